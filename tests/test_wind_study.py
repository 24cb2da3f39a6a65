"""The wind study: the two wind-as-input views of the GPRV, the paper's model in its zero-wind form, the study's rows.

References: the GPRV's f itself and its embedding's matrices evaluated at w = 0 (`Embedding.matrices`), a
different code path from the derived systems' own symbolic builds and kernels.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml
from conftest import job_counts, run_snakemake, sample_paper_box

from lpvkit.data.pi import PiTable
from lpvkit.evaluation.compiled import compile_model, compile_nonlinear
from lpvkit.evaluation.wind_closed_loop import closed_loop_record, closed_loop_setup
from lpvkit.evaluation.wind_formulations import EXACT, FORMULATIONS
from lpvkit.evaluation.wind_study import (
    DNNSettings,
    exact_row,
    fit_formulation,
    fit_models,
    formulation_rows,
    study_data,
    zero_wind_model,
)
from lpvkit.reduction.pca_methods import fit_cell
from lpvkit.systems.wind_input import wind_as_input
from lpvkit.tracking.sweep import WIND_TABLE


@pytest.fixture(scope="module")
def views(gprv_system):
    return wind_as_input(gprv_system), wind_as_input(gprv_system, at_zero=True)


def flight_box(n: int, seed: int):
    """Points of the paper's box near gliding flight (airspeed 8-20 m/s, |η| < 70°, 100-5,500 m), wind up to 18 m/s."""
    x, u, w = sample_paper_box(n, seed, max_euler=np.radians(70.0))
    rng = np.random.default_rng(seed + 1)
    x[:, 2] = 6.371e6 + rng.uniform(100.0, 5500.0, n)
    x[:, 6:9] = rng.uniform([8.0, -4.0, -2.0], [20.0, 4.0, 6.0], (n, 3))
    return x, u, w


def frozen_at_zero(embedding, x, u, w):
    """A(x, u, 0)x + B_u(x, u, 0)u + B_w(x, u, 0)w from the GPRV's own embedding (the reference of f₀)."""
    A, B_u, B_w = embedding.matrices(x, u, np.zeros_like(w))
    return np.einsum("nij,nj->ni", A, x) + np.einsum("nij,nj->ni", B_u, u) + np.einsum("nij,nj->ni", B_w, w)


def relative(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_the_wind_scheduled_embedding_is_exact_with_the_wind_on(gprv_system, views) -> None:
    scheduled, _ = views
    x, u, w = flight_box(4000, seed=1)
    f = gprv_system.f(x, u, w)
    inputs = np.hstack([u, w])
    assert scheduled.n_u == 5 and scheduled.n_w == 0
    assert relative(scheduled.f(x, inputs), f) < 1e-12
    embedding = scheduled.embedding()
    assert embedding.n_theta == 87 and sum(e.matrix == "B_u" and e.col >= 2 for e in embedding.entries) == 18
    assert relative(embedding.derivative(x, inputs), f) < 1e-12  # A x + [B_u B_w][u; w] = f, every B_w entry scheduled
    A, B_u, B_w = gprv_system.embedding(wind=True).matrices(x, u, w)  # the same with the wind as a disturbance
    assert relative(np.einsum("nij,nj->ni", A, x) + np.einsum("nij,nj->ni", B_u, u) + np.einsum("nij,nj->ni", B_w, w), f) < 1e-12


def test_the_zero_wind_view_is_the_embedding_frozen_at_w_0(gprv_system, gprv_embedding, views) -> None:
    _, zero_wind = views
    x, u, w = flight_box(4000, seed=2)
    reference = frozen_at_zero(gprv_system.embedding(wind=True), x, u, w)
    inputs = np.hstack([u, w])
    assert relative(zero_wind.f(x, inputs), reference) < 1e-12
    assert relative(zero_wind.embedding().derivative(x, inputs), reference) < 1e-12
    calm = np.hstack([u, np.zeros_like(w)])
    assert relative(zero_wind.f(x, calm), gprv_system.f(x, u)) < 1e-12  # f₀(x, [u; 0]) = f(x, u, 0)
    assert relative(zero_wind.f(x, inputs), gprv_system.f(x, u, w)) > 0.05  # and in wind it is another model
    assert relative(compile_nonlinear(zero_wind)(x, inputs), reference) < 1e-12
    trims = zero_wind.trim_points(zero_wind)
    assert all(np.array_equal(uz[2:], np.zeros(3)) and uz.size == 5 for _, uz in trims.values())
    family_x, family_u = zero_wind.trim_family(zero_wind)  # the GPRV's steady flights, in calm air
    calm_x, calm_u = gprv_system.trim_family(gprv_system)
    np.testing.assert_array_equal(family_x, calm_x)
    np.testing.assert_array_equal(family_u, np.hstack([calm_u, np.zeros((calm_u.shape[0], 3))]))


def calm_table(system, embedding, n: int, seed: int) -> PiTable:
    """A Π table of calm points of the flight box (Γ at w = 0)."""
    x, u, _ = flight_box(n, seed)
    gamma = embedding.gamma(x, u)
    columns = {**dict(zip(system.state_names, x.T)), **dict(zip(system.input_names, u.T)), **dict(zip(embedding.names, gamma.T))}
    return PiTable(columns=columns, metadata={"gamma_names": list(embedding.names), "wind": False})


def windy_table(system, embedding, n: int, seed: int) -> PiTable:
    """A Π table of windy points of the flight box (Γ at the wind, w columns)."""
    x, u, w = flight_box(n, seed)
    gamma = embedding.gamma(x, u, w)
    columns = {**dict(zip(system.state_names, x.T)), **dict(zip(system.input_names, u.T)),
               **dict(zip(system.disturbance_names, w.T)), **dict(zip(embedding.names, gamma.T))}
    return PiTable(columns=columns, metadata={"gamma_names": list(embedding.names), "wind": True})


@pytest.fixture(scope="module")
def data(gprv_system, gprv_embedding):
    tables = [calm_table(gprv_system, gprv_embedding, 3000, 10), calm_table(gprv_system, gprv_embedding, 1500, 11),
              windy_table(gprv_system, gprv_embedding, 3000, 12), windy_table(gprv_system, gprv_embedding, 1500, 13)]
    return study_data(gprv_system, *tables)


@pytest.mark.parametrize("method", ["pca", "pca-xdot-ls-ga"])
def test_the_paper_model_in_its_zero_wind_form_adds_B_w_at_zero_wind(gprv_system, data, method) -> None:
    model = fit_cell(method, gprv_system, data.calm_train, 3, "minmax").model
    converted = zero_wind_model(model, gprv_system, data.zero_wind)
    x, inputs = data.windy
    u, w = inputs[:, :2], inputs[:, 2:]
    embedding = gprv_system.embedding(model.embedding_route, wind=True)
    B_w = embedding.matrices(x, u, np.zeros_like(w))[2]
    reference = model.derivative(x, u) + np.einsum("nij,nj->ni", B_w, w)
    assert converted.n_u == 5 and converted.n_theta_hat == 3 + 18
    assert relative(converted.derivative(x, inputs), reference) < 1e-10
    assert relative(compile_model(converted)(x, inputs), reference) < 1e-9  # the flights' compiled kernel agrees


def test_the_zero_wind_form_flies_the_calm_model_exactly_in_calm_air(gprv_system, data) -> None:
    """With w = 0 replayed, the paper model's zero-wind form (5 inputs, 3 + 18 θ̂) flies the calm model's flight."""
    from lpvkit.evaluation.flight import FlightInputs, fly, flight_stops
    from lpvkit.systems.gprv import trim

    model = fit_cell("pca-ls", gprv_system, data.calm_train, 5, "minmax").model
    glide = trim(gprv_system, 3000.0)
    x0 = glide.x.copy()
    steps = 4000  # 10 s at 400 Hz
    brakes = np.tile(glide.u, (steps, 1))
    stops = flight_stops(gprv_system)
    calm = fly(compile_model(model), FlightInputs(x0, brakes, 0.0025, steps, "trim"), stops)
    zero = fly(compile_model(zero_wind_model(model, gprv_system, data.zero_wind)),
               FlightInputs(x0, np.hstack([brakes, np.zeros((steps, 3))]), 0.0025, steps, "trim"), stops)
    assert calm.status == zero.status and calm.x.shape == zero.x.shape and calm.x.shape[0] > 100
    np.testing.assert_allclose(zero.x, calm.x, rtol=1e-9, atol=1e-6)


def test_full_dimension_reductions_reach_the_exact_formulations(gprv_system, data) -> None:
    """At n_θ̂ = n_θ PCA keeps Γ whole: the wind-scheduled model is f itself, the paper's model is f₀."""
    exact = exact_row(data)
    assert exact["formulation"] == EXACT and exact["rms_e_xdot_per_sample_calm"] < 1e-12
    assert exact["rms_e_xdot_per_sample_windy"] > 0.01  # scheduling at w = 0 costs something in wind
    scheduled = fit_formulation(data, "scheduled", "pca", "std", 87)
    x, inputs = data.windy
    assert relative(scheduled.derivative(x, inputs), data.true_windy) < 1e-8
    (paper,) = formulation_rows(data, "paper", "pca", "std", [69], log=lambda line: None)
    assert paper["rms_e_xdot_per_sample_windy"] == pytest.approx(exact["rms_e_xdot_per_sample_windy"], rel=1e-6)
    assert paper["rms_e_xdot_per_sample_calm"] < 1e-8


def test_formulation_rows_report_every_n(data) -> None:
    for formulation in FORMULATIONS:
        rows = formulation_rows(data, formulation, "pca-ls", "minmax", [1, 3], log=lambda line: None)
        assert [(r["formulation"], r["method"], r["n"]) for r in rows] == [(formulation, "pca-ls", 1), (formulation, "pca-ls", 3)]
        for row in rows:
            assert all(np.isfinite(row[k]) and row[k] >= 0 for k in row if k.startswith(("rms_e", "max_e")))
            assert "flights" not in row  # no reference flights given


TINY_DNN = DNNSettings(protocol="fast", overrides={"epochs": 2, "hidden": [16, 16]}, seed=7)
"""A DNN of the paper's structure, small and short enough for a unit test (the properties hold for any weights)."""


def test_a_dnn_paper_model_in_its_zero_wind_form_adds_B_w_at_zero_wind(gprv_system, gprv_embedding, data) -> None:
    """The DNN's MLP joined by the exact B_w(x, u, 0) entries: the calm DNN model plus B_w(x, u, 0)w, NumPy and compiled."""
    from lpvkit.reduction.dnn.estimator import DNNReducer, from_dnn

    x_train, u_train = data.calm_train.signals(gprv_system)
    reducer = DNNReducer(2, "minmax", {"preset": "fast", "epochs": 2, "hidden": [16, 16]}, random_state=3)
    model = from_dnn(gprv_embedding, reducer.fit(np.hstack([x_train, u_train]), data.calm_train.gamma()), "dnn-fast")
    converted = zero_wind_model(model, gprv_system, data.zero_wind)
    x, inputs = data.windy
    u, w = inputs[:, :2], inputs[:, 2:]
    B_w = gprv_system.embedding(wind=True).matrices(x, u, np.zeros_like(w))[2]
    reference = model.derivative(x, u) + np.einsum("nij,nj->ni", B_w, w)
    assert converted.scheduling_map.kind == "zero-wind" and converted.n_u == 5 and converted.n_theta_hat == 2 + 18
    assert relative(converted.derivative(x, inputs), reference) < 1e-10
    compiled = compile_model(converted, data.zero_wind)
    assert compiled.family == "mlp-zero-wind" and compiled.n_w == 0
    assert relative(compiled(x, inputs), reference) < 1e-9
    calm = np.hstack([u, np.zeros_like(w)])
    assert relative(compiled(x, calm), model.derivative(x, u)) < 1e-9  # in calm air it is the calm model


def test_the_zero_wind_map_round_trips_and_refuses_a_map_with_an_embedding(gprv_system, data) -> None:
    from lpvkit.reduction.scheduling_map import scheduling_map_from_arrays
    from lpvkit.reduction.zero_wind_map import ZeroWindSchedulingMap

    (model,) = fit_models(data, "paper", "dnn-fast", "minmax", [2], TINY_DNN).values()
    smap = model.scheduling_map
    rebuilt = scheduling_map_from_arrays("zero-wind", smap.to_arrays(), smap.embedding)
    x, inputs = data.windy
    np.testing.assert_array_equal(rebuilt(x, inputs), smap(x, inputs))
    pca = fit_cell("pca", gprv_system, data.calm_train, 2, "minmax").model.scheduling_map
    with pytest.raises(ValueError, match="evaluates an embedding"):
        ZeroWindSchedulingMap(pca, smap.embedding, [0], 2)


def test_dnn_methods_fit_every_formulation(data) -> None:
    """A DNN method trains its n together for each formulation; the scheduled model (wind among the MLP's inputs, a
    system that is not registered) compiles and agrees with its NumPy derivative."""
    for formulation in FORMULATIONS:
        rows = formulation_rows(data, formulation, "dnn-fast", "minmax", [1, 2], log=lambda line: None, dnn=TINY_DNN)
        assert [(r["method"], r["n"]) for r in rows] == [("dnn-fast", 1), ("dnn-fast", 2)]
        assert all(np.isfinite(r[k]) for r in rows for k in r if k.startswith(("rms_e", "max_e")))
    models = fit_models(data, "scheduled", "dnn-fast", "minmax", [2], TINY_DNN)
    model = models[2]
    assert model.scheduling_map.kind == "dnn" and model.scheduling_map.n_inputs == 12 + 5 and model.system_name == "gprv_wind"
    x, inputs = data.windy
    compiled = compile_model(model, data.scheduled)
    assert compiled.family == "mlp" and compiled.n_w == 0
    assert relative(compiled(x, inputs), model.derivative(x, inputs)) < 1e-9


def test_closed_loop_landings_fly_each_view_in_the_wind_field(gprv_system, data) -> None:
    """The trim LQR lands the nonlinear GPRV from two 1 km starts, in wind and calm; through the disturbance adapter the
    wind-scheduled view's exact f (f itself) flies the same landings to the millimetre, f₀ another one in wind."""
    setup = closed_loop_setup(gprv_system, {"start_altitude": 1000.0, "start_offset": 800.0}, 11, 2, None, 1000.0, 0.25)
    assert all(start.wind.enabled for start in setup.starts["wind"]) and not any(start.wind.enabled for start in setup.starts["calm"])
    assert all(landing.landed and landing.miss < 150.0 for landings in setup.references.values() for landing in landings)
    same = closed_loop_record(compile_nonlinear(data.scheduled), setup)
    for condition in ("wind", "calm"):
        assert same[f"closed_loop_{condition}_landed"] == 2 and same[f"closed_loop_{condition}_deviation_max_m"] < 1e-3
        assert same[f"closed_loop_{condition}_misses_m"] == pytest.approx([landing.miss for landing in setup.references[condition]],
                                                                          abs=1e-3)
    zero = exact_row(data, closed_loop=setup)
    assert zero["closed_loop_wind_flights"] == 2 and zero["closed_loop_wind_deviation_max_m"] > 1.0  # f₀ is another model in wind
    assert zero["closed_loop_calm_deviation_max_m"] < 1e-3  # and f itself in calm air (f₀(x, [u; 0]) = f(x, u, 0))
    summary = setup.summary()
    assert summary["controller"] == "lqr-trim" and len(summary["nonlinear"]["wind"]) == 2 and summary["nonlinear"]["calm"][0]["landed"]


@pytest.mark.workflow
def test_the_smoke_runs_wind_study(smoke_run) -> None:
    results, configfile = smoke_run
    study = yaml.safe_load(configfile.read_text())["wind_study"]
    record = json.loads((results / "wind" / "study.json").read_text())
    rows = record["rows"]
    expected = {(f, m, n) for f in FORMULATIONS for m in study["methods"] for n in study["n"]} | {(EXACT, "exact", 87)}
    assert {(r["formulation"], r["method"], r["n"]) for r in rows} == expected
    validation = yaml.safe_load(configfile.read_text())["simulation"]["validation_descents"]
    for row in rows:
        if row["formulation"] == EXACT or row["n"] in study["flight_n"]:
            assert row["flights"] == validation and row["flights_landed"] + row["flights_diverged"] <= validation
            assert (row["touchdown_distance_max_m"] is None) == (row["flights_landed"] < validation)
            for condition in ("wind", "calm"):
                landed = row[f"closed_loop_{condition}_landed"]
                assert row[f"closed_loop_{condition}_flights"] == validation and landed <= validation
                assert (row[f"closed_loop_{condition}_miss_max_m"] is None) == (landed < validation)
        else:
            assert "closed_loop_wind_flights" not in row
    nonlinear = record["closed_loop"]["nonlinear"]
    assert record["closed_loop"]["controller"] == "lqr-trim" and all(len(nonlinear[c]) == validation for c in ("wind", "calm"))
    assert record["data"]["horizontal_wind_max_m_s"] > 1.0  # the descents flew in wind
    with open(results / "wind" / "study.csv") as handle:
        assert len(list(csv.DictReader(handle))) == len(rows)
    assert (results / "wind" / "wind.png").stat().st_size > 10_000
    summary = [line for line in (results / "wind" / "data" / "descents.csv").read_text().splitlines() if line]
    assert len(summary) > validation  # a header and one line per windy descent
    logged = json.loads((results / "mlflow" / "sweep.json").read_text())["artifacts"]
    assert {"wind/study.csv", "wind/study.json", "wind/wind.png", WIND_TABLE} <= set(logged)  # in the sweep's MLflow run


@pytest.mark.workflow
def test_turning_the_wind_study_off_reruns_only_the_sweep_run_logging(smoke_run, tmp_path) -> None:
    """The calm workflow does not depend on the wind study: switched off, only the sweep run's logging reruns (the
    config it logs, settings/config.json, and track_sweep, which logs the study's files when it is on)."""
    results, configfile = smoke_run
    config = yaml.safe_load(configfile.read_text())
    config["wind_study"] = {**config["wind_study"], "enabled": False}
    calm = tmp_path / "calm.yaml"
    calm.write_text(yaml.safe_dump(config, sort_keys=False))
    plan = run_snakemake(calm, extra=("-n", "--nolock"))
    assert plan.returncode == 0, plan.stderr[-3000:]
    assert job_counts(plan.stdout + plan.stderr) == {"settings_file": 1, "track_sweep": 1, "all": 1}


def test_the_wind_figure_adds_the_closed_loop_panel_where_the_rows_have_it() -> None:
    """Three panels when the rows hold closed-loop landings; a gap is drawn only where every closed-loop flight landed."""
    from lpvkit.plots.wind import wind_figure

    def row(formulation, n, landed, gap):
        return {"formulation": formulation, "method": "pca", "normalization": "minmax", "n": n, "rms_e_xdot_per_sample_windy": 1.0 + n,
                "flights": 2, "flights_landed": 2, "touchdown_distance_max_m": 100.0 * n, "closed_loop_wind_flights": 2,
                "closed_loop_wind_landed": landed, "closed_loop_wind_deviation_max_m": gap}

    rows = [row("paper", 3, 2, 50.0), row("paper", 5, 1, 7.0), row("scheduled", 3, 2, 20.0)]
    figure = wind_figure(rows)
    assert len(figure.axes) == 3
    paper_line = next(line for line in figure.axes[2].get_lines() if len(line.get_xdata()) == 2)
    np.testing.assert_array_equal(paper_line.get_ydata(), [50.0, np.nan])  # n = 5 lost a flight: a cross, not its short gap
    calm_rows = [{k: v for k, v in r.items() if not k.startswith("closed_loop")} for r in rows]
    assert len(wind_figure(calm_rows).axes) == 2

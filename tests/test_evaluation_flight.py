"""Open-loop flights: compiled right-hand sides, a full-rank PCA model on the nonlinear trajectory, divergence."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

import lpvkit
from conftest import ROOT
from lpvkit.cli import main as lpvkit_main
from lpvkit.configuration import load_config
from lpvkit.evaluation.cli import main as evaluation_main
from lpvkit.evaluation.compiled import compile_model, compile_nonlinear
from lpvkit.evaluation.flight import flight_stops, fly, inputs_from_shard, save_reference
from lpvkit.evaluation.flight_metrics import compare_flights, descents_record
from lpvkit.reduction.lpv_model import AffineLPV
from lpvkit.reduction.dnn.forward import features
from lpvkit.reduction.dnn.scheduling_map import DNNSchedulingMap
from lpvkit.simulation.config import SimulationConfig
from lpvkit.simulation.runner import run_descent
from lpvkit.systems import gprv

TEN_MINUTES = 600.0


@pytest.fixture(scope="module")
def system():
    return gprv.system()


@pytest.fixture(scope="module")
def long_descent(tmp_path_factory, system):
    """A smoke-config validation descent released at 3000 m instead of 300 m, so it flies for more than 10 minutes."""
    config = load_config(ROOT / "config" / "smoke.yaml")
    section = {k: v for k, v in config["simulation"].items() if not k.endswith("_descents")}
    section.update(start_altitude=3000.0, max_duration=2400.0)
    path = tmp_path_factory.mktemp("long") / "traj-0000.parquet"
    run_descent(system, SimulationConfig.from_mapping(section), config["seed"], "validation", 0, path, log=lambda line: None)
    inputs = inputs_from_shard(path, system, duration=TEN_MINUTES)
    reference = fly(compile_nonlinear(system), inputs, flight_stops(system), "nonlinear")
    return path, inputs, reference


@pytest.fixture(scope="module")
def full_rank_cell(smoke_run, tmp_path_factory):
    """A PCA cell with n_θ̂ = the numerical rank, reduced from the smoke Π tables."""
    results, _ = smoke_run
    rank = json.loads((results / "sweep" / "pca" / "minmax" / "n1" / "cell.json").read_text())["numerical_rank"]
    cell = tmp_path_factory.mktemp("sweep") / "pca" / "minmax" / f"n{rank}"
    args = ["reduce-pca", "--pi-train", str(results / "data" / "pi_train.parquet"), "--pi-validation",
            str(results / "data" / "pi_validation.parquet"), "--n", str(rank), "--output", str(cell)]
    assert lpvkit_main(args) == 0
    return cell


def random_dnn_model(base: AffineLPV, x: np.ndarray, u: np.ndarray, n: int = 3, seed: int = 0) -> AffineLPV:
    """An AffineLPV scheduled by a random 4 × 32 tanh MLP map (the DNN map's layout), normalized on (x, u)."""
    rng = np.random.default_rng(seed)
    F = features(np.hstack([x, u]))
    widths, weights, biases, width = (32, 32, 32, 32), [], [], F.shape[1]
    for w in widths:
        weights.append(rng.normal(size=(width, w)) / np.sqrt(width))
        biases.append(0.1 * rng.normal(size=w))
        width = w
    smap = DNNSchedulingMap((3, 4, 5), F.mean(axis=0), 1.0 / (F.std(axis=0) + 1e-9), weights, biases,
                            0.1 * rng.normal(size=(width, n)), 0.1 * rng.normal(size=n), 0.1 * rng.normal(size=(F.shape[1], n)),
                            x.shape[1] + u.shape[1])
    M = 1e-3 * rng.normal(size=(n, *base.M0.shape)) * (base.M[:1] != 0)
    return AffineLPV(base.M0, M, base.names, base.entries, smap, "dnn", "gprv", "physical")


def test_compiled_derivatives_match_numpy(smoke_run, system, long_descent):
    """The numba right-hand sides equal f (nonlinear), and Â(ψ̂)x + B̂(ψ̂)u of the PCA and MLP maps, to round-off."""
    results, _ = smoke_run
    _, inputs, reference = long_descent
    x, u = reference.x[::997], inputs.u[::997][: reference.x[::997].shape[0]]
    np.testing.assert_allclose(compile_nonlinear(system)(x, u), system.f(x, u), rtol=0, atol=1e-12 * np.abs(system.f(x, u)).max())
    pca = lpvkit.load_model(results / "sweep" / "pca" / "std" / "n3")
    dnn = random_dnn_model(pca, x, u)
    for model in (pca, dnn):
        want = model.derivative(x, u)
        got = compile_model(model)(x, u)
        assert np.max(np.abs(got - want) / np.abs(want).max(axis=0)) < 1e-12, model.method


def test_full_rank_pca_stays_on_the_nonlinear_trajectory_for_ten_minutes(system, long_descent, full_rank_cell):
    """n_θ̂ = rank reproduces Γ, so the self-scheduled flight stays within 1 m of the nonlinear one over 600 s."""
    _, inputs, reference = long_descent
    stops = flight_stops(system)
    flight = fly(compile_model(lpvkit.load_model(full_rank_cell)), inputs, stops, "full rank")
    record = compare_flights(reference, flight, system, stops.radius)
    assert flight.status == "time-up" and record["compared_until_s"] == pytest.approx(TEN_MINUTES)
    assert np.linalg.norm(reference.x[-1, :3] - reference.x[0, :3]) > 1000.0  # it really flew
    assert record["position_error_max_m"] < 1.0
    assert max(record["state_rms"].values()) < 1e-3


def test_poor_model_deviates_measurably(smoke_run, system, long_descent):
    """n_θ̂ = 1 leaves the nonlinear trajectory by more than 10 m (or diverges and is stopped, not raised)."""
    results, _ = smoke_run
    _, inputs, reference = long_descent
    stops = flight_stops(system)
    flight = fly(compile_model(lpvkit.load_model(results / "sweep" / "pca" / "minmax" / "n1")), inputs, stops, "n = 1")
    record = compare_flights(reference, flight, system, stops.radius)
    assert record["position_error_max_m"] > 10.0
    assert np.all(np.isfinite(flight.x))


def test_a_diverging_model_is_recorded_by_the_cli(smoke_run, system, tmp_path):
    """An unstable model blows up: `fly` stops it, writes flight.json with diverged = true and exits 0."""
    results, _ = smoke_run
    model = lpvkit.load_model(results / "sweep" / "pca" / "minmax" / "n1")
    M0 = model.M0.copy()
    M0[6, 6] = M0[9, 9] = 5.0  # u̇ = 5u, ṗ = 5p: exponential growth
    cell = tmp_path / "sweep" / "pca" / "minmax" / "n1"
    lpvkit.reduction.save_model(model.replace(M0, model.M, "pca"), cell)
    inputs = inputs_from_shard(results / "data" / "shards" / "validation" / "traj-0000.parquet", system, overrun=10.0)
    reference = fly(compile_nonlinear(system), inputs, flight_stops(system), "nonlinear")
    stops = flight_stops(system)
    save_reference(tmp_path / "reference.npz", reference, inputs, stops.radius)
    short = inputs_from_shard(results / "data" / "shards" / "validation" / "traj-0000.parquet", system, duration=5.0)
    save_reference(tmp_path / "short.npz", fly(compile_nonlinear(system), short, stops), short, stops.radius)
    references = [str(tmp_path / "reference.npz"), str(tmp_path / "short.npz")]
    assert evaluation_main(["fly", "--cell", str(cell), "--reference", *references]) == 0
    record = json.loads((cell / "flight.json").read_text())
    assert record["diverged"] and record["status"] in ("blow-up", "non-finite", "euler-singularity")
    assert record["end_s"] < 20.0 and record["reference"] == references[0]  # the top level is the first reference's
    assert record["descents_flown"] == 2 and [d["end_s"] for d in record["descents"]][0] == record["end_s"]
    assert record["survival_min_s"] == min(d["end_s"] for d in record["descents"])
    assert not record["all_landed"] and record["touchdown_distance_max_m"] is None
    with np.load(cell / "flight.npz") as data:
        assert np.all(np.isfinite(data["x"]))


def test_a_landed_flight_records_its_first_order_touchdown_budget(smoke_run, system, full_rank_cell, tmp_path):
    """`lpvkit fly` adds to every landed descent its budget (`touchdown_budget(...).outcome()`, every state row) and
    to flight.json the worst prediction and each row's largest share."""
    from lpvkit.evaluation.flight import load_reference
    from lpvkit.evaluation.touchdown_budget import touchdown_budget
    from lpvkit.reduction import load_model

    results, _ = smoke_run
    path = results / "flights" / "validation-0000" / "reference.npz"
    out = tmp_path / "flight.json"
    assert evaluation_main(["fly", "--cell", str(full_rank_cell), "--reference", str(path), "--output-json", str(out),
                            "--output-npz", str(tmp_path / "flight.npz")]) == 0
    record = json.loads(out.read_text())
    (descent,) = record["descents"]
    assert descent["landed"] and set(descent["touchdown_budget_m"]) == set(system.state_names)
    reference, inputs = load_reference(path)
    expected = touchdown_budget(load_model(full_rank_cell), system, reference, inputs).outcome()
    assert descent["touchdown_first_order_m"] == pytest.approx(expected["touchdown_first_order_m"], rel=1e-12, abs=1e-12)
    assert descent["touchdown_budget_m"] == pytest.approx(expected["touchdown_budget_m"], rel=1e-12, abs=1e-12)
    assert record["touchdown_first_order_max_m"] == descent["touchdown_first_order_m"]
    assert record["touchdown_budget_m"] == descent["touchdown_budget_m"]
    outcome = lambda shift, r_x: {"end_s": 1.0, "landed": True, "diverged": False, "touchdown_distance_m": 1.0,  # noqa: E731
                                  "touchdown_first_order_m": shift, "touchdown_budget_m": {"r_x": r_x, "u": 1.0}}
    both = descents_record([outcome(2.0, 5.0), outcome(3.0, 0.5)])
    assert both["touchdown_first_order_max_m"] == 3.0 and both["touchdown_budget_m"] == {"r_x": 5.0, "u": 1.0}
    unlanded = {"end_s": 40.0, "landed": False, "diverged": True, "touchdown_distance_m": None}
    assert "touchdown_budget_m" not in descents_record([outcome(2.0, 5.0), unlanded])  # as touchdown_distance_max_m


def test_descents_record_aggregates_every_descent() -> None:
    """Counts, the shortest flight, the worst errors; the worst touchdown only when every descent landed."""
    outcome = lambda end, landed, touchdown, error: {"end_s": end, "landed": landed, "diverged": not landed,  # noqa: E731
                                                      "touchdown_distance_m": touchdown, "position_error_max_m": error}
    landed = descents_record([outcome(1330.0, True, 12.0, 40.0), outcome(1320.0, True, 30.0, 20.0)])
    assert (landed["descents_flown"], landed["descents_landed"], landed["all_landed"], landed["descents_diverged"]) == (2, 2, True, 0)
    assert landed["survival_min_s"] == 1320.0 and landed["touchdown_distance_max_m"] == 30.0
    assert landed["position_error_max_all_m"] == 40.0
    partial = descents_record([outcome(1330.0, True, 12.0, 40.0), outcome(35.0, False, None, 900.0)])
    assert partial["descents_landed"] == 1 and not partial["all_landed"] and partial["touchdown_distance_max_m"] is None
    assert partial["descents_diverged"] == 1
    assert partial["survival_min_s"] == 35.0 and partial["position_error_max_all_m"] == 900.0


def test_workflow_flights_of_the_smoke_cells(smoke_run):
    """Every flown smoke cell has its metrics; the reference flight landed where the validation descent did."""
    results, config = smoke_run
    settings = yaml.safe_load(config.read_text())
    flown = [n for n in settings["evaluation"]["flight_n"] if n in settings["sweep"]["n"]]
    reference = json.loads((results / "flights" / "validation-0000" / "reference.json").read_text())
    assert reference["landed"] and abs(reference["final_altitude_m"]) < 1e-6
    for method in settings["sweep"]["methods"]:
        for norm in settings["sweep"]["normalizations"]:
            for n in flown:
                record = json.loads((results / "sweep" / method / norm / f"n{n}" / "flight.json").read_text())
                assert record["cell"] == f"{method}/{norm}/n{n}" and record["compared_until_s"] > 0
                assert record["descents_flown"] == settings["simulation"]["validation_descents"]  # every validation descent
                assert record["status"] in ("landed", "time-up", "blow-up", "non-finite", "euler-singularity")

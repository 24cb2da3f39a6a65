"""Open-loop flights of a system without touchdown (the robot arm): its stops, metrics, CLI and figure.

The arm's flights replay an excitation trajectory's held currents from its initial state and run to the
end of the inputs unless a joint rate passes the arm's limit; the position error is in the joint angles [rad].
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from lpvkit.data.shards import read_shard
from lpvkit.evaluation.cli import main as evaluation_main
from lpvkit.evaluation.compiled import compile_model, compile_nonlinear
from lpvkit.evaluation.flight import flight_stops, fly, inputs_from_shard
from lpvkit.evaluation.flight_metrics import compare_flights
from lpvkit.plots.cli import main as plot_main
from lpvkit.reduction.lpv_model import from_pca
from lpvkit.reduction.model_io import save_model
from lpvkit.reduction.pca import PCAReducer
from lpvkit.simulation.excitation import ExcitationSettings, run_excitation
from lpvkit.systems import gprv, robot_arm

SETTINGS = ExcitationSettings(duration=6.0, dt=0.01, hold=(0.2, 0.8))


@pytest.fixture(scope="module")
def arm_shard(tmp_path_factory, arm_system):
    path = tmp_path_factory.mktemp("arm") / "traj-0000.parquet"
    run_excitation(arm_system, SETTINGS, 11, "validation", 0, path, log=lambda line: None)
    return path


@pytest.fixture(scope="module")
def arm_models(arm_system):
    """PCA models of the arm from Γ on its operating region: full order (n = 10, exact) and n = 2."""
    emb = arm_system.embedding()
    rng = np.random.default_rng(4)
    lo, hi = np.array(arm_system.operating_region.intervals()).T
    points = rng.uniform(lo, hi, (4_000, lo.size))
    x, u = points[:, : arm_system.n_x], points[:, arm_system.n_x :]
    gamma = emb.gamma(x, u)
    return {n: from_pca(emb, PCAReducer(n_components=n, normalization="std").fit(gamma, names=emb.names)) for n in (10, 2)}


def test_each_system_declares_its_stops(arm_system):
    """The GPRV stops at touchdown (R = earth radius) and on 7 limited states; the arm on its 2 joint rates, no touchdown."""
    g = flight_stops(gprv.system())
    assert g.radius == gprv.EARTH_RADIUS and list(g.position) == [0, 1, 2]
    assert sorted(g.limit_state.tolist()) == [4, 6, 7, 8, 9, 10, 11]
    arm = flight_stops(arm_system)
    assert arm.radius == 0.0 and list(arm.position) == [0, 1]
    assert arm.limit_state.tolist() == [2, 3] and np.all(arm.limit_value == robot_arm.RATE_LIMIT)


def test_the_nonlinear_flight_replays_the_trajectory(arm_system, arm_shard):
    """f flown with the shard's held inputs runs to the end of them (no touchdown) and gives the shard's states."""
    inputs = inputs_from_shard(arm_shard, arm_system)
    flight = fly(compile_nonlinear(arm_system), inputs, flight_stops(arm_system))
    states = read_shard(arm_shard, arm_system).matrix(arm_system.state_names)
    assert flight.status == "time-up" and not flight.diverged and flight.t[-1] == pytest.approx(SETTINGS.duration)
    np.testing.assert_allclose(flight.x, states[: flight.x.shape[0]], rtol=0, atol=1e-12)


def test_a_full_order_model_flies_on_the_nonlinear_trajectory(arm_system, arm_shard, arm_models):
    """n_θ̂ = n_ρ = 10 reproduces Γ: the flight stays within 1e-8 rad of f's; n = 2 strays measurably and is compared in rad."""
    inputs, stops = inputs_from_shard(arm_shard, arm_system), flight_stops(arm_system)
    reference = fly(compile_nonlinear(arm_system), inputs, stops)
    full = compare_flights(reference, fly(compile_model(arm_models[10]), inputs, stops), arm_system)
    assert full["status"] == "time-up" and full["compared_until_s"] == pytest.approx(SETTINGS.duration)
    assert full["position_error_max_rad"] < 1e-8 and max(full["state_rms"].values()) < 1e-8
    assert "touchdown_distance_m" not in full and "altitude_error_max_m" not in full
    reduced = compare_flights(reference, fly(compile_model(arm_models[2]), inputs, stops), arm_system)
    assert reduced["position_error_max_rad"] > 1e3 * full["position_error_max_rad"]


def test_a_diverging_arm_model_is_stopped_at_the_rate_limit(arm_system, arm_shard, arm_models):
    """q̈1 = 50 q̇1 blows up: the flight stops as "blow-up" before the end, every kept rate within the limit."""
    model = arm_models[2]
    M0 = model.M0.copy()
    M0[2, 2] = 50.0
    unstable = model.replace(M0, model.M, "pca")
    inputs = inputs_from_shard(arm_shard, arm_system)
    flight = fly(compile_model(unstable), inputs, flight_stops(arm_system))
    assert flight.status == "blow-up" and flight.diverged and flight.t[-1] < SETTINGS.duration
    assert np.all(np.abs(flight.x[:, 2:]) <= robot_arm.RATE_LIMIT)


def test_the_cli_flies_an_arm_cell_and_draws_its_states(arm_system, arm_shard, arm_models, tmp_path):
    """fly-reference and fly write the arm's flight files (position error in rad, no touchdown); plot flights draws them."""
    reference = tmp_path / "reference.npz"
    assert evaluation_main(["fly-reference", "--system", "robot_arm", "--shard", str(arm_shard), "--overrun", "0",
                            "--output", str(reference)]) == 0
    summary = json.loads(reference.with_suffix(".json").read_text())
    assert summary["status"] == "time-up" and len(summary["final_position_rad"]) == 2 and "final_altitude_m" not in summary
    cell = tmp_path / "sweep" / "pca" / "std" / "n2"
    save_model(arm_models[2], cell)
    assert evaluation_main(["fly", "--cell", str(cell), "--reference", str(reference)]) == 0
    record = json.loads((cell / "flight.json").read_text())
    assert record["status"] == "time-up" and record["descents_flown"] == 1 and record["descents_diverged"] == 0
    assert record["position_error_max_all_rad"] == record["position_error_max_rad"] > 0
    assert "all_landed" not in record and "touchdown_distance_max_m" not in record
    stem = tmp_path / "fig4_flights_pca_std"
    assert plot_main(["plot", "flights", "--system", "robot_arm", "--reference", str(reference), "--flights",
                      str(cell / "flight.npz"), "--output", str(stem), "--formats", "png"]) == 0
    assert stem.with_suffix(".png").stat().st_size > 10_000

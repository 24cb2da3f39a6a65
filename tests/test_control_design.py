"""The GPRV's inner loop synthesized on a reduced model over a box, then flown on the nonlinear vehicle.

References independent of the solver: the LQR of each vertex system (scipy's Riccati solver) bounds the
box's guaranteed cost from below; the nonlinear model f itself (RK4) flies the gain.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.io

from lpvkit.cli import main
from lpvkit.control.closed_loop import step_response
from lpvkit.control.design import (
    GPRV_INNER_LOOP,
    augment,
    design_box,
    linearization,
    trim_lqr,
)
from lpvkit.control.lmi import check_solution
from lpvkit.control.lqr import lqr
from lpvkit.control.polytope import box_vertex_systems
from lpvkit.reduction.lpv_model import from_pca
from lpvkit.reduction.model_io import save_model
from lpvkit.reduction.pca import PCAReducer
from lpvkit.regions.scheduling import scheduling_regions, write_regions
from lpvkit.systems import get_system
from lpvkit.systems.gprv import trim

BRAKED = 0.25  # symmetric brake of the trim: ±0.25 of authority both ways
SPREAD = np.array([500, 500, 300, 0.15, 0.08, 3.0, 1.0, 1.0, 0.5, 0.05, 0.03, 0.05])  # rows about the trim [state units]


@pytest.fixture(scope="module")
def braked_design():
    """An n = 3 PCA (min-max) model of the gravity-attitude route fitted on rows about the braked trim at 1 km,
    its hypercube's vertex systems, and the inner-loop design over them at a 0.02 1/s decay rate."""
    system = get_system("gprv")
    embedding = system.embedding("gravity-attitude")
    point = trim(system, 1000.0, delta=(BRAKED, BRAKED))
    rng = np.random.default_rng(5)
    x = point.x + rng.normal(size=(2000, 12)) * SPREAD
    u = np.clip(point.u + rng.normal(size=(2000, 2)) * 0.15, 0.0, 1.0)
    model = from_pca(embedding, PCAReducer(3, "minmax").fit(embedding.gamma(x, u), names=embedding.names), method="pca-ga")
    report = scheduling_regions(model.schedule(x, u), model.M0, model.M, ["hypercube"])
    region = report.regions["hypercube"]
    A_v, B_v, _ = box_vertex_systems(region.M0_box, region.M_box, system.n_x)
    design = design_box(A_v, B_v, system.state_names, GPRV_INNER_LOOP, box="hypercube", decay_rate=0.02)
    return system, point, A_v, B_v, design, model, report


def test_augment_keeps_the_controlled_states_and_appends_the_heading_integrator() -> None:
    system = get_system("gprv")
    A = np.arange(144.0).reshape(12, 12)
    B = np.arange(24.0).reshape(12, 2)
    A_z, B_z = augment(A, B, system.state_names, GPRV_INNER_LOOP)
    keep = [system.state_names.index(s) for s in GPRV_INNER_LOOP.states]
    assert A_z.shape == (10, 10) and B_z.shape == (10, 2)
    np.testing.assert_array_equal(A_z[:9, :9], A[np.ix_(keep, keep)])
    np.testing.assert_array_equal(A_z[9], np.eye(10)[GPRV_INNER_LOOP.states.index("psi")])
    np.testing.assert_array_equal(B_z[9], 0.0)
    assert GPRV_INNER_LOOP.names[-1] == "int_psi"
    with pytest.raises(ValueError, match="unknown state"):
        augment(A, B, system.state_names[:-1] + ("x",), GPRV_INNER_LOOP)


@pytest.mark.slow
def test_the_boxs_guaranteed_cost_is_a_verified_bound_above_every_vertexs_lqr_cost(braked_design) -> None:
    system, _, A_v, B_v, design, *_ = braked_design
    cost = design.guaranteed_cost
    assert cost.feasible and cost.check.passed
    assert design.best_decay.feasible and design.best_decay.decay_rate >= cost.decay_rate
    # no gain can do better on any one vertex than that vertex's LQR: the common bound lies above them all
    A_z, B_z = augment(A_v, B_v, system.state_names, GPRV_INNER_LOOP)
    Q, R = GPRV_INNER_LOOP.weights()
    W = np.diag(GPRV_INNER_LOOP.state_scale() ** 2)
    vertex_costs = [np.trace(W @ lqr(A_z[v], B_z[v], Q, R)[1]) for v in range(A_z.shape[0])]
    assert cost.cost_bound >= max(vertex_costs) * (1 - 1e-6)
    # the synthesized gain stabilizes every frozen system of the box with the requested decay rate
    closed = A_z + B_z @ cost.K[0]
    assert np.linalg.eigvals(closed).real.max() <= -cost.decay_rate + 1e-9
    record = design.to_record(lqr_cost=float(min(vertex_costs)))
    assert record["feasible"] and record["cost_bound_over_lqr"] >= 1.0
    assert record["coupling"] < 1e-5  # only the gravity terms on the position columns reach the inner loop


@pytest.mark.slow
def test_the_gain_holds_a_heading_step_on_the_nonlinear_gprv(braked_design) -> None:
    system, point, _, _, design, *_ = braked_design
    A, B = linearization(system, point.x, point.u)
    K_trim, _ = trim_lqr(A, B, system.state_names, GPRV_INNER_LOOP)
    for K in (design.guaranteed_cost.K[0], K_trim):  # the LMI gain of the reduced model, the exact trim's LQR
        flight = step_response(system, GPRV_INNER_LOOP, K, point.x, point.u, reference=[0.6], seconds=90.0)
        assert not flight.diverged and flight.t[-1] == pytest.approx(90.0)
        assert np.all((flight.u >= 0.0) & (flight.u <= 1.0))
        assert abs(flight.error[-1, 0]) < 0.01  # rad, from a 0.6 rad step
        assert flight.settling_time(0.05) < 60.0
        assert flight.saturation_fraction < 0.1


def test_the_step_response_is_the_documented_law_flown_by_rk4_on_f() -> None:
    """step_response against a plain loop of its docstring's law, u = clip(u* + K z), RK4 steps of `System.f`
    (the checked, batched evaluation; the loop itself calls the compiled point kernel): the same flight."""
    system = get_system("gprv")
    point = trim(system, 1000.0, delta=(BRAKED, BRAKED))
    A, B = linearization(system, point.x, point.u)
    K, _ = trim_lqr(A, B, system.state_names, GPRV_INNER_LOOP)
    dt, steps, reference = 0.01, 300, 0.6
    flight = step_response(system, GPRV_INNER_LOOP, K, point.x, point.u, reference=[reference], seconds=steps * dt, dt=dt)
    names = list(system.state_names)
    controlled = [names.index(s) for s in GPRV_INNER_LOOP.states]
    tracked = names.index(GPRV_INNER_LOOP.integral[0])
    x, integral = point.x.copy(), 0.0
    for k in range(steps):
        e = (x[tracked] - reference + np.pi) % (2 * np.pi) - np.pi  # the heading's error, wrapped
        z = np.r_[x[controlled] - point.x[controlled], integral]
        z[GPRV_INNER_LOOP.states.index(GPRV_INNER_LOOP.integral[0])] = e
        command = point.u + K @ z
        u = np.clip(command, 0.0, 1.0)
        assert np.array_equal(u, flight.u[k]) and flight.saturated[k] == bool(np.any(u != command))
        integral += 0.0 if flight.saturated[k] else e * dt
        k1 = system.f(x, u)
        k2 = system.f(x + dt / 2 * k1, u)
        k3 = system.f(x + dt / 2 * k2, u)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + system.f(x + dt * k3, u))
        assert np.array_equal(x, flight.x[k + 1]), k
    assert not flight.diverged and flight.x.shape == (steps + 1, system.n_x)


def test_the_linearization_matches_f_to_first_order() -> None:
    system = get_system("gprv")
    point = trim(system, 1000.0, delta=(BRAKED, BRAKED))
    A, B = linearization(system, point.x, point.u)
    dx, du = 1e-4 * SPREAD, np.array([1e-4, -2e-4])
    predicted = system.f(point.x, point.u) + A @ dx + B @ du
    actual = system.f(point.x + dx, point.u + du)
    assert np.abs(actual - predicted).max() < 1e-6 * max(1.0, np.abs(A @ dx + B @ du).max())


@pytest.mark.slow
def test_control_cell_writes_a_checked_controller_and_its_flight(braked_design, tmp_path, capsys) -> None:
    system, point, A_v, B_v, _, model, report = braked_design
    cell = tmp_path / "sweep" / "pca-ga" / "minmax" / "n3"
    save_model(model, cell)
    write_regions(cell, report, system.n_x)
    assert main(["control-cell", "--cell", str(cell), "--boxes", "min-volume", "--output", str(cell / "controller.json")]) == 2
    assert "has no box 'min-volume'" in capsys.readouterr().err
    assert main(["control-cell", "--cell", str(cell), "--output", str(cell / "controller.json")]) == 0
    record = json.loads((cell / "controller.json").read_text())
    box = record["boxes"]["hypercube"]
    assert box["feasible"] and box["check"]["passed"] and box["cost_bound_over_lqr"] >= 1.0
    assert not box["step"]["diverged"] and box["step"]["settling_time_s"] < 60.0
    assert not record["lqr"]["step"]["diverged"]
    saved = np.load(cell / "controller.npz")
    assert list(saved["names"]) == list(GPRV_INNER_LOOP.names)
    A_z, B_z = augment(A_v, B_v, system.state_names, GPRV_INNER_LOOP)  # the saved gain, re-checked from the saved X
    assert check_solution(A_z, B_z, saved["hypercube.X"], saved["hypercube.K"], decay_rate=record["decay_rate"],
                          Q=GPRV_INNER_LOOP.weights()[0], R=GPRV_INNER_LOOP.weights()[1],
                          state_scale=GPRV_INNER_LOOP.state_scale(), input_scale=GPRV_INNER_LOOP.input_scales).passed
    mat = scipy.io.loadmat(cell / "controller.mat", squeeze_me=True, struct_as_record=False)
    np.testing.assert_allclose(mat["hypercube"].K, saved["hypercube.K"])
    np.testing.assert_allclose(mat["x_trim"], point.x)


def test_control_cell_refuses_a_system_without_an_inner_loop() -> None:
    from lpvkit.control.cli import inner_loop_of

    with pytest.raises(ValueError, match="leave control.cells empty"):
        inner_loop_of(get_system("robot_arm"))

"""LMI state-feedback synthesis (lpvkit.control) against answers known independently of the solver.

References: a single vertex's guaranteed cost is the LQR cost (scipy's Riccati solver, python-control's
lqr); a mode no input reaches bounds the decay rate; a polytope whose input matrix passes through zero
cannot be stabilized; a scalar polytope's common-gain cost by brute force over the gain; time-varying
simulations that must respect the guaranteed decay and input bounds.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
import scipy.linalg

from lpvkit.control import design, lmi
from lpvkit.control.design import InnerLoop, design_box
from lpvkit.control.lmi import check_solution, max_decay_rate, synthesize
from lpvkit.control.lqr import lqr
from lpvkit.control.polytope import (
    box_vertex_systems,
    coupling,
    multilinear_weights,
    subsystem,
)

A2 = np.array([[0.0, 1.0], [2.0, -1.0]])
B2 = np.array([[0.0], [1.0]])
Q2, R2 = np.diag([1.0, 0.5]), np.array([[0.3]])


def uncontrollable_mode_polytope(c: float) -> tuple[np.ndarray, np.ndarray]:
    """ẋ1 = −c x1 (no input reaches it), ẋ2 = a x2 + b u with a ∈ [−1, 2], b ∈ [0.5, 2]: the best decay rate is c."""
    A = [np.diag([-c, a]) for a in (-1.0, 2.0) for _ in (0, 1)]
    B = [np.array([[0.0], [b]]) for _ in (0, 1) for b in (0.5, 2.0)]
    return np.array(A), np.array(B)


def double_integrator(b_range: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """ẋ = [[0, 1], [0, 0]] x + [0, b]ᵀ u, b over an interval: the two vertex systems."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    return np.array([A, A]), np.array([[[0.0], [b]] for b in b_range])


def switching_flight(A: np.ndarray, B: np.ndarray, K: np.ndarray, x0: np.ndarray, seconds: float,
                     seed: int = 0, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """x(t) of ẋ = Σ λ_v (A_v + B_v K_v) x with λ jumping to a random point of the simplex every step: the
    fastest scheduling variation; exact per step (matrix exponential). Returns times and states."""
    rng = np.random.default_rng(seed)
    steps = round(seconds / dt)
    closed = A + B @ (K if K.shape[0] == A.shape[0] else K[[0] * A.shape[0]])
    x = np.empty((steps + 1, x0.size))
    x[0] = x0
    for k in range(steps):
        weights = rng.dirichlet(np.full(A.shape[0], 0.3))
        x[k + 1] = scipy.linalg.expm(np.tensordot(weights, closed, axes=1) * dt) @ x[k]
    return np.arange(steps + 1) * dt, x


def test_one_vertex_guaranteed_cost_is_the_lqr_cost() -> None:
    control = pytest.importorskip("control")
    result = synthesize(A2[None], B2[None], Q=Q2, R=R2)
    K, P = lqr(A2, B2, Q2, R2)
    K_control, P_control, _ = control.lqr(A2, B2, Q2, R2)
    np.testing.assert_allclose(K, -K_control, rtol=1e-10)
    np.testing.assert_allclose(P, P_control, rtol=1e-10)
    assert result.feasible and result.check.passed
    # the LMI optimum is the Riccati solution: P_ARE ⪯ X⁻¹ for every feasible X, with equality at the optimum
    assert result.cost_bound == pytest.approx(np.trace(P), rel=1e-4)
    np.testing.assert_allclose(result.K[0], K, rtol=1e-3)
    assert np.linalg.eigvalsh(np.linalg.inv(result.X) - P).min() > -1e-6 * np.trace(P)


def test_lqr_refuses_an_unstabilizable_pair() -> None:
    with pytest.raises(ValueError, match="no stabilizing LQR gain"):
        lqr(np.diag([1.0, 2.0]), np.array([[1.0], [0.0]]), np.eye(2), np.eye(1))


def test_the_decay_rate_is_bounded_by_the_mode_no_input_reaches() -> None:
    c = 0.5
    A, B = uncontrollable_mode_polytope(c)
    best = max_decay_rate(A, B, tol=1e-3)
    assert best.feasible and best.check.passed
    assert best.decay_rate == pytest.approx(c, abs=2e-3)
    low, high = best.info["bracket"]
    assert low <= c <= high + 1e-9
    assert not synthesize(A, B, decay_rate=1.02 * c).feasible
    # the guarantee, independently of the solver: V(x) = xᵀX⁻¹x decays as e^{−2αt} under the fastest switching
    t, x = switching_flight(A, B, best.K, np.array([1.0, -2.0]), seconds=3.0)
    V = np.einsum("ti,ij,tj->t", x, np.linalg.inv(best.X), x)
    assert np.all(V <= V[0] * np.exp(-2 * best.decay_rate * t) * (1 + 1e-6))


def test_the_bisection_builds_its_sdp_once_and_decides_every_rate_as_a_fresh_synthesis(
        monkeypatch: pytest.MonkeyPatch) -> None:
    A, B = uncontrollable_mode_polytope(0.5)
    builds = []
    real_init = lmi._SDP.__init__

    def counted(self, problem, **options):
        builds.append(problem.decay_rate)
        real_init(self, problem, **options)

    monkeypatch.setattr(lmi._SDP, "__init__", counted)
    best = max_decay_rate(A, B, tol=1e-2, solvers=("CLARABEL",))
    rates = best.info["rates"]
    assert len(builds) == 1 and len(rates) == best.info["solves"] > 5  # one build, every rate re-solved on it
    monkeypatch.setattr(lmi._SDP, "__init__", real_init)
    for rate in rates:  # each answer is the one a fresh build gives: the parameter reaches every vertex block
        fresh = synthesize(A, B, decay_rate=rate, solvers=("CLARABEL",))
        assert fresh.feasible == (rate <= best.decay_rate), rate
    assert best.decay_rate == pytest.approx(0.5, abs=1e-2)


def test_a_box_proved_unable_to_meet_the_decay_rate_skips_the_cost_sdp_which_is_indeed_infeasible(
        monkeypatch: pytest.MonkeyPatch) -> None:
    A, B = uncontrollable_mode_polytope(0.5)  # no gain gives a decay rate above 0.5
    loop = InnerLoop(states=("a", "b"), integral=(), scales={"a": 1.0, "b": 1.0}, input_scales=(1.0,))
    Q, R = loop.weights()
    cost_calls = []
    real_synthesize = design.synthesize
    monkeypatch.setattr(design, "synthesize", lambda *a, **k: cost_calls.append(k) or real_synthesize(*a, **k))
    hopeless = design_box(A, B, ("a", "b"), loop, decay_rate=0.6)
    assert not cost_calls and hopeless.best_decay.info["proved_infeasible_from"] <= 0.6
    assert not hopeless.guaranteed_cost.feasible and "nor then 0.6 1/s" in hopeless.guaranteed_cost.status
    direct = synthesize(A, B, decay_rate=0.6, Q=Q, R=R)  # what the skipped SDP would have said
    assert not direct.feasible
    reachable = design_box(A, B, ("a", "b"), loop, decay_rate=0.3)
    assert len(cost_calls) == 1 and reachable.guaranteed_cost.feasible and reachable.guaranteed_cost.check.passed


def test_the_cost_bisection_improves_a_poor_verified_bound_to_near_the_sdps_optimum() -> None:
    from cvxpy.error import SolverError

    A, B = double_integrator((0.5, 2.0))
    Q, R = np.eye(2), np.array([[1.0]])
    optimum = synthesize(A, B, decay_rate=0.1, Q=Q, R=R)  # the cost SDP solves this one directly
    assert optimum.feasible and optimum.status == "optimal"
    problem = lmi._prepare(A, B, decay_rate=0.1, Q=Q, R=R)
    poor = lmi._cost_by_scaling(problem, ("CLARABEL",), SolverError)  # the decay solution scaled: verified, far off
    lower = lmi._vertex_lqr_bound(problem)
    assert lmi._check_scaled(problem, *poor[:2]).passed and lmi._cost_bound(problem, poor[0]) > 2 * optimum.cost_bound
    X, K, _ = lmi._cost_by_bisection(problem, ("CLARABEL",), SolverError, {}, poor, lower)
    bound = lmi._cost_bound(problem, X)
    assert lmi._check_scaled(problem, X, K).passed
    # valid (no verified bound beats the SDP's optimum, nor the vertex LQR costs), and within the bisection's accuracy
    assert lower <= optimum.cost_bound * (1 + 1e-6) <= bound * (1 + 1e-6) <= optimum.cost_bound * (1 + lmi.COST_RTOL) ** 2
    per_vertex = [np.trace(lqr(a + 0.1 * np.eye(2), b, Q, R)[1]) for a, b in zip(A, B)]
    assert lower == pytest.approx(max(per_vertex), rel=1e-9)


def test_a_polytope_whose_input_passes_through_zero_is_reported_infeasible() -> None:
    A, B = double_integrator((-1.0, 1.0))  # b = 0 lies in the polytope: the double integrator cannot be stabilized
    result = synthesize(A, B)
    assert not result.feasible and result.K is None
    assert "infeasible" in result.status
    assert not max_decay_rate(A, B).feasible
    A, B = double_integrator((0.5, 2.0))
    result = synthesize(A, B, decay_rate=0.2)
    assert result.feasible
    for weight in np.linspace(0.0, 1.0, 11):  # every frozen system of the polytope is stable with margin α
        closed = weight * (A[0] + B[0] @ result.K[0]) + (1 - weight) * (A[1] + B[1] @ result.K[0])
        assert np.linalg.eigvals(closed).real.max() <= -0.2 + 1e-9


def scalar_cost_brute_force(a: np.ndarray, b: np.ndarray, q: float, r: float) -> float:
    """min over a common gain k of the smallest p with 2(a_v + b_v k) p + q + r k² ≤ 0 at every vertex."""
    k = np.linspace(-40.0, 0.0, 400_001)
    closed = a[:, None] + b[:, None] * k[None, :]
    p = np.where(np.all(closed < 0, axis=0), np.max((q + r * k**2) / (-2 * closed), axis=0), np.inf)
    return float(p.min())


def test_a_scalar_polytopes_common_gain_cost_matches_brute_force() -> None:
    a, b, q, r = np.array([-1.0, 2.0, 0.5]), np.array([1.0, 1.5, 0.6]), 2.0, 0.7
    result = synthesize(a[:, None, None], b[:, None, None], Q=[[q]], R=[[r]])
    assert result.feasible
    assert result.cost_bound == pytest.approx(scalar_cost_brute_force(a, b, q, r), rel=1e-4)


def test_the_shared_cost_border_poses_the_bordered_problem_with_vertex_blocks_of_the_state_size() -> None:
    """A common gain's cost posed with one shared border (the default) and bordered at every vertex: the same
    optimal bound on a 3-state, 8-vertex polytope and on the brute-forced scalar one, each verified by the check;
    the shared SDP's vertex blocks are n_x square, the bordered ones n_x + rank Q + rank R."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(1, 3, 3)) + rng.normal(size=(8, 3, 3)) * 0.2  # open-loop unstable at every vertex
    B = rng.normal(size=(1, 3, 2)) + rng.normal(size=(8, 3, 2)) * 0.1
    Q, R = np.diag([1.0, 2.0, 0.5]), np.diag([1.0, 0.3])
    shared, bordered = (synthesize(A, B, decay_rate=0.05, Q=Q, R=R, cost_blocks=kind) for kind in lmi.COST_BLOCKS)
    assert shared.feasible and bordered.feasible and shared.check.passed and bordered.check.passed
    assert shared.cost_bound == pytest.approx(bordered.cost_bound, rel=1e-4)
    sizes = {kind: Counter(c.args[0].shape[0] for c in lmi._SDP(lmi._prepare(A, B, Q=Q, R=R, cost_blocks=kind)).sdp.constraints)
             for kind in lmi.COST_BLOCKS}  # the PSD blocks' sizes: X ⪰ εI, the vertex blocks, [[Z, W½], [W½, X]], the border
    assert sizes == {"shared": Counter({3: 1 + 8, 6: 1, 3 + 3 + 2: 1}), "bordered": Counter({3: 1, 3 + 3 + 2: 8, 6: 1})}
    a, b, q, r = np.array([-1.0, 2.0, 0.5]), np.array([1.0, 1.5, 0.6]), 2.0, 0.7
    for kind in lmi.COST_BLOCKS:
        scalar = synthesize(a[:, None, None], b[:, None, None], Q=[[q]], R=[[r]], cost_blocks=kind)
        assert scalar.cost_bound == pytest.approx(scalar_cost_brute_force(a, b, q, r), rel=1e-4)
    with pytest.raises(ValueError, match="cost_blocks"):
        synthesize(A, B, Q=Q, R=R, cost_blocks="stacked")


def test_vertex_gains_cost_the_worst_vertex_riccati_and_need_a_constant_input() -> None:
    a, b, q, r = np.array([-1.0, 0.5, 3.0]), 2.0, 1.0, 0.5
    # with one gain per vertex and a common p, each vertex is its own Riccati inequality: p ≥ p_ARE(a_v)
    p_are = r * (a + np.sqrt(a**2 + b**2 * q / r)) / b**2
    result = synthesize(a[:, None, None], np.full((3, 1, 1), b), Q=[[q]], R=[[r]], gain="vertex")
    assert result.feasible and result.K.shape == (3, 1, 1)
    assert result.cost_bound == pytest.approx(p_are.max(), rel=1e-4)
    common = synthesize(a[:, None, None], np.full((3, 1, 1), b), Q=[[q]], R=[[r]])
    # no common gain does better than vertex gains, to the solvers' relative accuracy (CVXOPT stops at a gap of reltol)
    assert common.cost_bound >= result.cost_bound * (1 - 2 * lmi.SOLVER_OPTIONS["CVXOPT"]["reltol"])
    np.testing.assert_allclose(result.gain_at(np.eye(3))[:, 0, 0], result.K[:, 0, 0])
    with pytest.raises(ValueError, match="does not vary"):
        synthesize(a[:, None, None], np.array([1.0, 2.0, 3.0])[:, None, None], gain="vertex")


def test_the_check_rejects_a_perturbed_solution(monkeypatch: pytest.MonkeyPatch) -> None:
    A, B = uncontrollable_mode_polytope(0.5)
    good = synthesize(A, B, decay_rate=0.3)
    assert good.feasible and check_solution(A, B, good.X, good.K[0], decay_rate=0.3).passed
    worse = -good.K[0]  # the sign flipped: positive feedback on the unstable vertices (a = 2)
    check = check_solution(A, B, good.X, worse, decay_rate=0.3)
    assert not check.passed and check.vertex_margins.min() < 0
    assert "FAILED" in check.summary()
    # a solver that returns that solution as "optimal" is not believed
    real_solve = lmi._solve

    def lying_solver(problem, solver, built=None):
        status, X, K, margin = real_solve(problem, solver, built)
        return status, X, -K, margin

    monkeypatch.setattr(lmi, "_solve", lying_solver)
    rejected = synthesize(A, B, decay_rate=0.3)
    assert not rejected.feasible and "rejected by the check" in rejected.status
    assert rejected.check is not None and not rejected.check.passed


@pytest.mark.slow
def test_input_bounds_hold_along_the_closed_loop_from_the_given_states() -> None:
    A, B = double_integrator((0.5, 2.0))
    x0 = np.array([[1.0, 0.0], [0.0, 1.0], [-0.7, 0.7]])
    free = synthesize(A, B, decay_rate=0.3, initial_states=x0)
    bounded = synthesize(A, B, decay_rate=0.3, input_bounds=[1.5], initial_states=x0)
    assert free.feasible and bounded.feasible
    assert bounded.check.passed and bounded.check.input_margins.min() > -1e-9
    ellipsoid_peak = np.sqrt(bounded.K[0] @ bounded.X @ bounded.K[0].T).item()  # max |Kx| on xᵀX⁻¹x ≤ 1
    assert ellipsoid_peak <= 1.5 * (1 + 1e-5) < np.sqrt(free.K[0] @ free.X @ free.K[0].T).item()
    for start in x0:
        _, x = switching_flight(A, B, bounded.K, start, seconds=4.0, seed=1)
        assert np.abs(x @ bounded.K[0].T).max() <= 1.5 * (1 + 1e-5)


def test_scaling_solves_a_badly_scaled_problem_in_its_own_units() -> None:
    # metres against radians: x = (position [m], angle [rad]); the same double integrator in those units
    scale = np.array([1e3, 1e-2])
    A, B = double_integrator((0.5, 2.0))
    A_units = A * (scale[None, :, None] / scale[None, None, :])  # x = D x̃: A = D Ã D⁻¹, B = D B̃
    B_units = B * scale[None, :, None]
    result = synthesize(A_units, B_units, decay_rate=0.2, state_scale=scale)
    assert result.feasible
    for v in range(2):  # the decay inequality in the original units: congruent to the scaled one, same signs
        closed = A_units[v] + B_units[v] @ result.K[0]
        block = closed @ result.X + result.X @ closed.T + 0.4 * result.X
        assert np.linalg.eigvalsh((block + block.T) / 2).max() < 0
    assert check_solution(A_units, B_units, result.X, result.K[0], decay_rate=0.2, state_scale=scale).passed


def test_bad_arguments_get_clear_errors() -> None:
    with pytest.raises(ValueError, match="B_vertices"):
        synthesize(np.zeros((2, 2, 2)), np.zeros((3, 2, 1)))
    with pytest.raises(ValueError, match="both Q and R"):
        synthesize(A2[None], B2[None], Q=Q2)
    with pytest.raises(ValueError, match="positive semidefinite"):
        synthesize(A2[None], B2[None], Q=-Q2, R=R2)
    with pytest.raises(ValueError, match="gain must be"):
        synthesize(A2[None], B2[None], gain="scheduled")


def test_vertex_weights_rebuild_the_affine_model_in_the_box() -> None:
    rng = np.random.default_rng(3)
    n, n_x, n_u = 3, 4, 2
    M0, M = rng.normal(size=(n_x, n_x + n_u)), rng.normal(size=(n, n_x, n_x + n_u))
    A_v, B_v, signs = box_vertex_systems(M0, M, n_x)
    assert A_v.shape == (8, n_x, n_x) and B_v.shape == (8, n_x, n_u)
    s = rng.uniform(-1, 1, size=(50, n))
    weights = multilinear_weights(s, signs)
    assert np.all(weights >= 0) and np.allclose(weights.sum(axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(weights @ signs, s, atol=1e-14)
    affine = M0 + np.tensordot(s, M, axes=1)
    np.testing.assert_allclose(np.tensordot(weights, A_v, axes=1), affine[:, :, :n_x], atol=1e-12)
    np.testing.assert_allclose(np.tensordot(weights, B_v, axes=1), affine[:, :, n_x:], atol=1e-12)
    A_sub, B_sub = subsystem(A_v, B_v, [1, 3], [0])
    np.testing.assert_array_equal(A_sub, A_v[:, [1, 3]][:, :, [1, 3]])
    np.testing.assert_array_equal(B_sub, B_v[:, [1, 3]][:, :, [0]])
    assert coupling(np.diag([1.0, 2.0]), [0]) == 0.0 and coupling(A_v, [0, 1]) > 0


def test_a_solvers_claim_that_a_cost_problem_is_infeasible_does_not_end_the_search(monkeypatch: pytest.MonkeyPatch) -> None:
    """At the solvers' stopping tolerances an infeasibility certificate of a cost problem can be wrong (CVXOPT said so of
    a default-run box whose scaled decay solution passes the check): the search goes on to the scaled decay solution
    and the bisection, whose bound the check verifies."""
    A, B = double_integrator((0.5, 2.0))
    Q, R = np.eye(2), np.array([[1.0]])
    optimum = synthesize(A, B, decay_rate=0.1, Q=Q, R=R)
    solve = lmi._solve

    def claim_infeasible(problem, solver, built=None, cost_bound=None):
        if problem.Cq is not None and cost_bound is None:  # the cost SDP itself: every solver says "infeasible"
            return "infeasible", None, None, None
        return solve(problem, solver, built, cost_bound)

    monkeypatch.setattr(lmi, "_solve", claim_infeasible)
    result = synthesize(A, B, decay_rate=0.1, Q=Q, R=R)
    assert result.feasible and result.check.passed and "bisection" in result.status
    assert optimum.cost_bound * (1 - 1e-6) <= result.cost_bound <= optimum.cost_bound * (1 + lmi.COST_RTOL) ** 2

"""Polytopic state-feedback synthesis by LMIs, and its check in NumPy, independent of the solver.

References: Boyd, El Ghaoui, Feron & Balakrishnan 1994, *Linear Matrix Inequalities in System and Control
Theory*, SIAM, ch. 5 (quadratic stabilization) and ch. 7 (guaranteed cost, input bounds); design note
``shared/design/control.md``.

The model ẋ = A(λ) x + B(λ) u, (A(λ), B(λ)) = Σ_v λ_v (A_v, B_v) with λ in the unit simplex, covers an affine
LPV model over a box exactly (`lpvkit.control.polytope`). With X ≻ 0 common to every vertex and Y_v = K_v X:

* **decay rate** α [1/s]: A_v X + X A_vᵀ + B_v Y_v + Y_vᵀ B_vᵀ + 2α X ≺ 0 at every vertex, so that
  V(x) = xᵀ X⁻¹ x decays at least as e^{−2αt} along every trajectory of λ, however fast λ varies;
* **guaranteed cost**: that block bordered by X Q^{1/2} and Y_vᵀ R^{1/2} (a Schur complement), so that
  ∫ xᵀ Q x + uᵀ R u dt ≤ x(0)ᵀ X⁻¹ x(0); the bound minimized is trace(W X⁻¹), the mean of x(0)ᵀ X⁻¹ x(0)
  over initial states of covariance W;
* **input bounds**: |u_k| ≤ ū_k on the ellipsoid {xᵀ X⁻¹ x ≤ 1}, which is made to hold the given initial
  states (it is invariant, so the bound holds for all time from there).

A common gain (Y_v = Y) holds for any B(λ). Vertex gains K_v, interpolated as K(λ) = Σ λ_v K_v, are proved by
the vertex conditions only when B does not vary (B(λ) K(λ) is otherwise quadratic in λ): `synthesize`
refuses them otherwise. Strict inequalities are solved as ⪯ −εI, X ⪰ εI, in scaled coordinates
(x = D_x x̃, u = D_u ũ with D the ``state_scale`` and ``input_scale`` magnitudes, so that metres and radians
are comparable); `check_solution` re-checks every block in NumPy from the returned X and K alone (strictly
negative beyond the rounding of its eigenvalues), and a solution that fails is returned as infeasible ("rejected by the check"): solvers
report "optimal_inaccurate". Infeasibility is a result, never an exception. Clarabel, CVXOPT and SCS are
tried in that order (`SOLVERS`); a guaranteed-cost problem asks CVXOPT, then Clarabel (`INTERIOR_POINT`). A
common gain's cost blocks share their border X Q^{1/2}, Yᵀ R^{1/2}: it is bounded once, by a slack, and each
vertex keeps an n_x-square block (`COST_BLOCKS`; `_SDP`).
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

GAINS = ("common", "vertex")
"""A common gain K, or one gain per vertex interpolated by the vertex weights."""
SOLVERS = ("CLARABEL", "CVXOPT", "SCS")
"""The SDP solvers tried, in order, until one returns a solution that passes the check. Clarabel stops with a
numerical error on some guaranteed-cost problems of the GPRV's inner loop that CVXOPT solves; SCS, a
first-order method, is the last resort for the decay problems, with a bounded number of iterations (a
guaranteed-cost problem asks `INTERIOR_POINT` only)."""
SOLVER_OPTIONS: dict[str, dict[str, Any]] = {"SCS": {"max_iters": 5000, "eps_abs": 1e-7, "eps_rel": 1e-7},
                                             "CVXOPT": {"feastol": 1e-5, "reltol": 1e-5}}
"""Options passed to a solver. SCS unbounded took 480 s on a 10-state, 8-vertex cost problem. CVXOPT at its
defaults (residuals 10⁻⁷, relative gap 10⁻⁶) went on at the GPRV's cost optima, where its dual residual stalled
near 10⁻⁶ and then grew until the KKT matrix was singular (a failure, the iterate lost): it now stops there
(residuals and relative gap 10⁻⁵), and the NumPy check decides, as for every solver."""
EPSILON = 1e-6
"""Default margin of the strict inequalities, in the scaled coordinates."""
CHECK_RTOL = 1e-11
"""Relative rounding allowance of the check: an eigenvalue within CHECK_RTOL·‖block‖ of zero counts as zero."""
INTERIOR_POINT = ("CVXOPT", "CLARABEL")
"""The solvers a guaranteed-cost problem and each cost-bound bisection step ask, in this order, of those given
(SCS's bounded iterations answer them too inaccurately: no SCS cost solution passed the check on the GPRV's
boxes). CVXOPT first: on the GPRV's boxes Clarabel stopped with a numerical error, or returned a point the
check rejected, where CVXOPT's answer passed."""
COST_BLOCKS = ("shared", "bordered")
"""How a common gain's cost blocks are posed (`synthesize`'s ``cost_blocks``): with their border shared through
one slack (the default), or bordered at every vertex."""
COST_RTOL = 0.1
"""Relative accuracy of the cost-bound bisection that stands in for a cost SDP the solvers fail on."""
B_CONSTANT_TOL = 1e-9
"""Relative variation of B over the vertices below which it counts as constant (vertex gains allowed)."""


@dataclass(frozen=True)
class LMICheck:
    """The NumPy check of a solution: every margin is positive when its inequality holds.

    Attributes
    ----------
    lyapunov_margin : float
        Smallest eigenvalue of the scaled X (X ≻ 0).
    vertex_margins : ndarray, shape (V,)
        −(largest eigenvalue) of each vertex's block, the decay (or bordered cost) inequality.
    input_margins : ndarray, shape (V_K, n_bounded)
        Smallest eigenvalue of each input-bound block [[ū_k², Y_k], [Y_kᵀ, X]], one row per gain; empty without bounds.
    initial_margins : ndarray, shape (N_0,)
        1 − x(0)ᵀ X⁻¹ x(0) of each given initial state; empty without them.
    scales : ndarray, shape (V + 1,)
        The 2-norm of X and of each vertex block: the margins are judged relative to them.
    tolerance : float
        Relative rounding allowance: a strict margin must exceed tolerance·scale, a non-strict one −tolerance·scale.
    """

    lyapunov_margin: float
    vertex_margins: NDArray
    input_margins: NDArray
    initial_margins: NDArray
    scales: NDArray
    tolerance: float = CHECK_RTOL

    @property
    def passed(self) -> bool:
        """Whether every inequality holds beyond the rounding of its eigenvalues."""
        allowance = self.tolerance * self.scales
        strict = self.lyapunov_margin > allowance[0] and bool(np.all(self.vertex_margins > allowance[1:]))
        loose = all(float(np.min(m)) > -self.tolerance * float(np.max(self.scales))
                    for m in (self.input_margins, self.initial_margins) if m.size)
        return bool(strict and loose)

    @property
    def worst_vertex(self) -> int:
        """The vertex whose inequality has the smallest margin."""
        return int(np.argmin(self.vertex_margins))

    def summary(self) -> str:
        """One line: passed or not, and the smallest margin of each kind."""
        parts = [f"X min eig {self.lyapunov_margin:.3g}",
                 f"vertex margin {np.min(self.vertex_margins):.3g} (vertex {self.worst_vertex} of {self.vertex_margins.size})"]
        if self.input_margins.size:
            parts.append(f"input-bound margin {np.min(self.input_margins):.3g}")
        if self.initial_margins.size:
            parts.append(f"initial-state margin {np.min(self.initial_margins):.3g}")
        return ("check passed: " if self.passed else "check FAILED: ") + ", ".join(parts) + f" (relative tolerance {self.tolerance:.0e})"

    def to_record(self) -> dict[str, Any]:
        """JSON-ready margins."""
        return {"passed": self.passed, "tolerance": self.tolerance, "lyapunov_margin": self.lyapunov_margin,
                "vertex_margin_min": float(np.min(self.vertex_margins)), "worst_vertex": self.worst_vertex,
                "vertex_margin_relative_min": float(np.min(self.vertex_margins / self.scales[1:])),
                "input_margin_min": float(np.min(self.input_margins)) if self.input_margins.size else None,
                "initial_margin_min": float(np.min(self.initial_margins)) if self.initial_margins.size else None}


@dataclass(frozen=True)
class Synthesis:
    """A state feedback u = K(λ) x synthesized over a polytope, or why none was found.

    Attributes
    ----------
    feasible : bool
        Whether the solver found a solution and `check` passed.
    status : str
        The solver's status, or why the solution was rejected.
    decay_rate : float
        The decay rate α the solution guarantees [1/s] (the one asked for).
    gain : str
        "common" or "vertex".
    K : ndarray, shape (V_K, n_u, n_x) or None
        The gain: one matrix for a common gain, one per vertex otherwise, in the original units.
    X : ndarray, shape (n_x, n_x) or None
        The Lyapunov matrix: V(x) = xᵀ X⁻¹ x, and the invariant ellipsoid {xᵀ X⁻¹ x ≤ 1}.
    cost_bound : float or None
        trace(W X⁻¹): the guaranteed bound on ∫ xᵀQx + uᵀRu dt averaged over x(0) of covariance W (None
        without Q and R).
    check : LMICheck or None
        The NumPy check of the solution (None when the solver returned none).
    solver : str
        The solver that answered.
    seconds : float
        Wall time of the solve and the check [s].
    info : dict
        Further figures of the search that found it (`max_decay_rate`: the bracket, the rates solved at).
    margin : float or None
        Without Q and R: the largest common margin t* of the vertex blocks (block ⪯ −t I, in the scaled
        coordinates, X ⪯ I where the conditions are homogeneous) that the solver found; feasible needs t* > ε,
        and t* ≤ 0 proves that no gain meets the decay rate (`proved_infeasible`). None with a cost, or when
        no solver answered.
    """

    feasible: bool
    status: str
    decay_rate: float
    gain: str
    K: NDArray | None = None
    X: NDArray | None = None
    cost_bound: float | None = None
    check: LMICheck | None = None
    solver: str = ""
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    margin: float | None = None

    @property
    def proved_infeasible(self) -> bool:
        """Whether the solver showed that no gain meets the decay rate at all (t* ≤ 0), not only none with margin ε.

        A guaranteed cost at that rate is then infeasible too: its blocks bound the decay blocks.
        """
        return self.margin is not None and self.margin <= 0.0

    def gain_at(self, weights: ArrayLike) -> NDArray:
        """K(λ) = Σ_v λ_v K_v at vertex weights λ (N, V) or (V,); the common gain for any λ.

        Raises
        ------
        ValueError
            If the synthesis found no gain.
        """
        if self.K is None:
            raise ValueError(f"no gain was synthesized: {self.status}")
        weights = np.asarray(weights, dtype=float)
        if self.gain == "common":
            return self.K[0] if weights.ndim == 1 else np.broadcast_to(self.K[0], (weights.shape[0], *self.K.shape[1:]))
        return np.tensordot(weights, self.K, axes=(-1, 0))

    def to_record(self) -> dict[str, Any]:
        """JSON-ready summary (no matrices)."""
        return {"feasible": self.feasible, "status": self.status, "decay_rate": self.decay_rate, "gain": self.gain,
                "cost_bound": self.cost_bound, "solver": self.solver, "seconds": self.seconds, "margin": self.margin,
                "check": None if self.check is None else self.check.to_record(), **self.info}


def _psd_sqrt(M: NDArray) -> NDArray:
    """A factor C with Cᵀ C = M for a symmetric PSD M (rows of zero eigenvalues dropped)."""
    values, vectors = np.linalg.eigh((M + M.T) / 2)
    if values.min(initial=0.0) < -1e-12 * max(1.0, float(np.abs(values).max(initial=0.0))):
        raise ValueError(f"a weight matrix must be positive semidefinite, its smallest eigenvalue is {values.min():.3g}")
    keep = values > 1e-14 * max(1.0, float(values.max(initial=0.0)))
    return np.sqrt(values[keep])[:, None] * vectors[:, keep].T


@dataclass(frozen=True)
class _Problem:
    """A synthesis problem in scaled coordinates (x = D_x x̃, u = D_u ũ)."""

    A: NDArray  # (V, n, n)
    B: NDArray  # (V, n, m)
    decay_rate: float
    gain: str
    Cq: NDArray | None  # (r_q, n): Q̃ = Cqᵀ Cq
    Cr: NDArray | None  # (r_r, m)
    W_half: NDArray  # (n, n)
    bounds: NDArray  # (m,) ū̃ (inf: none)
    initial: NDArray  # (N0, n)
    eps: float
    Dx: NDArray  # (n,)
    Du: NDArray  # (m,)
    cost_blocks: str = "shared"

    @property
    def n_gains(self) -> int:
        return self.A.shape[0] if self.gain == "vertex" else 1

    def vertex_block(self, v: int, X: Any, Y: Any, bmat: Any, zeros: Any, eye: Any, decay_rate: Any = None) -> Any:
        """The vertex's inequality block (−block ≻ 0 wanted): decay, bordered by the cost terms if any.

        ``decay_rate`` replaces the problem's (the SDP passes its cvxpy parameter).
        """
        A, B = self.A[v], self.B[v]
        rate = self.decay_rate if decay_rate is None else decay_rate
        L = A @ X + X @ A.T + B @ Y + Y.T @ B.T + 2.0 * rate * X
        if self.Cq is None:
            return L
        rq, rr = self.Cq.shape[0], self.Cr.shape[0]
        return bmat([[L, X @ self.Cq.T, Y.T @ self.Cr.T],
                     [self.Cq @ X, -eye(rq), zeros((rq, rr))],
                     [self.Cr @ Y, zeros((rr, rq)), -eye(rr)]])


def _prepare(A_vertices: ArrayLike, B_vertices: ArrayLike, *, decay_rate: float = 0.0, Q: ArrayLike | None = None,
             R: ArrayLike | None = None, cost_weight: ArrayLike | None = None, gain: str = "common",
             input_bounds: ArrayLike | None = None, initial_states: ArrayLike | None = None,
             state_scale: ArrayLike | None = None, input_scale: ArrayLike | None = None, eps: float = EPSILON,
             cost_blocks: str = "shared") -> _Problem:
    """Validate the arguments of `synthesize` (the same names and defaults) and scale them."""
    A = np.asarray(A_vertices, dtype=float)
    B = np.asarray(B_vertices, dtype=float)
    if A.ndim == 2:
        A, B = A[None], B[None]
    if A.ndim != 3 or A.shape[1] != A.shape[2] or B.ndim != 3 or B.shape[:2] != A.shape[:2]:
        raise ValueError(f"A_vertices must be (V, n_x, n_x) and B_vertices (V, n_x, n_u), got {A.shape} and {B.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError("the vertex systems hold non-finite entries")
    n, m = A.shape[1], B.shape[2]
    if gain not in GAINS:
        raise ValueError(f"gain must be one of {GAINS}, got {gain!r}")
    if cost_blocks not in COST_BLOCKS:
        raise ValueError(f"cost_blocks must be one of {COST_BLOCKS}, got {cost_blocks!r}")
    if gain == "vertex":
        variation = float(np.max(np.abs(B - B[0]))) / max(1.0, float(np.max(np.abs(B))))
        if variation > B_CONSTANT_TOL:
            raise ValueError(f"vertex gains need an input matrix B that does not vary over the box (relative variation "
                             f"{variation:.3g}): use gain='common', or filter the input so that B is constant")
    if not np.isfinite(decay_rate):
        raise ValueError(f"decay_rate must be finite, got {decay_rate}")
    if (Q is None) != (R is None):
        raise ValueError("give both Q and R for a guaranteed cost, or neither")
    Dx = np.ones(n) if state_scale is None else np.asarray(state_scale, dtype=float).reshape(n)
    Du = np.ones(m) if input_scale is None else np.asarray(input_scale, dtype=float).reshape(m)
    if np.any(Dx <= 0) or np.any(Du <= 0):
        raise ValueError("state_scale and input_scale must be positive magnitudes")
    A_s = A * (Dx[None, None, :] / Dx[None, :, None])
    B_s = B * (Du[None, None, :] / Dx[None, :, None])
    Cq = Cr = None
    if Q is not None:
        Q, R = np.asarray(Q, dtype=float), np.asarray(R, dtype=float)
        if Q.shape != (n, n) or R.shape != (m, m):
            raise ValueError(f"Q must be ({n}, {n}) and R ({m}, {m}), got {Q.shape} and {R.shape}")
        if np.linalg.eigvalsh((R + R.T) / 2).min() <= 0:
            raise ValueError("R must be positive definite")
        Cq = _psd_sqrt(Dx[:, None] * Q * Dx[None, :])
        Cr = _psd_sqrt(Du[:, None] * R * Du[None, :])
    W = np.eye(n) if cost_weight is None else np.asarray(cost_weight, dtype=float)
    if W.shape != (n, n):
        raise ValueError(f"cost_weight must be ({n}, {n}), got {W.shape}")
    W_s = W / Dx[:, None] / Dx[None, :]
    values, vectors = np.linalg.eigh((W_s + W_s.T) / 2)
    W_half = (vectors * np.sqrt(np.clip(values, 0.0, None))) @ vectors.T
    bounds = np.full(m, np.inf) if input_bounds is None else np.asarray(input_bounds, dtype=float).reshape(m) / Du
    if np.any(bounds <= 0):
        raise ValueError("input_bounds must be positive (np.inf for an unbounded input)")
    initial = np.zeros((0, n)) if initial_states is None else np.atleast_2d(np.asarray(initial_states, dtype=float)) / Dx
    if initial.shape[1] != n:
        raise ValueError(f"initial_states must have {n} columns, got {initial.shape[1]}")
    return _Problem(A_s, B_s, float(decay_rate), gain, Cq, Cr, W_half, bounds, initial, float(eps), Dx, Du, cost_blocks)


def _check_scaled(problem: _Problem, X: NDArray, K: NDArray) -> LMICheck:
    """Every inequality of ``problem`` at the scaled X (n, n) and gains K (V_K, m, n), in NumPy."""
    X = (X + X.T) / 2
    lyapunov = float(np.linalg.eigvalsh(X).min())
    Y = K @ X
    vertex = np.empty(problem.A.shape[0])
    scales = np.empty(problem.A.shape[0] + 1)
    scales[0] = np.linalg.norm(X, 2)
    for v in range(problem.A.shape[0]):
        block = problem.vertex_block(v, X, Y[v if problem.gain == "vertex" else 0], np.block, np.zeros, np.eye)
        values = np.linalg.eigvalsh((block + block.T) / 2)
        vertex[v], scales[v + 1] = -values.max(), np.abs(values).max()
    bounded = np.flatnonzero(np.isfinite(problem.bounds))
    inputs = np.empty((Y.shape[0], bounded.size))
    for g in range(Y.shape[0]):
        for j, k in enumerate(bounded):
            block = np.block([[np.array([[problem.bounds[k] ** 2]]), Y[g, k][None, :]], [Y[g, k][:, None], X]])
            inputs[g, j] = np.linalg.eigvalsh(block).min()
    if problem.initial.size and lyapunov > 0:
        initial = 1.0 - np.einsum("ij,ji->i", problem.initial, np.linalg.solve(X, problem.initial.T))
    else:
        initial = np.full(problem.initial.shape[0], -np.inf)
    return LMICheck(lyapunov, vertex, inputs, initial, scales)


def _to_scaled(problem: _Problem, X: NDArray, K: NDArray) -> tuple[NDArray, NDArray]:
    """X and K of the original units in the scaled coordinates."""
    return X / problem.Dx[:, None] / problem.Dx[None, :], K * (problem.Dx[None, None, :] / problem.Du[None, :, None])


def _from_scaled(problem: _Problem, X: NDArray, K: NDArray) -> tuple[NDArray, NDArray]:
    """X and K of the scaled coordinates in the original units (the inverse of `_to_scaled`)."""
    return X * problem.Dx[:, None] * problem.Dx[None, :], K * (problem.Du[None, :, None] / problem.Dx[None, None, :])


def _cost_bound(problem: _Problem, X: NDArray) -> float:
    """trace(W X⁻¹) at the scaled X: the guaranteed cost averaged over initial states of covariance W."""
    return float(np.trace(problem.W_half @ np.linalg.solve(X, problem.W_half)))


def check_solution(A_vertices: ArrayLike, B_vertices: ArrayLike, X: ArrayLike, K: ArrayLike, *, decay_rate: float = 0.0,
                   Q: ArrayLike | None = None, R: ArrayLike | None = None, input_bounds: ArrayLike | None = None,
                   initial_states: ArrayLike | None = None, state_scale: ArrayLike | None = None,
                   input_scale: ArrayLike | None = None, eps: float = EPSILON) -> LMICheck:
    """Check in NumPy that X and K satisfy every inequality of the synthesis, vertex by vertex.

    Independent of any solver: the blocks are built from X and K (Y_v = K_v X) and their eigenvalues
    computed. Parameters are those of `synthesize`; ``K`` is (n_u, n_x) for a common gain or (V, n_u, n_x)
    for vertex gains.

    Returns
    -------
    LMICheck
        The margins; `LMICheck.passed` tells whether the solution holds (strict margins positive beyond rounding).
    """
    K = np.asarray(K, dtype=float)
    gain = "common" if K.ndim == 2 or K.shape[0] == 1 else "vertex"
    problem = _prepare(A_vertices, B_vertices, decay_rate=decay_rate, Q=Q, R=R, gain=gain, input_bounds=input_bounds,
                       initial_states=initial_states, state_scale=state_scale, input_scale=input_scale, eps=eps)
    return _check_scaled(problem, *_to_scaled(problem, np.asarray(X, dtype=float), K.reshape(-1, *K.shape[-2:])))


class _SDP:
    """A problem's SDP in cvxpy, built once with the decay rate (and a cost bound) as parameters.

    cvxpy's compile of the vertex blocks is most of a solve (23 of 35 s for 1,024 vertices of the GPRV's
    inner loop): a bisection over the decay rate (`max_decay_rate`) or the cost bound (`_cost_by_bisection`)
    builds this once per solver and re-solves it. With ``bounded_cost``, a cost problem becomes the margin
    problem of the cost blocks under trace(Z) ≤ γ, γ a parameter.

    A common gain's cost blocks share their border: by a Schur complement each is L_v + M ≺ 0 with L_v the
    vertex's decay block and M = (C_q X)ᵀ(C_q X) + (C_r Y)ᵀ(C_r Y) the same at every vertex. So M is bounded once
    by a slack S (one bordered block [[S, X C_qᵀ, Yᵀ C_rᵀ], [C_q X, I, 0], [C_r Y, 0, I]] ⪰ 0) and each vertex asks
    L_v + S ≺ 0, an n × n block instead of an (n + r_q + r_r)-square one: the same feasible (X, Y), as S = M + δI
    shows, at a fraction of the solver's work over many vertices (`benchmarks/control.py --cost`).
    ``problem.cost_blocks == "bordered"`` builds the per-vertex bordered blocks instead, as vertex gains always do
    (their M differs per vertex).
    """

    def __init__(self, problem: _Problem, bounded_cost: bool = False) -> None:
        import cvxpy as cp

        self.base = problem
        n, m = problem.A.shape[1], problem.B.shape[2]
        self.rate = cp.Parameter(name="decay_rate")
        self.cost_bound = cp.Parameter(nonneg=True, name="cost_bound") if bounded_cost and problem.Cq is not None else None
        self.X = X = cp.Variable((n, n), symmetric=True)
        self.Ys = Ys = [cp.Variable((m, n)) for _ in range(problem.n_gains)]
        eye = np.eye
        # Without a cost, the largest common margin t of the vertex blocks is maximized (capped at 1): the SDP is
        # always feasible and bounded, and t* ≤ ε is the answer "infeasible". As a bare feasibility problem,
        # an infeasible rate made Clarabel and CVXOPT fail numerically and SCS run out its iterations.
        self.margin = cp.Variable(name="margin") if problem.Cq is None or self.cost_bound is not None else None
        bound = -problem.eps if self.margin is None else -self.margin
        constraints = [X >> problem.eps * eye(n)]
        shared = problem.Cq is not None and problem.gain == "common" and problem.cost_blocks == "shared"
        if shared:  # S ⪰ M(X, Y), the cost border every vertex shares
            slack = cp.Variable((n, n), symmetric=True, name="slack")
            rq, rr = problem.Cq.shape[0], problem.Cr.shape[0]
            border = cp.bmat([[slack, X @ problem.Cq.T, Ys[0].T @ problem.Cr.T],
                              [problem.Cq @ X, eye(rq), np.zeros((rq, rr))],
                              [problem.Cr @ Ys[0], np.zeros((rr, rq)), eye(rr)]])
            constraints.append((border + border.T) / 2 >> 0)
            decay = dataclasses.replace(problem, Cq=None, Cr=None)
        for v in range(problem.A.shape[0]):
            if shared:
                block = decay.vertex_block(v, X, Ys[0], cp.bmat, np.zeros, eye, decay_rate=self.rate) + slack
            else:
                block = problem.vertex_block(v, X, Ys[v if problem.gain == "vertex" else 0], cp.bmat, np.zeros, eye,
                                             decay_rate=self.rate)
            constraints.append((block + block.T) / 2 << bound * eye(block.shape[0]))
        for Y in Ys:
            for k in np.flatnonzero(np.isfinite(problem.bounds)):
                row = Y[int(k):int(k) + 1, :]
                constraints.append(cp.bmat([[np.array([[problem.bounds[k] ** 2]]), row], [row.T, X]]) >> 0)
        for x0 in problem.initial:
            constraints.append(cp.bmat([[np.ones((1, 1)), x0[None, :]], [x0[:, None], X]]) >> 0)
        if problem.Cq is not None:
            Z = cp.Variable((n, n), symmetric=True)
            constraints.append(cp.bmat([[Z, problem.W_half], [problem.W_half, X]]) >> 0)
            objective = cp.Minimize(cp.trace(Z))
            if self.cost_bound is not None:
                constraints.append(cp.trace(Z) <= self.cost_bound)
        elif not problem.initial.size and not np.isfinite(problem.bounds).any():
            constraints.append(X << eye(n))  # the conditions are homogeneous in (X, Y): fix their scale
        if self.margin is not None:
            constraints.append(self.margin <= 1.0)
            objective = cp.Maximize(self.margin)
        self.sdp = cp.Problem(objective, constraints)

    def serves(self, problem: _Problem) -> bool:
        """Whether `problem` is this SDP's but for its decay rate (the same arrays: `dataclasses.replace`); the cost
        bound is a parameter of each solve."""
        return all(getattr(problem, f.name) is getattr(self.base, f.name)
                   for f in dataclasses.fields(_Problem) if f.name != "decay_rate")

    def solve(self, decay_rate: float, solver: str,
              cost_bound: float | None = None) -> tuple[str, NDArray | None, NDArray | None, float | None]:
        """Solve at `decay_rate` (and γ = `cost_bound`): (status, scaled X, scaled gains, largest margin), None
        where there is none."""
        import cvxpy as cp

        self.rate.value = decay_rate
        if self.cost_bound is not None:
            self.cost_bound.value = cost_bound
        with warnings.catch_warnings():  # "Solution may be inaccurate": the NumPy check decides
            warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
            self.sdp.solve(solver=solver, **SOLVER_OPTIONS.get(solver, {}))
        if self.sdp.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or self.X.value is None:
            return str(self.sdp.status), None, None, None
        margin = None if self.margin is None else float(self.margin.value)
        # a bounded-cost step needs only a positive margin (the NumPy check decides): its margins scale with X, which
        # a large cost makes small
        needed = 0.0 if self.cost_bound is not None else self.base.eps
        if margin is not None and margin <= needed:
            return f"infeasible (the largest margin {margin:.3g} ≤ {needed:g})", None, None, margin
        X_value = (self.X.value + self.X.value.T) / 2
        K_value = np.stack([np.linalg.solve(X_value, Y.value.T).T for Y in self.Ys])
        return str(self.sdp.status), X_value, K_value, margin


def _solve(problem: _Problem, solver: str, built: dict | None = None,
           cost_bound: float | None = None) -> tuple[str, NDArray | None, NDArray | None, float | None]:
    """Solve the problem's SDP with `solver`: (status, scaled X, scaled gains, the largest margin t* of a margin
    problem), None where there is none.

    ``built`` keeps the SDPs built so far, one per solver and kind (decay, cost, bounded cost), for the next call
    to reuse when only the decay rate or the cost bound differs; None builds afresh. With `cost_bound`, a cost
    problem is solved as the margin problem under trace(Z) ≤ cost_bound.
    """
    key = (solver, problem.Cq is not None, cost_bound is not None)
    sdp = None if built is None else built.get(key)
    if sdp is None or not sdp.serves(problem):
        sdp = _SDP(problem, bounded_cost=cost_bound is not None)
        if built is not None:
            built[key] = sdp
    return sdp.solve(problem.decay_rate, solver, cost_bound)


def _cost_by_scaling(problem: _Problem, solvers: tuple[str, ...], solver_error: type,
                     built: dict | None = None) -> tuple[NDArray, NDArray, str] | None:
    """A guaranteed-cost solution from the decay-rate problem alone, when the cost SDP fails numerically.

    The cost blocks are, by a Schur complement, L_v(X, Y) + M_v(X, Y) ≺ 0 with L_v the decay block and
    M_v = (C_q X)ᵀ(C_q X) + (C_r Y_v)ᵀ(C_r Y_v) quadratic; at (cX, cY) this is c (L_v + c M_v) ≺ 0, which a
    solution of L_v ≺ 0 satisfies for every c < 1/λ_max(M_v, −L_v). So the decay solution scaled by 0.9 times
    the smallest such c over the vertices is a (suboptimal) guaranteed-cost solution. None if the decay
    problem has no solution either. ``built`` as for `_solve`.
    """
    import scipy.linalg

    decay = dataclasses.replace(problem, Cq=None, Cr=None)
    for solver in solvers:
        try:
            _, X, K, _ = _solve(decay, solver, built)
        except (solver_error, ArithmeticError, np.linalg.LinAlgError):
            continue
        if X is None or not _check_scaled(decay, X, K).passed:
            continue
        Y = K @ X
        limit = np.inf
        for v in range(problem.A.shape[0]):
            Yv = Y[v if problem.gain == "vertex" else 0]
            L = decay.vertex_block(v, X, Yv, np.block, np.zeros, np.eye)
            M = (problem.Cq @ X).T @ (problem.Cq @ X) + (problem.Cr @ Yv).T @ (problem.Cr @ Yv)
            largest = scipy.linalg.eigh((M + M.T) / 2, -(L + L.T) / 2, eigvals_only=True).max()
            if largest > 0:
                limit = min(limit, 1.0 / largest)
        c = 0.9 * min(limit, 1e6)
        return c * X, K, solver
    return None


def _vertex_lqr_bound(problem: _Problem) -> float:
    """A lower bound on any common gain's guaranteed cost: the largest vertex LQR cost trace(W P_v) at the decay rate.

    On vertex v alone a gain's cost at decay rate α is at least the LQR optimum of (A_v + αI, B_v); 0 when some
    vertex has no stabilizing LQR (no bound from it).
    """
    from lpvkit.control.lqr import lqr

    Q, R = problem.Cq.T @ problem.Cq, problem.Cr.T @ problem.Cr
    shift = problem.decay_rate * np.eye(problem.A.shape[1])
    costs = []
    for A, B in zip(problem.A, problem.B):
        try:
            _, P = lqr(A + shift, B, Q, R)
        except ValueError:
            return 0.0
        costs.append(float(np.trace(problem.W_half @ P @ problem.W_half)))
    return max(costs)


def _interior_point(solvers: tuple[str, ...]) -> list[str]:
    """The solvers a cost problem asks: those of `INTERIOR_POINT` among ``solvers``, in its order (all of them if none)."""
    return [solver for solver in INTERIOR_POINT if solver in solvers] or list(solvers)


def _cost_by_bisection(problem: _Problem, solvers: tuple[str, ...], solver_error: type, built: dict | None,
                       upper: tuple[NDArray, NDArray, str], lower_bound: float) -> tuple[NDArray, NDArray, str]:
    """A better verified guaranteed-cost solution than ``upper`` (X, K, solver), by bisection on the bound γ.

    Where the cost SDP (minimize trace Z) fails numerically, each step solves the margin problem of its blocks
    under trace(Z) ≤ γ (the largest t with every block ⪯ −tI, X ⪰ εI, t ≤ 1), which interior-point solvers
    answer reliably; a step whose t* > 0 and whose solution passes the NumPy check (with any of the
    interior-point solvers among ``solvers``) lowers the bracket's top to its verified trace(W X⁻¹). The
    bracket is geometric, from ``lower_bound`` (`_vertex_lqr_bound`: no common gain does better) to ``upper``'s
    bound, and stops at a ratio of 1 + `COST_RTOL`. Returns the best verified solution.
    """
    best_X, best_K, best_solver = upper
    high = _cost_bound(problem, best_X)
    low = lower_bound if lower_bound > 0 else high * 1e-9
    steps = _interior_point(solvers)
    while high > low * (1.0 + COST_RTOL):
        middle = float(np.sqrt(low * high))
        for solver in steps:  # a "no" near the optimum can be one solver's inaccuracy: ask the next
            try:
                _, X, K, _ = _solve(problem, solver, built, cost_bound=middle)
            except (solver_error, ArithmeticError, np.linalg.LinAlgError):
                continue
            if X is not None and _check_scaled(problem, X, K).passed:
                best_X, best_K, best_solver = X, K, solver
                high = min(middle, _cost_bound(problem, X))
                break
        else:
            low = middle
    return best_X, best_K, best_solver


def synthesize(A_vertices: ArrayLike, B_vertices: ArrayLike, *, decay_rate: float = 0.0, Q: ArrayLike | None = None,
               R: ArrayLike | None = None, cost_weight: ArrayLike | None = None, gain: str = "common",
               input_bounds: ArrayLike | None = None, initial_states: ArrayLike | None = None,
               state_scale: ArrayLike | None = None, input_scale: ArrayLike | None = None, eps: float = EPSILON,
               cost_blocks: str = "shared", solvers: tuple[str, ...] = SOLVERS) -> Synthesis:
    """Synthesize a state feedback u = K(λ) x over the polytope of vertex systems (A_v, B_v), with a common X.

    Parameters
    ----------
    A_vertices : array_like, shape (V, n_x, n_x)
        The vertex state matrices (`lpvkit.control.polytope.box_vertex_systems`).
    B_vertices : array_like, shape (V, n_x, n_u)
        The vertex input matrices.
    decay_rate : float
        The decay rate α to guarantee [1/s]: every closed-loop trajectory's V(x) = xᵀX⁻¹x decays at least
        as e^{−2αt}. 0 asks for quadratic stability only.
    Q, R : array_like, shape (n_x, n_x) and (n_u, n_u), optional
        The cost ∫ xᵀQx + uᵀRu dt to bound (Q ⪰ 0, R ≻ 0, in the original units); then trace(W X⁻¹) is
        minimized. Without them the problem is a feasibility problem.
    cost_weight : array_like, shape (n_x, n_x), optional
        W, the covariance of the initial states the bound is averaged over; default the identity.
    gain : {"common", "vertex"}
        One gain for the whole box, or one per vertex (allowed only when B does not vary over the box).
    input_bounds : array_like, shape (n_u,), optional
        ū: |u_k| ≤ ū_k on the invariant ellipsoid (np.inf: unbounded), in the inputs' units.
    initial_states : array_like, shape (N_0, n_x), optional
        States the invariant ellipsoid must hold (with input bounds: where the bound is guaranteed from).
    state_scale, input_scale : array_like, shape (n_x,) and (n_u,), optional
        Typical magnitudes of the states and inputs [their units]; the LMIs are solved in x/state_scale,
        u/input_scale. Default ones.
    eps : float
        Margin ε of the strict inequalities (⪯ −εI, X ⪰ εI) in the scaled coordinates, asked of the solver.
    cost_blocks : {"shared", "bordered"}
        How a common gain's cost inequalities are posed to the solver (`COST_BLOCKS`): "shared", the border
        X Q^{1/2}, Yᵀ R^{1/2} bounded once by a slack S and each vertex block n_x square (L_v + S ≺ 0); or
        "bordered", each vertex's block bordered, (n_x + rank Q + rank R) square. The same feasible set; the
        check is the same either way. Vertex gains are always bordered.
    solvers : tuple of str
        cvxpy solvers tried in order until one returns a solution that passes the check (a guaranteed-cost
        problem asks those of `INTERIOR_POINT` among them, in its order).

    Returns
    -------
    Synthesis
        Feasible with the gain, X, the cost bound and the check; or infeasible with the solver's status
        (or the failed check) as the reason. When no solver returns a verified solution of a guaranteed-cost
        problem (a solver's claim of infeasibility included: it is not a proof at the solvers' tolerances), the
        decay-rate solution scaled into a cost solution (`_cost_by_scaling`), improved by the bisection on the
        bound, is returned if it passes the check, its status saying so.

    Raises
    ------
    ValueError
        For inconsistent shapes, non-finite entries, a non-PSD weight, or vertex gains with a varying B.
    """
    problem = _prepare(A_vertices, B_vertices, decay_rate=decay_rate, Q=Q, R=R, cost_weight=cost_weight, gain=gain,
                       input_bounds=input_bounds, initial_states=initial_states, state_scale=state_scale,
                       input_scale=input_scale, eps=eps, cost_blocks=cost_blocks)
    return _synthesize(problem, solvers)


def _synthesize(problem: _Problem, solvers: tuple[str, ...], built: dict | None = None) -> Synthesis:
    """`synthesize` on a prepared problem; ``built`` as for `_solve`."""
    from cvxpy.error import SolverError

    start = time.perf_counter()
    statuses = []
    result = margin = None
    # a cost problem asks the interior-point solvers only: where they fail, the bisection below stands in, and
    # SCS's bounded iterations were never verified on one (about 9 min a box at 1,024 vertices)
    asked = _interior_point(solvers) if problem.Cq is not None else solvers
    for solver in asked:
        try:
            status, X_s, K_s, answered = _solve(problem, solver, built)
        except (SolverError, ArithmeticError, np.linalg.LinAlgError) as error:  # it failed numerically: try the next
            statuses.append(f"{solver}: {type(error).__name__}: {error}".splitlines()[0])
            continue
        margin = margin if answered is None else answered
        if X_s is None:
            statuses.append(f"{solver}: {status}")
            if status.startswith("infeasible") and problem.Cq is None:
                break  # a certificate of infeasibility: another solver would not change the answer
            # a cost problem's certificate is not final: CVXOPT, stopping at `SOLVER_OPTIONS`' 1e-5, called
            # pca-xdot-ls-ga n3's MVEE-axes box (default data) infeasible where the scaled decay solution below passes
            # the check; the decay problem, whose margin t* ≤ 0 is a proof, decides (`design_box`)
            continue
        check = _check_scaled(problem, X_s, K_s)
        X, K = _from_scaled(problem, X_s, K_s)
        bound = _cost_bound(problem, X_s) if problem.Cq is not None and check.lyapunov_margin > 0 else None
        result = Synthesis(check.passed, status if check.passed else f"rejected by the check ({solver}: {status}): "
                           + check.summary(), problem.decay_rate, problem.gain, K, X, bound, check, solver,
                           margin=margin)
        if check.passed:
            break
        statuses.append(result.status)
    if (result is None or not result.feasible) and problem.Cq is not None:
        scaled = _cost_by_scaling(problem, solvers, SolverError, built)
        if scaled is not None and _check_scaled(problem, *scaled[:2]).passed:
            scaled_bound, lower = _cost_bound(problem, scaled[0]), _vertex_lqr_bound(problem)
            X_s, K_s, solver = _cost_by_bisection(problem, solvers, SolverError, built, scaled, lower)
            check = _check_scaled(problem, X_s, K_s)
            if check.passed:
                status = (f"the cost bound by bisection, from the decay-rate solution scaled to a guaranteed cost "
                          f"(bound {scaled_bound:.4g}; the cost SDP failed: " + "; ".join(statuses) + ")")
                X, K = _from_scaled(problem, X_s, K_s)
                result = Synthesis(True, status, problem.decay_rate, problem.gain, K, X, _cost_bound(problem, X_s), check,
                                   solver, info={"cost_lower_bound": lower, "scaled_cost_bound": scaled_bound})
    seconds = time.perf_counter() - start
    if result is None or not result.feasible:
        status = "; ".join(statuses) if statuses else "no solver answered"
        kept = {} if result is None else {"K": result.K, "X": result.X, "check": result.check, "solver": result.solver}
        return Synthesis(False, status, problem.decay_rate, problem.gain, seconds=seconds, margin=margin, **kept)
    return dataclasses.replace(result, seconds=seconds)


def max_decay_rate(A_vertices: ArrayLike, B_vertices: ArrayLike, *, lower: float = 0.0, tol: float = 1e-3,
                   max_rate: float = 1e3, **options: Any) -> Synthesis:
    """The largest decay rate α a feedback can guarantee over the polytope, by bisection (a GEVP).

    Parameters
    ----------
    A_vertices, B_vertices : array_like
        As for `synthesize`.
    lower : float
        The smallest decay rate of interest [1/s]; infeasible there means no such feedback exists.
    tol : float
        Bisection stops when the bracket is narrower than tol·max(1, α) [1/s].
    max_rate : float
        The search stops at this rate [1/s] (then reported as reached, not exceeded).
    **options
        Further arguments of `synthesize` (Q and R, input bounds, gain, scales, solvers, ...).

    Returns
    -------
    Synthesis
        The solution at the largest feasible α found (``info["bracket"]`` = [feasible α, infeasible α],
        ``info["rates"]`` the rates solved at, in order, ``info["proved_infeasible_from"]`` the smallest rate at
        which no gain exists at all, or None); the infeasible result at ``lower`` if none exists (its info with
        the rates and ``proved_infeasible_from`` too).

    Notes
    -----
    The SDP is built once per solver, with α a cvxpy parameter, and re-solved at each rate: each step after
    the first costs the solver's time only (`benchmarks/control.py` measures it against a fresh build per
    step, which is what a loop of `synthesize` calls does).
    """
    start = time.perf_counter()
    solvers = options.pop("solvers", SOLVERS)
    problem = _prepare(A_vertices, B_vertices, decay_rate=lower, **options)
    built: dict = {}  # one SDP per solver, re-solved at each rate
    rates: list[float] = []
    proved: list[float] = []  # rates at which no gain exists at all

    def solve_at(rate: float) -> Synthesis:
        rates.append(rate)
        trial = _synthesize(dataclasses.replace(problem, decay_rate=float(rate)), solvers, built)
        if trial.proved_infeasible:
            proved.append(rate)
        return trial

    best = solve_at(lower)
    if not best.feasible:
        return dataclasses.replace(best, seconds=time.perf_counter() - start,
                                   info={**best.info, "solves": 1, "rates": rates, "proved_infeasible_from": min(proved, default=None)})
    low, high = lower, lower + max(1.0, abs(lower))
    while True:  # widen the bracket until its upper end is infeasible (or max_rate is feasible)
        high = min(high, max_rate)
        trial = solve_at(high)
        if not trial.feasible:
            break
        best, low = trial, high
        if high >= max_rate:
            break
        high = lower + 4.0 * (high - lower)
    while high > low and high - low > tol * max(1.0, abs(low)):
        middle = (low + high) / 2
        trial = solve_at(middle)
        if trial.feasible:
            best, low = trial, middle
        else:
            high = middle
    return dataclasses.replace(best, seconds=time.perf_counter() - start,
                               info={**best.info, "bracket": [low, high], "solves": len(rates), "rates": rates,
                                     "proved_infeasible_from": min(proved, default=None)})

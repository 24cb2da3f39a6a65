"""Compiled open-loop flights (numba): RK4 of a self-scheduled reduced LPV model, or of the nonlinear model.

One loop template, ``_flight_loop``, integrates ẋ = derivative(x, u, w) with u held over each step and
stops at a non-finite state, beyond one of the system's state limits (`lpvkit.systems.base.StateLimit`:
for the GPRV |v| > 500 m/s, |ω| > 10 rad/s, the descent simulator's limits, and |θ| > 1.4 rad near the
Euler singularity), or, for a descent system, at touchdown (|r| − R ≤ 0, the last row interpolated
linearly to h = 0). The stops are run-time arrays (`FlightStops`), so one compiled loop serves every
system. The derivative is a compile-time global, bound per model family:

* nonlinear: the system's scalar kernel f(x, u, w),
* PCA map:   θ̂ = U_sᵀ S (Γ(x, u) − Π_c) with the embedding's scalar Γ kernel (a Gauss–Legendre sum
             of it for the FTC route), then M̂(θ̂)[x; u],
* MLP map:   θ̂ = MLP(N_in(φ(x, u))) + bypass, weights from the DNN map's arrays, then M̂(θ̂)[x; u],
* MLP map joined by exact entries (`lpvkit.reduction.zero_wind_map`): θ̂' = [MLP(x, u), Γ_p(x, u')] with
             the zero-wind view's Γ kernel, then M̂(θ̂')[x; u'],
* any of these for a wind-as-input view (u' = [u; w]) behind the disturbance adapter (`DISTURBANCE_INPUT`):
             u' joined from the loop's u and w, so a loop that passes the wind as w flies the view's model.

M̂(θ̂) = M̂_0 + Σ θ̂_k M̂_k is applied sparsely: the M̂_k are non-zero only at the scheduling entries.

The loop steps with the one compiled RK4 step of `lpvkit.rk4` (inputs held: its ``hold`` hook), and
binds its kernels with `lpvkit.rk4.bind`, which caches every compiled loop on disk under a name that
carries the kernels' names and a digest of every source file the loop reaches.
"""

from __future__ import annotations

import math

import numba
import numpy as np

import lpvkit.numba_cache  # noqa: F401  (before the decorators below: numba keeps their code per import closure)
from lpvkit.rk4 import bind, hold, rk4_scratch, rk4_step
from lpvkit.systems.base import STOP_REASONS

STATUS_RUNNING, STATUS_LANDED, STATUS_NONFINITE, STATUS_BLOWUP, STATUS_EULER = -1, 0, 2, 3, 4
STATUS_NAMES = {STATUS_RUNNING: "time-up", STATUS_LANDED: "landed", STATUS_NONFINITE: "non-finite",
                STATUS_BLOWUP: "blow-up", STATUS_EULER: "euler-singularity"}
DISTURBANCE_INPUT = "disturbance-input:"
"""The family prefix of a wind-as-input view's model flown with the wind as a disturbance (`_disturbance_input_derivative`)."""
REASON_STATUS = {name: status for status, name in STATUS_NAMES.items() if name in STOP_REASONS}
"""The status of a flight stopped by a `StateLimit`, by its reason."""
assert set(REASON_STATUS) == set(STOP_REASONS)
# Reassociation lets the dot products vectorize; no "nnan"/"ninf", so the divergence checks still see nan and inf.
FAST = {"reassoc", "contract"}

derivative = None  # bound per model family: derivative(x, u, w, params, work, out)
make_work = None  # bound per model family: make_work(params, n_w) -> scratch buffers
gamma_kernel = None  # the embedding's scalar Γ kernel (x, u, w, out)
quadrature_gamma = None  # _quadrature_gamma bound to an embedding's Γ kernel
f_kernel = None  # the system's scalar f kernel (x, u, w, out)
view_derivative = None  # a wind-as-input view's derivative, bound inside the disturbance adapter
view_work = None  # its scratch maker


@numba.njit(cache=True, error_model="numpy", fastmath=FAST)
def affine_apply(M0, rows, cols, Mv, theta, x, u, xu, m, out):
    """out = (M̂_0 + Σ_k θ̂_k M̂_k) [x; u], the M̂_k being non-zero only at (rows[p], cols[p]) with values Mv[k, p].

    Parameters
    ----------
    M0 : ndarray, shape (n_x, n_x + n_u)
        M̂_0.
    rows, cols : ndarray of int, shape (P,)
        The positions where any M̂_k is non-zero.
    Mv : ndarray, shape (n_θ̂, P)
        The M̂_k at those positions.
    theta : ndarray, shape (n_θ̂,)
        The scheduling parameters θ̂.
    x : ndarray, shape (n_x,)
        State.
    u : ndarray, shape (n_u,)
        Inputs.
    xu : ndarray, shape (n_x + n_u,)
        Scratch for [x; u].
    m : ndarray, shape (P,)
        Scratch for Σ_k θ̂_k M̂_k at the positions.
    out : ndarray, shape (n_x,)
        Receives ẋ.
    """
    n_x = x.size
    for j in range(n_x):
        xu[j] = x[j]
    for j in range(u.size):
        xu[n_x + j] = u[j]
    for i in range(n_x):
        total = 0.0
        for j in range(xu.size):
            total += M0[i, j] * xu[j]
        out[i] = total
    for p in range(m.size):
        m[p] = 0.0
    for k in range(theta.size):
        for p in range(m.size):
            m[p] += theta[k] * Mv[k, p]
    for p in range(m.size):
        out[rows[p]] += m[p] * xu[cols[p]]


@numba.njit(cache=True, error_model="numpy", fastmath=FAST)
def mlp_theta(x, u, params, z, h0, h1, theta):
    """θ̂ = tanh-MLP(z) W_out + b_out + z W_bypass with z = N_in(φ(x, u)) (φ: angle columns as sin, cos).

    Parameters
    ----------
    x : ndarray, shape (n_x,)
        State (angles in rad).
    u : ndarray, shape (n_u,)
        Inputs.
    params : tuple
        The sparse M̂ (4 arrays, unused here), then `lpvkit.evaluation.compiled.mlp_params` (10 arrays; any
        further ones are not read).
    z : ndarray
        Scratch for the normalized features.
    h0, h1 : ndarray
        Scratch for alternate hidden layers (the widest layer's width).
    theta : ndarray, shape (n_θ̂,)
        Receives θ̂.
    """
    source, op, in_center, in_scale, WT, B, widths, out_WT, out_b, bypass_T = params[4:14]
    n_x = x.size
    for k in range(source.size):
        j = source[k]
        v = x[j] if j < n_x else u[j - n_x]
        if op[k] == 1:
            v = math.sin(v)
        elif op[k] == 2:
            v = math.cos(v)
        z[k] = (v - in_center[k]) * in_scale[k]
    previous, width = z, z.size
    for layer in range(widths.size):
        target = h0 if layer % 2 == 0 else h1
        for j in range(widths[layer]):
            total = B[layer, j]
            for i in range(width):
                total += WT[layer, j, i] * previous[i]
            target[j] = math.tanh(total)
        previous, width = target, widths[layer]
    for k in range(theta.size):
        total = out_b[k]
        for i in range(width):
            total += out_WT[k, i] * previous[i]
        for i in range(z.size):
            total += bypass_T[k, i] * z[i]
        theta[k] = total


def _mlp_derivative(x, u, w, params, work, out):
    """Reduced-model derivative scheduled by an MLP map (params: the sparse M̂, then the map's arrays)."""
    z, h0, h1, theta, xu, m = work
    mlp_theta(x, u, params, z, h0, h1, theta)
    affine_apply(params[0], params[1], params[2], params[3], theta, x, u, xu, m, out)


def _mlp_work(params, n_w):
    """Scratch buffers of the MLP derivative: features, two hidden layers, θ̂, [x; u]."""
    M0, Mv, source, widths = params[0], params[3], params[4], params[10]
    width = max(widths.max() if widths.size else 1, 1)
    return (np.empty(source.size), np.empty(width), np.empty(width), np.empty(Mv.shape[0]), np.empty(M0.shape[1]),
            np.empty(Mv.shape[1]))


def _quadrature_gamma(x, u, w, nodes, weights, gamma, part, xs, us, ws):
    """Γ(x, u, w) into gamma: Σ_q weights[q]·Γ_kernel(λ_q x, λ_q u, λ_q w) (one node λ = 1 for the physical route).

    part, xs, us, ws are scratch of Γ's, x's, u's and w's sizes."""
    for j in range(gamma.size):
        gamma[j] = 0.0
    for q in range(nodes.size):
        lam = nodes[q]
        for j in range(x.size):
            xs[j] = lam * x[j]
        for j in range(u.size):
            us[j] = lam * u[j]
        for j in range(w.size):
            ws[j] = lam * w[j]
        gamma_kernel(xs, us, ws, part)
        for j in range(gamma.size):
            gamma[j] += weights[q] * part[j]


def _pca_derivative(x, u, w, params, work, out):
    """Reduced-model derivative scheduled by the PCA map (params: the sparse M̂, Π_c, S, U_sᵀ, nodes, weights)."""
    M0, rows, cols, Mv, center, scale, components_T, nodes, weights = params
    gamma, part, xs, us, ws, theta, xu, m = work
    # `_quadrature_gamma`, written out: called as a bound kernel it cost a PCA flight 8-16 % of its steps/s
    # (2026-12-23, smoke pca-xdot-ls-ga/minmax/n3, 107-118k against 127k steps/s)
    for j in range(gamma.size):
        gamma[j] = 0.0
    for q in range(nodes.size):
        lam = nodes[q]
        for j in range(x.size):
            xs[j] = lam * x[j]
        for j in range(u.size):
            us[j] = lam * u[j]
        for j in range(w.size):
            ws[j] = lam * w[j]
        gamma_kernel(xs, us, ws, part)
        for j in range(gamma.size):
            gamma[j] += weights[q] * part[j]
    for j in range(gamma.size):
        gamma[j] = (gamma[j] - center[j]) * scale[j]
    for k in range(theta.size):
        total = 0.0
        for j in range(gamma.size):
            total += components_T[k, j] * gamma[j]
        theta[k] = total
    affine_apply(M0, rows, cols, Mv, theta, x, u, xu, m, out)


def _pca_work(params, n_w):
    """Scratch buffers of the PCA derivative: Γ, one quadrature term, scaled x, u, w, θ̂, [x; u], M̂ values."""
    M0, Mv, center = params[0], params[3], params[4]
    n_x = M0.shape[0]
    n_u = M0.shape[1] - n_x
    return (np.empty(center.size), np.empty(center.size), np.empty(n_x), np.empty(n_u), np.empty(n_w), np.empty(Mv.shape[0]),
            np.empty(M0.shape[1]), np.empty(Mv.shape[1]))


def _mlp_zero_wind_derivative(x, u, w, params, work, out):
    """The zero-wind form of an MLP-scheduled model: θ̂' = [MLP(x, u), Γ_p(x, u')], then M̂(θ̂')[x; u'].

    params: the sparse M̂, the MLP's 10 arrays, then the passthrough positions p in Γ, the quadrature nodes
    and weights of the view's Γ kernel and [n_Π] (the number of Γ entries); u' = [u; w] (the MLP reads only
    its first n_u columns).
    """
    z, h0, h1, theta_map, theta, xu, m, gamma, part, xs, us, ws = work
    passthrough, nodes, weights = params[14], params[15], params[16]
    mlp_theta(x, u, params, z, h0, h1, theta_map)
    quadrature_gamma(x, u, w, nodes, weights, gamma, part, xs, us, ws)
    for k in range(theta_map.size):
        theta[k] = theta_map[k]
    for k in range(passthrough.size):
        theta[theta_map.size + k] = gamma[passthrough[k]]
    affine_apply(params[0], params[1], params[2], params[3], theta, x, u, xu, m, out)


def _mlp_zero_wind_work(params, n_w):
    """Scratch buffers: the MLP's, θ̂ of the MLP and θ̂', [x; u'], M̂ values, the view's Γ, one quadrature term, scaled x, u', w."""
    M0, Mv, source, widths, out_b, n_gamma = params[0], params[3], params[4], params[10], params[12], params[17][0]
    width = max(widths.max() if widths.size else 1, 1)
    n_x = M0.shape[0]
    return (np.empty(source.size), np.empty(width), np.empty(width), np.empty(out_b.size), np.empty(Mv.shape[0]),
            np.empty(M0.shape[1]), np.empty(Mv.shape[1]), np.empty(n_gamma), np.empty(n_gamma), np.empty(n_x),
            np.empty(M0.shape[1] - n_x), np.empty(n_w))


def _nonlinear_derivative(x, u, w, params, work, out):
    """The nonlinear model ẋ = f(x, u, w)."""
    f_kernel(x, u, w, out)


def _nonlinear_work(params, n_w):
    """The nonlinear derivative needs no scratch."""
    return (np.empty(0),)


def _disturbance_input_derivative(x, u, w, params, work, out):
    """A wind-as-input view's derivative (u' = [u; w], no disturbances) called as ẋ = derivative(x, u, w).

    params: (the view's params, [n_u + n_w]); the adapter lets every loop that passes the wind as w (the
    landing loop's wind field) fly a model of the view.
    """
    joined, none, inner = work
    for j in range(u.size):
        joined[j] = u[j]
    for j in range(w.size):
        joined[u.size + j] = w[j]
    view_derivative(x, joined, none, params[0], inner, out)


def _disturbance_input_work(params, n_w):
    """Scratch of the adapter: u' = [u; w], an empty w for the view, and the view's own scratch."""
    return np.empty(params[1][0]), np.empty(0), view_work(params[0], 0)


@numba.njit(cache=True, inline="always")
def step_stop(x: np.ndarray, x_new: np.ndarray, stops: tuple) -> tuple[int, float]:
    """Whether the step x → x_new ends a flight: (status, fraction), STATUS_RUNNING if it goes on.

    ``stops`` = (limit_state, limit_value, limit_status, position, radius) (`FlightStops.arguments`): a non-finite
    x_new stops with STATUS_NONFINITE; state limit_state[k] beyond ±limit_value[k] with limit_status[k]; with
    radius > 0, |x_new[position]| − radius ≤ 0 is touchdown (STATUS_LANDED), and x_new is then interpolated in
    place to h = 0 at the returned fraction of the step.

    Parameters
    ----------
    x, x_new : ndarray, shape (n_x,)
        The states before and after the step.
    stops : tuple
        The system's stops (see above).

    Returns
    -------
    tuple of (int, float)
        The status and, at touchdown, the fraction of the step at h = 0 (else 0).
    """
    limit_state, limit_value, limit_status, position, radius = stops
    for j in range(x_new.size):
        if not math.isfinite(x_new[j]):
            return STATUS_NONFINITE, 0.0
    for k in range(limit_state.size):
        if abs(x_new[limit_state[k]]) > limit_value[k]:
            return limit_status[k], 0.0
    if radius > 0.0:
        r2, r2_new = 0.0, 0.0
        for j in position:
            r2 += x[j] * x[j]
            r2_new += x_new[j] * x_new[j]
        h, h_new = math.sqrt(r2) - radius, math.sqrt(r2_new) - radius
        if h_new <= 0.0:
            a = h / (h - h_new)
            for j in range(x_new.size):
                x_new[j] = x[j] + a * (x_new[j] - x[j])
            return STATUS_LANDED, a
    return STATUS_RUNNING, 0.0


def _flight_loop(X, U, w, dt, start, stop, stops, params):
    """RK4 rows start+1..stop of X from X[start] with U[n] held over step n; returns (last row, status, fraction).

    ``stops`` = (limit_state, limit_value, limit_status, position, radius): state limit_state[k] beyond
    ±limit_value[k] stops the flight with limit_status[k]; touchdown when |x[position]| − radius ≤ 0 if
    radius > 0 (none otherwise). Status STATUS_RUNNING: reached ``stop``; STATUS_LANDED: row ``last`` is
    the touchdown state at t = (last − 1 + fraction)·dt; otherwise the non-finite / limit stop at row ``last``.
    """
    work = make_work(params, w.size)
    n_x = X.shape[1]
    k1, k2, k3, k4, tmp = rk4_scratch(n_x)
    for n in range(start, stop):
        x, u, x_new = X[n], U[n], X[n + 1]
        rk4_step(n * dt, dt, x, u, w, (params, work), None, k1, k2, k3, k4, tmp, x_new)
        status, fraction = step_stop(x, x_new, stops)
        if status != STATUS_RUNNING:
            return n + 1, status, fraction
    return stop, STATUS_RUNNING, 0.0


def _evaluate_many(X, U, w, params, out):
    """Evaluate the bound derivative on rows of X, U (for tests and the benchmark)."""
    work = make_work(params, w.size)
    for n in range(X.shape[0]):
        derivative(X[n], U[n], w, params, work, out[n])


mlp_derivative = numba.njit(cache=True, error_model="numpy")(_mlp_derivative)
mlp_work = numba.njit(cache=True)(_mlp_work)
mlp_zero_wind_work = numba.njit(cache=True)(_mlp_zero_wind_work)
pca_work = numba.njit(cache=True)(_pca_work)
nonlinear_work = numba.njit(cache=True)(_nonlinear_work)


def _gamma_of(kernel):
    """`_quadrature_gamma` bound to an embedding's scalar Γ kernel."""
    return bind(_quadrature_gamma, error_model="numpy", gamma_kernel=kernel)


def family_parts(family: str, kernel=None) -> dict[str, numba.core.registry.CPUDispatcher]:
    """The compiled derivative of a model family and its scratch maker, the hooks every flight loop binds.

    Parameters
    ----------
    family : str
        "nonlinear", "pca", "mlp" or "mlp-zero-wind", or one of them after `DISTURBANCE_INPUT` (a model of a
        wind-as-input view, its wind passed as w).
    kernel : numba dispatcher or None
        The system's scalar f kernel (nonlinear), the embedding's scalar Γ kernel (pca; the zero-wind view's for
        mlp-zero-wind), None (mlp).

    Returns
    -------
    dict
        ``derivative(x, u, w, params, work, out)`` and ``make_work(params, n_w)``.
    """
    if family.startswith(DISTURBANCE_INPUT):
        view = family_parts(family[len(DISTURBANCE_INPUT):], kernel)
        return {"derivative": bind(_disturbance_input_derivative, error_model="numpy", view_derivative=view["derivative"],
                                   view_work=view["make_work"]),
                "make_work": bind(_disturbance_input_work, view_work=view["make_work"])}
    if family == "mlp":
        return {"derivative": mlp_derivative, "make_work": mlp_work}
    if family == "mlp-zero-wind":
        return {"derivative": bind(_mlp_zero_wind_derivative, error_model="numpy", quadrature_gamma=_gamma_of(kernel)),
                "make_work": mlp_zero_wind_work}
    if family == "pca":
        return {"derivative": bind(_pca_derivative, error_model="numpy", gamma_kernel=kernel), "make_work": pca_work}
    if family == "nonlinear":
        return {"derivative": bind(_nonlinear_derivative, error_model="numpy", f_kernel=kernel), "make_work": nonlinear_work}
    raise ValueError(f"unknown model family {family!r}: expected 'nonlinear', 'pca', 'mlp' or 'mlp-zero-wind'")


def bound_functions(family: str, kernel=None) -> tuple[numba.core.registry.CPUDispatcher, numba.core.registry.CPUDispatcher]:
    """The compiled flight loop and batch evaluator of a model family.

    Parameters
    ----------
    family : str
        "nonlinear", "pca", "mlp" or "mlp-zero-wind".
    kernel : numba dispatcher or None
        The system's scalar f kernel (nonlinear), the embedding's scalar Γ kernel (pca; the zero-wind view's for
        mlp-zero-wind), None (mlp).

    Returns
    -------
    tuple of numba dispatcher
        ``loop(X, U, w, dt, start, stop, stops, params) -> (last row, status, fraction)`` (`_flight_loop`;
        ``stops`` is `lpvkit.evaluation.flight.FlightStops.arguments`)
        and ``many(X, U, w, params, out)`` (the derivative on rows).
    """
    parts = family_parts(family, kernel)
    loop = bind(_flight_loop, error_model="numpy", rhs=parts["derivative"], inputs=hold, make_work=parts["make_work"])
    return loop, bind(_evaluate_many, error_model="numpy", **parts)

"""Minimum-volume enclosing ellipsoid (MVEE) of a scheduling cloud by Khachiyan's algorithm."""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpvkit.regions.hull import hull_vertices
from lpvkit.regions.point_clouds import CloudMemo, affine_rank, as_point_cloud

HULL_REDUCTION_MAX_DIM = 5
ACTIVE_SET_MIN_POINTS = 5000
_REFRESH_EVERY = 250
_ADD_PER_ROUND = 1000
WEIGHTS_MEMO = CloudMemo()
"""The last Khachiyan weights computed in this process, by their exact inputs (`_memoized_weights`)."""


def _weights_to_ellipsoid(points: NDArray[np.float64], u: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """Center c = Σ u_i x_i and shape E = (Σ u_i (x_i - c)(x_i - c)^T)^{-1} / n of the weighted cloud."""
    n = points.shape[1]
    center = u @ points
    centered = points - center
    scatter = (centered * u[:, None]).T @ centered
    return center, np.linalg.inv(scatter) / n


def _khachiyan_loop(lifted: NDArray[np.float64], u: NDArray[np.float64], tol: float, max_iter: int,
                    refresh_every: int) -> int:
    """Khachiyan's iterations on the lifted points q_i = (x_i, 1), updating the weights ``u`` in place.

    Plain loops, compiled by numba (`compiled_loop`): one iteration is a few passes over the m points,
    O(m d) with d = n + 1. As NumPy array calls, the Python overhead of ~10 calls per iteration made
    the MVEE most of a boxes job (2026-12-24, 2-core machine: 15 of 19 s for smoke's pca/minmax/n3; 38 of
    72 s for quick's pca-ga/minmax/n5, whose two MVEEs ran to the cap of 200,000 iterations). Returns the
    last iteration's index.
    """
    m, d = lifted.shape
    x_inv = np.empty((d, d))
    m_vals = np.empty(m)
    w = np.empty(d)
    stale = True
    iterations = 0
    for iterations in range(max_iter):
        if stale or iterations % refresh_every == 0:  # X(u) = Σ u_i q_i q_iᵀ factorized afresh
            scatter = np.zeros((d, d))
            for i in range(m):
                if u[i] != 0.0:
                    for a in range(d):
                        weighted = u[i] * lifted[i, a]
                        for b in range(d):
                            scatter[a, b] += weighted * lifted[i, b]
            x_inv[:, :] = 0.0  # X⁻¹ by Gauss–Jordan: X is symmetric positive definite, so no pivoting is needed
            for a in range(d):
                x_inv[a, a] = 1.0
            for c in range(d):
                pivot = 1.0 / scatter[c, c]
                for b in range(d):
                    scatter[c, b] *= pivot
                    x_inv[c, b] *= pivot
                for r in range(d):
                    factor = scatter[r, c]
                    if r != c and factor != 0.0:
                        for b in range(d):
                            scatter[r, b] -= factor * scatter[c, b]
                            x_inv[r, b] -= factor * x_inv[c, b]
            for i in range(m):
                value = 0.0
                for a in range(d):
                    row = 0.0
                    for b in range(d):
                        row += x_inv[a, b] * lifted[i, b]
                    value += lifted[i, a] * row
                m_vals[i] = value
            stale = False
        j = 0
        k = -1
        for i in range(m):
            if m_vals[i] > m_vals[j]:
                j = i
            if u[i] > 0.0 and (k < 0 or m_vals[i] < m_vals[k]):
                k = i
        eps_plus = m_vals[j] / d - 1.0
        eps_minus = 1.0 - m_vals[k] / d
        if max(eps_plus, eps_minus) <= tol:
            break
        dropped = False
        if eps_plus >= eps_minus:
            idx = j
            tau = (m_vals[j] - d) / (d * (m_vals[j] - 1.0))
        else:
            idx = k
            drop = -u[k] / (1.0 - u[k])
            tau = (m_vals[k] - d) / (d * (m_vals[k] - 1.0)) if m_vals[k] > 1.0 + 1e-12 else drop
            dropped = tau <= drop
            tau = max(tau, drop)
        m_idx = m_vals[idx]
        denom = (1.0 - tau) + tau * m_idx
        for i in range(m):
            u[i] *= 1.0 - tau
        u[idx] = 0.0 if dropped else u[idx] + tau
        if denom <= 1e-12:
            stale = True
            continue
        for a in range(d):  # Sherman–Morrison on X⁻¹ and on every M_i = q_iᵀ X⁻¹ q_i
            value = 0.0
            for b in range(d):
                value += x_inv[a, b] * lifted[idx, b]
            w[a] = value
        scale = 1.0 / (1.0 - tau)
        for i in range(m):
            v = 0.0
            for a in range(d):
                v += lifted[i, a] * w[a]
            m_vals[i] = (m_vals[i] - tau * v * v / denom) * scale
        for a in range(d):
            for b in range(d):
                x_inv[a, b] = (x_inv[a, b] - tau * w[a] * w[b] / denom) * scale
    return iterations


@functools.cache
def compiled_loop() -> Callable[..., int]:
    """Return `_khachiyan_loop` compiled by numba, built on first use (numba's disk cache after the first run).

    The preload server (`lpvkit.preload_server.preload`) calls it once, so the boxes jobs it serves find it loaded.

    Returns
    -------
    numba dispatcher
        ``loop(lifted, u, tol, max_iter, refresh_every) -> last iteration index``, updating ``u`` in place.
    """
    import numba

    import lpvkit.numba_cache  # noqa: F401  (numba keeps the compiled loop per import closure)

    return numba.njit(cache=True, error_model="numpy")(_khachiyan_loop)


def _khachiyan(
    points: NDArray[np.float64], tol: float, u0: NDArray[np.float64] | None, max_iter: int
) -> tuple[NDArray[np.float64], int]:
    """Khachiyan's barycentric coordinate ascent with Todd–Yildirim away steps and rank-one updates.

    Stops when max_i M_i <= (1 + tol)(n + 1) and M_i >= (1 - tol)(n + 1) wherever u_i > 0, with
    M_i = q_i^T X(u)^{-1} q_i and q_i = (x_i, 1): then the ellipsoid of u enlarged by 1 + tol·(n+1)/n
    contains every point and is within a factor (1 + tol)^{(n+1)/2} of the minimum volume. One
    step costs O(m n) (Sherman–Morrison on X^{-1}), with a fresh factorization every few hundred;
    the iterations run compiled (`_khachiyan_loop`).
    """
    m = points.shape[0]
    lifted = np.hstack([points, np.ones((m, 1))])
    u = np.full(m, 1.0 / m) if u0 is None else np.array(u0, dtype=float)
    iterations = compiled_loop()(lifted, u, float(tol), int(max_iter), _REFRESH_EVERY)
    return u, int(iterations)


def _probe_indices(points: NDArray[np.float64], seed: int) -> NDArray[np.intp]:
    """Indices of points extreme along ± coordinate axes and random directions (all lie on the hull)."""
    n = points.shape[1]
    rng = np.random.default_rng(seed)
    random_dirs = rng.standard_normal((n, 4 * n))
    directions = np.hstack([np.eye(n), random_dirs])
    proj = points @ directions
    return np.unique(np.concatenate([proj.argmax(axis=0), proj.argmin(axis=0)]))


def _mvee_weights(points: NDArray[np.float64], tol: float, max_iter: int, seed: int) -> NDArray[np.float64]:
    """Khachiyan weights for all points, via an active set when there are many: solve, add violators, repeat."""
    m, n = points.shape
    if m <= ACTIVE_SET_MIN_POINTS:
        return _khachiyan(points, tol, None, max_iter)[0]
    rng = np.random.default_rng(seed)
    working = np.union1d(_probe_indices(points, seed), rng.choice(m, size=min(m, 500), replace=False))
    in_work = np.zeros(m, dtype=bool)
    in_work[working] = True
    u_work = None
    limit = 1.0 + tol * (n + 1) / n
    while True:
        u_work = _khachiyan(points[working], tol, u_work, max_iter)[0]
        center, shape = _weights_to_ellipsoid(points[working], u_work)
        centered = points - center
        level = np.einsum("ij,ij->i", centered @ shape, centered)
        violators = np.flatnonzero((level > limit) & ~in_work)
        if violators.size == 0:
            break
        worst = violators[np.argsort(level[violators])[::-1][:_ADD_PER_ROUND]]
        in_work[worst] = True
        working = np.concatenate([working, worst])
        u_work = np.concatenate([u_work, np.zeros(worst.size)])
    u = np.zeros(m)
    u[working] = u_work
    return u


def _memoized_weights(scaled: NDArray[np.float64], tol: float, max_iter: int, seed: int) -> NDArray[np.float64]:
    """`_mvee_weights` of exactly these inputs, computed once per process (`WEIGHTS_MEMO`).

    A boxes job asks twice for the MVEE of the same cloud: for the mvee-axes box and among the frames of the
    min-volume box (both reduce it to the same hull vertices), 0.5-0.7 s each for smoke's pca n = 3 cells and up
    to the iteration cap for quick's n = 5 ones.
    """
    return WEIGHTS_MEMO.get(scaled, (float(tol), int(max_iter), int(seed)),
                            lambda: _mvee_weights(scaled, tol, max_iter, seed))


def minimum_volume_ellipsoid(
    theta: ArrayLike,
    tol: float = 1e-7,
    use_hull: bool | None = None,
    max_iter: int = 200000,
    seed: int = 0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return (center, E) of the minimum-volume ellipsoid {x : (x - c)^T E (x - c) <= 1} enclosing θ̂.

    Khachiyan's algorithm (with away steps) runs on the hull vertices when `use_hull` (default:
    n <= 5 and N > 2000, where Qhull pays for itself) and otherwise on all points through an
    active set (solve on a working set, add the points left outside, repeat; vectorized). `tol`
    is Khachiyan's relative optimality gap. Since the stopping rule does not guarantee containment,
    E is finally rescaled so the farthest input point lies exactly on the boundary.

    Parameters
    ----------
    theta : array_like, shape (N, n)
        The θ̂ cloud, one sample per row.
    tol : float
        Khachiyan's relative optimality gap.
    use_hull : bool, optional
        Whether to run on the hull vertices; None for the measured default.
    max_iter : int
        The most Khachiyan iterations.
    seed : int
        The seed of the random probe directions of the active set.

    Returns
    -------
    tuple of ndarray
        The center c (n,) and the shape matrix E (n, n), symmetric positive definite.
    """
    points = as_point_cloud(theta)
    n_samples, n = points.shape
    rank = affine_rank(points)
    if rank < n:
        raise ValueError(
            f"the cloud is flat (affine dimension {rank} < n={n}), so every enclosing ellipsoid of it is"
            " degenerate; remove the redundant scheduling direction(s) and retry"
        )
    if use_hull is None:
        use_hull = n <= HULL_REDUCTION_MAX_DIM and n_samples > 2000
    work = hull_vertices(points) if use_hull else points
    shift = work.mean(axis=0)
    scale = float(np.max(np.abs(work - shift))) or 1.0
    scaled = (work - shift) / scale
    u = _memoized_weights(scaled, tol, max_iter, seed)
    support = u > 0.0
    center_scaled, shape_scaled = _weights_to_ellipsoid(scaled[support], u[support])
    center = shift + scale * center_scaled
    shape = shape_scaled / scale**2
    centered = points - center
    level = float(np.max(np.einsum("ij,ij->i", centered @ shape, centered)))
    shape = shape / level
    return center, (shape + shape.T) / 2.0

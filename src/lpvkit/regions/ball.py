"""Exact minimum enclosing ball of a scheduling cloud."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpvkit.regions.point_clouds import as_point_cloud
from lpvkit.regions.hull import hull_vertices

HULL_REDUCTION_MAX_DIM = 3
_BOUNDARY_RTOL = 1e-9
_STOP_RTOL = 1e-12


def _circumsphere(boundary: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Smallest sphere through all rows of `boundary`, its center in their affine hull (least squares if dependent)."""
    origin = boundary[0]
    if boundary.shape[0] == 1:
        return origin.copy(), 0.0
    spans = boundary[1:] - origin
    gram = spans @ spans.T
    coeffs = np.linalg.lstsq(gram, 0.5 * np.diag(gram), rcond=None)[0]
    center = origin + coeffs @ spans
    return center, float(np.max(np.linalg.norm(boundary - center, axis=1)))


def _welzl(points: NDArray[np.float64], boundary: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Welzl's recursion on a handful of points: smallest ball enclosing `points` with `boundary` on its sphere."""
    n = points.shape[1]
    if points.shape[0] == 0 or boundary.shape[0] == n + 1:
        return _circumsphere(boundary)
    last = points[-1]
    center, radius = _welzl(points[:-1], boundary)
    if np.linalg.norm(last - center) <= radius * (1.0 + _BOUNDARY_RTOL):
        return center, radius
    return _welzl(points[:-1], np.vstack([boundary, last]))


def _support_set_ball(points: NDArray[np.float64], max_iter: int) -> tuple[NDArray[np.float64], float]:
    """Exact ball by support-set pivoting: add the farthest point, re-solve on ≤ n+2 points, repeat.

    Each step solves the ball of the current support plus the farthest violator exactly (Welzl with
    that point pinned to the sphere), keeps the points on the new sphere and strictly grows the
    radius, so it terminates with the exact minimum enclosing ball; the farthest-point search is the
    only pass over the samples and is vectorized.
    """
    first = int(np.argmax(np.sum((points - points.mean(axis=0)) ** 2, axis=1)))
    support = points[[first]]
    center, radius = support[0].copy(), 0.0
    for _ in range(max_iter):
        dist2 = np.sum((points - center) ** 2, axis=1)
        far = int(np.argmax(dist2))
        if dist2[far] <= (radius * (1.0 + _STOP_RTOL)) ** 2:
            break
        pinned = points[[far]]
        center, radius = _welzl(support, pinned)
        candidates = np.vstack([support, pinned])
        on_sphere = np.linalg.norm(candidates - center, axis=1) >= radius * (1.0 - _BOUNDARY_RTOL)
        support = candidates[on_sphere]
    return center, radius


def minimum_enclosing_ball(
    theta: ArrayLike, use_hull: bool | None = None, max_iter: int = 10000
) -> tuple[NDArray[np.float64], float]:
    """Return (center, radius) of the exact minimum enclosing ball of θ̂, the tightest spherical region.

    The problem is solved on the hull vertices when `use_hull` (default: n <= 3 and N > 2000,
    where measured to pay off; Qhull costs more than it saves above that) and on
    all points otherwise, in coordinates centred and scaled for conditioning; the radius is finally
    taken as the largest distance from the center to any input point, so every point is inside.
    Exact to rounding (about 1e-12 relative) in any dimension; Welzl's inner step costs up to
    2^(n+2) tiny solves, which stays cheap for n <= 10.

    Parameters
    ----------
    theta : array_like, shape (N, n)
        The θ̂ cloud, one sample per row.
    use_hull : bool, optional
        Whether to solve on the hull vertices; None for the measured default.
    max_iter : int
        The most support-set iterations.

    Returns
    -------
    tuple of (ndarray, float)
        The center (n,) and the radius, in θ̂ units.
    """
    points = as_point_cloud(theta)
    n_samples, n = points.shape
    if use_hull is None:
        use_hull = n <= HULL_REDUCTION_MAX_DIM and n_samples > 2000
    work = hull_vertices(points) if use_hull else points
    shift = work.mean(axis=0)
    scale = float(np.max(np.abs(work - shift))) or 1.0
    center_scaled, _ = _support_set_ball((work - shift) / scale, max_iter)
    center = shift + scale * center_scaled
    radius = float(np.sqrt(np.max(np.sum((points - center) ** 2, axis=1))))
    return center, radius

"""Convex hulls of scheduling clouds: vertex reduction for the region fits and the hull volume."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull, QhullError

from lpvkit.regions.point_clouds import CloudMemo, affine_rank, as_point_cloud

HULL_MAX_DIM = 8
SUBSAMPLE_ABOVE_DIM = 6
DEFAULT_SUBSAMPLE = 20000
VERTICES_MEMO = CloudMemo()
"""The last hull vertices computed in this process, by their cloud (`hull_vertices`): a boxes job's min-volume box
(n ≤ 3), MVEE and ball each start from the same sample's hull (Qhull on 2·10^4 points in 5-D: ~1 s)."""


@dataclass(frozen=True)
class HullVolume:
    """Convex-hull volume of a cloud and how it was obtained (all points or a seeded subsample).

    Parameters
    ----------
    volume : float
        The hull volume, in θ̂ units to the power n.
    n_points : int
        The number of points in the cloud.
    n_used : int
        The number of points the hull was computed on.
    n_vertices : int
        The number of hull vertices.
    subsampled : bool
        Whether a subsample was used (then `volume` is a lower bound).
    seed : int or None
        The subsample's seed; None without subsampling.
    """

    volume: float
    n_points: int
    n_used: int
    n_vertices: int
    subsampled: bool
    seed: int | None

    def __float__(self) -> float:
        """Allow ``float(convex_hull_volume(theta))``."""
        return self.volume


def hull_vertices(theta: ArrayLike) -> NDArray[np.float64]:
    """Return the convex-hull vertices of the cloud (all points when it is flat), so fits run on a small set.

    Qhull runs once per cloud in a process (`VERTICES_MEMO`): a second call on the same points gets a copy.

    Parameters
    ----------
    theta : array_like, shape (N, n)
        The θ̂ cloud, one sample per row.

    Returns
    -------
    ndarray, shape (V, n)
        The hull vertices (for n = 1 the min and the max).
    """
    points = as_point_cloud(theta, require_full=False)
    if points.shape[1] == 1:
        return np.array([[points.min()], [points.max()]])
    return VERTICES_MEMO.get(points, (), lambda: _hull_vertices(points))


def _hull_vertices(points: NDArray[np.float64]) -> NDArray[np.float64]:
    try:
        hull = ConvexHull(points)
    except QhullError:
        return points
    return points[hull.vertices]


def convex_hull_volume(
    theta: ArrayLike,
    subsample: int | None = DEFAULT_SUBSAMPLE,
    seed: int = 0,
    subsample_above_dim: int = SUBSAMPLE_ABOVE_DIM,
) -> HullVolume:
    """Return the convex-hull volume (Qhull; max - min for n = 1), the denominator of the conservatism.

    For n > `subsample_above_dim` (default 6) the hull of a seeded random subsample of `subsample`
    points (plus the points extreme along each coordinate axis) is used, since Qhull's cost grows
    steeply with n; that volume is a lower bound of the true hull volume, so the conservatism
    computed from it is an upper bound. ``subsample=None`` uses every point. The returned
    :class:`HullVolume` records what was done. Raises ValueError for n > 8 or a flat cloud.

    Parameters
    ----------
    theta : array_like, shape (N, n)
        The θ̂ cloud, one sample per row.
    subsample : int, optional
        The subsample size for n > `subsample_above_dim`; None for every point.
    seed : int
        The subsample's seed.
    subsample_above_dim : int
        The dimension above which the hull is computed on a subsample.

    Returns
    -------
    HullVolume
        The volume and how it was obtained.

    Raises
    ------
    ValueError
        If n > 8 or the cloud is flat.
    """
    points = as_point_cloud(theta)
    n_points, n = points.shape
    if n == 1:
        return HullVolume(float(np.ptp(points)), n_points, n_points, 2, False, None)
    if n > HULL_MAX_DIM:
        raise ValueError(
            f"convex_hull_volume supports n <= {HULL_MAX_DIM} scheduling variables (Qhull cost explodes); got n={n}."
            " Compare region volumes directly, or reduce the scheduling dimension first"
        )
    rank = affine_rank(points)
    if rank < n:
        raise ValueError(
            f"the cloud is flat (its affine hull has dimension {rank} < n={n}), so its hull volume is zero and"
            " the conservatism is undefined; remove the redundant scheduling direction(s) (e.g. by a further"
            " PCA reduction) and retry"
        )
    subsampled = n > subsample_above_dim and subsample is not None and subsample < n_points
    if subsampled:
        rng = np.random.default_rng(seed)
        picked = rng.choice(n_points, size=subsample, replace=False)
        axis_extremes = np.concatenate([points.argmin(axis=0), points.argmax(axis=0)])
        used = points[np.union1d(picked, axis_extremes)]
    else:
        used = points
    try:
        hull = ConvexHull(used)
    except QhullError as exc:
        raise ValueError(
            "Qhull could not build the hull (the cloud is numerically flat); remove redundant scheduling"
            f" directions and retry. Qhull said: {str(exc).splitlines()[0] if str(exc) else exc!r}"
        ) from exc
    return HullVolume(
        volume=float(hull.volume),
        n_points=n_points,
        n_used=int(used.shape[0]),
        n_vertices=int(hull.vertices.size),
        subsampled=bool(subsampled),
        seed=seed if subsampled else None,
    )

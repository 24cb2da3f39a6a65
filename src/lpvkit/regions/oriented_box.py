"""Rotated enclosing boxes: PCA axes, MVEE axes and the minimum-volume box."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpvkit.regions.point_clouds import affine_rank, as_point_cloud
from lpvkit.regions.box import Box, aligned_box
from lpvkit.regions.calipers import min_area_rectangle
from lpvkit.regions.ellipsoid import minimum_volume_ellipsoid
from lpvkit.regions.hull import hull_vertices

MAX_3D_CANDIDATES = 1500
MAX_3D_VERTICES = 2000
REFINE_STARTS = 3
_NELDER_MEAD = {
    "initial_simplex": np.array([[0.0, 0.0], [0.05, 0.0], [0.0, 0.05]]),
    "xatol": 1e-9,
    "fatol": 0.0,
    "maxiter": 400,
}
_CHUNK = 8192


def _pca_axes(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Principal axes (columns, largest variance first) of the cloud."""
    centered = points - points.mean(axis=0)
    _, vecs = np.linalg.eigh(centered.T @ centered)
    return vecs[:, ::-1].copy()


def _frame_volume(points: NDArray[np.float64], frame: NDArray[np.float64]) -> float:
    """Volume of the min/max box of `points` along the columns of `frame`."""
    return float(np.prod(np.ptp(points @ frame, axis=0)))


def pca_axes_box(theta: ArrayLike) -> Box:
    """Return the min/max box along the principal axes of θ̂, a cheap rotated region and a baseline.

    Parameters
    ----------
    theta : array_like, shape (N, n)
        The θ̂ cloud, one sample per row.

    Returns
    -------
    Box
        The box of kind "pca-axes".
    """
    points = as_point_cloud(theta)
    return aligned_box(points, _pca_axes(points), kind="pca-axes")


def ellipsoid_axes_box(theta: ArrayLike, tol: float = 1e-7) -> Box:
    """Return the min/max box along the axes of the minimum-volume enclosing ellipsoid, for any n.

    Parameters
    ----------
    theta : array_like, shape (N, n)
        The θ̂ cloud, one sample per row.
    tol : float
        The ellipsoid's relative optimality gap (see `minimum_volume_ellipsoid`).

    Returns
    -------
    Box
        The box of kind "mvee-axes".
    """
    points = as_point_cloud(theta)
    _, shape = minimum_volume_ellipsoid(points, tol=tol)
    _, vecs = np.linalg.eigh(shape)
    return aligned_box(points, vecs, kind="mvee-axes")


def _complement(normal: NDArray[np.float64]) -> NDArray[np.float64]:
    """Orthonormal basis (3, 2) of the plane orthogonal to the unit vector `normal`."""
    _, _, vt = np.linalg.svd(normal[None, :])
    return vt[1:].T


def _frame_from_normal(points: NDArray[np.float64], normal: NDArray[np.float64]) -> tuple[NDArray, float]:
    """Best box with one axis along `normal`: exact calipers on the projection onto the orthogonal plane."""
    normal = normal / np.linalg.norm(normal)
    basis = _complement(normal)
    rect, area = min_area_rectangle(points @ basis)
    frame = np.column_stack([normal, basis @ rect])
    return frame, float(np.ptp(points @ normal)) * area


def _unique_directions(vectors: NDArray[np.float64], weights: NDArray[np.float64], limit: int) -> NDArray:
    """Unit directions up to sign, deduplicated, the `limit` heaviest kept (largest faces / longest edges)."""
    units = vectors / np.linalg.norm(vectors, axis=1, keepdims=True)
    pivot = np.argmax(np.abs(units), axis=1)
    units *= np.sign(units[np.arange(units.shape[0]), pivot])[:, None]
    _, first = np.unique(np.round(units, 9), axis=0, return_index=True)
    order = first[np.argsort(weights[first])[::-1]]
    return units[order[:limit]]


def _candidate_directions(verts: NDArray[np.float64], limit: int) -> NDArray[np.float64]:
    """Hull face normals and hull edge directions, the axes an optimal 3-D box tends to share with the hull."""
    # imported here, like minimize below: the import is for the boxes job alone
    from scipy.spatial import ConvexHull

    hull = ConvexHull(verts)
    tri = verts[hull.simplices]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    normals = _unique_directions(hull.equations[:, :3], areas, limit // 2)
    pairs = np.sort(np.concatenate([hull.simplices[:, [0, 1]], hull.simplices[:, [1, 2]], hull.simplices[:, [0, 2]]]))
    pairs = np.unique(pairs, axis=0)
    edge_vecs = verts[pairs[:, 1]] - verts[pairs[:, 0]]
    edges = _unique_directions(edge_vecs, np.linalg.norm(edge_vecs, axis=1), limit - normals.shape[0])
    return np.vstack([normals, edges])


def _refine_3d(verts: NDArray[np.float64], frame: NDArray[np.float64]) -> tuple[NDArray, float]:
    """Nelder–Mead over the direction of one box axis (2 tangent angles), the other two solved exactly."""
    from scipy.optimize import minimize

    best_frame, best_vol = frame, _frame_volume(verts, frame)
    for axis in range(3):
        start = frame[:, axis]
        tangent = _complement(start)

        def volume(step: NDArray[np.float64], start=start, tangent=tangent) -> float:
            """Best box volume with one axis tilted from `start` by `step` in its tangent plane."""
            return _frame_from_normal(verts, start + tangent @ step)[1]

        result = minimize(volume, np.zeros(2), method="Nelder-Mead", options=_NELDER_MEAD)
        if result.fun < best_vol:
            best_frame, best_vol = _frame_from_normal(verts, start + tangent @ result.x)
    return best_frame, best_vol


def _fibonacci_extremes(points: NDArray[np.float64], count: int) -> NDArray[np.float64]:
    """Points (nearly) extreme along `count` near-uniform Fibonacci directions: a small inner hull for huge hulls.

    Float32 suffices: the subset only steers the rotation search, the final bounds use every point.
    """
    k = np.arange(count) + 0.5
    polar = np.arccos(1.0 - 2.0 * k / count)
    azimuth = np.pi * (1.0 + np.sqrt(5.0)) * k
    directions = np.column_stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar), np.cos(polar)])
    directions = directions.astype(np.float32)
    single = points.astype(np.float32)
    best_val = np.full(count, -np.inf, dtype=np.float32)
    best_idx = np.zeros(count, dtype=np.intp)
    for start in range(0, points.shape[0], _CHUNK):
        proj = directions @ single[start : start + _CHUNK].T
        arg = np.argmax(proj, axis=1)
        val = proj[np.arange(count), arg]
        better = val > best_val
        best_val[better], best_idx[better] = val[better], arg[better] + start
    return points[np.unique(best_idx)]


def _min_volume_frame_3d(verts: NDArray[np.float64], max_candidates: int) -> tuple[NDArray, str]:
    """Search rotations for the smallest 3-D box: fixed frames, hull-derived axes + calipers, then local refinement."""
    fixed = {"axis-aligned": np.eye(3), "pca-axes": _pca_axes(verts)}
    _, shape = minimum_volume_ellipsoid(verts)
    fixed["mvee-axes"] = np.linalg.eigh(shape)[1]
    scored = [(_frame_volume(verts, f), f, name) for name, f in fixed.items()]
    seeds = [f[:, i] for f in fixed.values() for i in range(3)]
    for direction in [*seeds, *_candidate_directions(verts, max_candidates)]:
        frame, vol = _frame_from_normal(verts, direction)
        scored.append((vol, frame, "hull-calipers"))
    scored.sort(key=lambda item: item[0])
    for vol, frame, _ in scored[:REFINE_STARTS]:
        refined, refined_vol = _refine_3d(verts, frame)
        scored.append((refined_vol, refined, "refined"))
    best = min(scored, key=lambda item: item[0])
    return best[1], best[2]


def minimum_volume_box(
    theta: ArrayLike, max_candidates: int = MAX_3D_CANDIDATES, max_vertices: int = MAX_3D_VERTICES
) -> Box:
    """Return the smallest-volume enclosing box of θ̂ found for its dimension, the least conservative box region.

    n = 1: the interval. n = 2: exact, by rotating calipers over the hull edges. n = 3: best of the
    axis-aligned, PCA-axis and MVEE-axis boxes, of one box per hull face normal / hull edge
    direction / those fixed axes (axis fixed, the other two exact by calipers; at most
    `max_candidates` directions, largest faces and longest edges first) and of a Nelder–Mead
    refinement of the three best; not provably optimal, never worse than the fixed frames. A hull
    with more than `max_vertices` vertices is searched through its points extreme along that many
    near-uniform directions (the bounds still come from every point, so only the rotation is
    approximate).
    n > 3: the MVEE-axis box (or the PCA-axis or axis-aligned one if smaller). A flat cloud gets
    its PCA-axis box, which has the minimum volume 0. ``box.info["frame"]`` names the winner.

    Parameters
    ----------
    theta : array_like, shape (N, n)
        The θ̂ cloud, one sample per row.
    max_candidates : int
        The most candidate axis directions searched for n = 3.
    max_vertices : int
        The most hull vertices searched directly for n = 3 (above: extreme points along that many directions).

    Returns
    -------
    Box
        The smallest box found, of kind "min-volume".
    """
    points = as_point_cloud(theta)
    n = points.shape[1]
    if affine_rank(points) < n:
        return aligned_box(points, _pca_axes(points), kind="min-volume", info={"frame": "pca-axes (flat cloud)"})
    if n == 1:
        return aligned_box(points, np.eye(1), kind="min-volume", info={"frame": "interval"})
    verts = hull_vertices(points) if n <= 3 else points
    if n == 2:
        frame, _ = min_area_rectangle(verts)
        return aligned_box(points, frame, kind="min-volume", info={"frame": "rotating-calipers"})
    if n == 3:
        info = {"hull_vertices": int(verts.shape[0])}
        if verts.shape[0] > max_vertices:
            verts = _fibonacci_extremes(verts, max_vertices)
            info["search_vertices"] = int(verts.shape[0])
        frame, info["frame"] = _min_volume_frame_3d(verts, max_candidates)
        return aligned_box(points, frame, kind="min-volume", info=info)
    _, shape = minimum_volume_ellipsoid(points)
    frames = {"mvee-axes": np.linalg.eigh(shape)[1], "pca-axes": _pca_axes(points), "axis-aligned": np.eye(n)}
    name = min(frames, key=lambda key: _frame_volume(points, frames[key]))
    return aligned_box(points, frames[name], kind="min-volume", info={"frame": name})

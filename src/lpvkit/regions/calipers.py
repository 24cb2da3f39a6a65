"""Exact minimum-area enclosing rectangle in the plane by rotating calipers, compiled by numba."""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

TURN_RTOL = 1e-12
"""A hull vertex is kept where the chain turns by more than this times the squared extent of the points (a
cross product of two edge vectors): below, the vertex is a repeat or lies on its neighbours' line to rounding."""


def _principal_frame(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return a proper rotation whose first column is the principal axis (used for flat 2-D clouds)."""
    centered = points - points.mean(axis=0)
    _, vecs = np.linalg.eigh(centered.T @ centered)
    frame = vecs[:, ::-1].copy()
    if np.linalg.det(frame) < 0.0:
        frame[:, 1] = -frame[:, 1]
    return frame


def _rectangle_loop(points: NDArray[np.float64], out: NDArray[np.float64]) -> int:
    """The hull of the planar ``points`` and the smallest of its edges' rectangles, as plain loops (`compiled_rectangle`).

    The hull is Andrew's monotone chain (counter-clockwise, exact turns), then without the vertices where it turns
    by `TURN_RTOL` or less (the vertices of a 3-D hull edge seen end-on coincide but for rounding: their "edge"
    would have no direction). For each hull edge, with u its unit direction and v = (−u_y, u_x), the rectangle
    with a side on the edge spans [min p·u, max p·u] × [min p·v, max p·v] over the hull vertices p; the four
    extreme vertices move forward around the hull as the edge does (rotating calipers), so the edges cost O(h)
    together. Writes u_x, u_y and the area of the first smallest rectangle into ``out`` and returns the hull's
    vertex count h (below 3: no area, ``out`` untouched).

    The former NumPy version called Qhull and a dozen array functions per rectangle: ~1 ms each, and the 3-D
    min-volume search asks for ~6,300 rectangles per n = 3 box (4–5 s of a smoke boxes job, 2026-12-24).
    """
    n = points.shape[0]
    extent = max(points[:, 0].max() - points[:, 0].min(), points[:, 1].max() - points[:, 1].min())
    flat = TURN_RTOL * extent * extent  # a turn this small is none: nearly repeated or collinear points are dropped
    order = np.argsort(points[:, 1], kind="mergesort")
    order = order[np.argsort(points[order, 0], kind="mergesort")]  # by x, then y: a stable sort on each key
    chain = np.empty(2 * n + 1, dtype=np.int64)
    k = 0
    for half in range(2):  # the lower chain left to right, then the upper one right to left
        floor = k + 1 if half else 2
        for step in range(n - half):
            i = order[step] if half == 0 else order[n - 2 - step]
            while k >= floor:
                a, b = chain[k - 2], chain[k - 1]
                turn = ((points[b, 0] - points[a, 0]) * (points[i, 1] - points[a, 1])
                        - (points[b, 1] - points[a, 1]) * (points[i, 0] - points[a, 0]))
                if turn > 0.0:
                    break
                k -= 1
            chain[k] = i
            k += 1
    h = k - 1  # the chain ends where it began
    hull = np.empty((h, 2))
    for j in range(h):
        hull[j, 0], hull[j, 1] = points[chain[j], 0], points[chain[j], 1]
    dropped = True  # then drop each vertex that turns by `flat` or less (the polygon stays convex), until none does
    while dropped and h >= 3:
        dropped, j = False, 0
        while h >= 3 and j < h:
            a, c = (j - 1) % h, (j + 1) % h
            turn = ((hull[j, 0] - hull[a, 0]) * (hull[c, 1] - hull[a, 1])
                    - (hull[j, 1] - hull[a, 1]) * (hull[c, 0] - hull[a, 0]))
            if turn > flat:
                j += 1
                continue
            for m in range(j, h - 1):
                hull[m, 0], hull[m, 1] = hull[m + 1, 0], hull[m + 1, 1]
            h -= 1
            dropped = True
    if h < 3:
        return h
    extreme = np.zeros(4, dtype=np.int64)  # argmax of p·u, p·v, −p·u, −p·v
    best = np.inf
    for e in range(h):
        dx, dy = hull[(e + 1) % h, 0] - hull[e, 0], hull[(e + 1) % h, 1] - hull[e, 1]
        length = np.hypot(dx, dy)
        ux, uy = dx / length, dy / length
        spans = np.empty(4)
        for q in range(4):
            cx, cy = (ux, uy) if q % 2 == 0 else (-uy, ux)
            if q >= 2:
                cx, cy = -cx, -cy
            j = extreme[q]
            if e == 0:  # the first edge: a full scan; then each extreme only moves forward
                for m in range(h):
                    if hull[m, 0] * cx + hull[m, 1] * cy > hull[j, 0] * cx + hull[j, 1] * cy:
                        j = m
            else:  # across ties too: hull vertices that coincide in the plane (a 3-D hull edge seen end-on) are common
                for _ in range(h - 1):
                    m = (j + 1) % h
                    if hull[m, 0] * cx + hull[m, 1] * cy < hull[j, 0] * cx + hull[j, 1] * cy:
                        break
                    j = m
            extreme[q] = j
            spans[q] = hull[j, 0] * cx + hull[j, 1] * cy
        area = (spans[0] + spans[2]) * (spans[1] + spans[3])
        if area < best:
            best = area
            out[0], out[1], out[2] = ux, uy, area
    return h


@functools.cache
def compiled_rectangle() -> Callable[..., int]:
    """Return `_rectangle_loop` compiled by numba, built on first use (numba's disk cache after the first run).

    The preload server (`lpvkit.preload_server.preload`) calls it once, so the boxes jobs it serves find it loaded.

    Returns
    -------
    numba dispatcher
        ``loop(points, out) -> hull vertex count``, writing (u_x, u_y, area) into ``out``.
    """
    import numba

    import lpvkit.numba_cache  # noqa: F401  (numba keeps the compiled loop per import closure)

    return numba.njit(cache=True)(_rectangle_loop)


def min_area_rectangle(points: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Return (R, area): R (2, 2) a rotation whose columns are the sides of the minimum-area rectangle.

    The optimal rectangle has a side collinear with a hull edge (Freeman & Shapira), so every hull edge
    direction is tried, by rotating calipers (`_rectangle_loop`, compiled). A flat cloud (a hull of fewer than
    3 vertices) gets its principal frame and the area of its extent in it (0 for a segment).
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    out = np.empty(3)
    if points.shape[0] < 3 or compiled_rectangle()(points, out) < 3:
        frame = _principal_frame(points)
        proj = points @ frame
        return frame, float(np.prod(np.ptp(proj, axis=0)))
    ux, uy, area = out
    return np.array([[ux, -uy], [uy, ux]]), float(area)

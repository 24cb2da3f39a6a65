"""Conservatism of a scheduling region: how much volume it adds beyond the data's convex hull."""

from __future__ import annotations

from numpy.typing import ArrayLike

from lpvkit.regions.point_clouds import as_point_cloud
from lpvkit.regions.box import Box
from lpvkit.regions.hull import DEFAULT_SUBSAMPLE, HullVolume, convex_hull_volume


def conservatism(
    box: Box,
    theta: ArrayLike,
    subsample: int | None = DEFAULT_SUBSAMPLE,
    seed: int = 0,
    hull: HullVolume | None = None,
) -> float:
    """Return (Vol(box) - Vol(hull)) / Vol(hull), the relative excess volume a controller must cover.

    The hull volume comes from :func:`convex_hull_volume` (pass `hull` to reuse one); for n > 6 it
    is the hull of a seeded subsample, a lower bound, so the value returned is then an upper bound.

    Parameters
    ----------
    box : Box
        The region, in n dimensions.
    theta : array_like, shape (N, n)
        The θ̂ cloud, one sample per row.
    subsample : int, optional
        The subsample size of the hull for n > 6; None for every point.
    seed : int
        The seed of the subsample.
    hull : HullVolume, optional
        A hull volume of `theta` computed before, used instead of computing it again.

    Returns
    -------
    float
        The relative excess volume (dimensionless, ≥ 0 for an enclosing box).

    Raises
    ------
    ValueError
        If the box and the cloud differ in dimension.
    """
    points = as_point_cloud(theta)
    if points.shape[1] != box.dim:
        raise ValueError(f"box has n={box.dim} but theta has {points.shape[1]} columns")
    hull_volume = hull if hull is not None else convex_hull_volume(points, subsample=subsample, seed=seed)
    return (box.volume - hull_volume.volume) / hull_volume.volume

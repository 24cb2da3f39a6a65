"""Axis-aligned bounding box (the "hypercube" scheduling region)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from lpvkit.regions.point_clouds import as_point_cloud
from lpvkit.regions.box import Box


def hypercube(theta: ArrayLike) -> Box:
    """Return the axis-aligned min/max box of θ̂, the simplest scheduling region and the reference for the others.

    Parameters
    ----------
    theta : array_like, shape (N, n)
        The θ̂ cloud, one sample per row.

    Returns
    -------
    Box
        The box of kind "hypercube".
    """
    points = as_point_cloud(theta)
    t_min, t_max = points.min(axis=0), points.max(axis=0)
    half = (t_max - t_min) / 2.0
    n = points.shape[1]
    return Box(center=(t_min + t_max) / 2.0, rotation=np.eye(n), lower=-half, upper=half, kind="hypercube")

"""One entry point that builds a box-shaped scheduling region by name."""

from __future__ import annotations

from typing import Callable

from numpy.typing import ArrayLike

from lpvkit.regions.point_clouds import as_point_cloud
from lpvkit.regions.box import Box
from lpvkit.regions.axis_aligned import hypercube
from lpvkit.regions.oriented_box import ellipsoid_axes_box, minimum_volume_box

METHODS: dict[str, Callable[[ArrayLike], Box]] = {
    "hypercube": hypercube,
    "min-volume": minimum_volume_box,
    "mvee-axes": ellipsoid_axes_box,
}


def build_region(theta: ArrayLike, method: str = "min-volume") -> Box:
    """Return the box region of θ̂ built by `method` ("hypercube", "min-volume" or "mvee-axes").

    Parameters
    ----------
    theta : array_like, shape (N, n)
        The θ̂ cloud, one sample per row.
    method : {"hypercube", "min-volume", "mvee-axes"}
        The construction, a key of `METHODS`.

    Returns
    -------
    Box
        The region enclosing every sample.

    Raises
    ------
    ValueError
        If `method` is unknown.
    """
    if method not in METHODS:
        allowed = ", ".join(repr(name) for name in METHODS)
        raise ValueError(f"unknown region method {method!r}; allowed: {allowed}")
    return METHODS[method](as_point_cloud(theta))

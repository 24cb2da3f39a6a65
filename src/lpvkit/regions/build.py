"""One entry point that builds a box-shaped scheduling region by name."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from numpy.typing import ArrayLike

from lpvkit.regions.axis_aligned import hypercube
from lpvkit.regions.box import Box
from lpvkit.regions.constructions import BOX_NAMES
from lpvkit.regions.oriented_box import ellipsoid_axes_box, minimum_volume_box
from lpvkit.regions.point_clouds import as_point_cloud

METHODS: dict[str, Callable[[ArrayLike], Box]] = dict(
    zip(BOX_NAMES, (hypercube, minimum_volume_box, ellipsoid_axes_box), strict=True)
)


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
    check_methods([method])
    return METHODS[method](as_point_cloud(theta))


def check_methods(methods: Sequence[str]) -> Sequence[str]:
    """Return `methods` if every one is a box construction of `METHODS`, else raise ValueError naming them.

    Parameters
    ----------
    methods : sequence of str
        Names of box constructions.

    Returns
    -------
    sequence of str
        `methods`, unchanged.

    Raises
    ------
    ValueError
        If a name is not in `METHODS`; the message names the allowed ones.
    """
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"unknown region method(s) {', '.join(map(repr, unknown))}; "
                         f"allowed: {', '.join(map(repr, METHODS))}")
    return methods

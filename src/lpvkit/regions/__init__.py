"""Scheduling regions for reduced LPV models: boxes, balls and ellipsoids around the θ̂ cloud.

Follows Sadeghzadeh, Sharif & Tóth (2020, Sec. 4) as used by de Lange et al.: after reduction,
the scheduling set is over-bounded by a region that a controller synthesis can handle, and the
region is judged by its conservatism (excess volume relative to the data's convex hull).

Names are imported lazily (PEP 562), so the command line (``lpvkit.regions.cli``) loads no SciPy. No
module here is named like a name it exports: importing a submodule sets it as the package's attribute.
"""

from importlib import import_module

_EXPORTS = {
    "METHODS": "build",
    "BOX_NAMES": "constructions",
    "build_region": "build",
    "Box": "box",
    "aligned_box": "box",
    "transform_affine": "box",
    "conservatism": "excess_volume",
    "minimum_enclosing_ball": "ball",
    "minimum_volume_ellipsoid": "ellipsoid",
    "HullVolume": "hull",
    "convex_hull_volume": "hull",
    "hull_vertices": "hull",
    "hypercube": "axis_aligned",
    "ellipsoid_axes_box": "oriented_box",
    "minimum_volume_box": "oriented_box",
    "pca_axes_box": "oriented_box",
    "SchedulingBoxes": "scheduling",
    "build_boxes": "scheduling",
    "in_box_coordinates": "scheduling",
    "read_boxes": "scheduling",
    "scheduling_regions": "scheduling",
    "write_boxes": "scheduling",
    "write_regions": "scheduling",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(import_module(f"lpvkit.regions.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'lpvkit.regions' has no attribute {name!r}")

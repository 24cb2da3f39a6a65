"""All scheduling regions of one reduced model, with their conservatism and box-coordinate models.

For every box construction the reduced model M̂(θ̂) = M̂_0 + Σ θ̂_i M̂_i is rewritten in the box's
normalized coordinates s ∈ [-1, 1]^n (M'_0 + Σ s_i M'_i), so a synthesis tool sees an axis-aligned
unit box; on request the 2^n vertex systems M'_0 + Σ ±M'_i are exported too.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.io

from lpvkit.io import atomic_write
from lpvkit.regions.ball import minimum_enclosing_ball
from lpvkit.regions.box import Box, aligned_box, transform_affine
from lpvkit.regions.build import METHODS, build_region
from lpvkit.regions.hull import HullVolume, convex_hull_volume

CONSERVATISM_MAX_DIM = 6  # Qhull in 7+ dimensions takes minutes to hours on 10^5 points (benchmarks/regions.py)
HULL_EXACT_MAX_DIM = 4  # up to here Qhull takes every point; above, a seeded subsample
HULL_SUBSAMPLE = {5: 100_000, 6: 20_000}  # Qhull on real θ̂ data: ~10 s at n = 5, ~190 s at n = 6 on 10^5 points
SHAPE_SAMPLE = 20_000  # points on which box orientations, the ball and the MVEE are optimized
MAX_VERTEX_DIM = 10
REGIONS_NPZ, REGIONS_MAT, REGIONS_JSON = "regions.npz", "regions.mat", "regions.json"


@dataclass(frozen=True)
class Region:
    """One box around the θ̂ data, its conservatism and the model in the box's normalized coordinates."""

    method: str
    box: Box
    conservatism: float | None
    seconds: float
    M0_box: np.ndarray
    M_box: np.ndarray


@dataclass(frozen=True)
class RegionReport:
    """Every requested region of one model, the minimum enclosing ball and the convex hull used."""

    regions: dict[str, Region]
    ball_center: np.ndarray
    ball_radius: float
    hull: HullVolume | None
    conservatism_note: str


def shape_sample(theta: np.ndarray, size: int = SHAPE_SAMPLE, seed: int = 0) -> np.ndarray:
    """A seeded subsample of θ̂ plus its extreme points along ± the axes and 20·n random directions.

    The orientation of a box (or the ball, the ellipsoid) is optimized on this sample; the final
    bounds always come from every point, so each region contains all the data whatever the sample.
    """
    n_points, n = theta.shape
    if n_points <= size:
        return theta
    rng = np.random.default_rng(seed)
    directions = np.hstack([np.eye(n), rng.standard_normal((n, 20 * n))])
    projections = theta @ directions
    extremes = np.concatenate([projections.argmax(axis=0), projections.argmin(axis=0)])
    return theta[np.union1d(rng.choice(n_points, size=size, replace=False), extremes)]


def scheduling_regions(theta: np.ndarray, M0: np.ndarray, M: np.ndarray, methods: Sequence[str] = METHODS,
                       *, seed: int = 0) -> RegionReport:
    """Build each region of ``methods`` around θ̂ rows (N, n) and transform the model (M0, M) into it.

    Conservatism = (Vol(box) − Vol(hull)) / Vol(hull) is computed for n ≤ 6: on every point up to
    n = 4, above on the hull of a seeded subsample (HULL_SUBSAMPLE points; a lower bound of the
    hull volume, so the ratio is then an upper bound); above n = 6 it is not computed, and the note
    says which was done.
    """
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        raise ValueError(f"unknown region method(s) {unknown}; allowed: {list(METHODS)}")
    theta = np.asarray(theta, dtype=float)
    n = theta.shape[1]
    hull = None
    if n <= CONSERVATISM_MAX_DIM:
        hull = convex_hull_volume(theta, subsample=HULL_SUBSAMPLE.get(n), seed=seed, subsample_above_dim=HULL_EXACT_MAX_DIM)
        note = f"hull of {hull.n_used} of {hull.n_points} points" + (" (seeded subsample)" if hull.subsampled else "")
    else:
        note = f"not computed for n = {n} > {CONSERVATISM_MAX_DIM}: the convex hull is intractable there"
    sample = shape_sample(theta, seed=seed)
    regions = {}
    for method in methods:
        start = time.perf_counter()
        shaped = build_region(sample, method)
        box = aligned_box(theta, shaped.rotation, kind=shaped.kind, info={**shaped.info, "shape_points": len(sample)})
        ratio = None if hull is None else float((box.volume - hull.volume) / hull.volume)
        M0_box, M_box = transform_affine(M0, M, box, normalized=True)
        regions[method] = Region(method, box, ratio, time.perf_counter() - start, M0_box, M_box)
    center = np.asarray(minimum_enclosing_ball(sample)[0])
    radius = float(np.sqrt(np.max(np.sum((theta - center) ** 2, axis=1))))  # contains every point
    return RegionReport(regions, center, radius, hull, note)


def vertex_systems(M0_box: np.ndarray, M_box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 2^n vertex matrices M'_0 + Σ s_i M'_i, s ∈ {−1, 1}^n, and the sign patterns (2^n, n)."""
    n = M_box.shape[0]
    if n > MAX_VERTEX_DIM:
        raise ValueError(f"vertex systems are exported for n ≤ {MAX_VERTEX_DIM}, got n = {n}")
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
    return M0_box + np.tensordot(signs, M_box, axes=(1, 0)), signs


def region_summary(report: RegionReport) -> dict:
    """JSON-ready summary: per region its volume, conservatism, time and box; the ball; the hull."""
    return {
        "conservatism_note": report.conservatism_note,
        "hull_volume": None if report.hull is None else float(report.hull.volume),
        "ball": {"center": report.ball_center.tolist(), "radius": report.ball_radius},
        "regions": {
            method: {
                "kind": r.box.kind,
                "volume": float(r.box.volume),
                "conservatism": r.conservatism,
                "seconds": r.seconds,
                "center": r.box.center.tolist(),
                "rotation": r.box.rotation.tolist(),
                "lower": r.box.lower.tolist(),
                "upper": r.box.upper.tolist(),
            }
            for method, r in report.regions.items()
        },
    }


def write_regions(directory: Path | str, report: RegionReport, n_x: int, *, vertices: bool = False) -> list[Path]:
    """Write regions.json, regions.npz and regions.mat (box-coordinate models, vertex systems on request)."""
    directory = Path(directory)
    arrays: dict[str, np.ndarray] = {"ball_center": report.ball_center, "ball_radius": np.array(report.ball_radius)}
    mat: dict[str, object] = {"ball_center": report.ball_center, "ball_radius": report.ball_radius}
    for method, r in report.regions.items():
        key = method.replace("-", "_")
        fields = {"center": r.box.center, "rotation": r.box.rotation, "lower": r.box.lower, "upper": r.box.upper,
                  "M0_box": r.M0_box, "M_box": r.M_box}
        if vertices:
            fields["vertex_M"], fields["vertex_signs"] = vertex_systems(r.M0_box, r.M_box)
        arrays.update({f"{key}.{name}": value for name, value in fields.items()})
        mat_fields = {name: value for name, value in fields.items() if not name.startswith(("M_box", "vertex_M"))}
        mat_fields["A0_box"], mat_fields["B0_box"] = r.M0_box[:, :n_x], r.M0_box[:, n_x:]
        mat_fields["A_box"] = np.moveaxis(r.M_box[:, :, :n_x], 0, -1)  # MATLAB: A_box(:, :, i)
        mat_fields["B_box"] = np.moveaxis(r.M_box[:, :, n_x:], 0, -1)
        if vertices:
            mat_fields["vertex_A"] = np.moveaxis(fields["vertex_M"][:, :, :n_x], 0, -1)
            mat_fields["vertex_B"] = np.moveaxis(fields["vertex_M"][:, :, n_x:], 0, -1)
        mat[key] = mat_fields
    paths = [directory / REGIONS_JSON, directory / REGIONS_NPZ, directory / REGIONS_MAT]
    with atomic_write(paths[0], "w") as handle:
        json.dump(region_summary(report), handle, indent=2)
    with atomic_write(paths[1], "wb") as handle:
        np.savez(handle, **arrays)
    with atomic_write(paths[2], "wb") as handle:
        scipy.io.savemat(handle, mat, long_field_names=True, do_compression=True)
    return paths

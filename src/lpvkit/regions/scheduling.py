"""All scheduling regions of one reduced model, with their conservatism and box-coordinate models.

Two steps, so that models sharing a scheduling map share its boxes: `build_boxes` builds the boxes
around a θ̂ cloud (with the hull, the conservatism and the ball; saved as boxes.json), and
`in_box_coordinates` rewrites one model in each box's coordinates (its regions.{json,npz,mat}).

For every box construction the reduced model M̂(θ̂) = M̂_0 + Σ θ̂_i M̂_i is rewritten in the box's
normalized coordinates s ∈ [-1, 1]^n (M'_0 + Σ s_i M'_i), so a synthesis tool sees an axis-aligned
unit box; on request the 2^n vertex systems M'_0 + Σ ±M'_i are exported too.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lpvkit.io import atomic_write, write_json
from lpvkit.regions.ball import minimum_enclosing_ball
from lpvkit.regions.box import Box, aligned_box, transform_affine
from lpvkit.regions.build import METHODS, build_region, check_methods
from lpvkit.regions.hull import convex_hull_volume

CONSERVATISM_MAX_DIM = 6  # Qhull in 7+ dimensions takes minutes to hours on 10^5 points (benchmarks/regions.py)
HULL_EXACT_MAX_DIM = 4  # up to here Qhull takes every point; above, a seeded subsample
HULL_SUBSAMPLE = {5: 100_000, 6: 20_000}  # Qhull on real θ̂ data: ~10 s at n = 5, ~190 s at n = 6 on 10^5 points
SHAPE_SAMPLE = 20_000  # points on which box orientations, the ball and the MVEE are optimized
MAX_VERTEX_DIM = 10
REGIONS_NPZ, REGIONS_MAT, REGIONS_JSON = "regions.npz", "regions.mat", "regions.json"


@dataclass(frozen=True)
class SchedulingBoxes:
    """Every requested box around one θ̂ cloud, with its conservatism, the enclosing ball and the hull.

    This depends on the θ̂ data only, not on the model's matrices: cells that share a scheduling map
    (pca and pca-ls) share it (`build_boxes` once, `write_boxes` / `read_boxes`).

    Parameters
    ----------
    boxes : dict of str to Box
        The box of each construction, by its name in `METHODS`.
    conservatism : dict of str to float or None
        (Vol(box) − Vol(hull)) / Vol(hull) of each box; None where the hull was not computed (n > 6).
    seconds : dict of str to float
        Wall time of each construction [s].
    ball_center : ndarray, shape (n,)
        Center of the enclosing ball.
    ball_radius : float
        Radius of the enclosing ball (it contains every θ̂ row).
    hull_volume : float or None
        Volume of the convex hull used for the conservatism, or None.
    conservatism_note : str
        How the hull was computed (every point or a seeded subsample), or why not.
    n_points : int
        Number of θ̂ rows the boxes enclose.
    build_seconds : float
        Wall time of `build_boxes` as a whole: hull, boxes and ball [s].
    """

    boxes: dict[str, Box]
    conservatism: dict[str, float | None]
    seconds: dict[str, float]
    ball_center: np.ndarray
    ball_radius: float
    hull_volume: float | None
    conservatism_note: str
    n_points: int
    build_seconds: float = 0.0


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
    """Every region of one model: its boxes and the model rewritten in each box's coordinates."""

    boxes: SchedulingBoxes
    regions: dict[str, Region]

    @property
    def conservatism_note(self) -> str:
        """How the conservatism was computed (the hull used), or why it was not."""
        return self.boxes.conservatism_note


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


def build_boxes(theta: np.ndarray, methods: Sequence[str] = METHODS, *, seed: int = 0,
                conservatism_max_n: int = CONSERVATISM_MAX_DIM,
                on_step: Callable[[int, int, str], None] | None = None) -> SchedulingBoxes:
    """Build each box of ``methods`` around the θ̂ rows, with its conservatism.

    Conservatism = (Vol(box) − Vol(hull)) / Vol(hull) is computed for n ≤ ``conservatism_max_n`` (at
    most 6): on every point up to n = 4, above on the hull of a seeded subsample (HULL_SUBSAMPLE points;
    a lower bound of the hull volume, so the ratio is then an upper bound); above it is not computed,
    and the note says which was done.

    Parameters
    ----------
    theta : ndarray, shape (N, n)
        The θ̂ cloud, one sample per row.
    methods : sequence of str
        Box constructions, names of `METHODS`.
    seed : int
        Seed of the shape sample and of the hull subsample.
    conservatism_max_n : int
        The largest n whose hull (and so conservatism) is computed, 0 to 6 (Qhull at n = 6 takes
        minutes on the 20,000-point subsample; config ``sweep.conservatism_max_n``).
    on_step : callable, optional
        ``on_step(done, total, step)`` after each step (the hull, each box, the ball): a job's progress.

    Returns
    -------
    SchedulingBoxes
        The boxes (each contains every row), their conservatism, the ball and the hull volume.

    Raises
    ------
    ValueError
        If a construction is not in `METHODS`.
    """
    check_methods(methods)
    if not 0 <= conservatism_max_n <= CONSERVATISM_MAX_DIM:
        raise ValueError(f"conservatism_max_n must be 0 to {CONSERVATISM_MAX_DIM} (the hull is intractable above), got {conservatism_max_n}")
    started = time.perf_counter()
    theta = np.asarray(theta, dtype=float)
    n = theta.shape[1]
    steps = [*(["hull"] if n <= conservatism_max_n else []), *methods, "ball"]

    def done(step: str) -> None:
        if on_step is not None:
            on_step(steps.index(step) + 1, len(steps), step)

    hull = None
    if n <= conservatism_max_n:
        hull = convex_hull_volume(theta, subsample=HULL_SUBSAMPLE.get(n), seed=seed, subsample_above_dim=HULL_EXACT_MAX_DIM)
        note = f"hull of {hull.n_used} of {hull.n_points} points" + (" (seeded subsample)" if hull.subsampled else "")
        done("hull")
    elif conservatism_max_n < CONSERVATISM_MAX_DIM:
        note = f"not computed for n = {n} > {conservatism_max_n} (sweep.conservatism_max_n)"
    else:
        note = f"not computed for n = {n} > {CONSERVATISM_MAX_DIM}: the convex hull is intractable there"
    sample = shape_sample(theta, seed=seed)
    boxes, ratios, seconds = {}, {}, {}
    for method in methods:
        start = time.perf_counter()
        shaped = build_region(sample, method)
        box = aligned_box(theta, shaped.rotation, kind=shaped.kind, info={**shaped.info, "shape_points": len(sample)})
        boxes[method] = box
        ratios[method] = None if hull is None else float((box.volume - hull.volume) / hull.volume)
        seconds[method] = time.perf_counter() - start
        done(method)
    center = np.asarray(minimum_enclosing_ball(sample)[0])
    radius = float(np.sqrt(np.max(np.sum((theta - center) ** 2, axis=1))))  # contains every point
    done("ball")
    hull_volume = None if hull is None else float(hull.volume)
    return SchedulingBoxes(boxes, ratios, seconds, center, radius, hull_volume, note, int(theta.shape[0]),
                           time.perf_counter() - started)


def in_box_coordinates(boxes: SchedulingBoxes, M0: np.ndarray, M: np.ndarray) -> RegionReport:
    """Rewrite the model M̂(θ̂) = M0 + Σ θ̂_i M_i in the normalized coordinates s ∈ [-1, 1]^n of each box.

    Parameters
    ----------
    boxes : SchedulingBoxes
        The boxes of the model's scheduling map.
    M0 : ndarray, shape (n_x, n_x + n_u)
        The constant part [Â_0 B̂_0].
    M : ndarray, shape (n, n_x, n_x + n_u)
        The parts scheduled by θ̂_1 .. θ̂_n.

    Returns
    -------
    RegionReport
        The boxes and, per box, the model M'_0 + Σ s_i M'_i in its coordinates.
    """
    regions = {}
    for method, box in boxes.boxes.items():
        start = time.perf_counter()
        M0_box, M_box = transform_affine(M0, M, box, normalized=True)
        seconds = boxes.seconds[method] + time.perf_counter() - start
        regions[method] = Region(method, box, boxes.conservatism[method], seconds, M0_box, M_box)
    return RegionReport(boxes, regions)


def scheduling_regions(theta: np.ndarray, M0: np.ndarray, M: np.ndarray, methods: Sequence[str] = METHODS,
                       *, seed: int = 0) -> RegionReport:
    """Build each box of ``methods`` around the θ̂ rows and rewrite the model in it, in one step.

    Parameters
    ----------
    theta : ndarray, shape (N, n)
        The θ̂ cloud, one sample per row.
    M0 : ndarray, shape (n_x, n_x + n_u)
        The constant part [Â_0 B̂_0].
    M : ndarray, shape (n, n_x, n_x + n_u)
        The parts scheduled by θ̂_1 .. θ̂_n.
    methods : sequence of str
        Box constructions, names of `METHODS`.
    seed : int
        Seed of the shape sample and of the hull subsample.

    Returns
    -------
    RegionReport
        ``in_box_coordinates(build_boxes(theta, methods, seed=seed), M0, M)``.
    """
    return in_box_coordinates(build_boxes(theta, methods, seed=seed), M0, M)


def boxes_record(boxes: SchedulingBoxes, source: dict | None = None) -> dict:
    """JSON-ready boxes (every float exact: JSON keeps a float's shortest round-trip form)."""
    return {
        "n_points": boxes.n_points,
        "build_seconds": boxes.build_seconds,
        "conservatism_note": boxes.conservatism_note,
        "hull_volume": boxes.hull_volume,
        "ball": {"center": boxes.ball_center.tolist(), "radius": boxes.ball_radius},
        "boxes": {
            method: {
                "kind": box.kind,
                "volume": float(box.volume),
                "conservatism": boxes.conservatism[method],
                "seconds": boxes.seconds[method],
                "center": box.center.tolist(),
                "rotation": box.rotation.tolist(),
                "lower": box.lower.tolist(),
                "upper": box.upper.tolist(),
            }
            for method, box in boxes.boxes.items()
        },
        "source": source or {},
    }


def write_boxes(path: Path | str, boxes: SchedulingBoxes, source: dict | None = None) -> Path:
    """Write boxes.json atomically (every float exact), for `read_boxes`.

    Parameters
    ----------
    path : path-like
        The file to write; its folder is created.
    boxes : SchedulingBoxes
        The boxes.
    source : dict, optional
        What θ̂ the boxes were built on (model, data, seed), recorded as it is.

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_json(path, boxes_record(boxes, source))


def read_boxes(path: Path | str) -> SchedulingBoxes:
    """Read the boxes `write_boxes` wrote, bit for bit.

    Parameters
    ----------
    path : path-like
        A boxes.json.

    Returns
    -------
    SchedulingBoxes
        The boxes as they were written.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no boxes at {path}: run the boxes stage of that scheduling map first")
    record = json.loads(path.read_text())
    entries = record["boxes"]
    boxes = {m: Box(np.array(e["center"]), np.array(e["rotation"]), np.array(e["lower"]), np.array(e["upper"]), kind=e["kind"])
             for m, e in entries.items()}
    return SchedulingBoxes(
        boxes,
        {m: e["conservatism"] for m, e in entries.items()},
        {m: e["seconds"] for m, e in entries.items()},
        np.array(record["ball"]["center"], dtype=np.float64),
        float(record["ball"]["radius"]),
        record["hull_volume"],
        record["conservatism_note"],
        int(record["n_points"]),
        float(record["build_seconds"]),
    )


def box_key(method: str) -> str:
    """The prefix of a box's arrays in regions.npz and its struct in regions.mat: "min-volume" → "min_volume"."""
    return method.replace("-", "_")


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
        "hull_volume": report.boxes.hull_volume,
        "ball": {"center": report.boxes.ball_center.tolist(), "radius": report.boxes.ball_radius},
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
    """Write regions.json, regions.npz and regions.mat: the boxes and the model in each box's coordinates.

    Parameters
    ----------
    directory : path-like
        The cell folder.
    report : RegionReport
        The model's regions (`in_box_coordinates`).
    n_x : int
        Number of states: the first n_x columns of M̂ are Â, the others B̂ (split in regions.mat).
    vertices : bool
        Also write the 2^n vertex systems M'_0 + Σ ±M'_i of every box (n ≤ 10).

    Returns
    -------
    list of Path
        The three files written.
    """
    directory = Path(directory)
    ball_center, ball_radius = report.boxes.ball_center, report.boxes.ball_radius
    arrays: dict[str, np.ndarray] = {"ball_center": ball_center, "ball_radius": np.array(ball_radius)}
    mat: dict[str, object] = {"ball_center": ball_center, "ball_radius": ball_radius}
    for method, r in report.regions.items():
        key = box_key(method)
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
    import scipy.io  # here: ~0.3 s of imports that only the .mat writer needs (not the boxes jobs)

    with atomic_write(paths[2], "wb") as handle:
        scipy.io.savemat(handle, mat, long_field_names=True, do_compression=True)
    return paths

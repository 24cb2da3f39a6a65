"""Time the lpvkit.regions constructions on large scheduling clouds beside naive baselines.

Usage: ``PYTHONPATH=src python benchmarks/regions.py [--n-samples 500000] [--dims 2 3 5 10] [--cloud cube]``.
The cloud is an anisotropic Gaussian, randomly rotated and shifted (a stand-in for reduced θ̂
data), or with ``--cloud cube`` uniform in a rotated box: many points near the MVEE's boundary,
the slow case of Khachiyan's iterations; the real θ̂ clouds are slower still (quick's pca-ga/minmax/n5 ran
them to the cap of 200,000). Baselines: a brute-force 0.1° rotation grid on all points for the 2-D
box, and textbook Khachiyan (no away steps, no rank-one updates, no active set) on all points for the MVEE, cut
off after ``--budget`` seconds. Each construction is timed on its own (the hull and MVEE memos of `lpvkit.regions`
cleared before it); a last line times a boxes job's three constructions (`build_boxes`, whose min-volume and mvee-axes
boxes and ball share the sample's hull vertices and MVEE) beside the same with each construction computing its own.
``--cells`` times that on real θ̂ clouds instead: the sweep cells' scheduling maps on their Π tables.
"""

from __future__ import annotations

import argparse
import time
from typing import Any, Callable

import numpy as np

from lpvkit.regions import (
    convex_hull_volume,
    ellipsoid,
    ellipsoid_axes_box,
    hull,
    hypercube,
    minimum_enclosing_ball,
    minimum_volume_box,
    minimum_volume_ellipsoid,
    pca_axes_box,
)
from lpvkit.regions.hull import HULL_MAX_DIM
from lpvkit.regions.scheduling import build_boxes


def cloud(n_samples: int, n: int, seed: int, kind: str = "gaussian") -> np.ndarray:
    """Anisotropic rotated cloud with axis scales from 3 down to 0.3: Gaussian, or uniform in a box ("cube")."""
    rng = np.random.default_rng(seed)
    rotation, _ = np.linalg.qr(rng.standard_normal((n, n)))
    samples = rng.standard_normal((n_samples, n)) if kind == "gaussian" else rng.uniform(-1.0, 1.0, (n_samples, n))
    return samples * np.linspace(3.0, 0.3, n) @ rotation.T + rng.standard_normal(n)


def timed(func: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, float]:
    """Return (result, wall seconds) of one call, with no hull or MVEE remembered from an earlier one."""
    ellipsoid.WEIGHTS_MEMO.clear()
    hull.VERTICES_MEMO.clear()
    start = time.perf_counter()
    result = func(*args, **kwargs)
    return result, time.perf_counter() - start


def brute_force_rectangle(points: np.ndarray, step_deg: float = 0.1) -> float:
    """Naive 2-D baseline: bounding-rectangle area on a rotation grid, over every point."""
    best = np.inf
    for angle in np.deg2rad(np.arange(0.0, 90.0, step_deg)):
        c, s = np.cos(angle), np.sin(angle)
        u = points @ np.array([c, s])
        v = points @ np.array([-s, c])
        best = min(best, float(np.ptp(u) * np.ptp(v)))
    return best


def textbook_khachiyan(points: np.ndarray, eps: float, budget: float) -> tuple[float, int, bool]:
    """Naive MVEE baseline on all points; returns (log det E after rescaling, iterations, converged)."""
    m, n = points.shape
    q = np.hstack([points, np.ones((m, 1))])
    u = np.full(m, 1.0 / m)
    start, iterations, converged = time.perf_counter(), 0, False
    while time.perf_counter() - start < budget:
        vals = np.einsum("ij,ij->i", q @ np.linalg.inv(q.T @ (q * u[:, None])), q)
        j = int(np.argmax(vals))
        if vals[j] <= (n + 1.0) * (1.0 + eps):
            converged = True
            break
        step = (vals[j] - n - 1.0) / ((n + 1.0) * (vals[j] - 1.0))
        u *= 1.0 - step
        u[j] += step
        iterations += 1
    center = u @ points
    shape = np.linalg.inv((points - center).T @ ((points - center) * u[:, None])) / n
    level = np.einsum("ij,ij->i", (points - center) @ shape, points - center).max()
    return float(np.linalg.slogdet(shape / level)[1]), iterations, converged


def report(label: str, seconds: float, detail: str) -> None:
    """Print one aligned result line."""
    print(f"  {label:<34s} {seconds:8.3f} s   {detail}")


def bench_dimension(n_samples: int, n: int, seed: int, budget: float, kind: str = "gaussian") -> None:
    """Run every construction (and the baselines) for one dimension."""
    theta = cloud(n_samples, n, seed, kind)
    print(f"n = {n}, N = {n_samples}, {kind} cloud")
    box, sec = timed(hypercube, theta)
    report("hypercube", sec, f"volume {box.volume:.6g}")
    box, sec = timed(pca_axes_box, theta)
    report("pca_axes_box", sec, f"volume {box.volume:.6g}")
    box, sec = timed(minimum_volume_box, theta)
    report("minimum_volume_box", sec, f"volume {box.volume:.6g}  {box.info}")
    if n == 2:
        area, sec = timed(brute_force_rectangle, theta)
        report("  baseline: 0.1° grid, all points", sec, f"volume {area:.6g}")
    box, sec = timed(ellipsoid_axes_box, theta)
    report("ellipsoid_axes_box", sec, f"volume {box.volume:.6g}")
    (_, shape), sec = timed(minimum_volume_ellipsoid, theta)
    report("minimum_volume_ellipsoid (auto)", sec, f"log det E {np.linalg.slogdet(shape)[1]:.9f}")
    for use_hull in ([True, False] if n <= 6 else []):
        (_, shape), sec = timed(minimum_volume_ellipsoid, theta, use_hull=use_hull)
        path = "hull vertices" if use_hull else "all points, active set"
        report(f"  MVEE on {path}", sec, f"log det E {np.linalg.slogdet(shape)[1]:.9f}")
    (logdet, iterations, converged), sec = timed(textbook_khachiyan, theta, 1e-3, budget)
    state = "converged" if converged else f"not converged, cut at {budget:g} s"
    report("  baseline: textbook Khachiyan 1e-3", sec, f"log det E {logdet:.9f}  ({iterations} it, {state})")
    (_, radius), sec = timed(minimum_enclosing_ball, theta)
    report("minimum_enclosing_ball (auto)", sec, f"radius {radius:.12g}")
    for use_hull in ([True, False] if n <= 6 else []):
        (_, radius), sec = timed(minimum_enclosing_ball, theta, use_hull=use_hull)
        report(f"  ball on {'hull vertices' if use_hull else 'all points'}", sec, f"radius {radius:.12g}")
    if n <= HULL_MAX_DIM:
        hull, sec = timed(convex_hull_volume, theta)
        detail = f"volume {hull.volume:.6g}  ({hull.n_vertices} vertices, subsampled={hull.subsampled})"
        report("convex_hull_volume", sec, detail)
    else:
        report("convex_hull_volume", 0.0, f"refused for n > {HULL_MAX_DIM} (by design)")
    bench_boxes_job(theta)


def bench_boxes_job(theta: np.ndarray) -> None:
    """Time a boxes job's three constructions and ball (`build_boxes`, no conservatism hull) beside the same with each
    construction computing its own hull vertices and MVEE."""
    methods = ("hypercube", "min-volume", "mvee-axes")
    timed(build_boxes, theta, methods, conservatism_max_n=0)  # untimed: whatever a first call in the dimension loads
    boxes, sec = timed(build_boxes, theta, methods, conservatism_max_n=0)
    report("build_boxes (a boxes job, no hull)", sec, "hull and MVEE once: " + ", ".join(
        f"{name} {boxes.seconds[name]:.3f} s" for name in methods))
    sizes = ellipsoid.WEIGHTS_MEMO.size, hull.VERTICES_MEMO.size
    ellipsoid.WEIGHTS_MEMO.size = hull.VERTICES_MEMO.size = 0  # the baseline: nothing kept, each one computes its own
    try:
        again, sec = timed(build_boxes, theta, methods, conservatism_max_n=0)
    finally:
        ellipsoid.WEIGHTS_MEMO.size, hull.VERTICES_MEMO.size = sizes
    report("  baseline: each its own", sec, ", ".join(f"{name} {again.seconds[name]:.3f} s" for name in methods))
    same = all(np.array_equal(getattr(boxes.boxes[m], field), getattr(again.boxes[m], field))
               for m in methods for field in ("rotation", "lower", "upper"))
    print(f"  the same boxes both ways: {same}")


def cell_theta(cell: str, pi_tables: list[str]) -> np.ndarray:
    """θ̂ of every row of the Π tables under a sweep cell's scheduling map: the cloud its boxes job builds on."""
    from lpvkit.data.pi import read_pi
    from lpvkit.reduction import load_model
    from lpvkit.regions.cli import scheduling_data
    from lpvkit.systems import get_system

    model = load_model(cell)
    system = get_system(model.system_name)
    tables = [read_pi(path, system) for path in pi_tables]
    return scheduling_data(model, tables, system)


def main() -> None:
    """Parse the options and run the benchmark for each requested dimension."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-samples", type=int, default=500_000)
    parser.add_argument("--dims", type=int, nargs="+", default=[2, 3, 5, 10])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=float, default=20.0, help="seconds allowed to the textbook Khachiyan baseline")
    parser.add_argument("--cloud", choices=("gaussian", "cube"), default="gaussian", help="the cloud's distribution")
    parser.add_argument("--cells", nargs="+", help="instead of synthetic clouds: time the boxes jobs of these sweep "
                        "cells (e.g. results/smoke/sweep/pca/minmax/n3) on their θ̂ of --pi-tables")
    parser.add_argument("--pi-tables", nargs="+", help="the Π tables of --cells (their training and validation tables)")
    args = parser.parse_args()
    if args.cells and not args.pi_tables:
        parser.error("--cells needs --pi-tables (e.g. results/smoke/data/pi_train.parquet results/smoke/data/pi_validation.parquet)")
    minimum_volume_ellipsoid(cloud(100, 2, 0))  # the compiled MVEE kernel loaded (or compiled) before any timing
    build_boxes(cloud(2000, 3, 0), conservatism_max_n=0)  # and the boxes job's other kernels (calipers, ball)
    for cell in args.cells or ():
        theta = cell_theta(cell, args.pi_tables)
        print(f"{cell}: θ̂ of {theta.shape[0]} rows, n = {theta.shape[1]}")
        bench_boxes_job(theta)
    for n in () if args.cells else args.dims:
        bench_dimension(args.n_samples, n, args.seed, args.budget, args.cloud)


if __name__ == "__main__":
    main()

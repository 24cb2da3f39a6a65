"""Benchmark: the best-decay-rate bisection of `lpvkit.control.lmi.max_decay_rate` on the GPRV's inner loop over a
reduced model's hypercube, its SDP built once (as now) beside a fresh build at every step (a loop of `synthesize`
calls, as before); with ``--cost``, the guaranteed-cost synthesis at design_box's decay rate with the cost border
shared by every vertex (as now) beside the blocks bordered at every vertex (as before).

    PYTHONPATH=src python benchmarks/control.py            # n_θ̂ = 8: 256 vertex systems
    PYTHONPATH=src python benchmarks/control.py --n 10     # 1,024 vertex systems, as a default-run n = 10 cell
    PYTHONPATH=src python benchmarks/control.py --cost     # the guaranteed-cost synthesis, shared against bordered

The model is the one `tests/test_control_design.py` synthesizes on, at n_θ̂ = n: a PCA (min-max) model of the
gravity-attitude route fitted on 2,000 rows spread about the braked trim at 1 km (``--spread`` times the test's
spread: at the test's own, the hypercubes of n ≥ 6 admit no gain, and a bisection needs a feasible start); its
hypercube's 2^n vertex systems, restricted to the inner loop's 9 states and the heading integrator. The baseline solves the same
problem at the same rates the bisection visited, each with a fresh build, and must decide each rate alike. The
cost baseline solves the same problem with ``cost_blocks="bordered"``; both bounds are verified by the NumPy check.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lpvkit.control.design import GPRV_INNER_LOOP, augment
from lpvkit.control.lmi import COST_BLOCKS, max_decay_rate, synthesize
from lpvkit.control.polytope import box_vertex_systems
from lpvkit.reduction.lpv_model import from_pca
from lpvkit.reduction.pca import PCAReducer
from lpvkit.regions.scheduling import scheduling_regions
from lpvkit.systems import get_system
from lpvkit.systems.gprv import trim

SPREAD = np.array([500, 500, 300, 0.15, 0.08, 3.0, 1.0, 1.0, 0.5, 0.05, 0.03, 0.05])  # rows about the trim [state units]


def inner_loop_polytope(n: int, spread: float, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """The hypercube's vertex systems of an n-component model, restricted and augmented for the inner loop."""
    system = get_system("gprv")
    embedding = system.embedding("gravity-attitude")
    point = trim(system, 1000.0, delta=(0.25, 0.25))
    rng = np.random.default_rng(seed)
    x = point.x + rng.normal(size=(2000, 12)) * SPREAD * spread
    u = np.clip(point.u + rng.normal(size=(2000, 2)) * 0.15 * spread, 0.0, 1.0)
    model = from_pca(embedding, PCAReducer(n, "minmax").fit(embedding.gamma(x, u), names=embedding.names),
                     method="pca-ga")
    region = scheduling_regions(model.schedule(x, u), model.M0, model.M, ["hypercube"]).regions["hypercube"]
    A_v, B_v, _ = box_vertex_systems(region.M0_box, region.M_box, system.n_x)
    return augment(A_v, B_v, system.state_names, GPRV_INNER_LOOP)


def cost_benchmark(A_z: np.ndarray, B_z: np.ndarray, decay_rate: float, options: dict) -> None:
    """Time `synthesize`'s guaranteed cost with the shared cost border and with per-vertex bordered blocks."""
    Q, R = GPRV_INNER_LOOP.weights()
    seconds = {}
    for kind in COST_BLOCKS:
        start = time.perf_counter()
        result = synthesize(A_z, B_z, decay_rate=decay_rate, Q=Q, R=R, cost_weight=np.diag(options["state_scale"] ** 2),
                            cost_blocks=kind, **options)
        seconds[kind] = time.perf_counter() - start
        how = "the cost SDP's answer" if result.status == "optimal" else result.status.split(" (")[0]
        bound = "none" if result.cost_bound is None else f"{result.cost_bound:.6g}"
        print(f"{kind:9s}: {seconds[kind]:8.1f} s, feasible {result.feasible}, bound {bound} "
              f"({how}, {result.solver}), check passed {result.check is not None and result.check.passed}", flush=True)
    print(f"speed-up : {seconds['bordered'] / seconds['shared']:.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=8, help="n_θ̂ of the model: 2^n vertex systems")
    parser.add_argument("--spread", type=float, default=0.3, help="the rows' spread about the trim, times the test's")
    parser.add_argument("--tol", type=float, default=1e-2, help="relative accuracy of the bisection (design_box's)")
    parser.add_argument("--cost", action="store_true", help="benchmark the guaranteed-cost synthesis instead")
    parser.add_argument("--decay-rate", type=float, default=0.02, help="the cost synthesis' decay rate [1/s]")
    args = parser.parse_args()
    A_z, B_z = inner_loop_polytope(args.n, args.spread)
    options = {"state_scale": GPRV_INNER_LOOP.state_scale(), "input_scale": np.asarray(GPRV_INNER_LOOP.input_scales)}
    print(f"n_θ̂ = {args.n}: {A_z.shape[0]} vertex systems of {A_z.shape[1]} states and {B_z.shape[2]} inputs", flush=True)
    if args.cost:
        cost_benchmark(A_z, B_z, args.decay_rate, options)
        return
    start = time.perf_counter()
    best = max_decay_rate(A_z, B_z, tol=args.tol, **options)
    once = time.perf_counter() - start
    rates = best.info.get("rates", [0.0])
    print(f"built once : {once:8.1f} s for {len(rates)} solves ({once / len(rates):.1f} s a solve), "
          f"best decay rate {best.decay_rate:.4g} 1/s, feasible {best.feasible}", flush=True)
    start = time.perf_counter()
    answers = [synthesize(A_z, B_z, decay_rate=rate, **options).feasible for rate in rates]
    fresh = time.perf_counter() - start
    agree = answers == [best.feasible and rate <= best.decay_rate for rate in rates]
    print(f"fresh build: {fresh:8.1f} s for the same {len(rates)} rates ({fresh / len(rates):.1f} s a solve), "
          f"same answers: {agree}")
    print(f"speed-up   : {fresh / once:.2f}x")


if __name__ == "__main__":
    main()

"""Time the regions of several trained DNN cells: one after another (the baseline) against train-dnn's pool.

Usage: ``python benchmarks/dnn_regions.py [--sweep results/sweep] [--cells dnn/minmax/n3 ...] [--workers 2]``.
Needs a finished run (the cells' model.npz and the Π tables). θ̂ of the training and validation rows is
computed once per cell, as train-dnn does, then the cells' regions are built both ways into a temporary
folder; the results must agree, the figures are wall seconds and the speed-up.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from lpvkit.data.pi import read_pi
from lpvkit.evaluation.metrics import table_signals
from lpvkit.reduction.cli import REGION_METHODS
from lpvkit.reduction.dnn.cli import cell_regions, region_pool
from lpvkit.reduction.model_io import load_model
from lpvkit.systems import get_system


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", default="results/sweep", help="sweep folder of a finished run")
    parser.add_argument("--pi", nargs=2, default=["results/data/pi_train.parquet", "results/data/pi_validation.parquet"],
                        help="training and validation Π tables (the regions are built on θ̂ of both)")
    parser.add_argument("--cells", nargs="+", default=["dnn/minmax/n3", "dnn/minmax/n4", "dnn/std/n3", "dnn/std/n4"])
    parser.add_argument("--workers", type=int, default=2, help="pool processes (train-dnn: one per thread)")
    parser.add_argument("--seed", type=int, default=20261213, help="region seed (the workflow's seed)")
    args = parser.parse_args()

    system = get_system("gprv")
    names = system.embedding().names
    signals = [table_signals(read_pi(path, system, names), system) for path in args.pi]
    x = np.vstack([s[0] for s in signals])
    u = np.vstack([s[1] for s in signals])
    jobs = []
    for cell in args.cells:
        model = load_model(Path(args.sweep) / cell)
        jobs.append((cell, model.schedule(x, u), model.M0, model.M))
    print(f"{len(jobs)} cells, θ̂ on {x.shape[0]} rows each; regions {', '.join(REGION_METHODS)}")

    with tempfile.TemporaryDirectory() as tmp:
        def run(label: str, workers: int) -> tuple[float, dict[str, dict]]:
            folders = {cell: Path(tmp, label, cell) for cell, *_ in jobs}
            for folder in folders.values():
                folder.mkdir(parents=True)
            start = time.perf_counter()
            with region_pool(workers) as pool:
                arguments = {cell: (folders[cell], theta, M0, M, REGION_METHODS, args.seed, system.n_x, False) for cell, theta, M0, M in jobs}
                if pool is None:
                    results = {cell: cell_regions(*a)[0] for cell, a in arguments.items()}
                else:
                    futures = {cell: pool.submit(cell_regions, *a) for cell, a in arguments.items()}
                    results = {cell: future.result()[0] for cell, future in futures.items()}
            return time.perf_counter() - start, results

        serial_s, serial = run("serial", 1)
        pooled_s, pooled = run("pooled", args.workers)
    same = json.dumps(serial, sort_keys=True) == json.dumps(pooled, sort_keys=True)
    print(f"one after another: {serial_s:8.1f} s")
    print(f"pool of {args.workers}:        {pooled_s:8.1f} s   speed-up {serial_s / pooled_s:.2f}x; same regions: {same}")


if __name__ == "__main__":
    main()

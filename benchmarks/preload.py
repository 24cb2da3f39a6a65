"""Benchmark the job preloader: short `lpvkit` jobs served by a preload server beside the same jobs in their own processes.

Each job is a real stage command, run as Snakemake runs it (a new ``lpvkit`` process with
OMP_NUM_THREADS=1 and the server's socket in its environment): ``lpvkit info`` on the system (its
symbolic model, embedding and trim) and ``lpvkit embedding`` on a few samples (Θ's bounds through the
compiled kernels). The two ways alternate job by job, so a change in the machine's speed touches both.
The time to start the server (imports and the system's kernels, once per workflow run) is printed too.

    python benchmarks/preload.py                  # GPRV, 10 jobs of each command each way
    python benchmarks/preload.py --system robot_arm --repeat 20
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lpvkit import preload


def command_lines(system: str, folder: Path) -> dict[str, list[str]]:
    """The benchmarked jobs, by name: the console script beside this interpreter, as the workflow runs it."""
    lpvkit = shutil.which("lpvkit", path=str(Path(sys.executable).parent)) or "lpvkit"
    return {
        "info": [lpvkit, "info", "--system", system],
        "embedding": [lpvkit, "embedding", "--system", system, "--summary", str(folder / "embedding.json"),
                      "--bounds", str(folder / "bounds.csv"), "--samples", "2000"],
    }


def job_seconds(argv: list[str], env: dict[str, str]) -> float:
    """Wall time of one job, a new process as Snakemake starts it."""
    start = time.perf_counter()
    subprocess.run(argv, env=env, stdout=subprocess.DEVNULL, check=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--system", default="gprv", help="the system the jobs run on (and the server preloads)")
    parser.add_argument("--repeat", type=int, default=10, help="jobs of each command, each way")
    args = parser.parse_args()
    alone = {**os.environ, "OMP_NUM_THREADS": "1"}
    alone.pop(preload.SOCKET_ENV, None)
    with tempfile.TemporaryDirectory() as folder:
        jobs = command_lines(args.system, Path(folder))
        for argv in jobs.values():  # numba's caches and the generated kernels, before anything is timed
            job_seconds(argv, alone)
        start = time.perf_counter()
        path = preload.start_server(args.system, "physical")
        while not path.exists():
            time.sleep(0.01)
        ready = time.perf_counter() - start
        served = {**os.environ, "OMP_NUM_THREADS": "1"}  # start_server put the socket in this environment
        try:
            times = {(name, way): [] for name in jobs for way in ("own process", "served")}
            for _ in range(args.repeat):
                for name, argv in jobs.items():
                    times[name, "own process"].append(job_seconds(argv, alone))
                    times[name, "served"].append(job_seconds(argv, served))
        finally:
            preload.stop_server()
    print(f"preload server for {args.system}: listening {ready:.2f} s after its start (once per workflow run)")
    print(f"{'job':<12}{'way':<14}{'median s':>10}{'best s':>9}{'speed-up':>10}")
    for name in jobs:
        base = statistics.median(times[name, "own process"])
        for way in ("own process", "served"):
            values = times[name, way]
            median = statistics.median(values)
            print(f"{name:<12}{way:<14}{median:>10.3f}{min(values):>9.3f}{base / median:>9.1f}×")


if __name__ == "__main__":
    main()

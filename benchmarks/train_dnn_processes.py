"""DNN stack on two cores: two sub-stacks in Python threads of one process (the trainer) against two processes.

Run: python benchmarks/train_dnn_processes.py [--steps 300] [--rounds 3]

`train_stack` trains the 20 paper-protocol cells as two sub-stacks (cells dealt round-robin), each in a Python
thread with one intra-op thread. Where does the gap to the 2-thread dense-matmul roofline go: to the one process
(the GIL, one allocator) or to the two cores sharing the machine? Each round times, one after the other,
(a) the trainer as it is: 20 cells, threads=2, workers=2, and the 2-thread roofline, in one process; and (b) the
same two sub-stacks in two processes started together, one thread each, their rates added. Both train
--steps steps of the paper protocol (batch 128), best of two passes, on the data of benchmarks/train_dnn.py
(the Π tables in results/data, else its simulated descents). If (b) is not faster than (a), two processes
would not help the trainer, and the gap is the hardware's.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import train_dnn as bench  # noqa: E402  (its data, its 20 cells and its roofline)

from lpvkit.reduction.dnn.engine import train_stack  # noqa: E402
from lpvkit.reduction.dnn.protocol import resolve_protocol  # noqa: E402
from lpvkit.systems import gprv  # noqa: E402


def measure(part: str, steps: int, seed: int, start_at: float | None) -> dict:
    """Train `part` ("stack": all 20 cells on 2 threads; "0"/"1": one sub-stack on 1 thread); return GFLOP/s."""
    system = gprv.system()
    data = bench.build_parser().parse_args(["--seed", str(seed)])  # train_dnn.py's default rows and descents
    X, G, *_ = bench.load_data(data, system, system.embedding())
    protocol = resolve_protocol("paper")
    tables = bench.normalized_tables(X, G, ("std", "minmax"))
    specs = bench.sweep_specs(seed)
    threads, chosen = (2, specs) if part == "stack" else (1, specs[int(part)::2])  # the trainer's deal: worker w, specs[w::2]
    if start_at is not None:
        time.sleep(max(0.0, start_at - time.time()))
    gflops = max(
        train_stack(chosen, tables, np.arange(X.shape[0]), protocol, threads=threads, workers=threads, max_steps=steps)[0].info[
            "group_gflop_per_s"
        ]
        for _ in range(2)
    )
    return {"gflops": gflops, "roofline": bench.roofline(2) if part == "stack" else None}


def child(part: str, args, start_at: float | None = None) -> subprocess.Popen:
    """Start this script on `part` in a process of its own (training from `start_at`, a time.time(), if given)."""
    command = [sys.executable, __file__, "--part", part, "--steps", str(args.steps), "--seed", str(args.seed)]
    return subprocess.Popen(command + ([] if start_at is None else ["--start-at", repr(start_at)]), stdout=subprocess.PIPE, text=True)


def result(process: subprocess.Popen) -> dict:
    """Wait for a measuring process and return what it printed last (its JSON line)."""
    out, _ = process.communicate()
    if process.returncode != 0:
        raise SystemExit(f"a measuring process exited with {process.returncode}")
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="stack steps timed per pass")
    parser.add_argument("--rounds", type=int, default=3, help="alternated rounds (the machine's speed drifts)")
    parser.add_argument("--seed", type=int, default=bench.build_parser().get_default("seed"))
    parser.add_argument("--part", help=argparse.SUPPRESS)
    parser.add_argument("--start-at", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.part is not None:
        print(json.dumps(measure(args.part, args.steps, args.seed, args.start_at)), flush=True)
        return
    print(f"paper protocol, 20 cells as two sub-stacks of 10, {args.steps} steps per pass, best of 2 passes")
    print(f"{'round':>6s}{'roofline':>10s}{'threads':>10s}{'% roof':>8s}{'processes':>11s}{'% roof':>8s}{'ratio':>7s}")
    ratios = []
    for k in range(args.rounds):
        one = result(child("stack", args))
        start_at = time.time() + 15.0  # both children load data and kernels first, then start training together
        pair = [child(str(w), args, start_at) for w in (0, 1)]
        two = sum(result(p)["gflops"] for p in pair)
        roof = one["roofline"]
        ratios.append(two / one["gflops"])
        print(f"{k + 1:6d}{roof:10.1f}{one['gflops']:10.1f}{100 * one['gflops'] / roof:7.1f}%{two:11.1f}{100 * two / roof:7.1f}%"
              f"{ratios[-1]:7.2f}")
    print(f"GFLOP/s in GFLOP/s; ratio = processes / threads: {min(ratios):.2f}-{max(ratios):.2f} over {args.rounds} rounds")


if __name__ == "__main__":
    main()

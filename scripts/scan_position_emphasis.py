#!/usr/bin/env python
"""Choose pca-tdk-ls's position emphasis on training descents: fit at each factor, fly, keep the best.

    python scripts/scan_position_emphasis.py --results results --descents 0 3 6 9 12 15 18 21

For each factor k (``--emphasis``) and normalization, fits ``pca-tdk-ls`` at ``--n`` on the results' Π_train
(`lpvkit.reduction.pca_methods.fit_pca_tdk_ls`, the position rows ṙ weighted k times their touchdown
sensitivity in the map), flies it self-scheduled with the held inputs of each chosen **training** descent
(the nonlinear reference flown first, as `lpvkit fly-reference` does, with ``--overrun`` seconds of the
last input held) and prints the touchdown distance from the nonlinear model's, or how long the flight
lasted when it stopped. The pick is the k with the smallest worst touchdown over every descent and
normalization (a flight that stopped counts as worse than any landing). The validation descents are
never read: they stay the independent check (docs/reduction.md records both). ``--jobs`` fits and flies
factors in parallel processes.

Writes the table as JSON with ``--output`` (atomically).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

DEFAULT_EMPHASIS = [1, 2, 3, 5, 7, 10, 15, 20, 30]
DEFAULT_DESCENTS = [0, 3, 6, 9, 12, 15, 18, 21]

_state: dict[str, Any] = {}


def training_shards(results: str, descents: list[int]) -> list[Path]:
    """The shards of the chosen training descents; a missing one (or Π_train) exits with a line naming it."""
    root = Path(results) / "data"
    if not (root / "pi_train.parquet").is_file():
        raise SystemExit(f"{root / 'pi_train.parquet'}: no Π_train there; --results must name a workflow's results folder")
    shards = [root / "shards" / "train" / f"traj-{index:04d}.parquet" for index in descents]
    for shard in shards:
        if not shard.is_file():
            raise SystemExit(f"{shard}: no such training descent; pick --descents among those in {shard.parent}")
    return shards


def _load(results: str, descents: list[int], overrun: float) -> None:
    """Per process: the system, Π_train and the nonlinear reference flights of the training descents."""
    from lpvkit.data.pi import read_pi
    from lpvkit.evaluation.compiled import compile_nonlinear
    from lpvkit.evaluation.flight import flight_stops, fly, inputs_from_shard
    from lpvkit.systems import get_system

    system = get_system("gprv")
    embedding = system.embedding("physical")
    root = Path(results) / "data"
    stops = flight_stops(system)
    nonlinear = compile_nonlinear(system)
    references = []
    for shard in training_shards(results, descents):
        inputs = inputs_from_shard(shard, system, None, overrun)
        references.append((fly(nonlinear, inputs, stops, f"nonlinear {inputs.source}", log=lambda s: None), inputs))
    _state.update(system=system, embedding=embedding, stops=stops, references=references,
                  train=read_pi(root / "pi_train.parquet", system, embedding.names))


def _score(task: tuple[float, str, int]) -> dict[str, Any]:
    """Fit pca-tdk-ls at one factor and normalization and fly it against every reference."""
    from lpvkit.evaluation.compiled import compile_model
    from lpvkit.evaluation.flight import fly
    from lpvkit.evaluation.flight_metrics import compare_flights
    from lpvkit.reduction.pca_methods import fit_pca_tdk_ls

    emphasis, normalization, n = task
    start = time.perf_counter()
    system, stops = _state["system"], _state["stops"]
    model = fit_pca_tdk_ls(_state["embedding"], system, _state["train"], n, normalization, position_emphasis=emphasis).model
    compiled = compile_model(model)
    touchdowns, stopped = [], []
    for reference, inputs in _state["references"]:
        flight = fly(compiled, inputs, stops, inputs.source, log=lambda s: None)
        if flight.status == "landed":
            touchdowns.append(compare_flights(reference, flight, system, stops.radius)["touchdown_distance_m"])
        else:
            touchdowns.append(None)
            stopped.append(float(flight.t[-1]))
    return {"emphasis": emphasis, "normalization": normalization, "n": n, "touchdown_m": touchdowns,
            "stopped_after_s": stopped, "seconds": time.perf_counter() - start}


def worst(row: dict[str, Any]) -> float:
    """The row's worst touchdown distance [m]; inf if any flight stopped."""
    return math.inf if row["stopped_after_s"] else max(row["touchdown_m"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", default="results", help="the results folder of the data (its data/ holds Π_train and shards)")
    parser.add_argument("--descents", type=int, nargs="+", default=DEFAULT_DESCENTS, help="training descents to fly")
    parser.add_argument("--emphasis", type=float, nargs="+", default=DEFAULT_EMPHASIS, help="factors k to try")
    parser.add_argument("--n", type=int, default=10, help="n_θ̂ of the cells")
    parser.add_argument("--normalizations", nargs="+", default=["std", "minmax"], choices=["std", "minmax"])
    parser.add_argument("--overrun", type=float, default=60.0, help="hold the last input this long [s] (evaluation.flight_overrun)")
    parser.add_argument("--jobs", type=int, default=2, help="processes")
    parser.add_argument("--output", help="write the table here as JSON")
    args = parser.parse_args(argv)
    if any(not (k > 0 and math.isfinite(k)) for k in args.emphasis):
        parser.error(f"--emphasis: every factor must be a finite number > 0, got {args.emphasis}")

    training_shards(args.results, args.descents)  # a wrong folder or descent fails here, not in a worker
    tasks = [(k, norm, args.n) for k in args.emphasis for norm in args.normalizations]
    print(f"{len(tasks)} fits at n = {args.n}, each flown on {len(args.descents)} training descents, {args.jobs} processes", flush=True)
    rows, start = [], time.perf_counter()
    with ProcessPoolExecutor(args.jobs, initializer=_load, initargs=(args.results, args.descents, args.overrun)) as pool:
        for row in pool.map(_score, tasks):
            rows.append(row)
            cells = " ".join(f"{d:7.2f}" if d is not None else "   stop" for d in row["touchdown_m"])
            elapsed = time.perf_counter() - start
            eta = elapsed / len(rows) * (len(tasks) - len(rows))
            print(f"k = {row['emphasis']:5g} {row['normalization']:6s}: {cells}  worst {worst(row):7.2f} m"
                  f"   [{len(rows)}/{len(tasks)}, {elapsed:.0f} s, ETA {eta:.0f} s]", flush=True)
    by_factor = {k: max(worst(r) for r in rows if r["emphasis"] == k) for k in args.emphasis}
    pick = min(by_factor, key=by_factor.get)
    print("\nworst over both norms: " + ", ".join(f"k = {k:g}: {w:.2f} m" for k, w in by_factor.items()))
    print(f"pick: k = {pick:g} (worst {by_factor[pick]:.2f} m over {len(args.descents)} training descents)")
    if args.output:
        from lpvkit.io import write_json

        write_json(args.output, {"descents": args.descents, "n": args.n, "rows": rows, "pick": pick})
    return 0


if __name__ == "__main__":
    sys.exit(main())

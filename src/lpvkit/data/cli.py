"""``lpvkit pi``: build a Π_N table (sampled states, inputs and Γ) from a split's trajectory shards."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lpvkit.cli_options import add_embedding_options
from lpvkit.simulation.seeds import SPLITS
from lpvkit.systems import get_system


def pi(args: argparse.Namespace) -> int:
    """Sample rows uniformly across the shards, evaluate Γ, write the Parquet table."""
    from lpvkit.data.pi import build_pi, write_pi

    start = time.perf_counter()
    system = get_system(args.system)
    table = build_pi(system, [Path(p) for p in args.shards], args.samples, args.seed, args.split, args.route)
    meta = table.metadata
    if args.exact and meta["samples"] < args.samples:
        raise ValueError(f"dataset.pi_{args.split}_samples = {args.samples:,} but the {len(args.shards)} {args.split} shards hold "
                         f"only {meta['source_rows']:,} samples: lower it to at most {meta['source_rows']:,} or simulate more descents")
    write_pi(Path(args.output), table)
    print(f"Π {args.split}: {meta['samples']:,} of {meta['source_rows']:,} rows from {len(args.shards)} shards, "
          f"n_theta = {meta['n_theta']}, names hash {meta['names_hash']}, written to {args.output} "
          f"in {time.perf_counter() - start:.1f} s", flush=True)
    return 0


def register(subparsers) -> None:
    """Add ``pi`` to the lpvkit command line."""
    parser = subparsers.add_parser("pi", help="build the Π_N table of a split from its trajectory shards")
    add_embedding_options(parser)
    parser.add_argument("--split", required=True, choices=SPLITS)
    parser.add_argument("--shards", required=True, nargs="+", help="the split's shard files")
    parser.add_argument("--samples", required=True, type=int, help="rows to draw (all rows if the shards hold fewer)")
    parser.add_argument("--seed", required=True, type=int, help="master seed (the Π draw uses its own stream)")
    parser.add_argument("--exact", action="store_true", help="fail instead of taking all rows when the shards hold fewer than --samples")
    parser.add_argument("--output", required=True, help="output Parquet path")
    parser.set_defaults(handler=pi)

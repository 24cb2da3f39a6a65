"""``lpvkit <command>``: the command line the Snakemake rules and users call.

Each pipeline stage contributes its subcommands through a ``register(subparsers)`` function in its own
``cli`` module, so this file only lists the stages.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from lpvkit import __version__
from lpvkit.tracking.retry import TrackingWriteError

STAGE_MODULES = (
    "lpvkit.embedding.cli",
    "lpvkit.simulation.cli",
    "lpvkit.data.cli",
    "lpvkit.reduction.cli",
    "lpvkit.reduction.dnn.cli",
    "lpvkit.regions.cli",
    "lpvkit.evaluation.cli",
    "lpvkit.plots.cli",
    "lpvkit.tracking.cli",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every stage's subcommands."""
    parser = argparse.ArgumentParser(prog="lpvkit", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"lpvkit {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in STAGE_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as error:
            if error.name is None or not name.startswith(error.name):
                raise  # a missing dependency inside a stage, not a stage that is not installed
            continue
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lpvkit`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except (ValueError, FileNotFoundError, TrackingWriteError) as error:
        print(f"lpvkit {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""``lpvkit track-init``, ``track-dataset``, ``track-cells``, ``track-cell``, ``track-sweep`` and ``compare``: MLflow tracking.

``track-init``, ``track-dataset``, ``track-cells`` and ``track-sweep`` are what workflow/rules/track.smk runs (in
that order; ``track-cell`` logs one cell by hand); ``compare`` prints the sweep's comparison table from MLflow
for people in a terminal, from the store of the config it is given (``--config``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lpvkit.cli_options import add_config_option, add_log_option, add_pi_options
from lpvkit.io import json_argument, write_json
from lpvkit.termination import terminate_as_exit

from .compare import FORMATS

if TYPE_CHECKING:
    from .store import StoreInfo

DEFAULT_STORE = "results/mlflow/experiment.json"  # the workflow stage commands' default (the rules always name it)


def track_init(args: argparse.Namespace) -> int:
    """Create the store, the experiment and the sweep run; write experiment.json."""
    from .store import artifact_location, init_store, resolve_tracking_uri

    uri = resolve_tracking_uri(args.tracking_uri, args.results)
    location = artifact_location(uri, args.artifacts, args.results)
    info = init_store(uri, args.experiment, args.sweep_run, location)
    info.write(args.output)
    print(f"experiment {info.experiment_name!r} (id {info.experiment_id}) in {info.tracking_uri}, artifacts "
          f"{info.artifact_location}; sweep run {info.sweep_run_id} -> {args.output}")
    return 0


def track_dataset(args: argparse.Namespace) -> int:
    """Create the Π tables' dataset rows in the store (as inputs of the sweep run), then write dataset.json."""
    from .dataset import dataset_record, log_dataset
    from .store import StoreInfo

    record = dataset_record({"pi_train": args.pi_train, "pi_validation": args.pi_validation})
    logged = ""
    if args.store:
        store = StoreInfo.read(args.store)
        log_dataset(store, record)
        logged = f", logged into sweep run {store.sweep_run_id}"
    write_json(args.output, record)
    print(f"data set {record['hash']}: " + ", ".join(f"{n} {t['sha256'][:12]}" for n, t in record["tables"].items())
          + f"{logged} -> {args.output}")
    return 0


def _store_and_dataset(args: argparse.Namespace) -> tuple[StoreInfo, dict[str, Any] | None]:
    """The store of ``--store`` (checked against ``--tracking-uri``) and the record of ``--dataset``, for the logging commands."""
    from lpvkit.io import read_json

    from .store import StoreInfo, absolute_uri

    store = StoreInfo.read(args.store)
    if args.tracking_uri and absolute_uri(args.tracking_uri) != store.tracking_uri:
        raise ValueError(f"{args.store} names the store {store.tracking_uri}, not {args.tracking_uri}: rerun track-init")
    return store, read_json(args.dataset) if args.dataset else None


def track_cell(args: argparse.Namespace) -> int:
    """Log one cell as its MLflow run (replacing its previous run); write mlflow_run.json.

    SIGTERM stops it from start to end (`terminate_as_exit`): an unfinished run is deleted, and
    ``lpvkit`` exits with one line and status 143.
    """
    with terminate_as_exit() as received:
        from .cell import log_cell

        store, dataset = _store_and_dataset(args)
        run = log_cell(store, args.cell, json_argument(args.settings, "--settings"), dataset, args.pi_validation)
        if received:  # the signal was swallowed: the run finished and replaced the older ones, but stop as asked
            print(f"{run.cell}: terminated after run {run.run_id} had finished; {args.output or 'mlflow_run.json'} not "
                  "written", file=sys.stderr)
            return 128 + received[0]
        output = Path(args.output) if args.output else Path(args.cell) / "mlflow_run.json"
        run.write(output)
    replaced = f", replaced {len(run.replaced_runs)} older run(s)" if run.replaced_runs else ""
    print(f"{run.cell}: run {run.run_id} in experiment {run.experiment_id}, model {run.model_uri} ({run.model_flavor})"
          f"{replaced}; {run.seconds:.2f} s -> {output}")
    return 0


def track_cells(args: argparse.Namespace) -> int:
    """Log every listed cell whose run is missing or out of date, in one process (`batch`).

    Writes each logged cell's mlflow_run.json, and, once every cell has its run, ``--output`` (cell → run id).
    With ``--log`` everything it writes goes to that file, and a progress line every 30 s (cells done,
    rate, ETA) also to the terminal (`lpvkit.progress`).

    SIGTERM stops it between two writes (`terminate_as_exit`): the cell being logged is discarded, and
    ``lpvkit`` exits with one line and status 143; the cells logged before it keep their runs.
    """
    from lpvkit.progress import Progress

    started = time.perf_counter()
    with terminate_as_exit() as received:
        from .batch import log_stale_cells

        store, dataset = _store_and_dataset(args)
        settings = json_argument(args.settings, "--settings")
        progress = Progress("track_cells", len(args.cells), "cells", args.terminal)
        result = log_stale_cells(store, args.cells, settings, dataset, args.pi_validation, received, progress)
        if received:  # swallowed: the cell being logged finished and has its record, but stop as asked
            print(f"terminated after {result.done} of {len(args.cells)} cells: the next run logs the other "
                  f"{len(args.cells) - result.done}", file=sys.stderr)
            return 128 + received[0]
        write_json(args.output, {"cells": result.runs})
        print(f"{len(result.logged)} of {len(args.cells)} cell(s) logged, {len(result.kept)} kept (unchanged, their runs "
              f"in place); {time.perf_counter() - started:.1f} s -> {args.output}")
    return 0


def track_sweep(args: argparse.Namespace) -> int:
    """Log the summary, figures and config into the sweep run; write sweep.json."""
    from .store import StoreInfo
    from .sweep import log_sweep

    store = StoreInfo.read(args.store)
    record = log_sweep(store, args.summary, args.figures, json_argument(args.config, "--config"), args.runs, args.wind)
    write_json(args.output, record)
    print(f"sweep run {record['run_id']}: {len(record['artifacts'])} artifacts, {len(record['cells'])} cell runs -> {args.output}")
    return 0


def compare(args: argparse.Namespace) -> int:
    """Print the comparison table of the sweep's cells from MLflow.

    The store is ``--store``, else the experiment.json of the results folder of ``--config`` (default: the
    default config's); with ``--experiment`` the experiment is looked up by name in that config's store. When
    the store has no finished cell run, or no run has initialised it, the error names the other local stores
    under the default results folder and the command comparing each.
    """
    from lpvkit.configuration import configs_by_results, load_config, results_folder

    from .compare import NoCellRuns, comparison, no_runs_text, other_stores
    from .store import (
        StoreInfo,
        find_store,
        resolve_tracking_uri,
        store_file,
        store_name,
    )

    config = load_config(*args.config)
    results = Path(args.results) if args.results else results_folder(config)
    default_results = results_folder(load_config())

    def hint(what: str, read: str | None) -> str:
        return no_runs_text(what, other_stores(read, default_results, configs_by_results()))

    if args.experiment:
        uri = resolve_tracking_uri(args.tracking_uri or config["mlflow"]["tracking_uri"], results)
        store = find_store(uri, args.experiment, args.sweep_run)
    else:
        path = Path(args.store) if args.store else store_file(results)
        if not path.is_file():
            uri = resolve_tracking_uri(config["mlflow"]["tracking_uri"], results)
            raise ValueError(hint(f"no {path}: no run of this config has logged into {store_name(uri)}", uri))
        store = StoreInfo.read(path)
    try:
        text = comparison(store, args.format, args.columns)
    except NoCellRuns as error:
        raise ValueError(hint(str(error), store.tracking_uri)) from None
    print(text, end="")
    return 0


def add_logging_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of the cell-logging commands beside --store: the data set, the input example, the store check."""
    parser.add_argument("--dataset", default=None, help="dataset.json from track-dataset")
    parser.add_argument("--pi-validation", default=None, help="validation Π table: the models' input example (else no MLflow model)")
    parser.add_argument("--tracking-uri", default=None, help="check that the store file names this store")


def add_store_argument(parser: argparse.ArgumentParser) -> None:
    """The --store option of the commands that log to, or read from, an initialised store."""
    parser.add_argument("--store", default=DEFAULT_STORE, help="experiment.json from track-init")


def register(subparsers) -> None:
    """Add the tracking commands to the lpvkit command line."""
    parser = subparsers.add_parser("track-init", help="create the MLflow store, the sweep's experiment and its parent run")
    parser.add_argument("--results", required=True, help="results folder (default store: sqlite:///RESULTS/mlflow.db)")
    parser.add_argument("--tracking-uri", default=None, help="tracking URI (env MLFLOW_TRACKING_URI wins)")
    parser.add_argument("--experiment", required=True, help="experiment name")
    parser.add_argument("--sweep-run", default="sweep", help="name of the parent run of the cell runs")
    parser.add_argument("--artifacts", default=None,
                        help="artifact folder (relative to RESULTS) or URI; default RESULTS/mlartifacts, or the server's")
    parser.add_argument("--output", default=DEFAULT_STORE, help="experiment.json the logging jobs read")
    parser.set_defaults(handler=track_init)

    parser = subparsers.add_parser("track-dataset", help="digest of the Π tables (dataset.json) and their dataset rows in the store")
    add_pi_options(parser)
    parser.add_argument("--store", default=None,
                        help="experiment.json from track-init: create the tables' dataset rows there, before any cell logs")
    parser.add_argument("--output", required=True, help="dataset.json")
    parser.set_defaults(handler=track_dataset)

    parser = subparsers.add_parser("track-cell", help="log one sweep cell as its MLflow run (replaces its previous run)")
    add_store_argument(parser)
    parser.add_argument("--cell", required=True, help="cell folder results/sweep/{method}/{norm}/n{n}")
    parser.add_argument("--settings", default=None, help="the config values that shaped the cell (config.* params): a JSON file, or inline JSON")
    add_logging_arguments(parser)
    parser.add_argument("--output", default=None, help="run record (default: CELL/mlflow_run.json)")
    parser.set_defaults(handler=track_cell)

    parser = subparsers.add_parser("track-cells", help="log every sweep cell whose run is missing or out of date, in one process")
    add_store_argument(parser)
    parser.add_argument("--cells", nargs="+", required=True, help="cell folders results/sweep/{method}/{norm}/n{n}")
    parser.add_argument("--settings", required=True,
                        help="cell name -> the config values that shaped it (config.* params): a JSON file, or inline JSON")
    add_logging_arguments(parser)
    parser.add_argument("--output", required=True, help="cells.json: cell name -> run id of every listed cell")
    add_log_option(parser)
    parser.set_defaults(handler=track_cells)

    parser = subparsers.add_parser("track-sweep", help="log the summary, figures and config into the sweep's parent run")
    add_store_argument(parser)
    parser.add_argument("--summary", nargs="+", required=True, help="summary.csv and summary.md")
    parser.add_argument("--figures", nargs="*", default=[], help="figure files")
    parser.add_argument("--runs", nargs="*", default=[], help="the cells' mlflow_run.json, or the cells.json of track-cells (checked against the store)")
    parser.add_argument("--config", default=None, help="the workflow config (logged as config.json): a JSON file, or inline JSON")
    parser.add_argument("--wind", nargs="*", default=[], help="the wind study's study.csv, study.json, wind.png (logged under wind/)")
    parser.add_argument("--output", required=True, help="sweep.json")
    parser.set_defaults(handler=track_sweep)

    parser = subparsers.add_parser("compare", help="the sweep's comparison table from MLflow (columns of summary.csv)")
    add_config_option(parser, "whose store to read (its results folder's mlflow/experiment.json)")
    parser.add_argument("--store", default=None, help="experiment.json from track-init (default: the config's)")
    parser.add_argument("--experiment", default=None, help="look the experiment up by name instead (e.g. on a tracking server)")
    parser.add_argument("--tracking-uri", default=None,
                        help="with --experiment: the store (default: the config's; env MLFLOW_TRACKING_URI wins)")
    parser.add_argument("--results", default=None, help="with --experiment: results folder of the default store (default: the config's)")
    parser.add_argument("--sweep-run", default="sweep", help="with --experiment: name of the sweep run")
    parser.add_argument("--format", default="table", choices=FORMATS, help="table (aligned), csv (as summary.csv), markdown")
    parser.add_argument("--columns", nargs="+", default=None, metavar="COLUMN",
                        help="summary columns to show, e.g. max_e_xdot fit_s (default: every column)")
    parser.set_defaults(handler=compare)

"""The parent "sweep" run's content: the summary table, the figures and the workflow config as artifacts.

Logged after every cell (Snakemake rule ``track_sweep``), which also checks that the run each cell's
mlflow_run.json names is still the cell's active run. Artifacts keep their names, so logging again
replaces them: summary/summary.csv, summary/summary.md, figures/<figure>, config.json.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from lpvkit import __version__
from lpvkit.io import read_json

from .store import StoreInfo, client

NOTE_TAG = "mlflow.note.content"


def _cell_runs(run_files: Sequence[Path | str]) -> dict[str, str]:
    """cell name → run id from mlflow_run.json files."""
    runs = {}
    for path in run_files:
        record = read_json(path)
        runs[record["cell"]] = record["run_id"]
    return runs


def _check_runs(mlflow_client: Any, store: StoreInfo, runs: Mapping[str, str]) -> None:
    """Raise ValueError if a cell's recorded run is not an active FINISHED run under this sweep run."""
    from mlflow.entities import LifecycleStage

    for cell, run_id in runs.items():
        run = mlflow_client.get_run(run_id)
        if run.info.lifecycle_stage != LifecycleStage.ACTIVE or run.info.status != "FINISHED" \
                or run.data.tags.get("mlflow.parentRunId") != store.sweep_run_id:
            raise ValueError(f"the run {run_id} of cell {cell} is no longer its active finished run in this sweep: "
                             f"log the cell again (snakemake -R results/sweep/{cell}/mlflow_run.json)")


def note(runs: Mapping[str, str], summary: Sequence[Path]) -> str:
    """The parent run's description (markdown shown on its page in the UI)."""
    return (f"lpvkit sweep of {len(runs)} cells, one child run each (tag `cell`). Artifacts: "
            + ", ".join(f"`summary/{Path(p).name}`" for p in summary)
            + ", `figures/` (the paper's figures), `config.json` (the workflow config).")


def log_sweep(store: StoreInfo, summary: Sequence[Path | str], figures: Sequence[Path | str],
              config: Mapping[str, Any] | None, run_files: Sequence[Path | str]) -> dict[str, Any]:
    """Log the sweep's artifacts into the parent run and return the record of what was logged."""
    summary, figures = [Path(p) for p in summary], [Path(p) for p in figures]
    missing = [str(p) for p in (*summary, *figures) if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"missing sweep files: {', '.join(missing)}")
    mlflow_client = client(store.tracking_uri)
    runs = _cell_runs(run_files)
    _check_runs(mlflow_client, store, runs)
    run_id = store.sweep_run_id
    for path in summary:
        mlflow_client.log_artifact(run_id, str(path), "summary")
    for path in figures:
        mlflow_client.log_artifact(run_id, str(path), "figures")
    if config is not None:
        mlflow_client.log_dict(run_id, dict(config), "config.json")
    for key, value in {"lpvkit.version": __version__, "lpvkit.cells": str(len(runs)), NOTE_TAG: note(runs, summary)}.items():
        mlflow_client.set_tag(run_id, key, value)
    artifacts = [f"summary/{p.name}" for p in summary] + [f"figures/{p.name}" for p in figures]
    return {"run_id": run_id, "experiment_id": store.experiment_id, "tracking_uri": store.tracking_uri,
            "artifacts": artifacts + (["config.json"] if config is not None else []), "cells": runs}


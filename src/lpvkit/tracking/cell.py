"""Logging one sweep cell as an MLflow run that replaces the cell's previous run.

A cell's run lives in the sweep's experiment, is a child of the sweep run (tag mlflow.parentRunId) and is
tagged cell=pca/minmax/n3. Logging a cell again replaces its run, in this order:

1. create the new run (RUNNING) and log everything into it: tags, the model, params, metrics (each scalar
   metric also the model's, as MLflow links them), step curves, dataset inputs, artifacts;
2. finish it (FINISHED); on any error, an interrupt included, it is marked FAILED and deleted instead;
3. delete every other active run of the same cell and sweep that started before it (and their logged
   models), so the experiment keeps one active run per cell.

Two logging jobs of different cells never touch each other's runs; two of the same cell leave the one
that started last. A job killed outright (SIGKILL) during step 1 leaves a RUNNING run, which
`lpvkit compare` ignores (it reads FINISHED runs) and the next logging of that cell deletes.

Every write is retried on a lost race or a busy database (`retry`): the client calls through
`RetryingClient`, the fluent start and end of the run and the model logging through `retrying` (what a
model logging that lost a race left behind is deleted before it is logged again). The dataset rows the
run links to exist already: `dataset.log_dataset` created them, once, before any cell logs.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from lpvkit.io import write_json

from .dataset import dataset_inputs
from .record import CellRecord, read_cell
from .retry import RetryingClient, TrackingWriteError, retrying
from .review import NOTE_TAG, cell_note, log_table, source_tags
from .store import (
    KIND_TAG,
    PARENT_TAG,
    SWEEP_TAG,
    StoreInfo,
    client,
    fluent_uri,
    quoted,
)

if TYPE_CHECKING:
    from mlflow.entities import Run

    from .models import LoggedCellModel

T = TypeVar("T")
MAX_PARAMS_PER_BATCH = 100
MAX_METRICS_PER_BATCH = 1000
MAX_PARAM_LENGTH = 6000
MODEL_URI_TAG = "lpvkit.model_uri"
TABLES = "tables"


@dataclass(frozen=True)
class CellRun:
    """A logged cell (the content of its mlflow_run.json)."""

    cell: str
    run_id: str
    experiment_id: str
    experiment_name: str
    tracking_uri: str
    parent_run_id: str
    artifact_uri: str
    model_uri: str | None
    model_flavor: str | None
    replaced_runs: list[str] = field(default_factory=list)
    seconds: float = 0.0
    inputs_digest: str | None = None  # what the run holds (`batch.inputs_digest`), when logged by track-cells

    def write(self, path: Path | str) -> Path:
        """Write the record as JSON, atomically."""
        return write_json(path, asdict(self))


def chunks(items: Sequence[T], size: int) -> Iterator[Sequence[T]]:
    """Consecutive slices of at most `size` items."""
    for start in range(0, len(items), size):
        yield items[start:start + size]


def _log_values(mlflow_client: RetryingClient, run_id: str, record: CellRecord, model_id: str | None = None) -> None:
    """Params, metrics and step curves in batches within MLflow's limits.

    With `model_id` (the run's logged model), the scalar metrics (step 0) are the model's metrics too: what
    MLflow's model logging links when the metrics come first, where it reads each metric's history back, one
    query per metric (~0.2 s a cell).
    """
    from mlflow.entities import Metric, Param

    for key, value in record.params.items():
        if len(value) > MAX_PARAM_LENGTH:
            raise ValueError(f"{record.key.name}: param {key} has {len(value)} characters, MLflow keeps {MAX_PARAM_LENGTH}")
    now = int(time.time() * 1000)
    params = [Param(key, value) for key, value in record.params.items()]
    metrics = [Metric(key, value, now, 0, model_id=model_id) for key, value in record.metrics.items()]
    metrics += [Metric(key, value, now, step) for key, curve in record.curves.items()
                for step, value in enumerate(curve, 1) if value is not None and math.isfinite(value)]
    for batch in chunks(params, MAX_PARAMS_PER_BATCH):
        mlflow_client.log_batch(run_id, params=batch)
    for batch in chunks(metrics, MAX_METRICS_PER_BATCH):
        mlflow_client.log_batch(run_id, metrics=batch)


def _log_inputs(mlflow_client: RetryingClient, run_id: str, record: CellRecord) -> None:
    """The Π tables as the run's dataset inputs: links to the rows `dataset.log_dataset` created (retried)."""
    if record.datasets:
        mlflow_client.log_inputs(run_id, dataset_inputs(record.datasets))


def _log_tables(mlflow_client: RetryingClient, run_id: str, record: CellRecord) -> None:
    """The record's tables (per-entry and per-state errors) as MLflow tables, tables/<name>.json."""
    import pandas as pd

    for name, columns in record.tables.items():
        log_table(mlflow_client, run_id, pd.DataFrame(columns), f"{TABLES}/{name}.json")


def cell_filter(cell: str, store: StoreInfo) -> str:
    """The search filter for the runs of one cell under the store's sweep run."""
    return f"tags.cell = '{quoted(cell)}' and tags.`{PARENT_TAG}` = '{store.sweep_run_id}'"


def active_cell_runs(mlflow_client: RetryingClient, store: StoreInfo, cell: str) -> list[Run]:
    """Every active (not deleted) run of a cell under the sweep run, whatever its status."""
    return list(mlflow_client.search_runs([store.experiment_id], cell_filter(cell, store), max_results=1000))


def _delete_models(mlflow_client: RetryingClient, experiment_id: str, run_id: str) -> None:
    """Delete the models logged in a run."""
    for model in mlflow_client.search_logged_models([experiment_id], filter_string=f"source_run_id = '{run_id}'"):
        mlflow_client.delete_logged_model(model.model_id)


def _delete(mlflow_client: RetryingClient, experiment_id: str, run_id: str) -> None:
    """Delete a run and the models logged in it."""
    _delete_models(mlflow_client, experiment_id, run_id)
    mlflow_client.delete_run(run_id)


def _discard(mlflow_client: RetryingClient, experiment_id: str, run_id: str) -> None:
    """Mark a run that did not finish FAILED and delete it; report (not raise) a failure to do so."""
    from mlflow.exceptions import MlflowException

    try:
        mlflow_client.set_terminated(run_id, "FAILED")
        _delete(mlflow_client, experiment_id, run_id)
    except (MlflowException, TrackingWriteError, OSError) as error:  # the original error is what the caller must see
        print(f"could not delete the unfinished run {run_id}: {error}", file=sys.stderr)


def retire_older_runs(mlflow_client: RetryingClient, store: StoreInfo, cell: str, run: Run) -> list[str]:
    """Delete the cell's active runs that started before `run` (ties broken by run id); return their ids."""
    mine = (run.info.start_time, run.info.run_id)
    older = [r.info.run_id for r in active_cell_runs(mlflow_client, store, cell) if (r.info.start_time, r.info.run_id) < mine]
    for run_id in older:
        _delete(mlflow_client, store.experiment_id, run_id)
    return older


@contextlib.contextmanager
def active_run(run_id: str, tracking_uri: str) -> Iterator[None]:
    """The run as MLflow's active (fluent) run for the block, which logging a model needs; FINISHED after it.

    Starting and ending the run are retried (`retrying`); on an error in the block the run is ended
    FAILED, as far as the store allows (the caller then deletes it), and the error goes on.
    """
    import mlflow

    retrying(mlflow.start_run, run_id=run_id, what=f"resume run {run_id}", store=tracking_uri)
    try:
        yield
    except BaseException:
        with contextlib.suppress(Exception):
            mlflow.end_run("FAILED")
        raise
    retrying(mlflow.end_run, "FINISHED", what=f"end run {run_id}", store=tracking_uri)


def _log_model(mlflow_client: RetryingClient, store: StoreInfo, run_id: str, record: CellRecord, system: str,
               pi_validation: Path | str) -> LoggedCellModel:
    """The cell's MLflow model, logged into the active run; an attempt that lost a race is removed and logged again."""
    from .models import log_cell_model

    return retrying(log_cell_model, record.directory, record.key.name, record.key.method, system, pi_validation,
                    what=f"{record.key.name}: log the model", store=store.tracking_uri,
                    on_retry=lambda: _delete_models(mlflow_client, store.experiment_id, run_id))


def log_cell(store: StoreInfo, directory: Path | str, settings: Mapping[str, Any] | None = None,
             dataset: Mapping[str, Any] | None = None, pi_validation: Path | str | None = None) -> CellRun:
    """Log a cell folder as a new run, then retire the cell's older runs (see the module docstring).

    `settings` (config values that shaped the cell) and `dataset` (dataset.json) are logged where
    given; `pi_validation` (the validation Π table) gives the model's input example: without it the
    model is not logged as an MLflow model (model.npz is an artifact either way).
    """
    start = time.perf_counter()
    record = read_cell(directory, settings, dataset)
    system = record.tags.get("system")
    if pi_validation is not None and system is None:
        raise ValueError(f"{directory}/cell.json names no system: the model's input columns are unknown")
    mlflow_client = client(store.tracking_uri)
    tags = {**record.tags, **source_tags(), PARENT_TAG: store.sweep_run_id, SWEEP_TAG: store.sweep_name, KIND_TAG: "cell",
            NOTE_TAG: cell_note(record.key.name, record.key.method, record.metrics, record.tags)}
    run = mlflow_client.create_run(store.experiment_id, tags=tags, run_name=record.key.name)
    run_id = run.info.run_id
    model = None
    try:
        with fluent_uri(store.tracking_uri), active_run(run_id, store.tracking_uri):  # FINISHED at the end
            if pi_validation is not None:  # first: the metrics are then logged as the model's at once
                model = _log_model(mlflow_client, store, run_id, record, system, pi_validation)
                mlflow_client.set_tag(run_id, MODEL_URI_TAG, model.model_uri)
            _log_values(mlflow_client, run_id, record, model.model_id if model else None)
            _log_inputs(mlflow_client, run_id, record)
            for path in record.artifacts:
                mlflow_client.log_artifact(run_id, str(path))
            _log_tables(mlflow_client, run_id, record)
    except BaseException:
        _discard(mlflow_client, store.experiment_id, run_id)
        raise
    replaced = retire_older_runs(mlflow_client, store, record.key.name, run)
    return CellRun(record.key.name, run_id, store.experiment_id, store.experiment_name, store.tracking_uri, store.sweep_run_id,
                   run.info.artifact_uri, model.model_uri if model else None, model.flavor if model else None, replaced,
                   time.perf_counter() - start)

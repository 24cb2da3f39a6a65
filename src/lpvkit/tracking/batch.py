"""Logging the sweep's cells in one process: every cell whose run is missing or out of date, and no other.

Rule ``track_cells`` runs this once per workflow run instead of one ``track-cell`` process per cell. A
``track-cell`` job on a smoke cell spends ~8 of its ~9 s importing MLflow, opening the store and compiling
Γ(x, u) for the model's input example; one process pays that once (the 24 smoke cells: ~30 s in one
job, against ~250 job-s in 24 jobs). It is also the only writer of cell runs in a workflow run.

A cell is logged (`cell.log_cell`: a new run that replaces the cell's older ones) when

- its ``mlflow_run.json`` is missing or unreadable, or
- the digest of what its run holds (`inputs_digest`: the bytes of the cell files its run logs as
  artifacts, its settings, the data set record, the store, the experiment, the sweep run and the
  tracking code) differs from the one its ``mlflow_run.json`` records, or
- the run that file names is no longer the cell's active finished run under the sweep run (deleted in
  the UI, replaced by a ``track-cell`` by hand, killed while logging).

Any other cell keeps its run and its ``mlflow_run.json`` as they are. A change in one cell (a rerun of
that cell) therefore logs that cell alone; a change in the tracking code logs every cell again. The job's
output is ``results/mlflow/cells.json`` (cell → run id of every cell), which ``track_sweep`` reads.

SIGTERM (`terminate_as_exit`) stops the job between two writes: the cell being logged is discarded
(`log_cell` deletes its unfinished run), the cells logged before it keep their runs and records, and the
next run of the job logs what is left.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from lpvkit.cells import CellKey
from lpvkit.io import read_json
from lpvkit.progress import Progress

from .cell import CellRun, log_cell
from .record import ARTIFACTS
from .store import PARENT_TAG, StoreInfo, client

RUN_FILE = "mlflow_run.json"
CODE_MODULE = "lpvkit.tracking.cli"  # the module whose code digest the rule passes: what logging runs


def inputs_digest(directory: Path | str, settings: Mapping[str, Any] | None, dataset: Mapping[str, Any] | None,
                  store: StoreInfo, code: str) -> str:
    """SHA-256 (hex) of everything a cell's run is made of: its artifact files' bytes, settings, data set, store, code.

    Parameters
    ----------
    directory : Path or str
        The cell folder.
    settings, dataset : mapping or None
        The cell's settings and the dataset.json record, as `log_cell` takes them.
    store : StoreInfo
        The store, experiment and sweep run the run is logged into.
    code : str
        The digest of the tracking code (`lpvkit.provenance.code_digest`).
    """
    directory = Path(directory)
    header = {"settings": settings, "dataset": dataset, "code": code,
              "store": [store.tracking_uri, store.experiment_id, store.sweep_run_id]}
    digest = hashlib.sha256(json.dumps(header, sort_keys=True, default=str).encode())
    for name in ARTIFACTS:
        path = directory / name
        if path.is_file():
            digest.update(name.encode() + b"\0" + hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def recorded_run(directory: Path) -> dict[str, Any] | None:
    """The cell's mlflow_run.json, or None when it is missing or not a run record."""
    try:
        record = read_json(directory / RUN_FILE)
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and "run_id" in record else None


def finished_runs_by_cell(store: StoreInfo) -> dict[str, set[str]]:
    """cell name → ids of its active FINISHED runs under the store's sweep run (one query for the whole sweep)."""
    query = f"tags.`{PARENT_TAG}` = '{store.sweep_run_id}' and attributes.status = 'FINISHED'"
    runs: dict[str, set[str]] = {}
    token = None
    mlflow_client = client(store.tracking_uri)
    while True:
        page = mlflow_client.search_runs([store.experiment_id], query, max_results=1000, page_token=token)
        for run in page:
            if "cell" in run.data.tags:
                runs.setdefault(run.data.tags["cell"], set()).add(run.info.run_id)
        token = page.token
        if not token:
            return runs


def is_current(record: Mapping[str, Any] | None, digest: str, finished: Mapping[str, set[str]], cell: str) -> bool:
    """Whether a recorded run still holds the cell: the same inputs digest, and an active finished run of the cell."""
    return (record is not None and record.get("inputs_digest") == digest
            and record["run_id"] in finished.get(cell, ()))


@dataclasses.dataclass(frozen=True)
class BatchResult:
    """What `log_stale_cells` did: the cells it logged (their runs), the cells it kept, and every done cell's run id."""

    logged: list[CellRun]
    kept: list[str]
    runs: dict[str, str]  # cell name → run id, in logging order

    @property
    def done(self) -> int:
        """How many cells have their run: logged now or kept."""
        return len(self.runs)


def log_stale_cells(store: StoreInfo, directories: Sequence[Path | str], settings: Mapping[str, Mapping[str, Any]],
                    dataset: Mapping[str, Any] | None, pi_validation: Path | str | None,
                    received: Sequence[int] = (), progress: Progress | None = None) -> BatchResult:
    """Log every listed cell whose run is missing or out of date (module docstring); write each one's mlflow_run.json.

    Parameters
    ----------
    store : StoreInfo
        experiment.json of track-init.
    directories : sequence of Path or str
        The cell folders, in logging order.
    settings : mapping
        cell name (pca/minmax/n3) → the config values that shaped it (`settings.cell_settings`); every
        listed cell needs an entry.
    dataset : mapping or None
        dataset.json of track-dataset.
    pi_validation : Path, str or None
        The validation Π table (the models' input example; None: no MLflow models).
    received : sequence of int
        The signals `terminate_as_exit` swallowed: when one arrives, the job stops after the cell it is
        logging, whose record is written.
    progress : Progress or None
        Told after each cell (a line every 30 s on the terminal under `job_log`); each logged cell also
        gets a line on stdout.
    """
    from lpvkit.provenance import code_digest

    cells = [(Path(d), CellKey.from_folder(d).name) for d in directories]
    missing = [name for _, name in cells if name not in settings]
    if missing:
        raise ValueError(f"the settings name no entry for the cell(s) {', '.join(missing)}: rerun the workflow's settings_file job")
    code = code_digest(CODE_MODULE)
    finished = finished_runs_by_cell(store)
    result = BatchResult([], [], {})
    started = time.perf_counter()
    for index, (directory, name) in enumerate(cells, 1):
        digest = inputs_digest(directory, settings[name], dataset, store, code)
        record = recorded_run(directory)
        if is_current(record, digest, finished, name):
            result.kept.append(name)
            result.runs[name] = record["run_id"]
        else:
            run = dataclasses.replace(log_cell(store, directory, settings[name], dataset, pi_validation), inputs_digest=digest)
            run.write(directory / RUN_FILE)
            result.logged.append(run)
            result.runs[name] = run.run_id
            replaced = f", replaced {len(run.replaced_runs)} older run(s)" if run.replaced_runs else ""
            print(f"[{index}/{len(cells)}] {name}: run {run.run_id} ({run.seconds:.1f} s{replaced}); "
                  f"{time.perf_counter() - started:.0f} s so far", flush=True)
        if progress is not None:
            progress.update(index, f"{len(result.logged)} logged, {len(result.kept)} kept")
        if received:
            break
    return result

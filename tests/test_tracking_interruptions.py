"""A workflow killed outright while cells are being logged to MLflow: the rerun leaves one finished run per cell.

The smoke sweep pca × {std, minmax} × {n1, n2} (no flights) runs in its own process group with the default
sqlite store. Its `lpvkit` is a wrapper whose track-cells holds the second cell's run RUNNING (its logging
paused), so the kill lands on a schedule-proof state: one cell has its mlflow_run.json and another, without
one, has a RUNNING run. Then the whole group gets SIGKILL, so the job cannot mark that run FAILED.
`snakemake --cores 2` (the plain `lpvkit`) then reruns the incomplete track_cells job, which logs every
cell without a finished run on record (the killed one and those not reached), each logging deleting the
runs the cell had before, and keeps the cell logged before the kill: the store holds exactly one active
FINISHED run per cell, the one its mlflow_run.json names, no RUNNING run, and `lpvkit compare --format
csv` equals summary.csv. 1.2 to 2 min on two cores, depending on what else runs there."""

from __future__ import annotations

import subprocess
import sys
from itertools import product
from pathlib import Path
from typing import TYPE_CHECKING

import pytest
from conftest import ROOT, lpvkit_wrapper, run_snakemake, smoke_config, start_snakemake
from mlflow_server import BIN, env_without_uri
from workflow_runs import kill, wait_for

from lpvkit.configuration import load_config
from lpvkit.io import read_json
from lpvkit.tracking.cell import active_cell_runs
from lpvkit.tracking.compare import finished_cell_runs
from lpvkit.tracking.store import StoreInfo, client

if TYPE_CHECKING:
    from mlflow.entities import Run

pytestmark = [pytest.mark.slow, pytest.mark.workflow]
SWEEP = {"methods": ["pca"], "normalizations": ["std", "minmax"], "n": [1, 2], "regions": ["hypercube"], "vertices": False}
CELLS = [f"{m}/{k}/n{n}" for m, k, n in product(SWEEP["methods"], SWEEP["normalizations"], SWEEP["n"])]


# `lpvkit track-cells` with the second cell's logging paused once its run exists (RUNNING); any other command as it is.
PAUSED_TRACK_CELLS = """
import os, sys, time
from lpvkit.tracking import cell

log_values, logged = cell._log_values, []

def paused(client, run_id, record, *args, **kwargs):
    logged.append(record.key.name)
    if len(logged) == 2:  # the first cell has its record; this one stays RUNNING until the test kills the job
        time.sleep(600)
    return log_values(client, run_id, record, *args, **kwargs)

cell._log_values = paused
from lpvkit import cli
from lpvkit.preload import SOCKET_ENV

os.environ.pop(SOCKET_ENV, None)  # patched in this process, so it must run here, not on the run's preload server
sys.argv = ["lpvkit", *sys.argv[1:]]
sys.exit(cli.main())
"""


def pausing_lpvkit(folder: Path) -> Path:
    """A folder holding an `lpvkit` that runs track-cells as PAUSED_TRACK_CELLS and everything else as lpvkit."""
    script = folder / "paused_track_cells.py"
    wrapped = lpvkit_wrapper(folder, f'if [ "$1" = "track-cells" ]; then exec {sys.executable} {script} "$@"; fi')
    script.write_text(PAUSED_TRACK_CELLS)
    return wrapped


def recorded(results: Path) -> dict[str, str]:
    """cell → run id of the cells whose mlflow_run.json exists."""
    files = {cell: results / "sweep" / cell / "mlflow_run.json" for cell in CELLS}
    return {cell: read_json(path)["run_id"] for cell, path in files.items() if path.exists()}


def runs_by_cell(store: StoreInfo) -> dict[str, list[Run]]:
    """cell → its active runs (any status) under the sweep run."""
    mlflow_client = client(store.tracking_uri)
    return {cell: active_cell_runs(mlflow_client, store, cell) for cell in CELLS}


def test_killed_logging_is_replaced_by_one_finished_run_per_cell(tmp_path):
    smoke = load_config(ROOT / "config" / "smoke.yaml")
    configfile = smoke_config(tmp_path, sweep=SWEEP, evaluation={**smoke["evaluation"], "flight_n": [], "figure_formats": ["png"]},
                              wind_study={**smoke["wind_study"], "enabled": False})  # no wind study: the cells' logging is what is killed
    results, log = tmp_path / "results", tmp_path / "first.log"
    store_file = results / "mlflow" / "experiment.json"

    def logging_in_flight() -> bool:
        """A cell has its mlflow_run.json and another cell without one has a RUNNING run."""
        files = recorded(results)
        return bool(files) and any(run.info.status == "RUNNING" for cell, runs in runs_by_cell(store).items()
                                   if cell not in files for run in runs)

    first = start_snakemake(configfile, log=log, path_first=pausing_lpvkit(tmp_path / "bin"))
    try:
        wait_for(store_file.exists, first, 300, "experiment.json")
        store = StoreInfo.read(store_file)
        wait_for(logging_in_flight, first, 600, "a finished cell logging while another cell's run is RUNNING")
    finally:
        kill(first)
    before, files = runs_by_cell(store), recorded(results)
    kept = set(files)
    assert kept and len(kept) < len(CELLS) and not (results / "mlflow" / "cells.json").exists()
    assert all([r.info.run_id for r in before[cell]] == [files[cell]] for cell in kept)
    killed = {r.info.run_id for cell, runs in before.items() if cell not in files for r in runs if r.info.status == "RUNNING"}
    assert killed, "the kill did not land while a cell without mlflow_run.json was logging"
    assert not killed & set(finished_cell_runs(store)["run_id"])  # `lpvkit compare` does not count a killed run
    stale = {cell: [r.info.run_id for r in runs] for cell, runs in before.items() if cell not in kept and runs}

    rerun = run_snakemake(configfile)
    assert rerun.returncode == 0, rerun.stderr[-4000:]
    after, files = runs_by_cell(store), recorded(results)
    assert {cell: [r.info.run_id for r in runs] for cell, runs in after.items()} == {cell: [files[cell]] for cell in CELLS}
    assert {r.info.status for runs in after.values() for r in runs} == {"FINISHED"}
    assert all(files[cell] == before[cell][0].info.run_id for cell in kept)  # finished logging is not repeated
    mlflow_client = client(store.tracking_uri)
    logged = {line.split("] ")[1].split(": run ")[0]: line for line in (results / "logs" / "mlflow" / "cells.log").read_text().splitlines()
              if line.startswith("[") and ": run " in line}  # the rerun's track-cells lines, one per logged cell
    assert sorted(logged) == sorted(set(CELLS) - kept)
    for cell, run_ids in stale.items():
        assert {mlflow_client.get_run(run_id).info.lifecycle_stage for run_id in run_ids} == {"deleted"}
        assert f"run {files[cell]} " in logged[cell] and f"replaced {len(run_ids)} older run(s)" in logged[cell]

    command = [str(BIN / "lpvkit"), "compare", "--store", str(store_file), "--format", "csv"]
    csv = subprocess.run(command, env=env_without_uri(), capture_output=True, text=True, check=True).stdout
    assert csv == (results / "summary.csv").read_text()

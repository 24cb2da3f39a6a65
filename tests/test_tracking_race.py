"""Eight `lpvkit track-cell` processes at once on one fresh store, held so that they race on purpose.

Each round follows the workflow's order on a store nobody has written to: `init_store` (rule
``mlflow_init``), `log_dataset` (rule ``mlflow_dataset``: the Π tables' dataset rows, written by one writer
into the parent run), then PROCESSES `track-cell` processes of distinct smoke cells (PCA, PCA-LS and DNN,
flown and not, each with its MLflow model on SQLite), forked together from one process that has loaded
what they load and held at a barrier (`track_cell_at_barrier.py`) so that they send their dataset inputs
within about a millisecond of each other. Every round must end with every process exiting 0, exactly one FINISHED run per cell (the one its
mlflow_run.json names) and no other run but the parent, one logged model per cell run, the dataset rows
present once each (read from the database file with sqlite3, not through MLflow), every cell run linked to
both, and nothing in the Default experiment.

Before the fix (cells created the dataset rows themselves, check-then-insert, no retry) the sqlite rounds
failed in 5 of 5 rounds (1 to 6 of the 8 processes dying on "UNIQUE constraint failed:
datasets.experiment_id, datasets.name, datasets.digest"), the server rounds in 5 of 10 (1 to 4).
Against a real `mlflow server` each round uses a new experiment on one server (dataset rows belong to
an experiment, so a new experiment has none, as a new store has none); there the cells log no MLflow
model (test_remote_tracking.py logs them through a server), which halves a round's cost. Every round of a test
is prepared first and then forked by one launcher, which loads what the jobs load once (its ~8 s were paid by
each round until 2026-12-24, a round then 21 s); the launcher loads what the workflow's preload server loads,
MLflow's SQLite store and installed-packages map included, which took each process from 2.8 to 0.7 s of a core.
On the idle two cores: 30 s (3 SQLite rounds) and 36 s (5 server rounds), against 64 s and 75 s in `make test`
before. With the cells writing the dataset rows themselves and no retry, as before the fix, the first round of
each test still failed (1 of the 8 processes on SQLite, 2 against the server).

Rounds: 3 on SQLite, where the code before the fix failed every round it was given (5 of 5), and 5 against
the server, where it failed half of them (1 − 0.5⁵ = 97 % to catch that again). SQLite had 5 rounds until
2026-12-24 (232 s of `make test`, the second slowest test).
"""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from mlflow_server import BIN, env_without_uri, serving

from lpvkit.io import read_json, write_json
from lpvkit.tracking.dataset import dataset_record, log_dataset
from lpvkit.tracking.store import ENV_URI, StoreInfo, artifact_location, client, init_store

pytestmark = [pytest.mark.slow, pytest.mark.workflow]
PROCESSES = 8
SQLITE_ROUNDS = 3
SERVER_ROUNDS = 5
# Distinct cells of the smoke run: both normalizations, PCA, PCA-LS and DNN, flown (n3) and not.
CELLS = ("pca/minmax/n1", "pca/std/n2", "pca/minmax/n3", "pca-ls/std/n1", "pca-ls/minmax/n3",
         "dnn/minmax/n1", "dnn/std/n2", "dnn/minmax/n3")
BARRIER_SCRIPT = Path(__file__).with_name("track_cell_at_barrier.py")
TIMEOUT = 600


@pytest.fixture(scope="module")
def smoke(smoke_run):
    results, _ = smoke_run
    assert all((results / "sweep" / cell / "cell.json").is_file() for cell in CELLS)
    return results


def prepare(uri: str, folder: Path, results: Path, experiment: str) -> tuple[StoreInfo, dict]:
    """The store, experiment and sweep run, then the data set's rows: what mlflow_init and mlflow_dataset do."""
    location = None if uri.startswith("http") else artifact_location(uri, None, folder)
    store = init_store(uri, experiment, "sweep", location)
    store.write(folder / "experiment.json")
    tables = {"pi_train": results / "data" / "pi_train.parquet", "pi_validation": results / "data" / "pi_validation.parquet"}
    dataset = dataset_record(tables)
    write_json(folder / "dataset.json", dataset)
    log_dataset(store, dataset)
    return store, dataset


def race(folders: list[Path], results: Path, env: dict[str, str], models: bool) -> list[dict[str, dict]]:
    """Race PROCESSES barrier-held track-cell jobs in each prepared folder, one round after another, all forked by
    one launcher (with their MLflow models if `models`).

    Returns, per round, cell → its mlflow_run.json, after every process of every round exited 0.
    """
    rounds = []
    for folder in folders:
        barrier = folder / "barrier"
        barrier.mkdir()
        jobs = []
        for k, cell in enumerate(CELLS):
            arguments = ["--store", str(folder / "experiment.json"), "--cell", str(results / "sweep" / cell),
                         "--dataset", str(folder / "dataset.json"), "--output", str(folder / f"run-{k}.json")]
            arguments += ["--pi-validation", str(results / "data" / "pi_validation.parquet")] if models else []
            jobs.append({"arguments": arguments, "log": str(folder / f"job-{k}.log")})
        rounds.append({"barrier": str(barrier), "jobs": jobs})
    write_json(folders[0].parent / "rounds.json", rounds)
    launcher = subprocess.run([sys.executable, str(BARRIER_SCRIPT), str(folders[0].parent / "rounds.json"), "gprv", "physical"],
                              env=env, capture_output=True, text=True, timeout=TIMEOUT)
    assert launcher.returncode == 0, launcher.stderr[-3000:]
    recorded = []
    for folder, each, statuses in zip(folders, rounds, json.loads(launcher.stdout.splitlines()[-1]), strict=True):
        outputs = {cell: Path(job["log"]).read_text() for cell, job in zip(CELLS, each["jobs"])}
        failed = {cell: outputs[cell][-3000:] for cell, status in zip(CELLS, statuses) if status != 0}
        assert not failed, f"{folder.name}: {len(failed)} of {PROCESSES} track-cell processes failed: {failed}"
        assert len(list((folder / "barrier").glob("*.arrived"))) == PROCESSES  # every process reached the barrier
        retries = sum(output.count("transient tracking-store error") for output in outputs.values())
        print(f"{folder.name}: {PROCESSES} processes, {retries} retried writes")  # shown with pytest -s
        recorded.append({cell: read_json(folder / f"run-{k}.json") for k, cell in enumerate(CELLS)})
    return recorded


def dataset_rows(database: Path, experiment_id: str) -> list[tuple[str, str, str]]:
    """(uuid, name, digest) of the experiment's dataset rows, read from the database file itself."""
    with sqlite3.connect(f"file:{database}?mode=ro", uri=True) as connection:
        return connection.execute("SELECT dataset_uuid, name, digest FROM datasets WHERE experiment_id = ? ORDER BY name",
                                  (int(experiment_id),)).fetchall()


def run_inputs(database: Path, run_id: str) -> list[str]:
    """The dataset uuids a run is linked to (the inputs table)."""
    with sqlite3.connect(f"file:{database}?mode=ro", uri=True) as connection:
        rows = connection.execute("SELECT source_id FROM inputs WHERE source_type = 'DATASET' AND destination_type = 'RUN' "
                                  "AND destination_id = ?", (run_id,)).fetchall()
    return sorted(row[0] for row in rows)


def check_round(store: StoreInfo, dataset: dict, recorded: dict[str, dict], database: Path, models: bool) -> None:
    """One FINISHED run per cell and nothing else, one model each (if logged), the dataset rows once and linked,
    Default empty."""
    from mlflow.entities import ViewType

    mlflow_client = client(store.tracking_uri)
    every = mlflow_client.search_runs([store.experiment_id], run_view_type=ViewType.ALL, max_results=1000)
    cells = {run.data.tags["cell"]: run for run in every if run.data.tags.get("lpvkit.kind") == "cell"}
    assert len(every) == len(CELLS) + 1 and sorted(cells) == sorted(CELLS), sorted(r.data.tags.get("cell", "?") for r in every)
    for cell, run in cells.items():
        assert run.info.run_id == recorded[cell]["run_id"] and run.info.status == "FINISHED"
        assert run.info.lifecycle_stage == "active" and run.data.tags["mlflow.parentRunId"] == store.sweep_run_id
    logged = mlflow_client.search_logged_models([store.experiment_id])
    assert sorted(m.source_run_id for m in logged) == (sorted(r.info.run_id for r in cells.values()) if models else [])
    assert all(str(m.status) in ("READY", "LoggedModelStatus.READY") for m in logged)
    rows = dataset_rows(database, store.experiment_id)
    expected = sorted((name, table["sha256"][:36]) for name, table in dataset["tables"].items())
    assert [(name, digest) for _, name, digest in rows] == expected  # each table once
    uuids = sorted(uuid for uuid, _, _ in rows)
    assert run_inputs(database, store.sweep_run_id) == uuids  # written by the one dataset writer
    for run in cells.values():
        assert run_inputs(database, run.info.run_id) == uuids
    assert mlflow_client.search_runs(["0"], run_view_type=ViewType.ALL) == []


def test_eight_cells_logging_at_once_on_a_fresh_sqlite_store(smoke, tmp_path):
    env = {**env_without_uri(), "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}"}
    folders, prepared = [tmp_path / f"round-{k}" for k in range(SQLITE_ROUNDS)], []
    for folder in folders:  # each round its own new store, every one ready before the first round starts
        folder.mkdir()
        prepared.append(prepare(f"sqlite:///{folder / 'mlflow.db'}", folder, smoke, "race"))
    for folder, (store, dataset), recorded in zip(folders, prepared, race(folders, smoke, env, models=True), strict=True):
        check_round(store, dataset, recorded, folder / "mlflow.db", models=True)


def test_eight_cells_logging_at_once_to_a_real_mlflow_server(smoke, tmp_path):
    server = tmp_path / "server"
    server.mkdir()
    database = server / "server.db"
    arguments = ["server", "--backend-store-uri", f"sqlite:///{database}", "--artifacts-destination", str(server / "artifacts")]
    with serving(arguments, server / "server.log") as base:
        env = {**env_without_uri(), ENV_URI: base, "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}"}
        folders, prepared = [tmp_path / f"round-{k}" for k in range(SERVER_ROUNDS)], []
        for k, folder in enumerate(folders):  # each round its own new experiment on the one server
            folder.mkdir()
            prepared.append(prepare(base, folder, smoke, f"race-{k}"))
        for (store, dataset), recorded in zip(prepared, race(folders, smoke, env, models=False), strict=True):
            check_round(store, dataset, recorded, database, models=False)

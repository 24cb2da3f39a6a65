"""MLflow tracking (lpvkit.tracking) on a real sqlite store: init, cell runs and their replacement, models, compare.

The cells are the shared smoke workflow's (read-only); every test logs into a store of its own module
and, where it needs isolation, under a sweep run (parent run) of its own.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

import lpvkit
from lpvkit.reduction import load_model
from lpvkit.io import read_json
from lpvkit.evaluation.summary import cell_row, summary_rows, to_csv
from lpvkit.reduction.dnn.scheduling_map import DNNSchedulingMap
from lpvkit.tracking.batch import log_stale_cells
from lpvkit.tracking.cell import active_cell_runs, log_cell
from lpvkit.tracking.compare import INTEGER_COLUMNS, comparison
from lpvkit.tracking.dataset import dataset_record
from lpvkit.tracking.models import input_columns
from lpvkit.tracking.record import CURVES, KEY_METRICS, metric_name, place, read_cell
from lpvkit.tracking.review import EXPERIMENT_KIND_TAG, KEY_COLUMNS, REVIEW_VIEW, SHARED_VIEW_PREFIX, model_name
from lpvkit.tracking.settings import cell_settings
from lpvkit.tracking.store import (
    ENV_URI,
    StoreInfo,
    absolute_uri,
    artifact_location,
    client,
    fluent_uri,
    init_store,
    resolve_tracking_uri,
    sweep_runs,
)

PCA_CELL, LS_CELL, DNN_CELL = "pca/minmax/n3", "pca-ls/std/n1", "dnn/minmax/n3"
CELLS = (PCA_CELL, LS_CELL, DNN_CELL)


@pytest.fixture(scope="module")
def smoke(smoke_run):
    """(results folder, workflow config) of the shared smoke run."""
    results, configfile = smoke_run
    return results, yaml.safe_load(Path(configfile).read_text())


@pytest.fixture(scope="module")
def dataset(smoke):
    results, _ = smoke
    return dataset_record({"pi_train": results / "data" / "pi_train.parquet", "pi_validation": results / "data" / "pi_validation.parquet"})


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> StoreInfo:
    """A fresh sqlite store with the experiment "tests" and the sweep run "main"."""
    root = tmp_path_factory.mktemp("mlflow")
    uri = f"sqlite:///{root / 'mlflow.db'}"
    return init_store(uri, "tests", "main", artifact_location(uri, None, root))


def other_sweep(store: StoreInfo, name: str) -> StoreInfo:
    """The same experiment with a sweep run of its own (cell runs are replaced per sweep run)."""
    return init_store(store.tracking_uri, store.experiment_name, name, None)


def settings_of(config: dict, cell: str) -> dict:
    method, _, n = cell.split("/")
    return cell_settings(config, method, int(n[1:]) in config["evaluation"]["flight_n"])


def log(store: StoreInfo, smoke, dataset, cell: str, pi_validation: Path | None = None):
    """Log a smoke cell with its settings, data-set digest and model (input example from the validation Π)."""
    results, config = smoke
    pi_validation = pi_validation or results / "data" / "pi_validation.parquet"
    return log_cell(store, results / "sweep" / cell, settings_of(config, cell), dataset, pi_validation)


@pytest.fixture(scope="module")
def logged(store, smoke, dataset):
    """The three cells logged once under the "main" sweep run: cell → CellRun."""
    return {cell: log(store, smoke, dataset, cell) for cell in CELLS}


@pytest.fixture(scope="module")
def validation_rows(smoke):
    """The first 500 [x u] rows of the smoke validation Π table, as a DataFrame."""
    results, _ = smoke
    table = pq.read_table(results / "data" / "pi_validation.parquet", columns=input_columns("gprv"))
    return table.slice(0, 500).to_pandas()


def test_tracking_uri_env_wins_then_config_then_results_default(monkeypatch, tmp_path):
    monkeypatch.delenv(ENV_URI, raising=False)
    assert resolve_tracking_uri(None, "results") == "sqlite:///results/mlflow.db"
    assert resolve_tracking_uri("http://host:5000", "results") == "http://host:5000"
    monkeypatch.setenv(ENV_URI, "sqlite:////shared/mlflow.db")
    assert resolve_tracking_uri("http://host:5000", "results") == "sqlite:////shared/mlflow.db"
    monkeypatch.chdir(tmp_path)
    assert absolute_uri("sqlite:///results/mlflow.db") == f"sqlite:///{tmp_path / 'results' / 'mlflow.db'}"
    assert artifact_location("sqlite:///r/mlflow.db", None, "r") == (tmp_path / "r" / "mlartifacts").as_uri()
    assert artifact_location("http://host:5000", None, "r") is None  # the server's artifact root
    assert artifact_location("http://host:5000", "s3://bucket/lpvkit", "r") == "s3://bucket/lpvkit"


def test_a_new_sqlite_store_is_a_copy_of_an_empty_one_and_what_mlflow_builds_itself(tmp_path, monkeypatch):
    """client() seeds a new local store from an empty one built once per MLflow version (its migrations take
    1.5 s): the same schema and version as a store MLflow builds, the Default experiment (id 0) in the store's
    own artifact root, the next experiment id 1; an existing store is never replaced."""
    import sqlite3

    import mlflow

    from lpvkit.tracking.retry import RetryingClient
    from lpvkit.tracking.store import empty_store, seed_sqlite_store, sqlite_file

    monkeypatch.setenv("LPVKIT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)  # MLflow's default artifact root of a sqlite store: ./mlruns

    def schema(database: Path):
        """Tables, indexes and every table's columns, and the schema version. (Not the CREATE text: MLflow's
        own builds order a table's constraints by the process's hash seed.)"""
        with sqlite3.connect(database) as connection:
            objects = connection.execute("SELECT type, name FROM sqlite_master ORDER BY type, name").fetchall()
            columns = {name: connection.execute(f"PRAGMA table_info('{name}')").fetchall() for kind, name in objects if kind == "table"}
            version = connection.execute("SELECT version_num FROM alembic_version").fetchall()
        return objects, columns, version

    built, seeded = tmp_path / "built" / "mlflow.db", tmp_path / "seeded" / "mlflow.db"
    built.parent.mkdir()
    by_mlflow = RetryingClient(f"sqlite:///{built}")  # MLflow builds this one itself
    uri = f"sqlite:///{seeded}"
    assert sqlite_file(uri) == seeded and sqlite_file("http://host:5000") is None and sqlite_file("sqlite:///:memory:") is None
    mlflow_client = client(uri)
    template = empty_store()
    assert template.parent == tmp_path / "cache" and mlflow.__version__ in template.name
    assert schema(seeded) == schema(built) == schema(template)
    default, expected = mlflow_client.get_experiment("0"), by_mlflow.get_experiment("0")
    assert (default.name, default.artifact_location, default.lifecycle_stage) == (
        expected.name, expected.artifact_location, expected.lifecycle_stage) == ("Default", str(tmp_path / "mlruns" / "0"), "active")
    assert mlflow_client.create_experiment("next") == by_mlflow.create_experiment("next") == "1"
    with sqlite3.connect(template) as connection:
        assert connection.execute("SELECT COUNT(*) FROM experiments").fetchone() == (0,)  # the copy changed, not it

    before = seeded.read_bytes()
    seed_sqlite_store(uri)  # a store that exists is left as it is
    assert seeded.read_bytes() == before and mlflow_client.get_experiment_by_name("next").experiment_id == "1"
    assert not list(seeded.parent.glob(".*.seed"))


def test_init_store_is_idempotent(store, tmp_path, monkeypatch):
    again = init_store(store.tracking_uri, "tests", "main", None)
    assert again == store
    mlflow_client = client(store.tracking_uri)
    assert [r.info.run_id for r in sweep_runs(mlflow_client, store.experiment_id, "main")] == [store.sweep_run_id]
    parent = mlflow_client.get_run(store.sweep_run_id)
    assert parent.info.status == "FINISHED" and parent.data.tags["lpvkit.kind"] == "sweep"
    assert store.artifact_location == (Path(store.tracking_uri[len("sqlite:///"):]).parent / "mlartifacts").as_uri()
    store.write(tmp_path / "experiment.json")
    monkeypatch.delenv(ENV_URI, raising=False)
    assert StoreInfo.read(tmp_path / "experiment.json") == store
    monkeypatch.setenv(ENV_URI, "http://elsewhere:5000")
    with pytest.raises(ValueError, match="rerun track-init"):
        StoreInfo.read(tmp_path / "experiment.json")


def test_cell_settings_hold_what_shapes_the_cell(smoke):
    _, config = smoke
    pca = cell_settings(config, "pca", flown=False)
    assert set(pca) == {"system", "seed", "embedding", "simulation", "dataset", "sweep"}
    assert pca["sweep"] == {"regions": config["sweep"]["regions"], "vertices": config["sweep"]["vertices"]}
    dnn = cell_settings(config, "dnn-fast", flown=True)
    assert dnn["dnn"] == config["dnn"] and "figure_formats" not in dnn["evaluation"]
    assert dnn["evaluation"]["flight_descent"] == config["evaluation"]["flight_descent"]


def test_record_keeps_the_summary_columns_and_every_error_measure(smoke, dataset):
    results, config = smoke
    directory = results / "sweep" / PCA_CELL
    record = read_cell(directory, settings_of(config, PCA_CELL), dataset)
    row = cell_row(directory)
    for column, value in row.items():
        if isinstance(value, str):
            assert record.tags[column] == value
        elif value is not None:
            assert record.metrics[column] == value
    assert {c for c, v in row.items() if isinstance(v, int)} == set(INTEGER_COLUMNS)  # compare turns these back to int
    metrics = read_json(directory / "metrics.json")
    assert metric_name("A[6,10]") == "A_6_10"
    in_metrics = {f"e_pi_{label}": metrics[f"e_pi_{label}"] for label in ("raw", "std", "minmax")}  # e_Π in every normalization's metric
    assert record.tables["e_pi_entries"] == {"entry": metrics["entries"], "e_pi": metrics["e_pi"], **in_metrics}
    assert record.tables["e_xdot_states"] == {"state": metrics["states"], "e_xdot": metrics["e_xdot"]}
    assert not [k for k in record.metrics if k.startswith(("e_pi/", "e_xdot/"))]  # tables, not 81 single-bar charts
    assert record.curves["spectrum/singular_value"] == read_json(directory / "cell.json")["singular_values"]
    assert record.params["config.seed"] == str(config["seed"]) and record.params["code_version"] == lpvkit.__version__
    assert record.tags["dataset_hash"] == dataset["hash"] and len(record.datasets) == 2
    assert {p.name for p in record.artifacts} >= {"model.npz", "model.mat", "cell.json", "metrics.json", "flight.json", "regions.json"}


def test_dnn_record_has_per_epoch_curves_and_protocol_params(smoke):
    results, _ = smoke
    record = read_cell(results / "sweep" / DNN_CELL)
    training = read_json(results / "sweep" / DNN_CELL / "training.json")
    for name, values in training["history"].items():
        assert record.curves[CURVES.get(name, f"training/{name}")] == values
    assert {"loss/train", "loss/validation"} <= set(record.curves)
    assert record.metrics["loss/final_validation"] == training["final"]["validation_loss"]
    assert record.params["dnn.protocol.epochs"] == str(training["protocol"]["epochs"])
    assert record.params["dnn.seed"] == str(training["seed"])
    assert "training.json" in {p.name for p in record.artifacts}


def test_logged_run_holds_tags_params_metrics_curves_artifacts(store, logged, smoke):
    results, _ = smoke
    mlflow_client = client(store.tracking_uri)
    for cell, cell_run in logged.items():
        run = mlflow_client.get_run(cell_run.run_id)
        method, norm, n = cell.split("/")
        assert run.info.status == "FINISHED" and run.info.experiment_id == store.experiment_id
        assert {k: run.data.tags[k] for k in ("cell", "method", "norm", "n", "lpvkit.kind", "mlflow.parentRunId")} == \
               {"cell": cell, "method": method, "norm": norm, "n": n[1:], "lpvkit.kind": "cell", "mlflow.parentRunId": store.sweep_run_id}
        metrics = read_json(results / "sweep" / cell / "metrics.json")
        assert run.data.metrics["max_e_xdot"] == metrics["max_e_xdot"]
        assert run.data.params["n_train"] == str(read_json(results / "sweep" / cell / "cell.json")["n_train"])
        artifacts = {a.path for a in mlflow_client.list_artifacts(cell_run.run_id)}
        assert {"model.npz", "model.mat", "metrics.json", "cell.json", "regions.json", "regions.npz", "regions.mat"} <= artifacts
        assert ("training.json" in artifacts) == method.startswith("dnn")
        assert len(run.inputs.dataset_inputs) == 2
    history = mlflow_client.get_metric_history(logged[DNN_CELL].run_id, "loss/train")
    training = read_json(results / "sweep" / DNN_CELL / "training.json")
    assert [m.value for m in sorted(history, key=lambda m: m.step)] == training["history"]["train_loss"]
    assert [m.step for m in sorted(history, key=lambda m: m.step)] == list(range(1, len(history) + 1))


def test_logging_a_cell_again_replaces_its_run(store, smoke, dataset, monkeypatch):
    monkeypatch.delenv(ENV_URI, raising=False)
    sweep = other_sweep(store, "twice")
    first = log(sweep, smoke, dataset, LS_CELL)
    second = log(sweep, smoke, dataset, LS_CELL)
    assert ENV_URI not in os.environ  # mlflow.set_tracking_uri sets it; logging puts the environment back
    assert second.replaced_runs == [first.run_id]
    mlflow_client = client(store.tracking_uri)
    assert [r.info.run_id for r in active_cell_runs(mlflow_client, sweep, LS_CELL)] == [second.run_id]
    assert mlflow_client.get_run(first.run_id).info.lifecycle_stage == "deleted"
    models = mlflow_client.search_logged_models([store.experiment_id], filter_string=f"source_run_id = '{first.run_id}'")
    assert list(models) == []


def test_a_failed_logging_leaves_no_run_and_keeps_the_previous_one(store, smoke, dataset, tmp_path):
    from mlflow.entities import ViewType

    sweep = other_sweep(store, "failing")
    good = log(sweep, smoke, dataset, PCA_CELL)
    with pytest.raises(FileNotFoundError):
        log(sweep, smoke, dataset, PCA_CELL, pi_validation=tmp_path / "missing.parquet")
    mlflow_client = client(store.tracking_uri)
    assert [r.info.run_id for r in active_cell_runs(mlflow_client, sweep, PCA_CELL)] == [good.run_id]
    deleted = mlflow_client.search_runs([store.experiment_id], f"tags.cell = '{PCA_CELL}' and tags.`mlflow.parentRunId` = "
                                        f"'{sweep.sweep_run_id}'", run_view_type=ViewType.DELETED_ONLY)
    assert [r.info.status for r in deleted] == ["FAILED"]


def track_cell_command(experiment_json: Path, results: Path, cell: str, output: Path) -> list[str]:
    """`lpvkit track-cell` of a smoke cell with its model (what the workflow runs, without settings)."""
    return [sys.executable, "-m", "lpvkit.cli", "track-cell", "--store", str(experiment_json), "--cell", str(results / "sweep" / cell),
            "--pi-validation", str(results / "data" / "pi_validation.parquet"), "--output", str(output)]


def finish(job: subprocess.Popen, timeout: float) -> str:
    """The job's output once it ends; killed on the timeout, so that it is not left writing to the store the next test shares."""
    try:
        return job.communicate(timeout=timeout)[0]
    except subprocess.TimeoutExpired:
        job.kill()
        job.communicate()
        raise


def test_a_terminated_logging_job_leaves_only_the_previous_run(store, smoke, dataset, tmp_path):
    from mlflow.entities import ViewType

    results, _ = smoke
    sweep = other_sweep(store, "terminated")
    good = log(sweep, smoke, dataset, PCA_CELL)
    sweep.write(tmp_path / "experiment.json")
    env = {k: v for k, v in os.environ.items() if k != ENV_URI}
    job = subprocess.Popen(track_cell_command(tmp_path / "experiment.json", results, PCA_CELL, tmp_path / "run.json"), env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    mlflow_client = client(store.tracking_uri)
    deadline = time.monotonic() + 120
    while not [r for r in active_cell_runs(mlflow_client, sweep, PCA_CELL) if r.info.status == "RUNNING"]:
        assert job.poll() is None, "the logging job ended before its run was seen RUNNING"
        assert time.monotonic() < deadline
        time.sleep(0.05)
    job.send_signal(signal.SIGTERM)
    output = finish(job, timeout=60)
    assert job.returncode == 128 + signal.SIGTERM, output
    assert not (tmp_path / "run.json").exists()
    active = active_cell_runs(mlflow_client, sweep, PCA_CELL)
    deleted = mlflow_client.search_runs([store.experiment_id], f"tags.cell = '{PCA_CELL}' and tags.`mlflow.parentRunId` = "
                                        f"'{sweep.sweep_run_id}'", run_view_type=ViewType.DELETED_ONLY)
    assert len(active) == 1 and len(deleted) == 1
    if active[0].info.run_id == good.run_id:  # interrupted while logging: the new run is dropped
        assert deleted[0].info.status == "FAILED"
    else:  # the signal landed where Python ignores exceptions (a destructor): the new run finished first
        assert active[0].info.status == "FINISHED" and deleted[0].info.run_id == good.run_id


def test_two_processes_logging_two_cells_at_once_lose_nothing(store, smoke, tmp_path):
    results, _ = smoke
    sweep = other_sweep(store, "concurrent")
    sweep.write(tmp_path / "experiment.json")
    env = {k: v for k, v in os.environ.items() if k != ENV_URI}
    jobs = {cell: subprocess.Popen(track_cell_command(tmp_path / "experiment.json", results, cell, tmp_path / f"{k}.json"),
                                   env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            for k, cell in enumerate((PCA_CELL, LS_CELL))}
    for cell, job in jobs.items():
        output = finish(job, timeout=300)
        assert job.returncode == 0, output
    mlflow_client = client(store.tracking_uri)
    for k, cell in enumerate(jobs):
        recorded = read_json(tmp_path / f"{k}.json")
        assert [r.info.run_id for r in active_cell_runs(mlflow_client, sweep, cell)] == [recorded["run_id"]]
        assert mlflow_client.get_run(recorded["run_id"]).data.metrics["max_e_pi"] == cell_row(results / "sweep" / cell)["max_e_pi"]
    assert mlflow_client.search_runs(["0"]) == []  # nothing went to the Default experiment


def test_track_cells_logs_only_the_cells_whose_run_is_missing_or_out_of_date(store, smoke, dataset, tmp_path, monkeypatch):
    results, config = smoke
    sweep, cells = other_sweep(store, "batch"), [PCA_CELL, LS_CELL]
    folders = [shutil.copytree(results / "sweep" / cell, tmp_path / "sweep" / cell, ignore=shutil.ignore_patterns("mlflow_run.json"))
               for cell in cells]
    settings = {cell: settings_of(config, cell) for cell in cells}
    mlflow_client = client(store.tracking_uri)

    def batch() -> tuple[list[str], dict[str, str]]:
        """Run the batch; the cells it logged, and cell → its one active run (fails on a cell with two)."""
        result = log_stale_cells(sweep, folders, settings, dataset, results / "data" / "pi_validation.parquet")
        active = {cell: [r.info.run_id for r in active_cell_runs(mlflow_client, sweep, cell)] for cell in cells}
        assert active == {cell: [result.runs[cell]] for cell in cells}
        assert {cell: read_json(f / "mlflow_run.json")["run_id"] for cell, f in zip(cells, folders)} == result.runs
        assert sorted([r.cell for r in result.logged] + result.kept) == sorted(cells)
        return [r.cell for r in result.logged], result.runs

    assert batch()[0] == cells  # no run yet: every cell
    logged, runs = batch()
    assert logged == []  # nothing changed: no cell
    (folders[0] / "metrics.json").write_text((folders[0] / "metrics.json").read_text() + "\n")  # other bytes
    assert batch()[0] == [PCA_CELL]
    settings[LS_CELL] = {**settings[LS_CELL], "seed": settings[LS_CELL]["seed"] + 1}
    logged, runs = batch()
    assert logged == [LS_CELL]
    assert mlflow_client.get_run(runs[LS_CELL]).data.params["config.seed"] == str(settings[LS_CELL]["seed"])
    mlflow_client.delete_run(runs[PCA_CELL])  # e.g. in the UI
    assert batch()[0] == [PCA_CELL]
    monkeypatch.setattr("lpvkit.provenance.code_digest", lambda module: "other tracking code")
    assert batch()[0] == cells


def test_compare_rebuilds_the_summary_table(store, logged, smoke):
    results, _ = smoke
    rows = summary_rows(results / "sweep" / cell for cell in logged)
    assert comparison(store, "csv") == to_csv(rows)
    table = comparison(store, "table", ["max_e_xdot", "flight_status"]).splitlines()
    assert table[0].split() == ["method", "normalization", "n", "max_e_xdot", "flight_status"]
    for line, row in zip(table[1:], rows, strict=True):
        method, norm, n, max_e_xdot, *status = line.split()
        assert (method, norm, int(n), status) == (row["method"], row["normalization"], row["n"], [row["flight_status"]] if row["flight_status"] else [])
        assert float(max_e_xdot) == pytest.approx(row["max_e_xdot"], rel=1e-3)
    with pytest.raises(ValueError, match="unknown columns"):
        comparison(store, "table", ["no_such_column"])


def test_compare_lists_a_summary_column_that_is_empty_in_every_cell(smoke, dataset, tmp_path):
    """summary.csv has a column for every controller figure; one that is None in every cell is logged as no metric,
    and compare still lists it (the run's summary-columns tag), empty, as summary.csv does."""
    results, config = smoke
    folder = tmp_path / "sweep" / PCA_CELL
    shutil.copytree(results / "sweep" / PCA_CELL, folder)
    (folder / "controller.json").write_text(json.dumps({"boxes": {"hypercube": {
        "max_decay_rate": 0.1, "cost_bound_over_lqr": 2.0, "step": {"settling_time_s": None, "saturation_fraction": 0.0}}}}))
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    alone = init_store(uri, "empty-column", "main", artifact_location(uri, None, tmp_path))
    log_cell(alone, folder, settings_of(config, PCA_CELL), dataset, results / "data" / "pi_validation.parquet")
    csv = comparison(alone, "csv")
    assert csv == to_csv(summary_rows([folder]))
    assert "control_settling_s_hypercube" in csv.splitlines()[0].split(",")


def test_pyfunc_model_of_a_pca_cell_predicts_theta_hat(store, logged, smoke, validation_rows):
    import mlflow.pyfunc

    results, _ = smoke
    model = lpvkit.load_model(results / "sweep" / PCA_CELL)
    expected = model.schedule(validation_rows.iloc[:, :12].to_numpy(), validation_rows.iloc[:, 12:].to_numpy())
    assert logged[PCA_CELL].model_flavor == "pyfunc"
    with fluent_uri(store.tracking_uri):  # models:/ URIs resolve through the fluent tracking URI
        predicted = mlflow.pyfunc.load_model(logged[PCA_CELL].model_uri).predict(validation_rows)
    np.testing.assert_allclose(predicted, expected, rtol=0, atol=1e-12)


def test_pytorch_model_of_a_dnn_cell_equals_the_numpy_map(store, logged, smoke, validation_rows):
    import mlflow.pyfunc
    import mlflow.pytorch
    import torch

    results, _ = smoke
    model = load_model(results / "sweep" / DNN_CELL)
    rows = np.array(validation_rows, dtype=np.float64)  # writable: torch warns on read-only arrays
    expected = model.schedule(rows[:, :12], rows[:, 12:])
    assert logged[DNN_CELL].model_flavor == "pytorch"
    with fluent_uri(store.tracking_uri), torch.no_grad():
        theta = mlflow.pytorch.load_model(logged[DNN_CELL].model_uri)(torch.from_numpy(rows)).numpy()
        predicted = mlflow.pyfunc.load_model(logged[DNN_CELL].model_uri).predict(rows)
    np.testing.assert_allclose(theta, expected, rtol=0, atol=1e-6)
    np.testing.assert_allclose(predicted, expected, rtol=0, atol=1e-6)


@pytest.mark.parametrize("angles", [(3, 4, 5), ()])
def test_torch_encoder_equals_dnn_scheduling_map(angles):
    import torch

    from lpvkit.tracking.encoder import SchedulingEncoder, check_encoder

    rng = np.random.default_rng(7)
    n_inputs, widths, n = 14, (16, 8), 3
    features = n_inputs + len(angles)
    sizes = (features, *widths)
    smap = DNNSchedulingMap(angles, rng.normal(size=features), rng.uniform(0.5, 2.0, features),
                            [rng.normal(size=pair) for pair in pairwise(sizes)], [rng.normal(size=b) for b in widths],
                            rng.normal(size=(widths[-1], n)), rng.normal(size=n), rng.normal(size=(features, n)), n_inputs)
    rows = rng.normal(size=(200, n_inputs))
    module = SchedulingEncoder(smap)
    assert check_encoder(module, smap, rows) < 1e-12
    with torch.no_grad():
        module.out_bias += 1e-3
    with pytest.raises(ValueError, match="differs from the NumPy DNN map"):
        check_encoder(module, smap, rows)


@pytest.mark.parametrize("angles", [(3, 4, 5), (), (0, 1)])
def test_the_torch_encoder_exports_and_reloads_with_the_maps_values(angles, tmp_path):
    """torch.export saves the encoder (what mlflow.pytorch.log_model does) and the reloaded program gives the map's θ̂,
    also when no column precedes the first angle (the arm's q1, q2: an empty leading part once broke the save)."""
    import torch

    from lpvkit.tracking.encoder import SchedulingEncoder, encoder_output

    rng = np.random.default_rng(3)
    n_inputs, widths, n = 6, (8,), 2
    features = n_inputs + len(angles)
    smap = DNNSchedulingMap(angles, rng.normal(size=features), rng.uniform(0.5, 2.0, features),
                            [rng.normal(size=pair) for pair in pairwise((features, *widths))], [rng.normal(size=b) for b in widths],
                            rng.normal(size=(widths[-1], n)), rng.normal(size=n), rng.normal(size=(features, n)), n_inputs)
    rows = rng.normal(size=(50, n_inputs))
    module = SchedulingEncoder(smap).eval()
    path = tmp_path / "encoder.pt2"
    torch.export.save(torch.export.export(module, (torch.from_numpy(rows),)), path)
    reloaded = torch.export.load(path).module()
    expected = smap.encode(smap.normalized_features(rows))  # the NumPy map
    np.testing.assert_allclose(encoder_output(reloaded, rows), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(encoder_output(module, rows), encoder_output(reloaded, rows), rtol=0, atol=0)


def test_metric_names_put_the_key_metrics_first_and_keep_the_summary_columns(smoke):
    results, _ = smoke
    directory = results / "sweep" / PCA_CELL
    record, row = read_cell(directory), cell_row(directory)
    for key, column in KEY_METRICS.items():
        assert record.metrics[key] == row[column]
    trims = [v for c, v in row.items() if c.startswith("trim_") and c.endswith("_residual_m_s2") and "_exact_" not in c]
    assert len(trims) >= 1 and record.metrics["key/trim_residual_m_s2"] == max(trims)
    assert set(KEY_COLUMNS) <= set(record.metrics)
    # the UI sorts sections by name and puts the names without '/' last: key/ comes first
    sections = sorted({k.split("/")[0] for k in record.metrics if "/" in k})
    assert sections[0] == "key" and set(sections) <= {"key", "loss", "open_loop", "spectrum", "stability", "timing", "training", "other"}
    assert {k for k in record.metrics if "/" not in k} == {c for c, v in row.items() if isinstance(v, (int, float))}
    assert place("dynamics/trims/trim_500m/max_real_eig") == "stability/trims/trim_500m/max_real_eig"
    assert place("final/validation_loss") == "loss/final_validation" and place("training/initial/val_loss") == "loss/initial_validation"
    assert place("flight_state_rms/r_x") == "open_loop/state_rms/r_x" and place("max_e_pi", ["max_e_pi"]) == "max_e_pi"


def test_cell_run_is_described_named_and_has_its_commit(store, logged, smoke):
    import subprocess

    mlflow_client = client(store.tracking_uri)
    commit = subprocess.run(["git", "-C", str(Path(lpvkit.__file__).parent), "rev-parse", "HEAD"], capture_output=True,
                            text=True, check=True).stdout.strip()
    for cell, cell_run in logged.items():
        run = mlflow_client.get_run(cell_run.run_id)
        assert run.info.run_name == cell
        note = run.data.tags["mlflow.note.content"]
        assert note.startswith(f"**{cell}**") and f"{run.data.metrics['key/max_e_xdot']:.4g}" in note
        assert run.data.tags["mlflow.source.git.commit"] == commit and run.data.tags["mlflow.source.type"] == "LOCAL"
        assert run.data.tags["lpvkit.git.dirty"] in ("true", "false")
        tables = {a.path for a in mlflow_client.list_artifacts(cell_run.run_id, "tables")}
        assert tables == {"tables/e_pi_entries.json", "tables/e_xdot_states.json"}
        entries = read_json(mlflow_client.download_artifacts(cell_run.run_id, "tables/e_pi_entries.json"))
        assert entries["columns"] == ["entry", "e_pi", "e_pi_raw", "e_pi_std", "e_pi_minmax"] and len(entries["data"]) == len(read_json(
            smoke[0] / "sweep" / cell / "metrics.json")["entries"])
        models = list(mlflow_client.search_logged_models([store.experiment_id], filter_string=f"source_run_id = '{cell_run.run_id}'"))
        assert [m.name for m in models] == [model_name(cell)] == [cell.replace("/", "-")]
        # the model's metrics are the run's scalar metrics (step 0), as MLflow links them when a model is logged
        scalars = read_cell(smoke[0] / "sweep" / cell).metrics
        linked = {m.key: m for m in models[0].metrics}
        assert set(linked) == set(scalars) and {(m.step, m.run_id) for m in linked.values()} == {(0, cell_run.run_id)}
        assert all(linked[key].value == value for key, value in scalars.items() if np.isfinite(value))


def test_experiment_opens_on_runs_with_a_review_view(store, logged):
    import json

    assert init_store(store.tracking_uri, "tests", "main", None) == store  # the view follows the sweep initialised last
    experiment = client(store.tracking_uri).get_experiment(store.experiment_id)
    assert experiment.tags[EXPERIMENT_KIND_TAG] == "custom_model_development"
    view = json.loads(experiment.tags[SHARED_VIEW_PREFIX + REVIEW_VIEW])
    assert store.sweep_run_id in view["searchFilter"] and view["orderByKey"] == "metrics.`key/rms_e_xdot`"
    assert {f"metrics.`{k}`" for k in KEY_COLUMNS} <= set(view["selectedColumns"])
    assert {c["type"] for c in view["compareRunCharts"]} == {"SCATTER", "PARALLEL", "LINE"}
    note = experiment.tags["mlflow.note.content"]
    assert f"#/experiments/{store.experiment_id}/runs?workflowType=machine_learning&viewStateShareKey={REVIEW_VIEW}" in note and "compareRunsMode=CHART" in note
    # the view's filter finds exactly the cell runs of the sweep
    found = client(store.tracking_uri).search_runs([store.experiment_id], view["searchFilter"], max_results=1000)
    assert {r.data.tags["cell"] for r in found} == set(logged)


def test_a_table_logged_again_is_replaced_not_appended(tmp_path):
    import json

    import pandas as pd

    from lpvkit.tracking.review import LOGGED_ARTIFACTS_TAG, log_table

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    store = init_store(uri, "tables", "main", artifact_location(uri, None, tmp_path))
    mlflow_client = client(uri)
    frame = pd.DataFrame({"entry": ["A_6_0", "A_1_6"], "e_pi": [0.125, 1e-7 / 3]})
    for _ in range(2):
        log_table(mlflow_client, store.sweep_run_id, frame, "summary/summary_table.json")
    path = mlflow_client.download_artifacts(store.sweep_run_id, "summary/summary_table.json", str(tmp_path))
    assert read_json(path) == {"columns": ["entry", "e_pi"], "data": [["A_6_0", 0.125], ["A_1_6", 1e-7 / 3]]}  # 2 rows, exact
    loaded = pd.read_json(path, orient="split")  # how MLflow (load_table, the UI's table view) reads it
    assert loaded.to_dict("list") == frame.to_dict("list")
    tags = mlflow_client.get_run(store.sweep_run_id).data.tags
    assert json.loads(tags[LOGGED_ARTIFACTS_TAG]) == [{"path": "summary/summary_table.json", "type": "table"}]


def test_every_method_is_described_from_its_one_source():
    """A cell run's description names what its method is: a PCA-family method's fit docstring (and route), a DNN
    preset's loss; no method falls back to the bare name."""
    from lpvkit.cells import methods
    from lpvkit.reduction.pca_methods import PCA_REGISTRY
    from lpvkit.tracking.review import cell_note, method_description

    for method in methods():
        text = method_description(method)
        assert "docs/reduction.md" not in text and not text.endswith("."), (method, text)
        if method in PCA_REGISTRY:
            first = PCA_REGISTRY[method].fit.__doc__.split()[1:4]  # the docstring's words after the first
            assert " ".join(first) in text and (("gravity-attitude" in text) == method.endswith("-ga")), (method, text)
    assert "ẋ loss" in method_description("dnn-fast-xdot") and "ẋ loss" not in method_description("dnn-fast")
    assert method_description("pca-td").startswith("touchdown-weighted PCA")
    note = cell_note("pca-tdk-ls/std/n10", "pca-tdk-ls", {"key/rms_e_xdot": 16.5}, {})
    assert note.startswith(f"**pca-tdk-ls/std/n10**: {method_description('pca-tdk-ls')}, std normalization, n_θ̂ = 10.")

"""The workflow's MLflow tracking on the smoke config: one run per cell, reruns, `lpvkit compare`, the UI.

The clean-run checks read the shared smoke run; the rerun check works on a copy of its results
(without the tracking outputs, so the copy gets a store of its own) and runs the workflow there, on
the PCA cells only.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from itertools import product
from pathlib import Path

import pytest
import yaml
from conftest import run_snakemake, smoke_config
from mlflow_server import BIN, entries, get, search_runs, serving

from lpvkit.io import read_json
from lpvkit.tracking.store import ENV_URI, StoreInfo, client

pytestmark = [pytest.mark.slow, pytest.mark.workflow]
TRACKING_OUTPUTS = ("mlflow.db", "mlartifacts", "mlflow", "mlflow_run.json")
RERUN_CELL = "pca/minmax/n2"


def sweep_cells(config: dict) -> list[str]:
    """Every cell name of the config's sweep."""
    sweep = config["sweep"]
    return [f"{m}/{k}/n{n}" for m, k, n in product(sweep["methods"], sweep["normalizations"], sweep["n"])]


def active_runs(store: StoreInfo) -> dict[str, str]:
    """cell → run id of every active cell run in the store's experiment; fails on a cell with two."""
    runs = client(store.tracking_uri).search_runs([store.experiment_id], "tags.`lpvkit.kind` = 'cell'", max_results=1000)
    cells = [r.data.tags["cell"] for r in runs]
    assert len(cells) == len(set(cells)), f"cells with more than one active run: {sorted(c for c in cells if cells.count(c) > 1)}"
    return {r.data.tags["cell"]: r.info.run_id for r in runs}


@pytest.fixture(scope="module")
def smoke(smoke_run):
    """(results, configfile, config, store) of the shared smoke run."""
    results, configfile = smoke_run
    return results, configfile, yaml.safe_load(Path(configfile).read_text()), StoreInfo.read(results / "mlflow" / "experiment.json")


def test_clean_run_has_one_run_per_cell_and_the_sweep_run(smoke):
    results, _, config, store = smoke
    cells = sweep_cells(config)
    assert store.experiment_name == config["mlflow"]["experiment"]
    assert store.tracking_uri == f"sqlite:///{results.resolve() / 'mlflow.db'}"
    mlflow_client = client(store.tracking_uri)
    runs = active_runs(store)
    assert sorted(runs) == sorted(cells)
    assert mlflow_client.search_runs(["0"]) == []  # nothing went to the Default experiment
    for cell in cells:
        recorded = read_json(results / "sweep" / cell / "mlflow_run.json")
        assert recorded["run_id"] == runs[cell] and recorded["experiment_id"] == store.experiment_id
        run = mlflow_client.get_run(runs[cell])
        assert run.info.status == "FINISHED" and run.data.tags["mlflow.parentRunId"] == store.sweep_run_id
        assert run.data.tags["cell"] == cell and run.data.tags["dataset_hash"] == read_json(results / "mlflow" / "dataset.json")["hash"]
        assert run.data.metrics["rms_e_pi"] == read_json(results / "sweep" / cell / "metrics.json")["rms_e_pi"]
        assert run.data.params["config.seed"] == str(config["seed"]) and "code_version" in run.data.params
        artifacts = {a.path for a in mlflow_client.list_artifacts(runs[cell])}
        assert {"model.npz", "model.mat", "cell.json", "metrics.json", "regions.json"} <= artifacts
        assert run.data.tags["lpvkit.model_uri"] == recorded["model_uri"]
    parent = mlflow_client.get_run(store.sweep_run_id)
    assert parent.data.tags["lpvkit.kind"] == "sweep" and parent.data.tags["lpvkit.cells"] == str(len(cells))
    tables = {name: table["sha256"][:36] for name, table in read_json(results / "mlflow" / "dataset.json")["tables"].items()}
    for run_id in (store.sweep_run_id, *runs.values()):  # rule mlflow_dataset created the rows; the cells link to them
        inputs = mlflow_client.get_run(run_id).inputs.dataset_inputs
        assert {d.dataset.name: d.dataset.digest for d in inputs} == tables and len(inputs) == len(tables)
    figures = {a.path for a in mlflow_client.list_artifacts(store.sweep_run_id, "figures")}
    assert figures == {f"figures/{p.name}" for p in (results / "figures").iterdir()}
    summary = Path(mlflow_client.download_artifacts(store.sweep_run_id, "summary/summary.csv"))
    assert summary.read_text() == (results / "summary.csv").read_text()


def test_lpvkit_compare_prints_the_summary_table(smoke):
    results, _, config, _ = smoke
    env = {k: v for k, v in os.environ.items() if k != ENV_URI}
    command = [str(BIN / "lpvkit"), "compare", "--store", str(results / "mlflow" / "experiment.json")]
    csv = subprocess.run([*command, "--format", "csv"], env=env, capture_output=True, text=True, check=True).stdout
    assert csv == (results / "summary.csv").read_text()
    assert len(csv.splitlines()) == 1 + len(sweep_cells(config))


def test_a_complete_run_has_nothing_to_do(smoke):
    _, configfile, _, _ = smoke
    result = run_snakemake(configfile, extra=("--dry-run",))
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Nothing to be done" in result.stdout + result.stderr


def test_mlflow_ui_serves_every_cell_run(smoke, tmp_path):
    _, _, config, store = smoke
    with serving(["ui", "--backend-store-uri", store.tracking_uri], tmp_path / "ui.log") as base:
        experiment = get(base, "experiments/get-by-name", experiment_name=config["mlflow"]["experiment"])["experiment"]
        assert experiment["experiment_id"] == store.experiment_id
        found = search_runs(base, store.experiment_id, "tags.`lpvkit.kind` = 'cell'")
        assert sorted(entries(run, "tags")["cell"] for run in found) == sorted(sweep_cells(config))


def file_times(folder: Path) -> dict[str, int]:
    """relative path → mtime (ns) of every file under a folder."""
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


def test_rerunning_one_cell_replaces_only_its_files_and_run(smoke, tmp_path):
    results, _, config, _ = smoke
    shutil.copytree(results, tmp_path / "results", ignore=shutil.ignore_patterns(*TRACKING_OUTPUTS))
    configfile = smoke_config(tmp_path, sweep={**config["sweep"], "methods": ["pca"]})  # fewer cells to log: faster
    cells = sweep_cells(yaml.safe_load(configfile.read_text()))
    first = run_snakemake(configfile)
    assert first.returncode == 0, first.stderr[-4000:]
    store = StoreInfo.read(tmp_path / "results" / "mlflow" / "experiment.json")
    assert store.tracking_uri == f"sqlite:///{tmp_path / 'results' / 'mlflow.db'}"
    sweep = tmp_path / "results" / "sweep"
    before_files, before_runs = file_times(sweep), active_runs(store)

    rerun = run_snakemake(configfile, extra=("-R", str(sweep / RERUN_CELL / "model.npz")))
    assert rerun.returncode == 0, rerun.stderr[-4000:]
    after_files, after_runs = file_times(sweep), active_runs(store)
    changed = {path for path, mtime in after_files.items() if before_files.get(path) != mtime}
    assert changed == {path for path in after_files if path.startswith(f"{RERUN_CELL}/")}  # every file of the cell, no other
    assert "mlflow_run.json" in {Path(p).name for p in changed}
    assert sorted(after_runs) == sorted(before_runs) == sorted(cells)
    assert {c for c in after_runs if after_runs[c] != before_runs[c]} == {RERUN_CELL}
    assert client(store.tracking_uri).get_run(before_runs[RERUN_CELL]).info.lifecycle_stage == "deleted"
    assert read_json(tmp_path / "results" / "mlflow" / "sweep.json")["cells"][RERUN_CELL] == after_runs[RERUN_CELL]

    again = run_snakemake(configfile)
    assert again.returncode == 0 and "Nothing to be done" in again.stdout + again.stderr


def test_sweep_run_holds_the_summary_table_and_the_error_figures(smoke):
    import pandas as pd

    results, _, _, store = smoke
    mlflow_client = client(store.tracking_uri)
    parent = mlflow_client.get_run(store.sweep_run_id)
    table = read_json(mlflow_client.download_artifacts(store.sweep_run_id, "summary/summary_table.json"))
    expected = pd.read_csv(results / "summary.csv")
    assert table["columns"] == list(expected.columns) and len(table["data"]) == len(expected)
    images = {a.path for a in mlflow_client.list_artifacts(store.sweep_run_id, "images")}
    assert any("errors_vs_n" in path for path in images), images
    assert parent.data.tags["mlflow.source.type"] == "LOCAL" and "viewStateShareKey=lpvkit-review" in parent.data.tags["mlflow.note.content"]
    experiment = mlflow_client.get_experiment(store.experiment_id)
    assert experiment.tags["mlflow.experimentKind"] == "custom_model_development"

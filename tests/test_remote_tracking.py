"""The workflow tracking to a real MLflow tracking server (loopback), checked through the server's REST API.

One `mlflow server` with a sqlite backend and `--artifacts-destination` in a temporary folder; the small
smoke sweep pca/dnn × minmax × n1, n2 (20 s flights at n2, no wind study: the sweep run's wind files are logged as
its figures are, which this checks) runs with MLFLOW_TRACKING_URI pointing at it. Then
the experiment on the server must hold exactly one FINISHED run per cell under the parent sweep run, with
their metrics, params, artifacts and logged models in the server's artifact folder, and the results
folder no store of its own. About 2 min on two cores shared with another test run (the server starts in ~8 s).
"""

from __future__ import annotations

import subprocess
from itertools import product

import pytest
import yaml
from conftest import ROOT, run_snakemake, smoke_config
from mlflow_server import (
    BIN,
    entries,
    env_without_uri,
    get,
    list_artifacts,
    request,
    search_runs,
    serving,
)

from lpvkit.configuration import load_config
from lpvkit.io import read_json
from lpvkit.tracking.store import ENV_URI
from lpvkit.tracking.sweep import SUMMARY_TABLE

pytestmark = [pytest.mark.slow, pytest.mark.workflow]
SWEEP = {"methods": ["pca", "dnn"], "normalizations": ["minmax"], "n": [1, 2], "regions": ["hypercube"], "vertices": False}
FLIGHT_N = [2]
# Flights of the first 20 s of the descent only: the flown cells' files are logged all the same.
EVALUATION = {"flight_n": FLIGHT_N, "flight_duration": 20.0, "flight_overrun": 0.0, "figure_formats": ["png"]}
CELLS = [f"{m}/{k}/n{n}" for m, k, n in product(SWEEP["methods"], SWEEP["normalizations"], SWEEP["n"])]
CELL_ARTIFACTS = {"cell.json", "metrics.json", "model.npz", "model.mat", "regions.json", "regions.npz", "regions.mat",
                  "tables"}  # tables/: the per-entry and per-state errors (mlflow.log_table)


@pytest.fixture(scope="module")
def remote(tmp_path_factory):
    """(server URL, server folder, results, config, experiment) after the sweep ran against the server."""
    root = tmp_path_factory.mktemp("remote")
    server_dir = root / "server"
    server_dir.mkdir()
    smoke = load_config(ROOT / "config" / "smoke.yaml")
    configfile = smoke_config(root, sweep=SWEEP, evaluation={**smoke["evaluation"], **EVALUATION},
                              wind_study={**smoke["wind_study"], "enabled": False})  # the cells' logging is what is checked
    config = yaml.safe_load(configfile.read_text())
    arguments = ["server", "--backend-store-uri", f"sqlite:///{server_dir / 'server.db'}",
                 "--artifacts-destination", str(server_dir / "artifacts")]
    with serving(arguments, server_dir / "server.log") as base:
        result = run_snakemake(configfile, env={ENV_URI: base})
        assert result.returncode == 0, result.stderr[-4000:]
        name = config["mlflow"]["experiment"]
        experiment = get(base, "experiments/get-by-name", experiment_name=name)["experiment"]
        yield base, server_dir, root / "results", config, experiment


def cell_runs(base: str, experiment_id: str) -> dict[str, dict]:
    """cell → its active run on the server; fails on a cell with two."""
    runs = search_runs(base, experiment_id, "tags.`lpvkit.kind` = 'cell'")
    cells = [entries(run, "tags")["cell"] for run in runs]
    assert len(cells) == len(set(cells)), f"cells with more than one active run: {sorted(c for c in cells if cells.count(c) > 1)}"
    return dict(zip(cells, runs, strict=True))


def test_the_server_holds_one_finished_run_per_cell_and_the_sweep_run(remote):
    base, _, results, config, experiment = remote
    store = read_json(results / "mlflow" / "experiment.json")
    assert store["tracking_uri"] == base and store["experiment_id"] == experiment["experiment_id"]
    assert experiment["artifact_location"] == f"mlflow-artifacts:/{experiment['experiment_id']}"
    every = search_runs(base, experiment["experiment_id"])
    runs = cell_runs(base, experiment["experiment_id"])
    assert sorted(runs) == sorted(CELLS) and len(every) == len(CELLS) + 1
    assert search_runs(base, "0") == []  # nothing went to the Default experiment
    assert search_runs(base, experiment["experiment_id"], view="DELETED_ONLY") == []  # one logging per cell, nothing replaced
    parent = get(base, "runs/get", run_id=store["sweep_run_id"])["run"]
    assert entries(parent, "tags")["lpvkit.kind"] == "sweep" and entries(parent, "tags")["lpvkit.cells"] == str(len(CELLS))
    dataset = read_json(results / "mlflow" / "dataset.json")
    dataset_hash, tables = dataset["hash"], {name: table["sha256"] for name, table in dataset["tables"].items()}
    for cell, run in runs.items():
        recorded, tags = read_json(results / "sweep" / cell / "mlflow_run.json"), entries(run, "tags")
        assert recorded["run_id"] == run["info"]["run_id"] and recorded["tracking_uri"] == base
        assert run["info"]["status"] == "FINISHED" and tags["mlflow.parentRunId"] == store["sweep_run_id"]
        assert tags["dataset_hash"] == dataset_hash and tags["lpvkit.model_uri"] == recorded["model_uri"]
        metrics, params = entries(run, "metrics"), entries(run, "params")
        assert metrics["rms_e_pi"] == read_json(results / "sweep" / cell / "metrics.json")["rms_e_pi"]
        assert params["config.seed"] == str(config["seed"]) and params["method"] == cell.split("/")[0]
        inputs = {d["dataset"]["name"]: d["dataset"]["digest"] for d in run["inputs"]["dataset_inputs"]}
        assert inputs.keys() == tables.keys() and all(tables[name].startswith(inputs[name]) for name in inputs)


def test_artifacts_and_models_went_to_the_servers_artifact_folder(remote):
    base, server_dir, results, _, experiment = remote
    experiment_id = experiment["experiment_id"]
    runs = cell_runs(base, experiment_id)
    for cell, run in runs.items():
        run_id = run["info"]["run_id"]
        expected = CELL_ARTIFACTS | ({"flight.json", "flight.npz"} if cell.endswith(f"n{FLIGHT_N[0]}") else set())
        expected |= {"training.json"} if cell.startswith("dnn/") else set()
        assert list_artifacts(base, run_id) == expected
        assert run["info"]["artifact_uri"] == f"mlflow-artifacts:/{experiment_id}/{run_id}/artifacts"
        stored = server_dir / "artifacts" / experiment_id / run_id / "artifacts" / "model.npz"
        assert stored.read_bytes() == (results / "sweep" / cell / "model.npz").read_bytes()
    models = request(f"{base}/api/2.0/mlflow/logged-models/search", {"experiment_ids": [experiment_id]})["models"]
    assert sorted(m["info"]["source_run_id"] for m in models) == sorted(r["info"]["run_id"] for r in runs.values())
    for model in models:
        assert (server_dir / "artifacts" / experiment_id / "models" / model["info"]["model_id"] / "artifacts" / "MLmodel").is_file()
    sweep_run = read_json(results / "mlflow" / "experiment.json")["sweep_run_id"]
    assert list_artifacts(base, sweep_run, "summary") == {"summary/summary.csv", "summary/summary.md", SUMMARY_TABLE}
    assert list_artifacts(base, sweep_run, "figures") == {f"figures/{p.name}" for p in (results / "figures").iterdir()}
    summary = server_dir / "artifacts" / experiment_id / sweep_run / "artifacts" / "summary" / "summary.csv"
    assert summary.read_text() == (results / "summary.csv").read_text()


def test_no_local_store_and_every_job_talked_to_the_server(remote):
    base, server_dir, results, _, _ = remote
    assert not (results / "mlflow.db").exists() and not (results / "mlartifacts").exists()
    assert [p for p in results.rglob("*") if p.suffix == ".db" or p.name in ("mlruns", "mlartifacts")] == []
    assert f"in {base}, artifacts mlflow-artifacts:/" in (results / "logs" / "mlflow" / "init.log").read_text()
    access = (server_dir / "server.log").read_text()
    assert access.count('"POST /api/2.0/mlflow/runs/create HTTP/1.1" 200') == len(CELLS) + 1
    assert access.count('"PUT /api/2.0/mlflow-artifacts/artifacts/') >= len(CELLS) * len(CELL_ARTIFACTS)


def test_lpvkit_compare_reads_the_sweep_from_the_server(remote):
    base, _, results, config, _ = remote
    command = [str(BIN / "lpvkit"), "compare", "--tracking-uri", base, "--experiment", config["mlflow"]["experiment"],
               "--format", "csv"]
    csv = subprocess.run(command, env=env_without_uri(), cwd=results.parent, capture_output=True, text=True, check=True).stdout
    assert csv == (results / "summary.csv").read_text()

"""The DNN cells of the smoke workflow: trained together in one stacked job, each cell still rebuilt alone."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml

import lpvkit
from conftest import run_snakemake

pytestmark = pytest.mark.workflow

DNN_FILES = {"cell.json", "model.mat", "model.npz", "reduction.json", "regions.json", "regions.mat", "regions.npz", "request.json",
             "training.json", "metrics.json"}


def _dnn_cells(results, config):
    sweep = yaml.safe_load(config.read_text())["sweep"]
    return [results / "sweep" / m / norm / f"n{n}" for m in sweep["methods"] if m.startswith("dnn")
            for norm in sweep["normalizations"] for n in sweep["n"]]


def test_every_dnn_cell_came_from_the_stacked_job(smoke_run):
    results, config = smoke_run
    settings = yaml.safe_load(config.read_text())["dnn"]
    cells = _dnn_cells(results, config)
    assert cells
    names = [f"{c.parent.parent.name}/{c.parent.name}/{c.name}" for c in cells]
    # --cores 2: the stack in two one-thread jobs, the cells dealt round-robin
    parts = {part: json.loads((results / "dnn-stack" / f"manifest-{part}.json").read_text())["cells"] for part in (1, 2)}
    assert parts == {1: names[0::2], 2: names[1::2]}
    assert sorted(p.name for p in (results / "dnn-stack").iterdir()) == ["manifest-1.json", "manifest-2.json"]  # every entry taken once
    part_of = {name: members for members in parts.values() for name in members}
    for name, cell in zip(names, cells):
        assert DNN_FILES <= {p.name for p in cell.iterdir()}, cell
        record = json.loads((cell / "training.json").read_text())
        assert record["protocol"]["name"] == settings["protocol"]
        assert record["protocol"]["hidden"] == settings["settings"]["hidden"]
        assert record["training"]["group_size"] == len(part_of[name])  # trained in its part's stack, not alone
        assert record["training"]["threads"] == 1
        assert len(record["history"]["val_loss"]) == record["protocol"]["epochs"]
        summary = json.loads((cell / "cell.json").read_text())
        assert summary["n"] == int(cell.name[1:]) and set(summary["regions"]) == set(yaml.safe_load(config.read_text())["sweep"]["regions"])
        log = (results / "logs" / "sweep" / cell.relative_to(results / "sweep")).with_suffix(".log").read_text()
        assert "taken from the stacked training" in log


def test_a_workflow_dnn_model_schedules_without_torch(smoke_run):
    results, config = smoke_run
    cell = _dnn_cells(results, config)[-1]
    code = (
        "import sys, numpy as np, lpvkit; from lpvkit.data.pi import read_pi; from lpvkit.systems import gprv\n"
        f"m = lpvkit.load_model({str(cell)!r}); s = gprv.system(); t = read_pi({str(results / 'data' / 'pi_validation.parquet')!r}, s)\n"
        "x = np.column_stack([t.columns[n] for n in s.state_names]); u = np.column_stack([t.columns[n] for n in s.input_names])\n"
        "A, B = m.matrices(m.schedule(x, u)); assert np.isfinite(A).all() and A.shape == (len(x), 12, 12)\n"
        "assert 'torch' not in sys.modules, 'evaluating a saved DNN model imported torch'\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr


def test_rerunning_one_dnn_cell_retrains_it_alone_and_touches_nothing_else(smoke_run, tmp_path):
    source, config = smoke_run
    results = tmp_path / "results"
    # The copy leaves out the MLflow store (it names the original's path): tracking is checked in test_workflow_mlflow.
    shutil.copytree(source, results, symlinks=True, ignore=shutil.ignore_patterns("mlflow*", "mlartifacts"))
    settings = yaml.safe_load(config.read_text())
    settings["results"] = str(results)
    configfile = tmp_path / "config.yaml"
    configfile.write_text(yaml.safe_dump(settings, sort_keys=False))
    cells = _dnn_cells(results, configfile)
    target = results / "sweep" / "dnn" / "minmax" / "n2"
    before = {p: p.stat().st_mtime_ns for c in cells if c != target for p in c.iterdir()}
    original = lpvkit.load_model(target)

    summary = str(results / "summary.csv")
    run = run_snakemake(configfile, summary, extra=("-R", str(target / "model.npz")))
    assert run.returncode == 0, run.stderr[-3000:]
    assert "train_dnn_stack" not in run.stderr  # the stack is not retrained for one cell
    log = (results / "logs" / "sweep" / "dnn" / "minmax" / "n2.log").read_text()
    assert "1 cell(s) with protocol" in log and "taken from" not in log
    assert json.loads((target / "training.json").read_text())["training"]["group_size"] == 1
    assert {p: p.stat().st_mtime_ns for c in cells if c != target for p in c.iterdir()} == before
    retrained = lpvkit.load_model(target)  # alone equals stacked up to float32 round-off
    np.testing.assert_allclose(retrained.M, original.M, rtol=1e-5, atol=1e-5 * np.abs(original.M).max())
    again = run_snakemake(configfile, summary, "-n")
    assert again.returncode == 0 and "Nothing to be done" in again.stdout + again.stderr

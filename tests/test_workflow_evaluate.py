"""The evaluation rules of the smoke workflow: metrics.json per cell, summary table, conservatism collected."""

from __future__ import annotations

import csv
import json

import pytest
import yaml

pytestmark = pytest.mark.workflow


def test_every_cell_is_evaluated_and_summarized(smoke_run):
    results, config = smoke_run
    settings = yaml.safe_load(config.read_text())
    sweep = settings["sweep"]
    cells = [f"{m}/{norm}/n{n}" for m in sweep["methods"] for norm in sweep["normalizations"] for n in sweep["n"]]
    for name in cells:
        metrics = json.loads((results / "sweep" / name / "metrics.json").read_text())
        assert metrics["cell"] == name and metrics["n_samples"] == settings["dataset"]["pi_validation_samples"]
        assert len(metrics["e_pi"]) == len(metrics["entries"]) == 69 and len(metrics["e_xdot"]) == 12
        assert metrics["rms_e_pi"] >= metrics["max_e_pi"] > 0
    with open(results / "summary.csv") as handle:
        rows = {f"{r['method']}/{r['normalization']}/n{r['n']}": r for r in csv.DictReader(handle)}
    assert sorted(rows) == sorted(cells)
    for name, row in rows.items():
        cell = json.loads((results / "sweep" / name / "cell.json").read_text())
        for box, region in cell["regions"].items():
            assert float(row[f"conservatism_{box}"]) == region["conservatism"]
        assert row["numerical_rank"] == str(cell.get("numerical_rank", ""))  # a property of Π: PCA cells only
        assert (row["flight_status"] != "") == (int(name.rsplit("n", 1)[1]) in settings["evaluation"]["flight_n"])
    markdown = (results / "summary.md").read_text()
    assert markdown.count("\n| ") == len(cells) + 1

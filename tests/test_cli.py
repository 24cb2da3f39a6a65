"""The lpvkit command line: info and embedding."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

from lpvkit.cli import main


def test_info_prints_states_inputs_entries_and_trim(capsys):
    assert main(["info", "--system", "gprv"]) == 0
    out = capsys.readouterr().out
    assert "n_theta = 69" in out
    assert "delta_l" in out and "r_z" in out and "A[6,0]" in out and "B[11,1]" in out
    assert "trim at 5.5 km" in out and "airspeed 20.20 m/s" in out


def test_info_for_the_robot_arm_ftc_route(capsys):
    assert main(["info", "--system", "robot_arm", "--route", "ftc"]) == 0
    assert "n_theta = 12" in capsys.readouterr().out


def test_embedding_writes_summary_and_bounds(tmp_path):
    summary, bounds = tmp_path / "emb.json", tmp_path / "theta.csv"
    assert main(["embedding", "--summary", str(summary), "--bounds", str(bounds), "--samples", "5000"]) == 0
    data = json.loads(summary.read_text())
    assert data["n_theta"] == 69 and len(data["entries"]) == 69
    assert "A[3,10]" in data["unbounded_over_region"]
    rows = list(csv.DictReader(bounds.open()))
    assert [r["entry"] for r in rows] == data["entries"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["emb.json", "theta.csv"]  # no temporary leftovers


def test_console_script_reports_bad_arguments():
    result = subprocess.run([sys.executable, "-m", "lpvkit.cli", "info", "--system", "x38"], capture_output=True, text=True)
    assert result.returncode == 2
    assert "invalid choice: 'x38'" in result.stderr

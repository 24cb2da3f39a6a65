"""The Snakemake workflow's embedding stage, run for real on the smoke config into a temporary folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from lpvkit.configuration import load_config

pytestmark = pytest.mark.workflow

ROOT = Path(__file__).resolve().parents[1]


def _snakemake(configfile: Path, *targets: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    return subprocess.run(
        [sys.executable, "-m", "snakemake", *targets, "--cores", "2", "--nolock", "--configfile", str(configfile)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )


def test_embedding_rule_builds_and_is_then_up_to_date(tmp_path):
    config = load_config(ROOT / "config" / "smoke.yaml")
    config["results"] = str(tmp_path / "results")
    configfile = tmp_path / "config.yaml"
    configfile.write_text(yaml.safe_dump(config))
    target = tmp_path / "results" / "embedding" / "gprv" / "embedding.json"
    first = _snakemake(configfile, str(target))
    assert first.returncode == 0, first.stderr[-3000:]
    assert json.loads(target.read_text())["n_theta"] == 69
    second = _snakemake(configfile, str(target))
    assert second.returncode == 0 and "Nothing to be done" in second.stdout + second.stderr


def test_invalid_config_stops_before_any_work(tmp_path):
    config = load_config(ROOT / "config" / "smoke.yaml")
    config.update(results=str(tmp_path / "results"), seed="abc")
    configfile = tmp_path / "config.yaml"
    configfile.write_text(yaml.safe_dump(config))
    result = _snakemake(configfile)
    assert result.returncode != 0
    assert "seed = 'abc': not an integer" in result.stderr
    assert not (tmp_path / "results").exists()

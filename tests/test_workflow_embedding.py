"""The Snakemake workflow's embedding stage, run for real on the smoke config into a temporary folder."""

from __future__ import annotations

import json

import pytest
import yaml
from conftest import ROOT, run_snakemake

from lpvkit.configuration import load_config

pytestmark = pytest.mark.workflow


def test_embedding_rule_builds_and_is_then_up_to_date(tmp_path):
    config = load_config(ROOT / "config" / "smoke.yaml")
    config["results"] = str(tmp_path / "results")
    configfile = tmp_path / "config.yaml"
    configfile.write_text(yaml.safe_dump(config))
    target = tmp_path / "results" / "embedding" / "gprv" / "embedding.json"
    first = run_snakemake(configfile, str(target))
    assert first.returncode == 0, first.stderr[-3000:]
    assert json.loads(target.read_text())["n_theta"] == 69
    second = run_snakemake(configfile, str(target))
    assert second.returncode == 0 and "Nothing to be done" in second.stdout + second.stderr


def test_invalid_config_stops_before_any_work(tmp_path):
    config = load_config(ROOT / "config" / "smoke.yaml")
    config.update(results=str(tmp_path / "results"), seed="abc")
    configfile = tmp_path / "config.yaml"
    configfile.write_text(yaml.safe_dump(config))
    result = run_snakemake(configfile)
    assert result.returncode != 0
    assert "seed = 'abc': not an integer" in result.stderr
    assert not (tmp_path / "results").exists()

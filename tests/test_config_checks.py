"""The parse-time config checks that ask the model something: n_Π from the user's cache, shards only once they exist."""

from __future__ import annotations

import json

import pytest

from lpvkit import config_checks
from lpvkit.config_checks import SCHEDULING_ENTRIES_FOLDER, available_samples, scheduling_entries
from lpvkit.configuration import load_config
from lpvkit.systems import get_system


def _refuse_build(name):
    raise AssertionError(f"the check built the {name} model")


@pytest.mark.parametrize(("system", "route"), [("gprv", "physical"), ("gprv", "gravity-attitude"), ("robot_arm", "physical")])
def test_scheduling_entries_are_the_embeddings_and_later_parses_read_them_from_the_cache(tmp_path, monkeypatch, system, route):
    monkeypatch.setenv("LPVKIT_CACHE_DIR", str(tmp_path))
    config = {"system": system, "embedding": {"route": route}}
    expected = get_system(system).embedding(route).n_theta
    assert scheduling_entries(config) == expected
    (kept,) = (tmp_path / SCHEDULING_ENTRIES_FOLDER).iterdir()
    assert kept.name.startswith(f"{system}-{route}-") and json.loads(kept.read_text())["n_theta"] == expected
    monkeypatch.setattr(config_checks, "get_system", _refuse_build)
    assert scheduling_entries(config) == expected  # read, not built


def test_a_damaged_count_is_counted_again_and_another_code_digest_is_another_entry(tmp_path, monkeypatch):
    monkeypatch.setenv("LPVKIT_CACHE_DIR", str(tmp_path))
    config = {"system": "gprv", "embedding": {"route": "physical"}}
    expected = scheduling_entries(config)
    (kept,) = (tmp_path / SCHEDULING_ENTRIES_FOLDER).iterdir()
    kept.write_text("{\"n_the")  # a write cut short
    assert scheduling_entries(config) == expected and json.loads(kept.read_text())["n_theta"] == expected
    monkeypatch.setattr("lpvkit.provenance.code_digest", lambda name: "0123456789abcdef")  # an edit of the model's code
    assert scheduling_entries(config) == expected
    assert len(list((tmp_path / SCHEDULING_ENTRIES_FOLDER).iterdir())) == 2


def test_available_samples_builds_no_model_before_the_shards_exist(tmp_path, monkeypatch):
    config = load_config()
    config["results"] = str(tmp_path / "results")
    monkeypatch.setattr(config_checks, "get_system", _refuse_build)
    assert available_samples(config, "train") is None

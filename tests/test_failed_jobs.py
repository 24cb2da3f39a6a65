"""A failed job never deletes an existing good output, and the next run still rebuilds it.

The real workflow on the smoke config, with hand-made files instead of a smoke run (seconds, not minutes):
a good Π_train exists, its training shards are then corrupted, the Π job reruns and fails. Snakemake would
delete the old table before the job and again after it failed; the Snakefile's `outputflags: update`
keeps it, byte for byte, and the onerror hook marks it incomplete so that the next run rebuilds it.
"""

from __future__ import annotations

import os

import pytest
import yaml

from conftest import ROOT, run_snakemake
from lpvkit.configuration import load_config

pytestmark = pytest.mark.workflow


def test_a_failed_job_keeps_the_earlier_output_byte_identical_and_reruns_next_time(tmp_path):
    config = load_config(ROOT / "config" / "smoke.yaml")
    results = tmp_path / "results"
    config["results"] = str(results)
    configfile = tmp_path / "config.yaml"
    configfile.write_text(yaml.safe_dump(config))
    table = results / "data" / "pi_train.parquet"
    table.parent.mkdir(parents=True)
    good = os.urandom(4096)  # stands for a complete table: only its bytes matter here
    table.write_bytes(good)
    os.utime(table, (1_600_000_000, 1_600_000_000))  # older than the shards: the Π job must rerun
    shards = results / "data" / "shards" / "train"
    shards.mkdir(parents=True)
    for descent in range(config["simulation"]["train_descents"]):
        (shards / f"traj-{descent:04d}.parquet").write_bytes(b"corrupt, not Parquet " + os.urandom(16))

    run = run_snakemake(configfile, str(table))
    assert run.returncode != 0
    assert f"corrupt trajectory shard {shards / 'traj-0000.parquet'}" in run.stderr, run.stderr[-3000:]
    assert table.read_bytes() == good  # neither removed before the job nor after it failed
    assert "lpvkit: 1 job failed:" in run.stderr and "  pi_table (split=train): log " in run.stderr  # onerror
    assert f"rerun: snakemake {table} --cores 2 --nolock --configfile {configfile}" in run.stderr
    assert not list(tmp_path.rglob("*.tmp"))  # no half-written table left beside it

    plan = run_snakemake(configfile, str(table), extra=("--dry-run",))  # the kept table is not taken as up to date
    assert plan.returncode == 0, plan.stderr[-3000:]
    assert "pi_table train: the Π table" in plan.stdout + plan.stderr  # the job's message (the rule's one line)

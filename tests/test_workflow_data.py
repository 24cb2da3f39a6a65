"""End to end: the smoke workflow simulates its descents and builds pi_train.parquet through Snakemake."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from lpvkit.cli import main
from lpvkit.data.pi import read_pi
from lpvkit.systems import gprv

pytestmark = pytest.mark.workflow

ROOT = Path(__file__).parents[1]


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("snakemake") is None and not (Path(sys.executable).parent / "snakemake").exists(),
                    reason="snakemake not installed")
def test_smoke_workflow_builds_pi_train(tmp_path, capsys):
    """`snakemake --cores 2 --configfile config/smoke.yaml <results>/data/pi_train.parquet` in a temporary folder."""
    results = tmp_path / "results"
    override = tmp_path / "override.yaml"
    override.write_text(f"results: {results}\n")
    snakemake = shutil.which("snakemake") or str(Path(sys.executable).parent / "snakemake")
    target = results / "data" / "pi_train.parquet"
    run = subprocess.run([snakemake, "--cores", "2", "--snakefile", str(ROOT / "Snakefile"), "--directory", str(tmp_path),
                          "--configfile", str(ROOT / "config" / "smoke.yaml"), str(override), "--quiet", "all", "--", str(target)],
                         cwd=ROOT, env=dict(os.environ, PATH=f"{Path(snakemake).parent}{os.pathsep}{os.environ['PATH']}"),
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    system = gprv.system()
    table = read_pi(target, system, system.embedding().names)
    assert table.metadata["samples"] == 5000 and table.metadata["split"] == "train"
    shards = sorted((results / "data" / "shards" / "train").glob("traj-*.parquet"))
    assert [p.name for p in shards] == ["traj-0000.parquet", "traj-0001.parquet"]
    log = (results / "logs" / "simulate" / "train" / "traj-0000.log").read_text()
    assert "descent train/0000:" in log and "samples/s" in log
    assert main(["check-descents", *map(str, shards), "--max-sink", "3.5", "--duration", "0.5", "5", "--exclude-flare", "--strict"]) == 0
    assert "2 descents" in capsys.readouterr().out

"""A workflow killed mid-run leaves no output that a later run takes as valid; `snakemake` then completes it.

The small smoke run is started in its own process group and killed twice: gracefully (SIGTERM, again
after 1 s, then SIGKILL after 10 s) once the first descent has finished while the others are still being
simulated, and hard (SIGTERM and SIGKILL at once, so Snakemake cannot clean up) once a PCA cell is being
fitted. So that each kill lands there on any schedule, one job of each run is held until the kill
(`holding_lpvkit`: the validation descent in the first, the min-max cell's fit in the second); until 2026-12-25
a loaded machine could finish every descent between the first one's end and the kill (1 of 5 runs beside two
busy loops). After each kill every output present must read back as valid; a plain rerun (the default profile
sets rerun-incomplete) must finish, and its results must equal a clean run's: the shared small run
(`conftest.small_run`; the test ran a clean run of its own until 2026-12-25). About 1 min on two cores.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import lpvkit_wrapper, run_snakemake, start_snakemake
from lpvkit.data.pi import read_pi
from lpvkit.data.shards import read_shard
from lpvkit.reduction.model_io import load_model
from lpvkit.systems import gprv
from workflow_runs import CELLS, assert_same_results, interrupt, load_config, small_config, targets, wait_for

pytestmark = [pytest.mark.slow, pytest.mark.workflow]


def holding_lpvkit(folder: Path, arguments: str) -> Path:
    """``folder`` holding an `lpvkit` (put it first on PATH) whose commands with ``arguments`` among theirs never end:
    they sleep until the test kills the run. Every other command runs as lpvkit."""
    return lpvkit_wrapper(folder, f'case " $* " in *" {arguments} "*) exec sleep 600;; esac')


def assert_outputs_valid(results: Path) -> None:
    """Every shard, Π table and model present reads back completely (none is half-written)."""
    system = gprv.system()
    for shard in (results / "data" / "shards").rglob("traj-*.parquet"):
        read_shard(shard, system)
    for table in (results / "data").glob("pi_*.parquet"):
        read_pi(table, system, system.embedding().names)
    for model in (results / "sweep").rglob("model.npz"):
        load_model(model.parent)


def test_killed_workflow_completes_to_a_clean_runs_results(small_run, tmp_path):
    """Kill while writing shards, kill while fitting a cell, rerun: the same results as an uninterrupted run (the
    shared small run)."""
    killed_dir = tmp_path / "killed"
    killed_dir.mkdir()
    results = killed_dir / "results"
    configfile = small_config(killed_dir)
    shards = results / "data" / "shards"
    log = killed_dir / "first.log"
    held_descent = holding_lpvkit(killed_dir / "hold-descent", "--split validation")
    first = start_snakemake(configfile, *targets(results), log=log, path_first=held_descent)
    # Wait for a finished descent job, not a file: Snakemake deletes the output of a job it kills, even a complete
    # one. (Not any finished job: the settings files, the embedding and the MLflow store finish before a descent.)
    wait_for(lambda: "(Rule: simulate_descent)" in log.read_text(), first, 300, "first finished descent")
    interrupt(first, grace=10)
    written = sorted(shards.rglob("traj-*.parquet"))
    assert 1 <= len(written) < 3, f"the kill did not land while shards were being written: {written}"
    if (results / "data" / "pi_train.parquet").exists():  # only from every training shard, never from some
        train_descents = load_config(configfile)["simulation"]["train_descents"]
        assert all((shards / "train" / f"traj-{k:04d}.parquet").exists() for k in range(train_descents))
    assert_outputs_valid(results)

    fitting = results / "logs" / "sweep" / f"{CELLS[0]}.log"  # created when the cell's job starts
    second = start_snakemake(configfile, *targets(results), log=killed_dir / "second.log",
                             path_first=holding_lpvkit(killed_dir / "hold-fit", f"--normalization {CELLS[1].split('/')[1]}"))
    wait_for(fitting.exists, second, 300, f"fit of {CELLS[0]}")
    interrupt(second, grace=0)
    assert not all((results / "sweep" / cell / "model.npz").exists() for cell in CELLS), "the kill came too late"
    assert_outputs_valid(results)

    rerun = run_snakemake(configfile, *targets(results))
    assert rerun.returncode == 0, rerun.stderr[-4000:]
    assert_same_results(small_run[0], results)

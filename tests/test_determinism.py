"""The same config run twice into two folders gives the same data and models, bit for bit.

Shards and Π tables are compared as file bytes (their Parquet footers hold no time stamp and no path);
model.npz and regions.npz by their arrays (zip entries carry their write time). About 1 min on two cores.
"""

from __future__ import annotations

import pytest

from conftest import run_snakemake
from workflow_runs import CELLS, assert_same_results, small_config, targets

pytestmark = [pytest.mark.slow, pytest.mark.workflow]


def test_two_runs_give_identical_shards_pi_tables_and_models(tmp_path):
    """Two clean runs of one config: identical shards and Π tables (bytes), identical PCA model arrays."""
    folders = []
    for name in ("first", "second"):
        directory = tmp_path / name
        directory.mkdir()
        run = run_snakemake(small_config(directory), *targets(directory / "results"))
        assert run.returncode == 0, run.stderr[-4000:]
        folders.append(directory / "results")
    first, second = folders
    assert len(list((first / "data" / "shards").rglob("traj-*.parquet"))) == 3
    assert all((first / "sweep" / cell / "model.npz").is_file() for cell in CELLS)
    assert_same_results(first, second)

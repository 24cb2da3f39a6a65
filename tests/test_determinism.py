"""The same config run twice into two folders gives the same data and models, bit for bit.

The first run is the shared small run (`conftest.small_run`, run by whichever test needs it first, in either xdist
worker), the second this test's own, in another folder and another process; until 2026-12-25 the test ran both.

Shards and Π tables are compared as file bytes (their Parquet footers hold no time stamp and no path);
model.npz and regions.npz by their arrays (zip entries carry their write time). About 30 s on two cores.
"""

from __future__ import annotations

import pytest

from conftest import run_snakemake
from workflow_runs import CELLS, assert_same_results, small_config, targets

pytestmark = [pytest.mark.slow, pytest.mark.workflow]


def test_two_runs_give_identical_shards_pi_tables_and_models(small_run, tmp_path):
    """Two clean runs of one config (the shared small run and one here, in another folder and process): identical
    shards and Π tables (bytes), identical PCA model arrays."""
    first = small_run[0]
    run = run_snakemake(small_config(tmp_path), *targets(tmp_path / "results"))
    assert run.returncode == 0, run.stderr[-4000:]
    second = tmp_path / "results"
    assert len(list((first / "data" / "shards").rglob("traj-*.parquet"))) == 3
    assert all((first / "sweep" / cell / "model.npz").is_file() for cell in CELLS)
    assert_same_results(first, second)

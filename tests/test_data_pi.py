"""Π_N tables: uniform row draws across shards, column layout, Γ values, seeding and layout checks."""

from __future__ import annotations

import numpy as np
import pytest

from lpvkit.data.pi import build_pi, names_hash, read_pi, split_rows, write_pi
from lpvkit.data.shards import ShardError, read_shard
from lpvkit.simulation.config import SimulationConfig
from lpvkit.simulation.runner import run_descent

SHORT = SimulationConfig.from_mapping({
    "start_altitude": 150.0, "start_offset": 300.0, "max_duration": 300.0,
    "programme": {"homing_duration": [2.0, 4.0], "hold": [5.0, 10.0], "final_approach_altitude": [60.0, 80.0]},
})


@pytest.fixture(scope="module")
def system(gprv_system):
    return gprv_system


@pytest.fixture(scope="module")
def shards(system, tmp_path_factory):
    folder = tmp_path_factory.mktemp("shards")
    paths = [folder / f"traj-{k:04d}.parquet" for k in range(3)]
    for k, path in enumerate(paths):
        run_descent(system, SHORT, 1, "train", k, path, log=lambda line: None)
    return paths


def test_split_rows_is_uniform_without_replacement():
    """Draws are unique, sorted per shard, in range, spread in proportion to shard size (±3σ); all rows if n ≥ total."""
    counts = [100_000, 300_000, 600_000]
    picks = split_rows(counts, 50_000, np.random.default_rng(0))
    assert sum(p.size for p in picks) == 50_000
    for count, p in zip(counts, picks):
        assert p.min() >= 0 and p.max() < count and np.all(np.diff(p) > 0)
        expected = 50_000 * count / sum(counts)
        assert abs(p.size - expected) < 3 * np.sqrt(expected)
    everything = split_rows([3, 4], 10, np.random.default_rng(0))
    assert [list(p) for p in everything] == [[0, 1, 2], [0, 1, 2, 3]]


def test_pi_table_layout_and_values(system, shards, tmp_path):
    """Columns t, descent_id, states, inputs, then exactly emb.names; rows are shard rows; Γ = emb.gamma on them."""
    emb = system.embedding()
    table = build_pi(system, shards, 2000, seed=4, split="train")
    names = list(table.columns)
    assert names == ["t", "descent_id", *system.state_names, *system.input_names, *emb.names]
    assert table.columns["t"].size == 2000
    x = np.column_stack([table.columns[n] for n in system.state_names])
    u = np.column_stack([table.columns[n] for n in system.input_names])
    np.testing.assert_array_equal(table.gamma(), emb.gamma(x, u))
    for k, path in enumerate(shards):
        shard = read_shard(path, system)
        mine = table.columns["descent_id"] == k
        rows = np.searchsorted(shard.column("t"), table.columns["t"][mine])
        np.testing.assert_array_equal(shard.matrix(system.state_names)[rows], x[mine])
    meta = table.metadata
    assert meta["parameter_hash"] == system.parameter_hash and meta["names_hash"] == names_hash(emb.names)
    assert meta["n_theta"] == emb.n_theta == 69


def test_pi_seeded_and_capped(system, shards, tmp_path):
    """Same seed → same rows; another seed → other rows; asking for more rows than exist gives all rows."""
    a = build_pi(system, shards, 500, seed=4, split="train")
    b = build_pi(system, shards, 500, seed=4, split="train")
    c = build_pi(system, shards, 500, seed=5, split="train")
    np.testing.assert_array_equal(a.columns["t"], b.columns["t"])
    assert not np.array_equal(a.columns["t"], c.columns["t"])
    total = sum(read_shard(p).table.num_rows for p in shards)
    assert build_pi(system, shards, 10**9, seed=4, split="train").columns["t"].size == total


def test_pi_file_round_trip_and_layout_check(system, shards, tmp_path):
    """write_pi/read_pi keep the columns; a reader expecting another Γ layout is refused."""
    table = build_pi(system, shards, 300, seed=4, split="validation")
    path = write_pi(tmp_path / "pi_validation.parquet", table)
    back = read_pi(path, system, system.embedding().names)
    assert list(back.columns) == list(table.columns)
    np.testing.assert_array_equal(back.gamma(), table.gamma())
    with pytest.raises(ShardError, match="different Γ layout"):
        read_pi(path, system, ["A[0,0]"])
    with pytest.raises(ShardError, match="missing Π table"):
        read_pi(tmp_path / "none.parquet")


def test_pi_cli_exact_refuses_too_few_samples_and_writes_nothing(shards, tmp_path, capsys):
    """`lpvkit pi --exact` (the workflow's Π_train) fails naming the config key when N exceeds the samples."""
    from lpvkit.cli import main

    output = tmp_path / "pi_train.parquet"
    argv = ["pi", "--split", "train", "--samples", str(10**9), "--seed", "1", "--shards", *map(str, shards), "--output", str(output)]
    assert main([*argv, "--exact"]) == 2
    assert "dataset.pi_train_samples = 1,000,000,000" in capsys.readouterr().err and not output.exists()
    assert main(argv) == 0 and output.is_file()  # without --exact: every row (the validation table's rule)

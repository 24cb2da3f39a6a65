"""Trajectory shards: round trip, metadata, compression, and the errors for missing, corrupt and stale shards."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from lpvkit import __version__
from lpvkit.data.shards import ShardError, read_shard, read_shard_metadata, shard_path, write_shard
from lpvkit.systems import gprv
from lpvkit.systems.base import Parameter


@pytest.fixture(scope="module")
def system(gprv_system):
    return gprv_system


def _write(system, path, wind=False, n=50):
    rng = np.random.default_rng(1)
    t = np.arange(n) * 0.0025
    x, u = rng.normal(size=(n, 12)), rng.uniform(size=(n, 2))
    w = rng.normal(size=(n, 3)) if wind else None
    meta = {"seed": 7, "split": "train", "descent_id": 3, "dt": 0.0025, "integrator": "rk4"}
    write_shard(path, system, t, x, u, w, meta)
    return t, x, u, w


def test_round_trip_columns_and_metadata(system, tmp_path):
    """Columns t + 12 states + 2 inputs, float64, zstd; metadata names system, hash, seed, id, dt, integrator, version."""
    path = shard_path(tmp_path, "train", 3)
    assert path.name == "traj-0003.parquet" and path.parent.name == "train"
    t, x, u, _ = _write(system, path)
    shard = read_shard(path, system)
    assert shard.table.column_names == ["t", *system.state_names, *system.input_names]
    assert all(str(field.type) == "double" for field in shard.table.schema)
    np.testing.assert_array_equal(shard.matrix(system.state_names), x)
    np.testing.assert_array_equal(shard.column("t"), t)
    meta = shard.metadata
    assert (meta["system"], meta["parameter_hash"], meta["seed"], meta["descent_id"], meta["dt"], meta["integrator"], meta["version"]) == (
        "gprv", system.parameter_hash, 7, 3, 0.0025, "rk4", __version__)
    assert pq.ParquetFile(path).metadata.row_group(0).column(0).compression == "ZSTD"
    assert list(tmp_path.rglob(".*.tmp")) == []


def test_wind_columns(system, tmp_path):
    """With wind the shard ends in w_x, w_y, w_z and says so in its metadata."""
    _write(system, tmp_path / "w.parquet", wind=True)
    shard = read_shard(tmp_path / "w.parquet", system)
    assert shard.table.column_names[-3:] == ["w_x", "w_y", "w_z"] and shard.has_wind


def test_stale_parameter_hash_says_what_to_rerun(system, tmp_path):
    """A shard simulated with other parameters is refused, naming the file, both hashes and the rerun command."""
    other = gprv.system({"mass": Parameter(2600.0, "kg", "test")})
    _write(other, tmp_path / "old.parquet")
    with pytest.raises(ShardError, match=r"old\.parquet.*parameter hash.*rerun the simulation: snakemake") as info:
        read_shard(tmp_path / "old.parquet", system)
    assert other.parameter_hash in str(info.value) and system.parameter_hash in str(info.value)


def test_missing_and_corrupt_shards_name_the_file(system, tmp_path):
    """A missing file and a truncated file both raise ShardError naming the path."""
    with pytest.raises(ShardError, match=r"missing trajectory shard .*nope\.parquet"):
        read_shard(tmp_path / "nope.parquet", system)
    path = tmp_path / "bad.parquet"
    _write(system, path)
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ShardError, match=r"corrupt trajectory shard .*bad\.parquet"):
        read_shard_metadata(path, system)


def test_foreign_parquet_is_refused(system, tmp_path):
    """A Parquet file without lpvkit metadata is not taken for a shard."""
    import pyarrow as pa

    pq.write_table(pa.table({"t": [0.0]}), tmp_path / "foreign.parquet")
    with pytest.raises(ShardError, match="not an lpvkit trajectory shard"):
        read_shard(tmp_path / "foreign.parquet")


def _arrow_reference_table():
    """Numeric columns of several dtypes in three chunks, sliced so the first chunk starts at an offset, plus a bool."""
    import pyarrow as pa

    rng = np.random.default_rng(3)
    batch = {"f8": rng.normal(size=7), "f4": rng.normal(size=7).astype(np.float32), "i4": np.arange(7, dtype=np.int32),
             "u2": np.arange(7, dtype=np.uint16), "flag": rng.uniform(size=7) > 0.5}
    batches = [pa.record_batch({k: pa.array(v + k_ if v.dtype.kind in "fiu" else v) for k, v in batch.items()})
               for k_ in range(3)]
    return pa.Table.from_batches(batches).slice(2, 16)


def test_column_array_equals_arrows_to_numpy_on_any_chunking():
    """Values, dtype and the read-only flag of Arrow's to_numpy, for offset and multi-chunk columns and the bool fallback."""
    from lpvkit.data.shards import column_array

    table = _arrow_reference_table()
    single = table.combine_chunks()
    for source in (table, single, table.slice(3, 0)):
        for name in source.column_names:
            ours, arrows = column_array(source, name), source.column(name).to_numpy()
            assert ours.dtype == arrows.dtype and ours.shape == arrows.shape, name
            np.testing.assert_array_equal(ours, arrows)
            assert not ours.flags.writeable


def test_arrow_array_writes_the_same_parquet_bytes_as_pa_array(tmp_path):
    """write_table's buffer route gives byte-identical Parquet files to pa.array (same data, bit for bit)."""
    import pyarrow as pa

    from lpvkit.data.shards import WRITE_OPTIONS, arrow_array, write_table

    rng = np.random.default_rng(4)
    columns = {"t": np.arange(300) * 0.0025, "x": rng.normal(size=(300, 2))[:, 1], "descent_id": np.full(300, 5, dtype=np.int32)}
    assert not columns["x"].flags.c_contiguous
    for name, values in columns.items():
        assert arrow_array(values).equals(pa.array(np.ascontiguousarray(values))), name
    write_table(tmp_path / "ours.parquet", columns, {"format": "test"})
    table = pa.table({k: pa.array(np.ascontiguousarray(v)) for k, v in columns.items()})
    pq.write_table(table.replace_schema_metadata({b"lpvkit.format": b'"test"'}), tmp_path / "arrows.parquet", **WRITE_OPTIONS)
    assert (tmp_path / "ours.parquet").read_bytes() == (tmp_path / "arrows.parquet").read_bytes()


def test_reading_and_writing_tables_does_not_import_pandas(tmp_path):
    """Every workflow job reads or writes shards: pandas (~0.25 s of imports) stays out of those processes."""
    import subprocess
    import sys

    script = f"""
import sys
import numpy as np
from lpvkit.data.shards import write_table
path = write_table({str(tmp_path / 't.parquet')!r}, {{"t": np.arange(5.0), "i": np.arange(5, dtype=np.int32)}}, {{"format": "x"}})
import pyarrow.parquet as pq
from lpvkit.data.shards import column_array
table = pq.ParquetFile(path).read()
assert column_array(table, "t")[4] == 4.0 and column_array(table, "i").dtype == np.int32
print("pandas" in sys.modules)
"""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"

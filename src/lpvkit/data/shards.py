"""Trajectory shards: one Parquet file per descent, float64 columns, zstd, self-describing metadata.

Layout (architecture.md): ``results/data/shards/{split}/traj-{id:04d}.parquet`` with columns ``t`` plus
the states and inputs (plus the wind when simulated with wind). Key-value metadata (all under the
``lpvkit.`` prefix) records the system, its parameter hash, seed, split, descent id, dt, integrator and
package version, so a reader can refuse data that no longer matches the model. Files are written
atomically (a killed job leaves no shard behind).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lpvkit import __version__
from lpvkit.io import atomic_path

if TYPE_CHECKING:
    from lpvkit.systems.base import System

PREFIX = "lpvkit."
REQUIRED_KEYS = ("format", "system", "parameter_hash", "seed", "split", "descent_id", "dt", "integrator", "version")
FORMAT = "lpvkit-trajectory-1"
RERUN_HINT = "rerun the simulation: snakemake --cores 2 -R simulate_descent (every descent, then what is built from them)"
WRITE_OPTIONS = {"compression": "zstd", "use_dictionary": False, "use_byte_stream_split": True}


# Arrow's NumPy conversions (`pa.array` of an ndarray, `to_numpy`) import pandas on first use, ~0.25 s per
# process for every workflow job that writes or reads a shard or a Π table. The numeric columns lpvkit writes
# (float64, int32, no nulls) go through their data buffers instead: the same values, dtype and Parquet bytes.


def arrow_array(values: np.ndarray) -> pa.Array:
    """A 1-D numeric NumPy array as an Arrow array over its (contiguous) buffer; any other array through ``pa.array``."""
    values = np.ascontiguousarray(values)
    if values.ndim != 1 or values.dtype.kind not in "fiu" or not values.dtype.isnative:
        return pa.array(values)
    return pa.Array.from_buffers(pa.from_numpy_dtype(values.dtype), len(values), [None, pa.py_buffer(values)])


def column_array(table: pa.Table, name: str) -> np.ndarray:
    """Column ``name`` of ``table`` as a read-only NumPy array (a view of Arrow's memory where it can be).

    Numeric columns without nulls are read from their data buffer, with the values and dtype of Arrow's
    ``to_numpy``; any other column falls back to ``to_numpy``. The array is read-only, as Arrow's view is.
    """
    column = table.column(name)
    chunks = [_chunk_array(chunk) for chunk in column.chunks]
    array = chunks[0] if len(chunks) == 1 else np.concatenate(chunks) if chunks else column.to_numpy()
    array.flags.writeable = False
    return array


def _chunk_array(chunk: pa.Array) -> np.ndarray:
    kind = chunk.type
    if chunk.null_count or not (pa.types.is_floating(kind) or pa.types.is_integer(kind)):
        return chunk.to_numpy(zero_copy_only=False)
    code = "f" if pa.types.is_floating(kind) else ("i" if pa.types.is_signed_integer(kind) else "u")
    dtype = np.dtype(f"{code}{kind.bit_width // 8}")
    return np.frombuffer(chunk.buffers()[1], dtype=dtype, count=len(chunk), offset=chunk.offset * dtype.itemsize)


class ShardError(ValueError):
    """A shard is missing, unreadable, or does not match the current system: the message names the file."""


def rerun_hint(path: Path | str) -> str:
    """The command that rebuilds one workflow output (and everything computed from it): `snakemake -R <path>`."""
    return f"rerun: snakemake --cores 2 -R {path} (with the run's --configfile, if any)"


def shard_path(results: Path | str, split: str, descent_id: int) -> Path:
    """``{results}/data/shards/{split}/traj-{id:04d}.parquet``."""
    return Path(results) / "data" / "shards" / split / f"traj-{descent_id:04d}.parquet"


def shard_columns(system: System, wind: bool) -> tuple[str, ...]:
    """Column order of a shard: t, states, inputs (, wind)."""
    return ("t", *system.state_names, *system.input_names, *(system.disturbance_names if wind else ()))


def encode_metadata(values: Mapping[str, Any]) -> dict[bytes, bytes]:
    """Prefix keys and store every value as JSON text."""
    return {f"{PREFIX}{k}".encode(): json.dumps(v).encode() for k, v in values.items()}


def decode_metadata(raw: Mapping[bytes, bytes] | None) -> dict[str, Any]:
    """The ``lpvkit.`` entries of a Parquet key-value metadata block, JSON-decoded."""
    out = {}
    for k, v in (raw or {}).items():
        key = k.decode()
        if key.startswith(PREFIX):
            out[key[len(PREFIX):]] = json.loads(v.decode())
    return out


def write_table(path: Path | str, columns: Mapping[str, np.ndarray], metadata: Mapping[str, Any]) -> Path:
    """Write float/int columns and lpvkit metadata to a Parquet file atomically (zstd, byte-stream split)."""
    table = pa.table({name: arrow_array(values) for name, values in columns.items()})
    table = table.replace_schema_metadata(encode_metadata(metadata))
    path = Path(path)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, **WRITE_OPTIONS)
    return path


def write_shard(path: Path | str, system: System, t: np.ndarray, x: np.ndarray, u: np.ndarray, w: np.ndarray | None,
                metadata: Mapping[str, Any]) -> Path:
    """Write one descent; ``metadata`` must hold seed, split, descent_id, dt and integrator (system keys are added)."""
    rows = np.vstack([t[None, :], x.T, u.T, *(() if w is None else (w.T,))])
    columns = dict(zip(shard_columns(system, w is not None), rows))
    meta = {"format": FORMAT, "system": system.name, "parameter_hash": system.parameter_hash, "version": __version__,
            "wind": w is not None, **metadata}
    missing = [k for k in REQUIRED_KEYS if k not in meta]
    if missing:
        raise ValueError(f"shard metadata lacks {missing}")
    return write_table(path, columns, meta)


@dataclass(frozen=True)
class Shard:
    """A descent read back: its column table and decoded metadata."""

    path: Path
    table: pa.Table
    metadata: dict[str, Any]

    def column(self, name: str) -> np.ndarray:
        return column_array(self.table, name)

    def matrix(self, names: Sequence[str]) -> np.ndarray:
        """Columns ``names`` stacked as (N, len(names)) float64."""
        return np.column_stack([self.column(n) for n in names]) if names else np.empty((self.table.num_rows, 0))

    @property
    def has_wind(self) -> bool:
        return bool(self.metadata.get("wind", False))


def read_shard_metadata(path: Path | str, system: System | None = None) -> tuple[dict[str, Any], int]:
    """Validated metadata and row count of a shard, without reading its data."""
    path = Path(path)
    if not path.is_file():
        raise ShardError(f"missing trajectory shard {path}: {rerun_hint(path)}")
    try:
        info = pq.read_metadata(path)
    except (OSError, pa.ArrowException) as error:
        raise ShardError(f"corrupt trajectory shard {path} ({error}): {rerun_hint(path)}") from error
    meta = decode_metadata(info.metadata)
    _validate(path, meta, system)
    return meta, info.num_rows


def read_shard(path: Path | str, system: System | None = None, columns: Sequence[str] | None = None) -> Shard:
    """Read and validate a shard; with ``system`` its name and parameter hash must match."""
    path = Path(path)
    meta, _ = read_shard_metadata(path, system)
    try:
        table = pq.ParquetFile(path).read(columns=list(columns) if columns is not None else None)  # not pq.read_table (pi.read_pi)
    except (OSError, pa.ArrowException) as error:
        raise ShardError(f"corrupt trajectory shard {path} ({error}): {rerun_hint(path)}") from error
    if system is not None:
        expected = shard_columns(system, bool(meta.get("wind", False)))
        wanted = expected if columns is None else tuple(columns)
        absent = [c for c in wanted if c not in table.column_names]
        if absent or (columns is None and tuple(table.column_names) != expected):
            raise ShardError(f"trajectory shard {path} has columns {table.column_names}, expected {list(expected)}: {rerun_hint(path)}")
    return Shard(path=path, table=table, metadata=meta)


def _validate(path: Path, meta: dict[str, Any], system: System | None) -> None:
    missing = [k for k in REQUIRED_KEYS if k not in meta]
    if missing:
        raise ShardError(f"{path} is not an lpvkit trajectory shard (metadata lacks {missing}): {rerun_hint(path)}")
    if meta["format"] != FORMAT:
        raise ShardError(f"{path} has format {meta['format']!r}, this lpvkit reads {FORMAT!r}: {rerun_hint(path)}")
    if system is None:
        return
    if meta["system"] != system.name:
        raise ShardError(f"{path} holds a {meta['system']!r} descent, expected {system.name!r}: check the config's system")
    if meta["parameter_hash"] != system.parameter_hash:
        raise ShardError(
            f"{path} was simulated with {meta['system']} parameter hash {meta['parameter_hash']}, but the current model has "
            f"{system.parameter_hash}: the model parameters changed since; {RERUN_HINT}"
        )

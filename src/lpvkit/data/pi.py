"""Π_N tables: N rows drawn uniformly from all descents of a split, with Γ(x, u) evaluated on them.

Rows are drawn as global row indices (seeded, without replacement) over the concatenation of the
split's shards; each shard is then read once and only its drawn rows are kept, so the 10^7-row data
set is never held in memory at once. The table holds t, the descent id, the states, the inputs (and
the wind, when the shards have it), then one column per scheduling entry named exactly as
``Embedding.names``, in that order (paper §4.1: N = 5·10^5 for the SVD).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from lpvkit import __version__
from lpvkit.data.shards import (RERUN_HINT, ShardError, arrow_array, column_array, decode_metadata, read_shard,
                                 read_shard_metadata, rerun_hint, write_table)
from lpvkit.simulation.seeds import pi_generator
from lpvkit.systems.base import System

FORMAT = "lpvkit-pi-1"


def names_hash(names: Sequence[str]) -> str:
    """A short hash of the scheduling-entry names in order: ties a Π table to its embedding layout."""
    return hashlib.sha256("\n".join(names).encode()).hexdigest()[:16]


def split_rows(row_counts: Sequence[int], n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Per shard, the sorted local row indices of a uniform draw of n rows without replacement (all if n ≥ total)."""
    counts = np.asarray(row_counts, dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    if n >= offsets[-1]:
        return [np.arange(c) for c in counts]
    drawn = np.sort(rng.choice(offsets[-1], size=n, replace=False))
    edges = np.searchsorted(drawn, offsets)
    return [drawn[edges[k]:edges[k + 1]] - offsets[k] for k in range(counts.size)]


@dataclass(frozen=True)
class PiTable:
    """A Π_N table: its columns (name → array, in file order) and metadata."""

    columns: dict[str, np.ndarray]
    metadata: dict[str, Any]

    @property
    def n_rows(self) -> int:
        """The number of rows N."""
        return len(next(iter(self.columns.values())))

    def gamma(self) -> np.ndarray:
        """The (N, n_θ) block of scheduling columns."""
        return np.column_stack([self.columns[n] for n in self.metadata["gamma_names"]])

    def in_route(self, embedding: Any, system: System) -> PiTable:
        """This table with the Γ columns of ``embedding``: itself when it holds them, else a copy with Γ(x, u, w) evaluated.

        For reductions on another factorization route than the one the table was built with (e.g.
        `lpvkit.reduction.pca_methods`' "-ga" methods on the GPRV's "gravity-attitude" route).

        Parameters
        ----------
        embedding : Embedding
            The embedding whose Γ entries are wanted.
        system : System
            The system of the table (its signal columns).

        Returns
        -------
        PiTable
            The table with that embedding's Γ columns and metadata (route, names, names hash).
        """
        if tuple(self.metadata.get("gamma_names", ())) == tuple(embedding.names):
            return self
        x, u = self.signals(system)
        w = np.column_stack([self.columns[n] for n in system.disturbance_names]) if self.metadata.get("wind") else None
        gamma = embedding.gamma(x, u, w)
        old = set(self.metadata.get("gamma_names", ()))
        columns = {name: values for name, values in self.columns.items() if name not in old}
        columns.update({name: gamma[:, k] for k, name in enumerate(embedding.names)})
        metadata = {**self.metadata, "embedding_route": embedding.route, "n_theta": embedding.n_theta,
                    "gamma_names": list(embedding.names), "names_hash": names_hash(embedding.names)}
        return PiTable(columns=columns, metadata=metadata)

    def signals(self, system: System) -> tuple[np.ndarray, np.ndarray]:
        """The sampled states x (N, n_x) and inputs u (N, n_u), in the system's order."""
        x = np.column_stack([self.columns[name] for name in system.state_names])
        u = np.column_stack([self.columns[name] for name in system.input_names])
        return x, u


def build_pi(system: System, shards: Sequence[Path | str], samples: int, seed: int, split: str, route: str = "physical") -> PiTable:
    """Draw ``samples`` rows uniformly from ``shards`` and evaluate Γ on them."""
    if not shards:
        raise ValueError(f"no shards given for the {split} Π table")
    embedding = system.embedding(route)
    metas, counts = zip(*(read_shard_metadata(p, system) for p in shards))
    winds = {bool(m.get("wind", False)) for m in metas}
    if len(winds) > 1:
        raise ShardError(f"the {split} shards mix descents with and without wind: {RERUN_HINT}")
    wind = winds.pop()
    picks = split_rows(counts, samples, pi_generator(seed, split))
    signal_names = ["t", *system.state_names, *system.input_names, *(system.disturbance_names if wind else ())]
    parts, ids = [], []
    for path, meta, rows in zip(shards, metas, picks):
        if rows.size == 0:
            continue
        table = read_shard(path, system).table.select(signal_names).take(arrow_array(rows))
        parts.append(np.column_stack([column_array(table, n) for n in signal_names]))
        ids.append(np.full(rows.size, int(meta["descent_id"]), dtype=np.int32))
    data = np.concatenate(parts)
    n_x, n_u = system.n_x, system.n_u
    x, u = data[:, 1:1 + n_x], data[:, 1 + n_x:1 + n_x + n_u]
    w = data[:, 1 + n_x + n_u:] if wind else None
    gamma = embedding.gamma(x, u, w)
    bad = ~np.isfinite(gamma)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise ValueError(f"Γ is not finite in {bad.sum()} entries of the {split} Π table; first {embedding.names[col]} at sampled row {row}")
    columns: dict[str, np.ndarray] = {"t": data[:, 0], "descent_id": np.concatenate(ids)}
    columns.update({name: data[:, 1 + k] for k, name in enumerate(signal_names[1:])})
    columns.update({name: gamma[:, k] for k, name in enumerate(embedding.names)})
    metadata = {
        "format": FORMAT,
        "system": system.name,
        "parameter_hash": system.parameter_hash,
        "embedding_route": route,
        "n_theta": embedding.n_theta,
        "gamma_names": list(embedding.names),
        "names_hash": names_hash(embedding.names),
        "seed": int(seed),
        "split": split,
        "samples": int(data.shape[0]),
        "requested_samples": int(samples),
        "source_rows": int(sum(counts)),
        "shards": [Path(p).name for p in shards],
        "wind": wind,
        "version": __version__,
    }
    return PiTable(columns=columns, metadata=metadata)


def write_pi(path: Path | str, table: PiTable) -> Path:
    """Write a Π table atomically (zstd Parquet, metadata under ``lpvkit.``)."""
    return write_table(path, table.columns, table.metadata)


def read_pi(path: Path | str, system: System | None = None, names: Sequence[str] | None = None) -> PiTable:
    """Read a Π table; with ``system`` / ``names`` check the parameter hash and the Γ layout."""
    path = Path(path)
    if not path.is_file():
        raise ShardError(f"missing Π table {path}: {rerun_hint(path)}")
    try:
        table = pq.ParquetFile(path).read()  # not pq.read_table: its dataset layer costs ~0.3 s of imports per process
    except (OSError, pa.ArrowException) as error:
        raise ShardError(f"corrupt Π table {path} ({error}): {rerun_hint(path)}") from error
    meta = decode_metadata(table.schema.metadata)
    if meta.get("format") != FORMAT:
        raise ShardError(f"{path} is not an lpvkit Π table (format {meta.get('format')!r}): {rerun_hint(path)}")
    if system is not None and meta["parameter_hash"] != system.parameter_hash:
        raise ShardError(f"{path} was built for {meta['system']} parameter hash {meta['parameter_hash']}, the current model has "
                         f"{system.parameter_hash}: the model parameters changed since; {RERUN_HINT}")
    if names is not None and meta["names_hash"] != names_hash(names):
        raise ShardError(f"{path} has a different Γ layout (names hash {meta['names_hash']}, expected {names_hash(names)}): "
                         f"{rerun_hint(path)}")
    return PiTable(columns={n: column_array(table, n) for n in table.column_names}, metadata=meta)

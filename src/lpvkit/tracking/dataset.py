"""The data-set digest of a sweep: SHA-256 of each Π table file, with the provenance in its metadata.

Computed once per sweep (Snakemake rule ``mlflow_dataset``, `dataset.json`) rather than in every cell's
logging job: a paper-size Π table is a few hundred MB. Every cell run is tagged with `dataset_hash`
and lists the two tables as MLflow dataset inputs (digest, source path).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from lpvkit.evaluation.records import write_json

CHUNK = 1 << 22
# Π metadata kept in dataset.json (the Γ names are long and are in every model.npz already).
METADATA_KEYS = ("system", "parameter_hash", "embedding_route", "n_theta", "names_hash", "seed", "split", "samples",
                 "requested_samples", "source_rows", "shards", "wind", "version")


def file_digest(path: Path | str) -> str:
    """SHA-256 of a file's bytes, read in chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(CHUNK):
            digest.update(block)
    return digest.hexdigest()


def table_record(path: Path | str) -> dict[str, Any]:
    """Path, size, digest and provenance metadata of one Π table."""
    import pyarrow.parquet as pq

    from lpvkit.data.shards import decode_metadata

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no Π table at {path}: run the data stage first")
    metadata = decode_metadata(pq.read_metadata(path).metadata)
    return {"path": str(path.resolve()), "bytes": path.stat().st_size, "sha256": file_digest(path),
            "metadata": {k: metadata[k] for k in METADATA_KEYS if k in metadata}}


def dataset_record(tables: dict[str, Path | str]) -> dict[str, Any]:
    """The digest record of named Π tables; `hash` (16 hex digits) covers every table's digest, in name order."""
    records = {name: table_record(path) for name, path in sorted(tables.items())}
    combined = hashlib.sha256("\n".join(f"{n}:{r['sha256']}" for n, r in records.items()).encode()).hexdigest()
    return {"hash": combined[:16], "tables": records}


def write_dataset_record(tables: dict[str, Path | str], output: Path | str) -> dict[str, Any]:
    """Compute the record and write it as JSON, atomically."""
    record = dataset_record(tables)
    write_json(output, record)
    return record

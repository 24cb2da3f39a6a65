"""The data set of a sweep: SHA-256 of each Π table file, with its provenance, and its MLflow dataset rows.

Computed once per sweep (Snakemake rule ``mlflow_dataset``, `dataset.json`) rather than in every cell's
logging job: a paper-size Π table is a few hundred MB. Every cell run is tagged with `dataset_hash`
and lists the two tables as MLflow dataset inputs (name, digest, source path).

MLflow keeps one dataset row per experiment, name and digest, and creates it on the first
`log_inputs` that names it by checking for the row and inserting it in separate steps: two runs logging
the same new dataset at once race, and the second insert fails (UNIQUE constraint failed). So the rows
are created by one writer before any cell logs: `log_dataset`, in the same job that writes dataset.json,
logs the tables as inputs of the parent sweep run; the cells' `log_inputs` then only link their run to
rows that exist (and are retried, `lpvkit.tracking.retry`, should a row still be missing).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .store import StoreInfo, client

if TYPE_CHECKING:
    from mlflow.entities import DatasetInput

CHUNK = 1 << 22
DIGEST_LENGTH = 36  # the longest dataset digest MLflow stores
CONTEXTS = {"pi_train": "training", "pi_validation": "validation"}  # the mlflow.data.context of each table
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


def dataset_entries(record: dict[str, Any]) -> list[dict[str, str]]:
    """The MLflow dataset of each table of a dataset.json record: name, digest (DIGEST_LENGTH hex digits), source path."""
    return [{"name": name, "digest": table["sha256"][:DIGEST_LENGTH], "source": table["path"]}
            for name, table in record["tables"].items()]


def dataset_inputs(entries: list[dict[str, str]]) -> list[DatasetInput]:
    """MLflow dataset inputs of `dataset_entries`, each tagged with its role (mlflow.data.context)."""
    from mlflow.entities import Dataset, DatasetInput, InputTag

    return [DatasetInput(Dataset(e["name"], e["digest"], "local", e["source"]),
                         [InputTag("mlflow.data.context", CONTEXTS.get(e["name"], e["name"]))]) for e in entries]


def log_dataset(store: StoreInfo, record: dict[str, Any]) -> None:
    """Create the experiment's dataset rows of the Π tables, as inputs of the parent sweep run (the one writer).

    Idempotent: logging the same tables again links nothing new; new tables (another digest) add rows.
    """
    client(store.tracking_uri).log_inputs(store.sweep_run_id, dataset_inputs(dataset_entries(record)))

"""JSON and NPZ records of the evaluation stage, written atomically; non-finite numbers become null."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lpvkit.io import atomic_write, jsonable


def write_json(path: Path | str, record: Mapping[str, Any]) -> Path:
    """Write ``record`` as indented, strict JSON through a temporary file (a killed job leaves no half file)."""
    path = Path(path)
    with atomic_write(path, "w") as handle:
        json.dump(jsonable(record), handle, indent=1, allow_nan=False)
        handle.write("\n")
    return path


def read_json(path: Path | str) -> dict[str, Any]:
    """Read a JSON record, naming the file when it is missing."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no {path.name} at {path}: run the stage that writes it first")
    return json.loads(path.read_text())


def read_optional_json(path: Path | str) -> dict[str, Any]:
    """A JSON record's content, or {} when the file does not exist (yet): a cell folder may be partial."""
    path = Path(path)
    return json.loads(path.read_text()) if path.is_file() else {}


def write_npz(path: Path | str, **arrays: np.ndarray) -> Path:
    """Write plain arrays to an .npz atomically (read back with allow_pickle=False)."""
    path = Path(path)
    with atomic_write(path, "wb") as handle:
        np.savez(handle, **{k: np.asarray(v) for k, v in arrays.items()})
    return path


def as_float(value: Any) -> float:
    """A JSON number (None for a non-finite one) back to float, None → nan."""
    return float("nan") if value is None else float(value)

"""Plain file I/O of every stage: atomic writes (a job killed mid-write never leaves a file a later run would take
as valid), JSON-ready values, and JSON and NPZ records (non-finite numbers written as null)."""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np


@contextlib.contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``, on error removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; results are meant to be shared
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_write(path: Path | str, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; it replaces ``path`` only if the block succeeds."""
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as handle:
        yield handle


def jsonable(value: Any) -> Any:
    """Plain-Python copy of nested dicts/lists/arrays for json.dump; nan and ±inf become None (valid JSON)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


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


def json_argument(text: str | None, option: str) -> dict[str, Any] | None:
    """A JSON object given on the command line: the path of a JSON file, or inline JSON (starting with ``{``).

    The workflow passes long settings as files, so that a job's shell line stays short; inline JSON stays
    accepted for calls by hand.

    Parameters
    ----------
    text : str or None
        The option's value: inline JSON starting with ``{``, else the path of a file holding a JSON object.
    option : str
        The option's name (e.g. ``--settings``), for the error messages.

    Returns
    -------
    dict or None
        The object; None when the option was not given.

    Raises
    ------
    ValueError
        When the text or the file is not valid JSON or holds no JSON object.
    FileNotFoundError
        When the value is a path with no file there.
    """
    if text is None:
        return None
    source = option
    if not text.lstrip().startswith("{"):
        path = Path(text)
        if not path.is_file():
            raise FileNotFoundError(f"{option} {text}: no such file (give a JSON file, or inline JSON starting with '{{')")
        source, text = f"{option} {path}", path.read_text()
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{source} is not valid JSON: {error}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{source} must be a JSON object")
    return value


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

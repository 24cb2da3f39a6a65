"""The stack cache of ``train-dnn``: a cell trained in a stacked run is reused only if it was trained for the same request.

Snakemake's stacked job trains every DNN cell of the sweep into a stack folder and writes a manifest;
then one job per cell moves its result into the sweep (`take_from_stack`) if the entry's
``request.json`` equals what the cell would be trained with now (`cell_request`: protocol, seeds,
data files by `file_identity`, lpvkit version), else the cell trains alone.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from lpvkit.cells import REDUCTION_JSON
from lpvkit.io import jsonable, write_json

from .protocol import DNNProtocol

__all__ = ["REQUEST_JSON", "cell_request", "file_identity", "take_from_stack", "write_manifest"]

REQUEST_JSON = "request.json"


def file_identity(path: str | Path | None) -> list[Any] | None:
    """Return what identifies an input file's content: it changes whenever the file is rewritten.

    Parameters
    ----------
    path : str or Path or None
        The file.

    Returns
    -------
    list or None
        [absolute path, size in bytes, mtime in ns], or None for no file.
    """
    if path is None:
        return None
    stat = os.stat(path)
    return [str(Path(path).resolve()), stat.st_size, stat.st_mtime_ns]


def cell_request(cell: str, protocol: DNNProtocol, args: argparse.Namespace, system: Any) -> dict[str, Any]:
    """Return everything that shapes a trained cell: a stacked result is reused for a cell only if this matches.

    Parameters
    ----------
    cell : str
        Cell name, e.g. "dnn/minmax/n3".
    protocol : DNNProtocol
        The cell's protocol.
    args : argparse.Namespace
        The train-dnn arguments (seed, route, max_rows, data files).
    system : System
        The system the Π tables were written for.

    Returns
    -------
    dict
        The request, JSON-ready (what request.json holds).
    """
    from lpvkit import __version__

    return jsonable(
        {
            "cell": cell,
            "protocol": protocol.to_dict(),
            "seed": args.seed,
            "system": system.name,
            "parameter_hash": system.parameter_hash,
            "route": args.route,
            "max_rows": args.max_rows,
            "train": file_identity(args.train),
            "validation": file_identity(args.validation),
            "lpvkit": __version__,
        }
    )


def take_from_stack(entry: Path, folder: Path, request: dict[str, Any]) -> bool:
    """Move a complete cell trained in a stack into its sweep folder if it was trained for ``request``.

    The entry is used once: its files are moved (os.replace, then touched so they are newer than the
    stack's manifest), reduction.json last; a later run of the same cell finds no entry and trains it alone.

    Parameters
    ----------
    entry : Path
        The cell's folder in the stack.
    folder : Path
        The cell's folder in the sweep.
    request : dict
        The cell's `cell_request` now.

    Returns
    -------
    bool
        Whether the cell was taken from the stack.
    """
    request_file = entry / REQUEST_JSON
    if not (entry / REDUCTION_JSON).is_file() or not request_file.is_file():
        return False
    if json.loads(request_file.read_text()) != request:
        return False
    folder.mkdir(parents=True, exist_ok=True)
    names = sorted(p.name for p in entry.iterdir() if p.is_file() and p.name != REDUCTION_JSON) + [REDUCTION_JSON]
    for name in names:
        target = folder / name
        os.replace(entry / name, target)
        os.utime(target)
    for emptied in (entry, entry.parent, entry.parent.parent):  # {method}/{norm}/n{n}: drop emptied folders
        try:
            emptied.rmdir()
        except OSError:
            break
    return True


def write_manifest(path: Path, out_root: Path, requests: dict[str, dict[str, Any]]) -> None:
    """Write the manifest of a finished run: its cells, its output folder and each cell's request.

    Parameters
    ----------
    path : Path
        The manifest file (JSON, written atomically).
    out_root : Path
        The folder the cells were written to.
    requests : dict of str to dict
        Each cell's `cell_request`.
    """
    write_json(Path(path), {"cells": list(requests), "out": str(out_root), "requests": requests})

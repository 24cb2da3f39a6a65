"""Saving and loading reduced affine LPV models: `model.npz` (what lpvkit reads) and `model.mat` (MATLAB).

Both files are written atomically (a temporary file in the same folder, then os.replace), the
`.mat` first, so a folder with `model.npz` always holds a complete model. `model.npz` is read with
allow_pickle=False: every value is a plain array, strings included.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from lpvkit.io import atomic_write

from .lpv_model import AffineLPV
from .scheduling_map import SCHEDULING_MAPS, scheduling_map_from_arrays

FORMAT_VERSION = 1
MODEL_NPZ = "model.npz"
MODEL_MAT = "model.mat"
_MAP = "map."
_EXTRA = "extra."


class ModelFormatError(ValueError):
    """A model folder that this lpvkit cannot read as it is (other format version, other Γ layout)."""


def _atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Write `path` through a temporary file in the same folder, then os.replace, so readers never see half a file."""
    with atomic_write(path, "wb") as handle:
        write(handle)


def _flatten(values: Mapping[str, Any], prefix: str) -> dict[str, np.ndarray]:
    """Flatten nested mappings to 'prefix.key.sub' plain (non-object) arrays for np.savez."""
    out: dict[str, np.ndarray] = {}
    for key, value in values.items():
        if "." in str(key):
            raise ValueError(f"extra keys must not contain '.', got {key!r}")
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{prefix}{key}."))
            continue
        arr = np.asarray(value)
        if arr.dtype == object:
            raise TypeError(f"extra value {prefix}{key} is not a plain array, number or string")
        out[f"{prefix}{key}"] = arr
    return out


def _unflatten(arrays: Mapping[str, np.ndarray], prefix: str) -> dict[str, Any]:
    """Invert `_flatten`: 0-d arrays become Python scalars/strings."""
    out: dict[str, Any] = {}
    for key, arr in arrays.items():
        if not key.startswith(prefix):
            continue
        *parents, leaf = key[len(prefix) :].split(".")
        node = out
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = arr.item() if arr.ndim == 0 else arr
    return out


def _package_version() -> str:
    """Return lpvkit's version for provenance."""
    from lpvkit import __version__

    return __version__


def _npz_payload(model: AffineLPV, extra: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Collect everything `load_model` needs as named plain arrays."""
    smap = model.scheduling_map
    payload = {
        "format_version": np.int64(FORMAT_VERSION),
        "lpvkit_version": np.str_(_package_version()),
        "M0": model.M0,
        "M": model.M,
        "n_x": np.int64(model.n_x),
        "n_u": np.int64(model.n_u),
        "names": np.array(model.names, dtype=str),
        "entry_matrix": np.array([m for m, _, _ in model.entries], dtype=str),
        "entry_row": np.array([r for _, r, _ in model.entries], dtype=np.int64),
        "entry_col": np.array([c for _, _, c in model.entries], dtype=np.int64),
        # the shared positions (copies) of the entries: Γ column, matrix, row, col, coefficient
        "copy_source": np.array([j for j, group in enumerate(model.copies) for _ in group], dtype=np.int64),
        "copy_matrix": np.array([m for group in model.copies for m, _, _, _ in group], dtype=str).reshape(-1),
        "copy_row": np.array([r for group in model.copies for _, r, _, _ in group], dtype=np.int64),
        "copy_col": np.array([c for group in model.copies for _, _, c, _ in group], dtype=np.int64),
        "copy_coefficient": np.array([k for group in model.copies for *_, k in group], dtype=np.float64),
        "method": np.str_(model.method),
        "system_name": np.str_(model.system_name or ""),
        "embedding_route": np.str_(model.embedding_route or ""),
        "map_kind": np.str_(smap.kind if smap is not None else ""),
    }
    if smap is not None:
        payload.update({f"{_MAP}{k}": np.asarray(v) for k, v in smap.to_arrays().items()})
    payload.update(_flatten(extra, _EXTRA))
    return payload


def _mat_payload(model: AffineLPV, extra: Mapping[str, Any]) -> dict[str, Any]:
    """Collect the MATLAB view: M̂_0 split into A0/B0, stacks A_i(:,:,k), B_i(:,:,k), names, map arrays."""
    n_x = model.n_x
    smap = model.scheduling_map
    payload: dict[str, Any] = {
        "README": (
            "Reduced affine LPV model [A B](theta) = M0 + sum_k theta(k) M(k,:,:); A = A0 + sum_k theta(k) A_i(:,:,k), "
            "B = B0 + sum_k theta(k) B_i(:,:,k). names are 0-based entry names of Gamma; entry_index gives the "
            "same entries 1-based as (row, column) in M0 = [A0 B0]."
        ),
        "format_version": FORMAT_VERSION,
        "M0": model.M0,
        "M": model.M,
        "A0": model.M0[:, :n_x],
        "B0": model.M0[:, n_x:],
        "A_i": np.moveaxis(model.M[:, :, :n_x], 0, -1),
        "B_i": np.moveaxis(model.M[:, :, n_x:], 0, -1),
        "names": np.array(model.names, dtype=object).reshape(-1, 1),
        "entry_index": np.column_stack([model._rows + 1, model._cols + 1]).astype(np.float64),
        "method": model.method,
        "system_name": model.system_name or "",
        "embedding_route": model.embedding_route or "",
        "map_kind": smap.kind if smap is not None else "",
    }
    if smap is not None:
        payload.update({f"map_{k}": np.asarray(v) for k, v in smap.to_arrays().items()})
    if extra:
        payload["extra"] = dict(extra)
    return payload


def save_model(model: AffineLPV, directory: str | os.PathLike, extra: Mapping[str, Any] | None = None) -> Path:
    """Write `model.npz` and `model.mat` into `directory` (created if needed) and return the npz path.

    `extra` (merged over `model.extra`) holds further metadata such as the region box: nested
    mappings of arrays, numbers or strings.

    Parameters
    ----------
    model : AffineLPV
        The reduced model to save.
    directory : str or os.PathLike
        The model folder.
    extra : Mapping of str to Any, optional
        Further metadata, merged over `model.extra`.

    Returns
    -------
    pathlib.Path
        The path of `model.npz`.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    merged = {**model.extra, **(extra or {})}
    npz = _npz_payload(model, merged)
    mat = _mat_payload(model, merged)
    import scipy.io  # here: every process that loads a model would pay its import

    _atomic_write(directory / MODEL_MAT, lambda f: scipy.io.savemat(f, mat, long_field_names=True, do_compression=True))
    _atomic_write(directory / MODEL_NPZ, lambda f: np.savez(f, **npz))
    return directory / MODEL_NPZ


def build_embedding(system_name: str, route: str | None = None) -> Any:
    """Rebuild a system's embedding by name (and factorization route) via `lpvkit.systems.get_system`."""
    from lpvkit.systems import get_system

    system = get_system(system_name)
    return system.embedding(route=route) if route else system.embedding()


def load_model(directory: str | os.PathLike, embedding: Any = None) -> AffineLPV:
    """Load the model saved in `directory`, with a working `schedule`.

    Parameters
    ----------
    directory : str or os.PathLike
        A folder written by `save_model`.
    embedding : Embedding, optional
        The embedding the scheduling map needs (used when it is on the model's route, e.g. the sweep's
        embedding for its cells); None, or one on another route, to rebuild it from the saved system name
        and route.

    Returns
    -------
    AffineLPV
        The model, its scheduling map included.

    Raises
    ------
    FileNotFoundError
        If `directory` has no `model.npz`.
    ModelFormatError
        If the file has another format version, or the embedding no longer has the saved Γ layout.
    """
    directory = Path(directory)
    path = directory / MODEL_NPZ
    if not path.is_file():
        raise FileNotFoundError(f"no {MODEL_NPZ} in {directory}: not a reduced-model folder, or its cell has not run")
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    version = int(arrays["format_version"]) if "format_version" in arrays else None
    if version != FORMAT_VERSION:
        raise ModelFormatError(
            f"{path} has model format version {version}, this lpvkit reads version {FORMAT_VERSION}: "
            f"rerun the cell that wrote {directory}: snakemake --cores 2 -R {path} (with the run's --configfile, if any)"
        )
    names = tuple(str(s) for s in arrays["names"])
    entries = tuple(zip(map(str, arrays["entry_matrix"]), map(int, arrays["entry_row"]), map(int, arrays["entry_col"])))
    copies: list[list[tuple[str, int, int, float]]] = [[] for _ in entries]
    for j, m, r, c, k in zip(*(arrays.get(f"copy_{f}", ()) for f in ("source", "matrix", "row", "col", "coefficient"))):
        copies[int(j)].append((str(m), int(r), int(c), float(k)))
    system_name = str(arrays["system_name"]) or None
    route = str(arrays["embedding_route"]) or None
    kind = str(arrays["map_kind"])
    smap = None
    if kind:
        map_arrays = {k[len(_MAP) :]: v for k, v in arrays.items() if k.startswith(_MAP)}
        needs = kind in SCHEDULING_MAPS and SCHEDULING_MAPS[kind].needs_embedding
        if needs and embedding is not None and route and getattr(embedding, "route", route) != route:
            embedding = None  # the model was reduced on another factorization route than the one given
        if needs and embedding is None:
            if system_name is None:
                raise ModelFormatError(f"{path} has no system name to rebuild its embedding from: pass embedding=")
            embedding = build_embedding(system_name, route)
        if needs and tuple(embedding.names) != names:
            raise ModelFormatError(
                f"the embedding of system {system_name!r} no longer has the Γ layout {path} was fitted on "
                f"(entries or order changed): rerun the cell that wrote {directory}: snakemake --cores 2 -R {path}"
            )
        smap = scheduling_map_from_arrays(kind, map_arrays, embedding)
    return AffineLPV(
        arrays["M0"],
        arrays["M"],
        names,
        entries,
        smap,
        str(arrays["method"]),
        system_name,
        route,
        _unflatten(arrays, _EXTRA),
        copies,
    )

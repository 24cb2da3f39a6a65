"""The sweep cell contract, one place for every stage: a cell's key, its names and folder, its cell.json.

A sweep cell is one reduced model: a reduction method, a normalization of Π and a reduced scheduling
dimension n_θ̂. Its key is written ``{method}/{norm}/n{n}`` (e.g. ``pca/minmax/n3``); that name is also
the cell's folder below the sweep folder (``results/sweep/pca/minmax/n3/``), and with dashes the stem of
its log and benchmark files (``pca-minmax-n3``). The vocabularies come from the libraries that define
them, so a new one is added there and only there:

- normalizations: `lpvkit.reduction.NORMALIZATION_KINDS`;
- methods: `lpvkit.reduction.PCA_METHODS` (a PCA scheduling map; one job per cell), and the DNN methods
  ``dnn`` and ``dnn-{preset}`` for every preset of `lpvkit.reduction.dnn.protocol.PROTOCOLS` (trained
  together in one stacked job).

A cell's reduction writes its model and ``reduction.json`` (`write_reduction_json`); the regions stage
then writes its regions and ``cell.json``. A cell folder is complete once its cell.json exists:
`write_cell_json` writes it, last and atomically, and `read_cell_json` reads it.

Cells whose methods fit the same scheduling map ψ̂ share its boxes: `map_name` names the map
(pca-ls keeps PCA's map; every other method has its own), and `CellKey.map_key` is the key of a
cell's boxes, built once per map in ``results/regions/{map}/{norm}/n{n}/boxes.json``.

Snakemake rules take their wildcard constraints (`wildcard_constraints`) and cell lists (`sweep_keys`)
from here too. This module is light (nothing beyond NumPy): the Snakefile
and the commands import it.
"""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lpvkit.io import write_json
from lpvkit.reduction import NORMALIZATION_KINDS, PCA_METHODS, check_kind

CELL_JSON = "cell.json"
REDUCTION_JSON = "reduction.json"
BOXES_JSON = "boxes.json"
DNN_METHOD = "dnn"
_METHOD = r"[a-z0-9]+(?:-[a-z0-9]+)*"  # method and normalization names: lower-case words joined by dashes
_NAME = re.compile(rf"^(?P<method>{_METHOD})/(?P<norm>{_METHOD})/n(?P<n>[0-9]+)$")
_FOLDER = re.compile(r"^n(?P<n>[0-9]+)$")


def dnn_presets() -> tuple[str, ...]:
    """The DNN protocol presets (``dnn-{preset}`` methods), from `lpvkit.reduction.dnn.protocol`."""
    from lpvkit.reduction.dnn.protocol import PROTOCOLS

    return tuple(PROTOCOLS)


def is_dnn(method: str) -> bool:
    """Whether a method is a DNN reduction: ``dnn`` or ``dnn-{preset}`` (known preset or not)."""
    return method == DNN_METHOD or method.startswith(f"{DNN_METHOD}-")


def is_pca(method: str) -> bool:
    """Whether a method fits a PCA scheduling map (`lpvkit.reduction.PCA_METHODS`)."""
    return method in PCA_METHODS


def methods() -> tuple[str, ...]:
    """Every method a sweep may hold: the PCA methods, ``dnn`` and ``dnn-{preset}`` for each preset."""
    return (*PCA_METHODS, DNN_METHOD, *(f"{DNN_METHOD}-{preset}" for preset in dnn_presets()))


def map_name(method: str) -> str:
    """The name of the scheduling map a method fits: the method whose map it keeps, else the method itself.

    pca-ls keeps PCA's map (it re-fits only M̂), so "pca-ls" and "pca" both name the map "pca" and share
    its boxes (`lpvkit.reduction.pca_methods.PCA_REGISTRY`).
    """
    from lpvkit.reduction.pca_methods import PCA_REGISTRY

    entry = PCA_REGISTRY.get(method)
    return entry.shares_map_of or method if entry is not None else method


def map_names() -> tuple[str, ...]:
    """Every scheduling-map name a sweep may hold (the {map} wildcard of the boxes rule)."""
    return tuple(dict.fromkeys(map_name(m) for m in methods()))


def check_method(method: str) -> str:
    """`method` if it is one of `methods()`, else ValueError naming the allowed ones."""
    if method not in methods():
        raise ValueError(f"unknown reduction method {method!r}; allowed: {', '.join(methods())}")
    return method


@dataclass(frozen=True, order=True)
class CellKey:
    """A sweep cell's key: method (pca, pca-ls, dnn, dnn-{preset}), normalization (std, minmax, none), n_θ̂ ≥ 1."""

    method: str
    normalization: str
    n: int

    @property
    def name(self) -> str:
        """The cell's name, e.g. "pca/minmax/n3" (also its folder below the sweep folder)."""
        return f"{self.method}/{self.normalization}/n{self.n}"

    @property
    def stem(self) -> str:
        """The stem of the cell's log and benchmark files, e.g. "pca-minmax-n3"."""
        return f"{self.method}-{self.normalization}-n{self.n}"

    def folder(self, sweep: Path | str) -> Path:
        """The cell's folder below a sweep folder."""
        return Path(sweep) / self.method / self.normalization / f"n{self.n}"

    @property
    def map_key(self) -> CellKey:
        """The key of the cell's scheduling map and boxes: ``pca/{norm}/n{n}`` for pca-ls, else the cell's own."""
        return CellKey(map_name(self.method), self.normalization, self.n)

    def checked(self) -> CellKey:
        """The key itself, once its method, normalization and n are known to be valid (else ValueError)."""
        check_method(self.method)
        check_kind(self.normalization)
        if self.n < 1:
            raise ValueError(f"cell {self.name}: n must be >= 1")
        return self

    @classmethod
    def parse(cls, name: str) -> CellKey:
        """The key of a cell name such as "pca/minmax/n3", checked; ValueError naming the form otherwise."""
        match = _NAME.match(name.strip())
        if match is None:
            raise ValueError(f"cell {name!r} is not of the form {{method}}/{{norm}}/n{{n}}, e.g. pca/minmax/n3")
        try:
            return cls(match["method"], match["norm"], int(match["n"])).checked()
        except ValueError as error:
            raise ValueError(f"cell {name!r}: {error}") from None

    @classmethod
    def from_folder(cls, directory: Path | str) -> CellKey:
        """The key of a cell folder .../{method}/{norm}/n{n}, read from its path (not checked: any method)."""
        directory = Path(directory)
        match = _FOLDER.match(directory.name)
        if match is None or len(directory.parts) < 3:
            raise ValueError(f"{directory} is not a sweep cell folder of the form .../{{method}}/{{norm}}/n{{n}}")
        return cls(directory.parent.parent.name, directory.parent.name, int(match["n"]))

    @classmethod
    def from_stem(cls, stem: str) -> CellKey | None:
        """The key of a log or benchmark file stem "pca-minmax-n3", or None if the stem names no cell."""
        norms = "|".join(NORMALIZATION_KINDS)
        match = re.match(rf"^(?P<method>{_METHOD})-(?P<norm>{norms})-n(?P<n>[0-9]+)$", stem)
        return cls(match["method"], match["norm"], int(match["n"])) if match else None


def sweep_keys(methods_: Iterable[str], normalizations: Iterable[str], ns: Iterable[int]) -> list[CellKey]:
    """Every cell of a sweep, method-major then normalization then n (the order `snakemake.io.expand` uses)."""
    return [CellKey(m, k, int(n)) for m, k, n in itertools.product(methods_, normalizations, ns)]


def wildcard_constraints(methods_: Iterable[str] | None = None) -> dict[str, str]:
    """Snakemake wildcard constraints of the cell wildcards {method}, {norm}, {n}.

    `methods_` limits {method} to the given methods (e.g. `PCA_METHODS` for the PCA rule); by default
    any method-like name.
    """
    method = "|".join(methods_) if methods_ is not None else _METHOD
    return {"method": method, "norm": "|".join(NORMALIZATION_KINDS), "n": r"[0-9]+"}


def write_reduction_json(directory: Path | str, summary: dict[str, Any]) -> Path:
    """Write the reduction's summary of a cell (reduction.json), after its model: what the regions stage reads."""
    return write_json(Path(directory) / REDUCTION_JSON, summary)


def write_cell_json(directory: Path | str, summary: dict[str, Any]) -> Path:
    """Write a cell's cell.json atomically; write it last: its presence marks a complete cell folder."""
    return write_json(Path(directory) / CELL_JSON, summary)


def read_cell_json(directory: Path | str) -> dict[str, Any]:
    """A cell's cell.json, with the rebuild command in the error when the cell is not complete."""
    path = Path(directory) / CELL_JSON
    if not path.is_file():
        key = CellKey.from_folder(directory)
        raise FileNotFoundError(f"no {CELL_JSON} in {directory}: the cell {key.name} is not complete; rebuild it with "
                                f"snakemake --cores 2 -R {path}")
    return json.loads(path.read_text())

"""Sweep cells on disk: the folder layout results/sweep/{method}/{norm}/n{n}/ and loading a cell's model."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # importing the reduction package pulls in scikit-learn: only loaders need it
    from lpvkit.reduction.affine import AffineLPV

CELL_DIR = re.compile(r"^n(?P<n>[0-9]+)$")


@dataclass(frozen=True, order=True)
class CellKey:
    """A sweep cell's name parts: method (pca, pca-ls, dnn, ...), normalization (std, minmax), n_θ̂."""

    method: str
    normalization: str
    n: int

    @property
    def name(self) -> str:
        """The cell's name, e.g. "pca/minmax/n3" (also its path below the sweep folder)."""
        return f"{self.method}/{self.normalization}/n{self.n}"


def cell_key(directory: Path | str) -> CellKey:
    """The key of a cell folder .../{method}/{norm}/n{n}, read from its path (the layout is the contract)."""
    directory = Path(directory)
    match = CELL_DIR.match(directory.name)
    if match is None or len(directory.parts) < 3:
        raise ValueError(f"{directory} is not a sweep cell folder of the form .../{{method}}/{{norm}}/n{{n}}")
    return CellKey(directory.parent.parent.name, directory.parent.name, int(match["n"]))


def load_cell_model(directory: Path | str) -> "AffineLPV":
    """Load a cell's model.npz (any scheduling-map kind: PCA, DNN, ...)."""
    from lpvkit.reduction.model_io import load_model

    return load_model(directory)

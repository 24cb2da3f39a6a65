"""The zero-wind scheduling map (kind "zero-wind"): a model's own map of (x, u), joined by exact entries of B_w(x, u, 0).

The paper's formulation of a windy system schedules a reduced model at w = 0 and lets the wind enter only
through the exact B_w(x, u, 0) (`lpvkit.evaluation.wind_study`). As a model of the zero-wind view
(`lpvkit.systems.wind_input.wind_as_input(system, at_zero=True)`, inputs u' = [u; w]) its scheduling is
θ̂' = [ψ̂(x, u), γ_w(x, u')], ψ̂ the reduced model's own map and γ_w the varying entries of B_w(x, u, 0),
passed through. A PCA map folds into one PCA map of the view (`wind_study.zero_wind_model`); any other map
(the DNN's MLP) is joined by this one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .samples import as_samples
from .scheduling_map import SchedulingMap, scheduling_map_from_arrays

__all__ = ["ZeroWindSchedulingMap"]

_BASE = "base."


class ZeroWindSchedulingMap(SchedulingMap, kind="zero-wind"):
    """θ̂' = [ψ̂(x, u), Γ_p(x, u')]: a map of (x, u) and the ``passthrough`` entries of the view's Γ, in that order.

    Parameters
    ----------
    base : SchedulingMap
        The reduced model's own map ψ̂(x, u), of the base system's states and inputs; one that does not
        evaluate an embedding (``needs_embedding`` false: the DNN's MLP).
    embedding : Embedding
        The zero-wind view's embedding, Γ(x, u') with u' = [u; w].
    passthrough : sequence of int
        The positions, in ``embedding.names``, of the entries passed through (the varying B_w(x, u, 0) entries).
    n_u : int
        The base system's number of inputs: the first n_u columns of u' are u.

    Raises
    ------
    ValueError
        If the base map needs an embedding of its own, or a position is not one of the embedding's entries.
    """

    needs_embedding = True

    def __init__(self, base: SchedulingMap, embedding: Any, passthrough: Sequence[int], n_u: int) -> None:
        if base.needs_embedding:
            raise ValueError(f"the zero-wind map joins maps of (x, u) alone; a {base.kind!r} map evaluates an embedding of its "
                             "own (a PCA map folds into one PCA map of the view instead: wind_study.zero_wind_model)")
        self.base = base
        self.embedding = embedding
        self.passthrough = np.asarray(passthrough, dtype=np.int64).ravel().copy()
        self.n_u = int(n_u)
        n_entries = len(embedding.names)
        if self.passthrough.size and (self.passthrough.min() < 0 or self.passthrough.max() >= n_entries):
            raise ValueError(f"passthrough positions {self.passthrough.tolist()} are not all among the embedding's {n_entries} entries")

    @property
    def n_theta_hat(self) -> int:
        """The base map's θ̂ and the entries passed through."""
        return self.base.n_theta_hat + self.passthrough.size

    def __call__(self, x: ArrayLike, u: ArrayLike, w: ArrayLike | None = None) -> NDArray[np.float64]:
        """Return [ψ̂(x, u), Γ_p(x, u')], shape (N, n_theta_hat).

        Parameters
        ----------
        x : array_like, shape (N, n_x)
            States in the system's units.
        u : array_like, shape (N, n_u + n_w)
            The view's inputs u' = [u; w] (w in m/s).
        w : None
            The view has no disturbances; must be None.

        Returns
        -------
        ndarray, shape (N, n_theta_hat)
            θ̂'.
        """
        if w is not None:
            raise ValueError("the zero-wind map takes the wind as the last inputs of u' = [u; w], not as w")
        x, inputs = as_samples(x, "x"), as_samples(u, "u")
        gamma = np.asarray(self.embedding.gamma(x, inputs), dtype=np.float64)
        return np.hstack([self.base(x, inputs[:, : self.n_u]), gamma[:, self.passthrough]])

    def to_arrays(self) -> dict[str, NDArray]:
        """Return the base map's arrays (prefixed ``base.``), its kind, the passthrough positions and n_u.

        Returns
        -------
        dict of str to ndarray
            "base_kind", "passthrough", "n_u" and "base.{name}" for each of the base map's arrays.
        """
        arrays = {f"{_BASE}{name}": value for name, value in self.base.to_arrays().items()}
        return {**arrays, "base_kind": np.array(self.base.kind), "passthrough": self.passthrough, "n_u": np.array(self.n_u)}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, NDArray], embedding: Any = None) -> ZeroWindSchedulingMap:
        """Rebuild from `to_arrays` output and the zero-wind view's embedding.

        Parameters
        ----------
        arrays : Mapping of str to ndarray
            As `to_arrays` returns them.
        embedding : Embedding
            The zero-wind view's embedding (required despite the default None, which raises).

        Returns
        -------
        ZeroWindSchedulingMap
            The rebuilt map.

        Raises
        ------
        ValueError
            If `embedding` is None.
        """
        if embedding is None:
            raise ValueError("the zero-wind map needs the zero-wind view's embedding to evaluate the B_w entries")
        base_arrays = {name[len(_BASE):]: value for name, value in arrays.items() if name.startswith(_BASE)}
        base = scheduling_map_from_arrays(str(arrays["base_kind"]), base_arrays)
        return cls(base, embedding, arrays["passthrough"], int(arrays["n_u"]))

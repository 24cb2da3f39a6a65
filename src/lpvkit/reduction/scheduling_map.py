"""Scheduling maps ψ̂(x, u) -> θ̂ of reduced LPV models, stored as plain arrays, and the PCA map.

Samples are in rows everywhere: x (N, n_x), u (N, n_u), θ̂ (N, n), Γ (N, n_Π).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from importlib import import_module
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
SCHEDULING_MAPS: dict[str, type[SchedulingMap]] = {}


class SchedulingMap(ABC):
    """A map ψ̂(x, u) -> θ̂ that can be stored as plain arrays, so reduced models save without pickle.

    Subclasses register themselves by kind: `class DNNSchedulingMap(SchedulingMap, kind="dnn")`.
    `load_model` then rebuilds them with `from_arrays`; `needs_embedding` says whether that needs
    the system's embedding (the PCA map evaluates Γ(x, u) through it, an MLP map does not).

    The base class takes no parameters; see the subclasses for theirs.
    """

    kind: ClassVar[str]
    needs_embedding: ClassVar[bool] = False

    def __init_subclass__(cls, kind: str | None = None, **kwargs: Any) -> None:
        """Register a concrete subclass under `kind` so a saved model names its map by a string."""
        super().__init_subclass__(**kwargs)
        if kind is not None:
            known = SCHEDULING_MAPS.get(kind)
            if known is not None and (known.__module__, known.__qualname__) != (cls.__module__, cls.__qualname__):
                raise ValueError(f"scheduling map kind {kind!r} is already registered by {SCHEDULING_MAPS[kind].__name__}")
            cls.kind = kind
            SCHEDULING_MAPS[kind] = cls

    @property
    @abstractmethod
    def n_theta_hat(self) -> int:
        """Number of reduced scheduling variables the map returns."""

    @abstractmethod
    def __call__(self, x: ArrayLike, u: ArrayLike, w: ArrayLike | None = None) -> NDArray[np.float64]:
        """Return θ̂ (N, n_theta_hat) for states x (N, n_x) and inputs u (N, n_u)."""

    @abstractmethod
    def to_arrays(self) -> dict[str, NDArray]:
        """Return the map's parameters as named arrays (what `save_model` writes).

        Returns
        -------
        dict of str to ndarray
            The arrays `from_arrays` rebuilds the map from.
        """

    @classmethod
    @abstractmethod
    def from_arrays(cls, arrays: Mapping[str, NDArray], embedding: Any = None) -> SchedulingMap:
        """Rebuild the map from `to_arrays` output (and the embedding where `needs_embedding`).

        Parameters
        ----------
        arrays : Mapping of str to ndarray
            The output of `to_arrays`.
        embedding : Embedding, optional
            The system's embedding, required where `needs_embedding`.

        Returns
        -------
        SchedulingMap
            The rebuilt map.
        """


# Kinds defined outside this module, imported on first use so loading a saved model needs no extra import.
MAP_MODULES: dict[str, str] = {"dnn": "lpvkit.reduction.dnn.scheduling_map", "zero-wind": "lpvkit.reduction.zero_wind_map"}


def scheduling_map_from_arrays(kind: str, arrays: Mapping[str, NDArray], embedding: Any = None) -> SchedulingMap:
    """Rebuild a registered scheduling map of `kind` from its arrays (importing its module if known).

    Parameters
    ----------
    kind : str
        The registered kind, e.g. "pca" or "dnn".
    arrays : Mapping of str to ndarray
        The map's arrays, as its `to_arrays` returned them.
    embedding : Embedding, optional
        The system's embedding, for the maps that need it.

    Returns
    -------
    SchedulingMap
        The rebuilt map.

    Raises
    ------
    ValueError
        If `kind` is not registered.
    """
    if kind not in SCHEDULING_MAPS and kind in MAP_MODULES:
        import_module(MAP_MODULES[kind])
    if kind not in SCHEDULING_MAPS:
        raise ValueError(
            f"unknown scheduling map kind {kind!r}: registered kinds are {sorted(SCHEDULING_MAPS)} "
            "(import the module that defines it first)"
        )
    return SCHEDULING_MAPS[kind].from_arrays(arrays, embedding)


def _embedding_gamma(embedding: Any, x: ArrayLike, u: ArrayLike, w: ArrayLike | None) -> NDArray[np.float64]:
    """Evaluate Γ(x, u[, w]) through the embedding, passing w only when given."""
    gamma = embedding.gamma(x, u) if w is None else embedding.gamma(x, u, w)
    return np.asarray(gamma, dtype=np.float64)


class PCASchedulingMap(SchedulingMap, kind="pca"):
    """ψ̂(x, u) = U_sᵀ S (Γ(x, u) - Π_c): the PCA map, evaluated through the full embedding's Γ.

    Parameters
    ----------
    embedding : Embedding
        The embedding that evaluates Γ(x, u[, w]) (n_Π entries).
    center : array_like, shape (n_Π,)
        The normalizer's centre Π_c.
    scale : array_like, shape (n_Π,)
        The normalizer's scale, the diagonal of S.
    components : array_like, shape (n_Π, n)
        U_s, the principal components as columns.

    Raises
    ------
    ValueError
        If the array shapes do not match the embedding's n_Π entries.
    """

    needs_embedding = True

    def __init__(self, embedding: Any, center: ArrayLike, scale: ArrayLike, components: ArrayLike) -> None:
        self.embedding = embedding
        self.center = np.asarray(center, dtype=np.float64).copy()
        self.scale = np.asarray(scale, dtype=np.float64).copy()
        self.components = np.atleast_2d(np.asarray(components, dtype=np.float64)).copy()
        n_entries = len(embedding.names)
        if self.center.shape != (n_entries,) or self.scale.shape != (n_entries,) or self.components.shape[0] != n_entries:
            raise ValueError(
                f"PCA map arrays (center {self.center.shape}, scale {self.scale.shape}, components "
                f"{self.components.shape}) do not match the embedding's {n_entries} entries"
            )

    @classmethod
    def from_reducer(cls, embedding: Any, reducer: Any) -> PCASchedulingMap:
        """Build the map from a fitted `PCAReducer`.

        Parameters
        ----------
        embedding : Embedding
            The embedding the reducer's Γ came from.
        reducer : PCAReducer
            A fitted reducer.

        Returns
        -------
        PCASchedulingMap
            The map θ̂ = U_sᵀ N(Γ(x, u)).
        """
        return cls(embedding, reducer.normalizer_.center_, reducer.normalizer_.scale_, reducer.components_)

    @property
    def n_theta_hat(self) -> int:
        """Number of principal components kept."""
        return self.components.shape[1]

    def __call__(self, x: ArrayLike, u: ArrayLike, w: ArrayLike | None = None) -> NDArray[np.float64]:
        """Return θ̂ = ((Γ(x, u) - center) * scale) @ components, shape (N, n)."""
        return self.of_gamma(_embedding_gamma(self.embedding, x, u, w))

    def of_gamma(self, gamma: ArrayLike) -> NDArray[np.float64]:
        """Return θ̂ = ((Γ - center) * scale) @ components for Γ already evaluated (a Π table's columns).

        Parameters
        ----------
        gamma : array_like, shape (N, n_Π)
            The scheduling entries Γ(x, u), one sample per row, in the embedding's order.

        Returns
        -------
        ndarray, shape (N, n)
            θ̂ of every row, computed as the reduction computed it.
        """
        return ((np.asarray(gamma, dtype=np.float64) - self.center) * self.scale) @ self.components

    def to_arrays(self) -> dict[str, NDArray]:
        """Return center, scale and components.

        Returns
        -------
        dict of str to ndarray
            "center" (n_Π,), "scale" (n_Π,) and "components" (n_Π, n).
        """
        return {"center": self.center, "scale": self.scale, "components": self.components}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, NDArray], embedding: Any = None) -> PCASchedulingMap:
        """Rebuild from `to_arrays` output; the embedding is required (the map evaluates Γ).

        Parameters
        ----------
        arrays : Mapping of str to ndarray
            "center", "scale" and "components", as `to_arrays` returns them.
        embedding : Embedding
            The system's embedding (required despite the default None, which raises).

        Returns
        -------
        PCASchedulingMap
            The rebuilt map.

        Raises
        ------
        ValueError
            If `embedding` is None.
        """
        if embedding is None:
            raise ValueError("the PCA scheduling map needs the system's embedding to evaluate Γ(x, u)")
        return cls(embedding, arrays["center"], arrays["scale"], arrays["components"])

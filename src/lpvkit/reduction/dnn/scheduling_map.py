"""The saved DNN scheduling map ψ̂(x, u) (kind "dnn"): the trained encoder's arrays, evaluated in NumPy.

A reduced model saved by a DNN cell names its map "dnn"; `lpvkit.reduction.scheduling_map.MAP_MODULES`
points that kind here, so loading and scheduling a saved model imports this module and never torch.
The computation is `forward.features`, `forward.normalize` and `forward.encode`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..samples import as_samples
from ..scheduling_map import SchedulingMap
from .forward import encode, features, normalize

__all__ = ["DNNSchedulingMap"]


class DNNSchedulingMap(SchedulingMap, kind="dnn"):
    """ψ̂(x, u) = encoder(N_in(φ(x, u))) in plain NumPy (float64) from the saved weights; no torch, no embedding.

    Parameters
    ----------
    angle_columns : array_like of int
        Columns of [x u] given to the network as sin and cos (rad).
    input_center : array_like, shape (n_features,)
        Center c of the features φ (their units).
    input_scale : array_like, shape (n_features,)
        Scale s of the features (1 / their units).
    hidden_weights, hidden_biases, out_weight, out_bias, bypass_weight : array_like
        The network's arrays, shaped as `forward.encode` takes them (width_0 = n_features).
    n_inputs : int
        Number of columns of [x u] (n_x + n_u).

    Raises
    ------
    ValueError
        If the shapes do not chain.
    """

    needs_embedding = False

    def __init__(
        self,
        angle_columns: ArrayLike,
        input_center: ArrayLike,
        input_scale: ArrayLike,
        hidden_weights: Sequence[ArrayLike],
        hidden_biases: Sequence[ArrayLike],
        out_weight: ArrayLike,
        out_bias: ArrayLike,
        bypass_weight: ArrayLike,
        n_inputs: int,
    ) -> None:
        """Keep the encoder arrays as float64 and check that their shapes chain."""
        self.angle_columns = tuple(int(a) for a in np.atleast_1d(np.asarray(angle_columns, dtype=np.int64)))
        self.input_center = np.asarray(input_center, dtype=np.float64).ravel().copy()
        self.input_scale = np.asarray(input_scale, dtype=np.float64).ravel().copy()
        self.hidden_weights = [np.asarray(W, dtype=np.float64).copy() for W in hidden_weights]
        self.hidden_biases = [np.asarray(b, dtype=np.float64).ravel().copy() for b in hidden_biases]
        self.out_weight = np.atleast_2d(np.asarray(out_weight, dtype=np.float64)).copy()
        self.out_bias = np.asarray(out_bias, dtype=np.float64).ravel().copy()
        self.bypass_weight = np.atleast_2d(np.asarray(bypass_weight, dtype=np.float64)).copy()
        self.n_inputs = int(n_inputs)
        width = self.input_center.size
        for W, b in zip(self.hidden_weights, self.hidden_biases, strict=True):
            if W.shape[0] != width or b.shape != (W.shape[1],):
                raise ValueError(f"hidden layer shapes do not chain: {W.shape} after width {width}, bias {b.shape}")
            width = W.shape[1]
        n = self.out_bias.size
        if self.out_weight.shape != (width, n) or self.bypass_weight.shape != (self.input_center.size, n):
            raise ValueError(
                f"output weight {self.out_weight.shape} / bypass {self.bypass_weight.shape} do not match widths "
                f"({width}, {self.input_center.size}) and n = {n}"
            )
        if self.input_scale.shape != self.input_center.shape:
            raise ValueError("input_center and input_scale must have the same length")
        expected = self.n_inputs + len(self.angle_columns)
        if expected != self.input_center.size:
            raise ValueError(f"{self.n_inputs} inputs with {len(self.angle_columns)} angles give {expected} features, not {self.input_center.size}")

    @property
    def n_theta_hat(self) -> int:
        """Number of reduced scheduling variables."""
        return self.out_bias.size

    def encode(self, Z: ArrayLike) -> NDArray[np.float64]:
        """Return θ̂ for already normalized features.

        Parameters
        ----------
        Z : array_like, shape (N, n_features)
            Normalized features z = N_in(φ).

        Returns
        -------
        ndarray, shape (N, n)
            θ̂ (dimensionless).
        """
        return encode(as_samples(Z, "Z"), self.hidden_weights, self.hidden_biases, self.out_weight, self.out_bias, self.bypass_weight)

    def normalized_features(self, X: ArrayLike) -> NDArray[np.float64]:
        """Return z = N_in(φ(X)).

        Parameters
        ----------
        X : array_like, shape (N, n_x + n_u)
            Rows [x u] in the system's units.

        Returns
        -------
        ndarray, shape (N, n_features)
            The normalized features.
        """
        X = as_samples(X, "X")
        if X.shape[1] != self.n_inputs:
            raise ValueError(f"the DNN map takes {self.n_inputs} columns [x u], got {X.shape[1]}")
        return normalize(features(X, self.angle_columns), self.input_center, self.input_scale)

    def __call__(self, x: ArrayLike, u: ArrayLike, w: ArrayLike | None = None) -> NDArray[np.float64]:
        """Return θ̂ for states and inputs; wind is not an input of the map.

        Parameters
        ----------
        x : array_like, shape (N, n_x)
            States in the system's units.
        u : array_like, shape (N, n_u)
            Inputs.
        w : array_like, optional
            Wind (m/s); ignored.

        Returns
        -------
        ndarray, shape (N, n)
            θ̂.
        """
        return self.encode(self.normalized_features(np.hstack([as_samples(x, "x"), as_samples(u, "u")])))

    def to_arrays(self) -> dict[str, NDArray]:
        """Return the encoder as named plain arrays (hidden layer k as hidden_weight_k / hidden_bias_k).

        Returns
        -------
        dict of str to ndarray
            What `save_model` writes and `from_arrays` reads.
        """
        arrays: dict[str, NDArray] = {
            "angle_columns": np.asarray(self.angle_columns, dtype=np.int64),
            "input_center": self.input_center,
            "input_scale": self.input_scale,
            "out_weight": self.out_weight,
            "out_bias": self.out_bias,
            "bypass_weight": self.bypass_weight,
            "n_inputs": np.int64(self.n_inputs),
            "n_hidden": np.int64(len(self.hidden_weights)),
        }
        for k, (W, b) in enumerate(zip(self.hidden_weights, self.hidden_biases)):
            arrays[f"hidden_weight_{k}"], arrays[f"hidden_bias_{k}"] = W, b
        return arrays

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, NDArray], embedding: Any = None) -> DNNSchedulingMap:
        """Rebuild the map from `to_arrays` output.

        Parameters
        ----------
        arrays : mapping of str to ndarray
            The saved arrays.
        embedding : object, optional
            Not needed (the map does not evaluate Γ); accepted for the common signature.

        Returns
        -------
        DNNSchedulingMap
            The map.
        """
        n_hidden = int(arrays["n_hidden"])
        return cls(
            arrays["angle_columns"],
            arrays["input_center"],
            arrays["input_scale"],
            [arrays[f"hidden_weight_{k}"] for k in range(n_hidden)],
            [arrays[f"hidden_bias_{k}"] for k in range(n_hidden)],
            arrays["out_weight"],
            arrays["out_bias"],
            arrays["bypass_weight"],
            int(arrays["n_inputs"]),
        )

"""One network's weights: what a model of a stack is (`ModelSpec`), how it starts, and what training hands back.

NumPy only. A model's initial weights (Glorot-uniform weights, zero biases, Keras' defaults) and its
per-epoch shuffles come from two independent generators spawned from its seed, so a model starts and
shuffles the same whichever models it trains beside. `pca_init` is the optional PCA start
(protocol init "pca"). Weights are keyed W0, b0, ... (hidden layers), W_out, b_out, W_bypass, W_dec,
b_dec, matrices as (fan_in, fan_out).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["ModelSpec", "TrainedWeights", "glorot", "initial_weights", "pca_init", "shuffle_generator"]


@dataclass
class TrainedWeights:
    """One trained network in normalized coordinates, float64 (what the trainer hands back per model).

    Parameters
    ----------
    hidden_weights : list of ndarray
        W_k of the hidden layers, (width_{k-1}, width_k).
    hidden_biases : list of ndarray
        b_k of the hidden layers, (width_k,).
    out_weight : ndarray
        W_out, (width_L, n).
    out_bias : ndarray
        b_out, (n,).
    bypass_weight : ndarray
        W_bypass, (n_features, n).
    decoder_weight : ndarray
        W_dec, (n, n_Π).
    decoder_bias : ndarray
        b_dec, (n_Π,).
    history : dict of str to ndarray
        Per-epoch curves (losses, learning rate, epoch time in s).
    info : dict
        Timings (s), steps, seeds, device and the like.
    """

    hidden_weights: list[NDArray[np.float64]]
    hidden_biases: list[NDArray[np.float64]]
    out_weight: NDArray[np.float64]
    out_bias: NDArray[np.float64]
    bypass_weight: NDArray[np.float64]
    decoder_weight: NDArray[np.float64]
    decoder_bias: NDArray[np.float64]
    history: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)


@dataclass
class ModelSpec:
    """One network of a stack.

    Parameters
    ----------
    n : int
        Its number of reduced scheduling variables n_θ̂.
    table : int
        Which data table (normalization) it trains on.
    seed : int
        Seed of its initial weights and shuffles.
    init : dict of str to ndarray, optional
        Initial weights that override the Glorot start (e.g. `pca_init`).
    """

    n: int
    table: int
    seed: int
    init: dict[str, NDArray[np.float64]] | None = None


def glorot(rng: np.random.Generator, fan_in: int, fan_out: int) -> NDArray[np.float64]:
    """Return a Glorot-uniform weight matrix.

    Parameters
    ----------
    rng : numpy.random.Generator
        The generator drawn from.
    fan_in : int
        Rows (inputs of the layer).
    fan_out : int
        Columns (outputs of the layer).

    Returns
    -------
    ndarray, shape (fan_in, fan_out)
        Uniform on ±sqrt(6 / (fan_in + fan_out)).
    """
    limit = np.sqrt(6.0 / (fan_in + fan_out))
    return rng.uniform(-limit, limit, (fan_in, fan_out))


def initial_weights(spec: ModelSpec, n_features: int, hidden: Sequence[int], n_out: int) -> dict[str, NDArray[np.float64]]:
    """Return one network's initial weights (unpadded): Glorot weights, zero biases, or spec.init's overrides.

    Parameters
    ----------
    spec : ModelSpec
        The network (its n, seed and overrides).
    n_features : int
        Number of input features.
    hidden : sequence of int
        Hidden layer widths.
    n_out : int
        Number of decoded entries n_Π.

    Returns
    -------
    dict of str to ndarray
        W0, b0, ..., W_out, W_bypass, b_out, W_dec, b_dec.
    """
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed).spawn(2)[0])
    widths = [n_features, *hidden]
    weights: dict[str, NDArray[np.float64]] = {}
    for k, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
        weights[f"W{k}"], weights[f"b{k}"] = glorot(rng, a, b), np.zeros(b)
    weights["W_out"] = glorot(rng, widths[-1], spec.n)
    weights["W_bypass"] = glorot(rng, n_features, spec.n)
    weights["b_out"] = np.zeros(spec.n)
    weights["W_dec"] = glorot(rng, spec.n, n_out)
    weights["b_dec"] = np.zeros(n_out)
    weights.update(spec.init or {})
    return weights


def shuffle_generator(seed: int) -> np.random.Generator:
    """Return the generator of a model's per-epoch shuffles (independent of its initial weights).

    Parameters
    ----------
    seed : int
        The model's seed (`ModelSpec.seed`).

    Returns
    -------
    numpy.random.Generator
        The second generator spawned from the seed (the first draws the initial weights).
    """
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])


def pca_init(Z: NDArray[np.float64], Y: NDArray[np.float64], n: int, hidden_last: int) -> dict[str, NDArray[np.float64]]:
    """Return PCA-start weights: decoder = U_sᵀ and mean of Γ̄, bypass = least squares of the scores on Z, W_out = 0.

    Parameters
    ----------
    Z : ndarray, shape (N, n_features)
        Normalized features of the fit rows.
    Y : ndarray, shape (N, n_Π)
        Normalized Γ̄ of the fit rows.
    n : int
        Number of components n_θ̂.
    hidden_last : int
        Width of the last hidden layer (rows of W_out).

    Returns
    -------
    dict of str to ndarray
        W_out, W_bypass, b_out, W_dec, b_dec (overrides for `ModelSpec.init`).
    """
    mean = Y.mean(axis=0)
    centered = Y - mean
    _, vecs = np.linalg.eigh(centered.T @ centered)
    U = vecs[:, ::-1][:, :n]
    U = U * np.where(U[np.argmax(np.abs(U), axis=0), np.arange(n)] < 0, -1.0, 1.0)
    scores = centered @ U
    Z1 = np.hstack([Z, np.ones((Z.shape[0], 1))])
    coef, *_ = np.linalg.lstsq(Z1, scores, rcond=None)
    return {
        "W_out": np.zeros((hidden_last, n)),
        "W_bypass": coef[:-1],
        "b_out": coef[-1],
        "W_dec": U.T.copy(),
        "b_dec": mean,
    }

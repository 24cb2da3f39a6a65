"""The forward pass of the DNN scheduling network: the one definition every evaluation of a DNN map uses.

For rows X = [x u] (samples in rows) the network computes

    φ = features(X)                  the angle columns replaced by their sines, then their cosines,
    z = (φ - c) ⊙ s                  input normalization N_in (center c, scale s),
    h_0 = z, h_k = tanh(h_{k-1} W_k + b_k)     hidden layers k = 1..L,
    θ̂ = h_L W_out + b_out + z W_bypass         output layer plus a linear bypass from the input,
    Γ̄̂ = θ̂ W_dec + b_dec                       the affine decoder, in normalized Γ space.

Two implementations, nothing else: NumPy on one network's float64 arrays (`features`, `normalize`,
`encode`, `decode`: the saved map `DNNSchedulingMap`, the estimator), and torch on a stack of M
networks with batched products (`torch_features`, `torch_encode`, `torch_decode`: the trainer's
monitor losses, the MLflow encoder, the tests' autograd reference; one network is a stack of one). The
torch side takes the output layer and the bypass as one readout matrix [W_out; W_bypass] applied to
[h_L | z] (`readout_weight` builds it), the layout the trainer stores. `normalize` serves both (it is
plain arithmetic). torch is imported inside the torch functions only: they receive tensors, so the
NumPy path never loads torch.

Written out elsewhere on purpose, and checked against `encode` by the tests: the training step
(`engine.train_step`, the same function fused with its backward into preallocated buffers) and the
numba kernel of the compiled flights (`lpvkit.evaluation.kernels.mlp_theta`, scalar loops).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..samples import as_samples

if TYPE_CHECKING:
    import torch

__all__ = [
    "GPRV_ANGLE_COLUMNS",
    "decode",
    "encode",
    "feature_columns",
    "features",
    "normalize",
    "readout_weight",
    "torch_decode",
    "torch_encode",
    "torch_features",
]

GPRV_ANGLE_COLUMNS: tuple[int, ...] = (3, 4, 5)


def feature_columns(n_inputs: int, angle_columns: Sequence[int]) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """Return the columns of [x u] that make up the features φ, in their order.

    Parameters
    ----------
    n_inputs : int
        Number of columns of [x u] (n_x + n_u).
    angle_columns : sequence of int
        Columns given to the network as sin and cos (angles in rad).

    Returns
    -------
    head : ndarray of int
        Non-angle columns before the first angle (φ starts with them).
    angles : ndarray of int
        The angle columns (φ continues with their sines, then their cosines).
    tail : ndarray of int
        The remaining non-angle columns (φ ends with them).

    Raises
    ------
    ValueError
        If the angle columns are not distinct columns of the input.
    """
    angles = np.asarray(angle_columns, dtype=np.intp).reshape(-1)
    if angles.size == 0:
        return np.arange(n_inputs, dtype=np.intp), angles, np.zeros(0, dtype=np.intp)
    if angles.min() < 0 or angles.max() >= n_inputs or np.unique(angles).size != angles.size:
        raise ValueError(f"angle columns {tuple(angles.tolist())} must be distinct columns of the {n_inputs}-column input")
    rest = np.setdiff1d(np.arange(n_inputs), angles)
    return rest[rest < angles.min()], angles, rest[rest > angles.min()]


def features(X: ArrayLike, angle_columns: Sequence[int] = GPRV_ANGLE_COLUMNS) -> NDArray[np.float64]:
    """Return the network input φ(x, u): the angle columns replaced by [sin, cos] blocks.

    For the GPRV's [x u] (14 columns, η in columns 3-5) this is (r, sin η, cos η, v, ω, δ), 17 columns.

    Parameters
    ----------
    X : array_like, shape (N, n_x + n_u)
        Rows [x u] in the system's units (m, rad, m/s, rad/s, brake fraction for the GPRV).
    angle_columns : sequence of int, default (3, 4, 5)
        Columns of X given to the network as sin and cos (rad).

    Returns
    -------
    ndarray, shape (N, n_x + n_u + len(angle_columns))
        φ: the columns before the first angle, sin of every angle, cos of every angle, then the other columns.
    """
    X = as_samples(X, "X")
    head, angles, tail = feature_columns(X.shape[1], angle_columns)
    A = X[:, angles]
    return np.hstack([X[:, head], np.sin(A), np.cos(A), X[:, tail]])


def normalize(F: Any, center: Any, scale: Any) -> Any:
    """Return the normalized features z = (φ - center) ⊙ scale (NumPy arrays or torch tensors alike).

    Parameters
    ----------
    F : ndarray or torch.Tensor, shape (N, n_features)
        Features φ.
    center : ndarray or torch.Tensor, shape (n_features,)
        Center c of every feature (its unit).
    scale : ndarray or torch.Tensor, shape (n_features,)
        Scale s of every feature (1 / its unit).

    Returns
    -------
    ndarray or torch.Tensor, shape (N, n_features)
        z, dimensionless.
    """
    return (F - center) * scale


def encode(
    Z: NDArray[np.float64],
    hidden_weights: Sequence[NDArray[np.float64]],
    hidden_biases: Sequence[NDArray[np.float64]],
    out_weight: NDArray[np.float64],
    out_bias: NDArray[np.float64],
    bypass_weight: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Return θ̂ = h_L W_out + b_out + z W_bypass for normalized features (NumPy, one network).

    Parameters
    ----------
    Z : ndarray, shape (N, n_features)
        Normalized features z.
    hidden_weights : sequence of ndarray, shapes (width_{k-1}, width_k)
        W_k of the tanh hidden layers, width_0 = n_features (empty: no hidden layer, h_L = z).
    hidden_biases : sequence of ndarray, shapes (width_k,)
        b_k of the hidden layers.
    out_weight : ndarray, shape (width_L, n)
        W_out of the output layer.
    out_bias : ndarray, shape (n,)
        b_out.
    bypass_weight : ndarray, shape (n_features, n)
        W_bypass of the linear bypass from z.

    Returns
    -------
    ndarray, shape (N, n)
        The reduced scheduling variables θ̂ (dimensionless).
    """
    h = Z
    for W, b in zip(hidden_weights, hidden_biases, strict=True):
        h = np.tanh(h @ W + b)
    return h @ out_weight + out_bias + Z @ bypass_weight


def decode(theta: NDArray[np.float64], weight: NDArray[np.float64], bias: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the normalized Γ̄̂ = θ̂ W_dec + b_dec (NumPy, one network).

    Parameters
    ----------
    theta : ndarray, shape (N, n)
        Reduced scheduling variables θ̂.
    weight : ndarray, shape (n, n_Π)
        Decoder weight W_dec.
    bias : ndarray, shape (n_Π,)
        Decoder bias b_dec.

    Returns
    -------
    ndarray, shape (N, n_Π)
        Γ̄̂ in normalized Γ space.
    """
    return theta @ weight + bias


def readout_weight(out_weight: Any, bypass_weight: Any) -> Any:
    """Return the torch side's readout [W_out; W_bypass], rows stacked along the input axis (NumPy or torch).

    Parameters
    ----------
    out_weight : ndarray or torch.Tensor, shape (..., width_L, n)
        W_out.
    bypass_weight : ndarray or torch.Tensor, shape (..., n_features, n)
        W_bypass.

    Returns
    -------
    ndarray or torch.Tensor, shape (..., width_L + n_features, n)
        The readout matrix applied to [h_L | z].
    """
    if isinstance(out_weight, np.ndarray):
        return np.concatenate([out_weight, bypass_weight], axis=-2)
    import torch

    return torch.cat([out_weight, bypass_weight], dim=-2)


def torch_features(rows: torch.Tensor, head: torch.Tensor, angles: torch.Tensor, tail: torch.Tensor) -> torch.Tensor:
    """Return φ for rows [x u] as a tensor, the layout of `features` (columns from `feature_columns`).

    Parameters
    ----------
    rows : torch.Tensor, shape (N, n_x + n_u)
        Rows [x u] in the system's units.
    head : torch.Tensor of int64
        Non-angle columns before the first angle.
    angles : torch.Tensor of int64
        Angle columns (rad).
    tail : torch.Tensor of int64
        The other non-angle columns.

    Returns
    -------
    torch.Tensor, shape (N, n_features)
        φ: head, sin of the angles, cos of the angles, tail.
    """
    import torch

    angle = rows[:, angles]
    return torch.cat([rows[:, head], torch.sin(angle), torch.cos(angle), rows[:, tail]], dim=1)


def torch_encode(
    Z: torch.Tensor,
    hidden_weights: Sequence[torch.Tensor],
    hidden_biases: Sequence[torch.Tensor],
    readout: torch.Tensor,
    out_bias: torch.Tensor,
) -> torch.Tensor:
    """Return θ̂ = [h_L | z] [W_out; W_bypass] + b_out of M stacked networks (batched products).

    Parameters
    ----------
    Z : torch.Tensor, shape (M, N, n_features)
        Normalized features z of each network's rows.
    hidden_weights : sequence of torch.Tensor, shapes (M, width_{k-1}, width_k)
        W_k of the tanh hidden layers.
    hidden_biases : sequence of torch.Tensor, shapes (M, 1, width_k)
        b_k of the hidden layers.
    readout : torch.Tensor, shape (M, width_L + n_features, n)
        [W_out; W_bypass] (`readout_weight`).
    out_bias : torch.Tensor, shape (M, 1, n)
        b_out.

    Returns
    -------
    torch.Tensor, shape (M, N, n)
        θ̂ of every network.
    """
    import torch

    h = Z
    for W, b in zip(hidden_weights, hidden_biases, strict=True):
        h = torch.tanh(torch.baddbmm(b, h, W))
    return torch.baddbmm(out_bias, torch.cat([h, Z], dim=2), readout)


def torch_decode(theta: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """Return the normalized Γ̄̂ = θ̂ W_dec + b_dec of M stacked networks.

    Parameters
    ----------
    theta : torch.Tensor, shape (M, N, n)
        θ̂ of every network.
    weight : torch.Tensor, shape (M, n, n_Π)
        Decoder weights W_dec.
    bias : torch.Tensor, shape (M, 1, n_Π)
        Decoder biases b_dec.

    Returns
    -------
    torch.Tensor, shape (M, N, n_Π)
        Γ̄̂ in normalized Γ space.
    """
    import torch

    return torch.baddbmm(bias, theta, weight)

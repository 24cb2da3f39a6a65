"""State Jacobians ∂f/∂x of a vector field on rows, by central differences with a Richardson error estimate.

For each state j the step is h_j = ε^{1/3}·max(|x_j|, 1) (ε = 2.2e-16, so h_j ≈ 6e-6 for angles and
rates, ≈ 40 m for the GPRV's |r| ≈ 6.4e6 m): the truncation error of the central difference,
h_j²/6·|∂³f/∂x_j³|, and its rounding error, ε|f|/h_j, are then of the same order. The error is estimated
by comparing with the difference at 2h_j (Richardson: D(h) − D(2h) ≈ −3·c·h², so |D(h) − D(2h)|/3
estimates the truncation error of D(h)) plus the rounding bound ε·max(|f(x ± h)|)/h_j, and `jacobian`
returns that estimate beside the Jacobian.

Every derivative is evaluated once on a stacked batch of (1 + 4 n_x)·N rows, so a vector field that is
vectorized over rows (the compiled f, an `AffineLPV`'s self-scheduled derivative) is called once.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

VectorField = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
RELATIVE_STEP = np.finfo(np.float64).eps ** (1.0 / 3.0)


class Jacobians(NamedTuple):
    """∂f/∂x on rows (N, n_x, n_x) and the estimate of each entry's absolute error (same shape)."""

    J: NDArray[np.float64]
    error: NDArray[np.float64]


def steps(x: ArrayLike) -> NDArray[np.float64]:
    """The difference steps h (N, n_x): ε^{1/3}·max(|x_j|, 1), rounded so that x + h − x = h exactly."""
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    h = RELATIVE_STEP * np.maximum(np.abs(x), 1.0)
    return (x + h) - x


def jacobian(field: VectorField, x: ArrayLike, u: ArrayLike) -> Jacobians:
    """Return ∂f/∂x at each row (x, u) of a row-vectorized vector field f(x, u) -> ẋ.

    Parameters
    ----------
    field : callable
        ``field(x, u)`` with x (M, n_x), u (M, n_u) returning ẋ (M, n_x), in the states' units per second.
    x : array_like, shape (N, n_x)
        States at which to differentiate.
    u : array_like, shape (N, n_u)
        Inputs, held fixed.

    Returns
    -------
    Jacobians
        J (N, n_x, n_x) with J[k, i, j] = ∂f_i/∂x_j at row k [unit of ẋ_i per unit of x_j], and the
        Richardson estimate of its absolute error.
    """
    x = np.atleast_2d(np.asarray(x, dtype=np.float64))
    u = np.atleast_2d(np.asarray(u, dtype=np.float64))
    n, n_x = x.shape
    h = steps(x)
    eye = np.eye(n_x)
    offsets = np.concatenate([c * eye for c in (1.0, -1.0, 2.0, -2.0)])  # (4 n_x, n_x): +h, −h, +2h, −2h per state
    X = (x[:, None, :] + offsets[None, :, :] * h[:, None, :]).reshape(-1, n_x)
    U = np.repeat(u, 4 * n_x, axis=0)
    f = np.asarray(field(X, U), dtype=np.float64).reshape(n, 4, n_x, n_x)  # [row, offset kind, perturbed state j, output i]
    D1 = (f[:, 0] - f[:, 1]) / (2.0 * h[:, :, None])
    D2 = (f[:, 2] - f[:, 3]) / (4.0 * h[:, :, None])
    rounding = np.finfo(np.float64).eps * np.maximum(np.abs(f[:, 0]), np.abs(f[:, 1])) / h[:, :, None]
    return Jacobians(np.swapaxes(D1, 1, 2), np.swapaxes(np.abs(D1 - D2) / 3.0 + rounding, 1, 2))


def max_real_eigenvalue(J: ArrayLike) -> NDArray[np.float64]:
    """The largest real part of the eigenvalues of each Jacobian [1/s] (N,) of (N, n_x, n_x); NaN where J is not finite.

    Parameters
    ----------
    J : array_like, shape (N, n_x, n_x)
        Jacobians.

    Returns
    -------
    ndarray, shape (N,)
        max_k Re λ_k(J) per row.
    """
    J = np.asarray(J, dtype=np.float64)
    out = np.full(J.shape[0], np.nan)
    finite = np.isfinite(J).all(axis=(1, 2))
    if finite.any():
        out[finite] = np.linalg.eigvals(J[finite]).real.max(axis=1)
    return out

"""LQR baselines for the LMI designs: a gain at one frozen system (the trim, or a frozen A(θ), B(θ) along a flight).

Sign convention u = K x, as in `lpvkit.control.lmi` (python-control's ``lqr`` returns −K).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray


def lqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> tuple[NDArray, NDArray]:
    """The infinite-horizon LQR gain of ẋ = A x + B u for the cost ∫ xᵀQx + uᵀRu dt.

    Parameters
    ----------
    A : array_like, shape (n_x, n_x)
    B : array_like, shape (n_x, n_u)
    Q : array_like, shape (n_x, n_x)
        State weight, Q ⪰ 0 [1/unit² of each state].
    R : array_like, shape (n_u, n_u)
        Input weight, R ≻ 0.

    Returns
    -------
    K : ndarray, shape (n_u, n_x)
        u = K x = −R⁻¹ Bᵀ P x.
    P : ndarray, shape (n_x, n_x)
        The stabilizing solution of the continuous algebraic Riccati equation: the optimal cost is x(0)ᵀ P x(0).

    Raises
    ------
    ValueError
        If (A, B) is not stabilizable with that Q (the Riccati equation has no stabilizing solution).
    """
    A, B, Q, R = (np.asarray(M, dtype=float) for M in (A, B, Q, R))
    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise ValueError(f"no stabilizing LQR gain: the Riccati equation has no stabilizing solution ({error})") from None
    P = (P + P.T) / 2
    K = -np.linalg.solve(R, B.T @ P)
    if np.linalg.eigvals(A + B @ K).real.max() >= 0:
        raise ValueError("no stabilizing LQR gain: (A, B) is not stabilizable")
    return K, P

"""θ̂ point clouds as the region constructions take them: shape and finiteness checks, the affine rank."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def as_point_cloud(theta: ArrayLike, *, name: str = "theta", require_full: bool = True) -> NDArray[np.float64]:
    """Return `theta` as a finite float64 (N, n) array, failing loudly on bad shapes so no construction guesses."""
    points = np.asarray(theta, dtype=np.float64)
    if points.ndim != 2:
        raise ValueError(
            f"{name} must be a 2-D array of shape (N, n) with one sample per row; got shape {points.shape}"
            " (for a single scheduling variable use theta.reshape(-1, 1))"
        )
    n_samples, n_dim = points.shape
    if n_dim < 1:
        raise ValueError(f"{name} must have at least one column; got shape {points.shape}")
    if not np.all(np.isfinite(points)):
        bad = int(np.count_nonzero(~np.isfinite(points).all(axis=1)))
        raise ValueError(f"{name} contains NaN or inf in {bad} row(s); drop or repair those samples first")
    if require_full and n_samples < n_dim + 1:
        raise ValueError(
            f"{name} has N={n_samples} samples in n={n_dim} dimensions; at least n+1={n_dim + 1} are needed"
            " to enclose a full-dimensional region"
        )
    return points


def affine_rank(points: NDArray[np.float64], rtol: float = 1e-10) -> int:
    """Return the dimension of the affine hull of `points`, used to detect degenerate (flat) clouds."""
    centered = points - points.mean(axis=0)
    singular = np.linalg.svd(centered, compute_uv=False)
    if singular.size == 0 or singular[0] == 0.0:
        return 0
    return int(np.count_nonzero(singular > rtol * singular[0]))

"""θ̂ point clouds as the region constructions take them: shape and finiteness checks, the affine rank."""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable, Hashable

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


class CloudMemo:
    """The last few results of a deterministic computation on a point cloud, found again by the cloud's exact bytes.

    A boxes job builds several constructions on the same θ̂ sample, and some of them start with the same step: the
    cloud's hull vertices (the min-volume box for n ≤ 3, the MVEE, the ball) and its MVEE (the min-volume box's
    frames, the mvee-axes box). Each step asks its memo: the first asks compute, the others get a copy of that
    result. The key is a digest of the array's bytes, its shape and the step's settings, so a hit is the result a
    second computation would give.

    Parameters
    ----------
    size : int
        How many results are kept (the oldest goes first); 0 keeps none.
    """

    def __init__(self, size: int = 4) -> None:
        self.size = size
        self._results: OrderedDict[tuple, NDArray] = OrderedDict()

    def get(self, points: NDArray[np.float64], settings: tuple[Hashable, ...],
            compute: Callable[[], NDArray]) -> NDArray:
        """A copy of ``compute()``'s result for this cloud and these settings, computed only if not kept."""
        array = np.ascontiguousarray(points)
        key = (hashlib.blake2b(array.tobytes(), digest_size=20).digest(), array.shape, array.dtype.str, settings)
        result = self._results.get(key)
        if result is None:
            result = self._results[key] = compute()
            while len(self._results) > self.size:
                self._results.popitem(last=False)
        else:
            self._results.move_to_end(key)
        return result.copy()

    def clear(self) -> None:
        """Forget every result (a benchmark timing each computation afresh)."""
        self._results.clear()

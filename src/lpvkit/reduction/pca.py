"""PCA scheduling reduction (paper §3.1, after Sadeghzadeh, Sharif & Tóth 2020), samples in rows.

Layout: the paper's Π_N is n_Π × N (samples in columns); here Π is (N, n_Π) (samples in rows), so
the paper's Π̄_N = U Σ Vᵀ is our Π̄ = V Σ Uᵀ and the paper's U_s is our `components_` (n_Π, n).

Solvers, all on the normalized Π̄ and all in float64:

* "qr" (default): Householder QR of Π̄ in row blocks (TSQR: each block is stacked under the current
  R factor and re-factorized), then the SVD of the n_Π × n_Π factor R. Backward stable, so every
  singular value is accurate to about eps·σ_1, which is what the numerical-rank bound
  σ_1·max(n_Π, N)·eps needs; memory is one block, not a copy of Π.
* "svd": LAPACK thin SVD (gesdd) of the whole Π̄. As accurate as "qr", but it forms the N × n_Π left
  factor as well: about twice the time of "qr" and three copies of Π in memory.
* "gram": eigen-decomposition of the Gram matrix Π̄ᵀΠ̄ accumulated block by block with BLAS syrk:
  the fastest route (about 4x faster than "qr"), but forming Π̄ᵀΠ̄ squares the condition number, so
  singular values below about σ_1·1e-8 (and their components) are round-off, floored near
  σ_1·1e-9 to σ_1·1e-8 where the true values are ~1e-16. Its `numerical_rank_` therefore
  over-counts (GPRV: 58 instead of 42) and n_components="rank" is refused with it; use it when only
  the leading components matter.

Figures from benchmarks/pca.py (5e5 × 71, 2 shared cores): qr 1.0 s / 18 MiB traced, gram 0.26 s /
13 MiB, svd 2.2 s / 813 MiB, sklearn PCA(svd_solver="full") 2.2 s / 1084 MiB.

Sign convention: each component is flipped so that its entry of largest magnitude is positive.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import blas, lapack
from sklearn.base import BaseEstimator, TransformerMixin, clone
from sklearn.utils.validation import check_is_fitted
from threadpoolctl import threadpool_limits

from .normalization import NormalizationKind, Normalizer, as_samples, check_kind, fit_samples

Solver = Literal["qr", "svd", "gram"]
SOLVERS: tuple[str, ...] = ("qr", "svd", "gram")
BLOCK_ROWS = 8192


def normalized_blocks(Pi: NDArray[np.float64], normalizer: Normalizer, rows: int):
    """Yield N(Π) in row blocks, so the QR and Gram routes never hold a normalized copy of Π."""
    for start in range(0, Pi.shape[0], rows):
        yield (Pi[start : start + rows] - normalizer.center_) * normalizer.scale_


def tsqr_r(blocks, n: int) -> NDArray[np.float64]:
    """Return the R factor (min(N, n) × n) of the row-stacked blocks by Householder TSQR.

    BLAS runs single-threaded here: a threaded dgeqrf on a few-thousand-row panel spends more on
    synchronisation than it gains (5e5 × 71 on a shared 2-core machine: 0.8 s with 1 thread, 7 s with 2).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        R = np.zeros((0, n))
        for block in blocks:
            stacked = np.empty((R.shape[0] + block.shape[0], n), order="F")
            stacked[: R.shape[0]] = R
            stacked[R.shape[0] :] = block
            qr, _, _, info = lapack.dgeqrf(stacked, overwrite_a=1)
            if info != 0:
                raise np.linalg.LinAlgError(f"LAPACK dgeqrf failed with info={info}")
            R = np.triu(qr[: min(n, stacked.shape[0])])
    return R


def gram(blocks, n: int) -> NDArray[np.float64]:
    """Return Π̄ᵀΠ̄ (n × n) accumulated over row blocks with BLAS syrk."""
    G = np.zeros((n, n), order="F")
    for block in blocks:
        G = blas.dsyrk(1.0, block.T, beta=1.0, c=G, trans=0, lower=0, overwrite_c=1)
    return np.triu(G) + np.triu(G, 1).T


def fix_signs(components: NDArray[np.float64]) -> NDArray[np.float64]:
    """Flip each column so its largest-magnitude entry is positive (deterministic across solvers)."""
    pivot = components[np.argmax(np.abs(components), axis=0), np.arange(components.shape[1])]
    return components * np.where(pivot < 0, -1.0, 1.0)


def spectrum(Z_blocks, n: int, n_samples: int, solver: str, Z_full=None) -> tuple[NDArray, NDArray]:
    """Return (singular values descending, length n; right singular vectors as columns, n × n)."""
    if solver == "qr":
        R = tsqr_r(Z_blocks, n)
        _, s, Vt = sla.svd(R, full_matrices=True, check_finite=False)
        V = Vt.T
    elif solver == "svd":
        _, s, Vt = sla.svd(Z_full, full_matrices=n_samples < n, check_finite=False, overwrite_a=True)
        V = Vt.T
    else:
        w, V = sla.eigh(gram(Z_blocks, n), check_finite=False)
        s, V = np.sqrt(np.clip(w[::-1], 0.0, None)), V[:, ::-1]
    return np.concatenate([s, np.zeros(n - s.size)]), fix_signs(V)


class PCAReducer(TransformerMixin, BaseEstimator):
    """Reduce the scheduling Γ (n_Π entries) to θ̂ = U_sᵀ N(Γ) with n principal components (paper §3.1).

    Following scikit-learn, `__init__` stores the parameters unchanged and `fit` validates them.

    Parameters
    ----------
    n_components : int or "rank"
        The number n of components kept: an int in 1..n_Π, or "rank" for `numerical_rank_` (not with
        solver "gram").
    normalization : {"minmax", "std", "none"}
        The normalization of Π before the decomposition (see `Normalizer`; "none": the raw, centred Γ).
    solver : {"qr", "svd", "gram"}
        The decomposition route (see the module docstring).
    block_rows : int
        The row-block size (≥ 1) of the "qr" and "gram" routes.
    normalizer : Normalizer, optional
        A normalizer used (cloned) instead of ``Normalizer(normalization)``, e.g. a `FixedNormalizer`
        with the ẋ weights; None (the paper) for the normalization alone.

    Attributes
    ----------
    normalizer_ : Normalizer
        The normalization N fitted on Π.
    components_ : ndarray, shape (n_Π, n)
        U_s, the kept right singular vectors of N(Π) as columns.
    singular_values_ : ndarray, shape (n_Π,)
        All singular values of N(Π), descending (zero-padded when N < n_Π).
    explained_variance_ratio_ : ndarray, shape (n_Π,)
        σ_i² / Σσ², for all n_Π values.
    rank_tol_ : float
        σ_1·max(n_Π, N)·eps, the numerical-rank threshold.
    numerical_rank_ : int
        The count of σ_i ≥ `rank_tol_`.
    n_components_ : int
        n, the number of components kept.
    all_components_ : ndarray, shape (n_Π, n_Π)
        Every right singular vector, as columns.
    names_ : tuple of str
        The entry names given to `fit`.
    n_features_in_ : int
        n_Π, the number of entries seen by `fit`.
    n_samples_ : int
        N, the number of samples seen by `fit`.
    """

    def __init__(
        self,
        n_components: int | Literal["rank"] = "rank",
        normalization: NormalizationKind = "minmax",
        solver: Solver = "qr",
        block_rows: int = BLOCK_ROWS,
        normalizer: Normalizer | None = None,
    ) -> None:
        self.n_components = n_components
        self.normalization = normalization
        self.solver = solver
        self.block_rows = block_rows
        self.normalizer = normalizer

    def _validate_params(self, n_entries: int) -> None:
        """Raise ValueError naming the parameter and its allowed values if a setting is invalid."""
        check_kind(self.normalization, "normalization")
        if self.solver not in SOLVERS:
            raise ValueError(f"unknown solver {self.solver!r}: allowed values are {', '.join(map(repr, SOLVERS))}")
        rows = self.block_rows
        if isinstance(rows, bool) or not isinstance(rows, (int, np.integer)) or rows < 1:
            raise ValueError(f"block_rows must be an int >= 1, got {rows!r}")
        n = self.n_components
        if isinstance(n, str) and n == "rank":
            if self.solver == "gram":
                raise ValueError(
                    'n_components="rank" needs accurate small singular values, which the "gram" solver '
                    'does not give (it squares the condition number): use solver="qr" or "svd"'
                )
        elif isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= n_entries:
            raise ValueError(f'n_components must be an int in 1..{n_entries} or "rank", got {n!r}')

    def fit(self, Pi: ArrayLike, y: None = None, names: Sequence[str] | None = None) -> PCAReducer:
        """Normalize Π and compute its principal components.

        Parameters
        ----------
        Pi : array_like, shape (N, n_Π)
            The variation data, one sample per row (at least 2; every entry finite and varying).
        y : None
            Ignored, as in `Normalizer.fit`.
        names : sequence of str, optional
            The n_Π entry names, kept as `names_` and used in error messages (default "column j").

        Returns
        -------
        PCAReducer
            This estimator, fitted.

        Raises
        ------
        ValueError
            If a parameter is invalid for Π, or `Normalizer.fit` refuses Π.
        """
        Pi = fit_samples(Pi)
        n_samples, n_entries = Pi.shape
        self._validate_params(n_entries)
        normalizer = Normalizer(self.normalization) if self.normalizer is None else clone(self.normalizer)
        self.normalizer_ = normalizer.fit(Pi, names=names)
        blocks = normalized_blocks(Pi, self.normalizer_, int(self.block_rows))
        full = self.normalizer_.transform(Pi) if self.solver == "svd" else None
        s, V = spectrum(blocks, n_entries, n_samples, self.solver, full)
        self.singular_values_ = s
        self.explained_variance_ratio_ = s**2 / np.sum(s**2)
        self.rank_tol_ = float(s[0] * max(n_entries, n_samples) * np.finfo(np.float64).eps)
        self.numerical_rank_ = int(np.count_nonzero(s >= self.rank_tol_))
        self.all_components_ = V
        self.n_components_ = self.numerical_rank_ if self.n_components == "rank" else int(self.n_components)
        self.components_ = V[:, : self.n_components_].copy()
        self.names_ = self.normalizer_.names_
        self.n_features_in_ = n_entries
        self.n_samples_ = n_samples
        return self

    def transform(self, Gamma: ArrayLike) -> NDArray[np.float64]:
        """Return θ̂ = U_sᵀ N(Γ).

        Parameters
        ----------
        Gamma : array_like, shape (N, n_Π)
            Scheduling values, one sample per row.

        Returns
        -------
        ndarray, shape (N, n)
            The reduced scheduling θ̂.
        """
        check_is_fitted(self, "components_")
        return self.normalizer_.transform(Gamma) @ self.components_

    def inverse_transform(self, theta_hat: ArrayLike) -> NDArray[np.float64]:
        """Return Γ̂ = N⁻¹(U_s θ̂).

        Parameters
        ----------
        theta_hat : array_like, shape (N, n)
            Reduced scheduling values, one sample per row.

        Returns
        -------
        ndarray, shape (N, n_Π)
            The reconstructed scheduling Γ̂.
        """
        check_is_fitted(self, "components_")
        theta_hat = as_samples(theta_hat, "theta_hat")
        if theta_hat.shape[1] != self.n_components_:
            raise ValueError(f"theta_hat has {theta_hat.shape[1]} columns, the reducer keeps {self.n_components_}")
        return self.normalizer_.inverse_transform(theta_hat @ self.components_.T)

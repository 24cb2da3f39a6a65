"""Centering and scaling of the variation data Π (paper Remark 1), samples in rows."""

from __future__ import annotations

from collections.abc import Sequence
from numbers import Real
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from lpvkit.reduction import NORMALIZATION_KINDS, check_kind
from lpvkit.reduction.samples import as_samples

__all__ = ["NORMALIZATION_KINDS", "FixedNormalizer", "NormalizationKind", "Normalizer", "as_samples", "check_kind"]

NormalizationKind = Literal["std", "minmax", "none"]


def fit_samples(Pi: ArrayLike) -> NDArray[np.float64]:
    """Return the data of a `fit` as `as_samples` does, refusing a Π with no entries."""
    Pi = as_samples(Pi)
    if Pi.shape[1] == 0:
        raise ValueError(f"Pi has 0 feature(s) (shape={Pi.shape}) while a minimum of 1 is required.")
    return Pi


def entry_names(names: Sequence[str] | None, n: int) -> tuple[str, ...]:
    """Return the entry names, defaulting to 'column j', so errors can point at the offending entries."""
    if names is None:
        return tuple(f"column {j}" for j in range(n))
    names = tuple(str(s) for s in names)
    if len(names) != n:
        raise ValueError(f"got {len(names)} entry names for {n} columns")
    return names


def _list_entries(names: tuple[str, ...], mask: NDArray[np.bool_], limit: int = 20) -> str:
    """Format the names selected by `mask` for an error message, truncated after `limit`."""
    picked = [names[j] for j in np.flatnonzero(mask)]
    shown = ", ".join(picked[:limit])
    return shown + (f", ... ({len(picked) - limit} more)" if len(picked) > limit else "")


def scale_of(Pi: NDArray[np.float64], kind: str, spread: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Return the diagonal of S for a normalization kind: 1/std (ddof 1), 1/(max - min), or 1 ("none").

    Parameters
    ----------
    Pi : ndarray, shape (N, n_Π)
        The data, one sample per row.
    kind : {"std", "minmax", "none"}
        The normalization.
    spread : ndarray, shape (n_Π,), optional
        max - min per entry, if the caller has it.

    Returns
    -------
    ndarray, shape (n_Π,)
        The scale per entry (inf where a "std" or "minmax" entry does not vary).
    """
    check_kind(kind, "kind")
    if kind == "none":
        return np.ones(Pi.shape[1])
    if kind == "std":
        return 1.0 / Pi.std(axis=0, ddof=1)
    return 1.0 / (Pi.max(axis=0) - Pi.min(axis=0) if spread is None else spread)


class Normalizer(TransformerMixin, BaseEstimator):
    """Affine map N(Γ) = S (Γ - Π_c) of paper Remark 1, so PCA sees entries of comparable size.

    The centre Π_c is the per-entry sample mean for every kind. The scale S = diag(scale_) is
    1/std with the sample standard deviation (ddof=1, "square root of the sample variance" as in
    the paper; scikit-learn's StandardScaler uses ddof=0) for kind "std", 1/(max - min) for
    kind "minmax" (then every normalized entry lies in [-1, 1] with zero mean), and 1 for kind
    "none" (S = I: the entries in their own units).

    Kind "none" still centres, on purpose: PCA of the centred raw Γ gives the best affine rank-n
    approximation Γ ≈ Π_c + U_s θ̂ in the raw Frobenius norm ‖Γ - Γ̂‖_F (Eckart–Young on Γ - mean;
    the mean is the optimal offset of any affine rank-n fit), so a "none" cell is the PCA optimal in
    the raw metric, as "std" and "minmax" cells are in theirs. Without centring the rank-n subspace
    would also have to carry the mean and waste a component on it.

    An entry that does not vary over the data (max - min <= constant_rtol * max|value|) belongs to
    the constant part A_0 of the embedding, not to Γ: fitting on it is an error that names it.

    Following scikit-learn, `__init__` stores the parameters unchanged and `fit` validates them.

    Parameters
    ----------
    kind : {"minmax", "std", "none"}
        The scaling: 1/(max - min), 1/(sample standard deviation) or 1 per entry.
    constant_rtol : float
        Relative spread (of max|value|, ≥ 0) at or below which an entry counts as constant.

    Attributes
    ----------
    center_ : ndarray, shape (n_Π,)
        The per-entry sample mean Π_c.
    scale_ : ndarray, shape (n_Π,)
        The diagonal of S.
    names_ : tuple of str
        The entry names given to `fit` (default "column j").
    n_features_in_ : int
        The number of entries n_Π seen by `fit`.
    """

    def __init__(self, kind: NormalizationKind = "minmax", constant_rtol: float = 1e-12) -> None:
        self.kind = kind
        self.constant_rtol = constant_rtol

    def _validate_params(self) -> None:
        """Raise ValueError naming the parameter and its allowed values if a setting is invalid."""
        check_kind(self.kind, "kind")
        rtol = self.constant_rtol
        if isinstance(rtol, bool) or not isinstance(rtol, Real) or not rtol >= 0:
            raise ValueError(f"constant_rtol must be a real number >= 0, got {rtol!r}")

    def fit(self, Pi: ArrayLike, y: None = None, names: Sequence[str] | None = None) -> Normalizer:
        """Estimate `center_` and `scale_` from Π.

        Parameters
        ----------
        Pi : array_like, shape (N, n_Π)
            The variation data, one sample per row, at least 2 samples, every entry finite and varying.
        y : None
            Ignored; present for the scikit-learn API.
        names : sequence of str, optional
            The n_Π entry names the error messages use (default "column j").

        Returns
        -------
        Normalizer
            This estimator, fitted.

        Raises
        ------
        ValueError
            If a parameter is invalid, or Π has fewer than 2 samples, a non-finite or a constant entry.
        """
        self._validate_params()
        Pi = fit_samples(Pi)
        n_samples, n_entries = Pi.shape
        names_t = entry_names(names, n_entries)
        if n_samples < 2:
            raise ValueError(f"need at least 2 samples to normalize, got n_samples = {n_samples}")
        lo = Pi.min(axis=0)
        hi = Pi.max(axis=0)
        finite = np.isfinite(lo) & np.isfinite(hi)
        if not finite.all():
            raise ValueError(f"non-finite values (nan or inf) in entries: {_list_entries(names_t, ~finite)}")
        spread = hi - lo
        constant = spread <= self.constant_rtol * np.maximum(np.abs(lo), np.abs(hi))
        if constant.any():
            raise ValueError(
                "entries do not vary over the data and belong to the constant part A_0, not to Γ: "
                f"{_list_entries(names_t, constant)}"
            )
        self.center_ = Pi.mean(axis=0)
        self.scale_ = scale_of(Pi, self.kind, spread)
        self.names_ = names_t
        self.n_features_in_ = n_entries
        return self

    def _checked(self, X: ArrayLike, name: str) -> NDArray[np.float64]:
        """Validate that X is fitted-compatible (N, n_Π) data."""
        check_is_fitted(self, ("center_", "scale_"))
        X = as_samples(X, name)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"{name} has {X.shape[1]} columns, the normalizer was fitted on {self.n_features_in_}")
        return X

    def transform(self, Gamma: ArrayLike) -> NDArray[np.float64]:
        """Return N(Γ) = (Γ - center_) * scale_ row-wise.

        Parameters
        ----------
        Gamma : array_like, shape (N, n_Π)
            Scheduling values, one sample per row.

        Returns
        -------
        ndarray, shape (N, n_Π)
            The normalized values Γ̄.
        """
        Gamma = self._checked(Gamma, "Gamma")
        return (Gamma - self.center_) * self.scale_

    def inverse_transform(self, Gamma_bar: ArrayLike) -> NDArray[np.float64]:
        """Return N⁻¹(Γ̄) = Γ̄ / scale_ + center_ row-wise.

        Parameters
        ----------
        Gamma_bar : array_like, shape (N, n_Π)
            Normalized values, one sample per row.

        Returns
        -------
        ndarray, shape (N, n_Π)
            The values Γ in the entries' own units.
        """
        Gamma_bar = self._checked(Gamma_bar, "Gamma_bar")
        return Gamma_bar / self.scale_ + self.center_


class FixedNormalizer(Normalizer):
    """N(Γ) = (Γ - center_) * scale_ with a given scale, and a given centre or the sample mean.

    For reductions whose weighting is not a statistic of Γ alone: the ẋ-weighted PCA's scale is the
    size of the signal each entry multiplies over the size of the ẋ row it enters
    (`lpvkit.reduction.xdot_weighting`), and its trim-preserving variant is centred at the trim's Γ.

    Parameters
    ----------
    scale : float or array_like, shape (n_Π,)
        The diagonal of S (one value for every entry, or one per entry), every value finite and > 0.
    center : float or array_like, shape (n_Π,), optional
        The centre Π_c (as for `scale`); None for the per-entry sample mean of the data given to `fit`.

    Attributes
    ----------
    center_ : ndarray, shape (n_Π,)
        The centre Π_c.
    scale_ : ndarray, shape (n_Π,)
        The diagonal of S.
    names_ : tuple of str
        The entry names given to `fit` (default "column j").
    n_features_in_ : int
        The number of entries n_Π seen by `fit`.
    """

    def __init__(self, scale: float | ArrayLike = 1.0, center: float | ArrayLike | None = None) -> None:
        self.scale = scale
        self.center = center

    def fit(self, Pi: ArrayLike, y: None = None, names: Sequence[str] | None = None) -> FixedNormalizer:
        """Check the given scale (and centre) against Π and take the sample mean as the centre if none was given.

        Parameters
        ----------
        Pi : array_like, shape (N, n_Π)
            The variation data, one sample per row, every value finite.
        y : None
            Ignored; present for the scikit-learn API.
        names : sequence of str, optional
            The n_Π entry names the error messages use (default "column j").

        Returns
        -------
        FixedNormalizer
            This estimator, fitted.

        Raises
        ------
        ValueError
            If the scale or centre does not have one finite value per entry (scale > 0), or Π is not finite.
        """
        Pi = fit_samples(Pi)
        n_samples, n_entries = Pi.shape
        names_t = entry_names(names, n_entries)
        if n_samples < 2:
            raise ValueError(f"need at least 2 samples to normalize, got n_samples = {n_samples}")
        finite = np.isfinite(Pi).all(axis=0)
        if not finite.all():
            raise ValueError(f"non-finite values (nan or inf) in entries: {_list_entries(names_t, ~finite)}")
        scale = self._per_entry(self.scale, "scale", n_entries)
        if not (scale > 0).all():
            raise ValueError(f"scale must be > 0 for every entry: not for {_list_entries(names_t, ~(scale > 0))}")
        center = Pi.mean(axis=0) if self.center is None else self._per_entry(self.center, "center", n_entries)
        self.center_, self.scale_ = center, scale
        self.names_ = names_t
        self.n_features_in_ = n_entries
        return self

    @staticmethod
    def _per_entry(value: float | ArrayLike, parameter: str, n_entries: int) -> NDArray[np.float64]:
        """A scalar or per-entry parameter as n_entries finite float64 values, else ValueError naming it."""
        values = np.asarray(value, dtype=np.float64)
        if values.ndim > 1 or (values.ndim == 1 and values.size != n_entries):
            raise ValueError(f"{parameter} must be one number or {n_entries} (one per entry), got shape {values.shape}")
        if not np.isfinite(values).all():
            raise ValueError(f"{parameter} must be finite, got {value!r}")
        return np.broadcast_to(values, (n_entries,)).copy()

"""Centering and scaling of the variation data Π (paper Remark 1), samples in rows."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from lpvkit.reduction import NORMALIZATION_KINDS, check_kind

__all__ = ["NORMALIZATION_KINDS", "NormalizationKind", "Normalizer", "as_samples", "check_kind"]

NormalizationKind = Literal["std", "minmax"]


def as_samples(Pi: ArrayLike, name: str = "Pi") -> NDArray[np.float64]:
    """Return `Pi` as a 2-D float64 array (samples in rows) so every routine sees one layout."""
    arr = np.asarray(Pi, dtype=np.float64)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be 2-D with samples in rows and one column per entry, got shape {arr.shape}")
    return arr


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


class Normalizer(BaseEstimator):
    """Affine map N(Γ) = S (Γ - Π_c) of paper Remark 1, so PCA sees entries of comparable size.

    The centre Π_c is the per-entry sample mean for both kinds. The scale S = diag(scale_) is
    1/std with the sample standard deviation (ddof=1, "square root of the sample variance" as in
    the paper; scikit-learn's StandardScaler uses ddof=0) for kind "std", and 1/(max - min) for
    kind "minmax" (then every normalized entry lies in [-1, 1] with zero mean).

    An entry that does not vary over the data (max - min <= constant_rtol * max|value|) belongs to
    the constant part A_0 of the embedding, not to Γ: fitting on it is an error that names it.
    """

    def __init__(self, kind: NormalizationKind = "minmax", constant_rtol: float = 1e-12) -> None:
        """Store the settings (validated here so a typo fails at once, and again in fit)."""
        self.kind = check_kind(kind)
        self.constant_rtol = constant_rtol

    def fit(self, Pi: ArrayLike, names: Sequence[str] | None = None) -> Normalizer:
        """Estimate center_ and scale_ from Π of shape (N, n_Π); `names` label the entries in errors."""
        check_kind(self.kind)
        Pi = as_samples(Pi)
        n_samples, n_entries = Pi.shape
        names_t = entry_names(names, n_entries)
        if n_samples < 2:
            raise ValueError(f"need at least 2 samples to normalize, got {n_samples}")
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
        self.scale_ = 1.0 / (Pi.std(axis=0, ddof=1) if self.kind == "std" else spread)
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
        """Return N(Γ) = (Γ - center_) * scale_ row-wise, shape (N, n_Π)."""
        Gamma = self._checked(Gamma, "Gamma")
        return (Gamma - self.center_) * self.scale_

    def inverse_transform(self, Gamma_bar: ArrayLike) -> NDArray[np.float64]:
        """Return N⁻¹(Γ̄) = Γ̄ / scale_ + center_ row-wise, shape (N, n_Π)."""
        Gamma_bar = self._checked(Gamma_bar, "Gamma_bar")
        return Gamma_bar / self.scale_ + self.center_

    def fit_transform(self, Pi: ArrayLike, names: Sequence[str] | None = None) -> NDArray[np.float64]:
        """Fit on Π and return N(Π)."""
        return self.fit(Pi, names).transform(Pi)

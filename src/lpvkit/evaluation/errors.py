"""The paper's error measures (eqs. 13-14) on validation data, with aggregates that compare across N.

e_Π,i = ‖Π_N,i − Π̂_N,i‖₂ / ‖Π_N,i‖_∞ per scheduling entry, e_ẋ,i = ‖f^N_i − f̂^N_i‖₂ / ‖f^N_i‖_∞ per
state. The paper's "RMS" is sqrt(Σ_i e_i²) (no mean); both grow like √N, so the per-sample forms divide
by √N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def normalized_row_errors(reference: np.ndarray, approximation: np.ndarray) -> np.ndarray:
    """Return ‖a_i − â_i‖₂ / ‖a_i‖_∞ for every column i of (N, n) arrays (samples in rows); eqs. 13 and 14.

    A column that is identically zero in the reference gives 0 if it is reproduced exactly, else inf.

    Parameters
    ----------
    reference : ndarray, shape (N, n)
        The reference values a (Γ or f^N), one sample per row.
    approximation : ndarray, shape (N, n)
        The approximation â, same shape and units.

    Returns
    -------
    ndarray, shape (n,)
        The relative error of each column (dimensionless).

    Raises
    ------
    ValueError
        If the arrays are not 2-D of equal shape.
    """
    reference = np.asarray(reference, dtype=float)
    approximation = np.asarray(approximation, dtype=float)
    if reference.shape != approximation.shape or reference.ndim != 2:
        raise ValueError(f"reference and approximation must be equal (N, n) arrays, got {reference.shape} and {approximation.shape}")
    numerator = np.linalg.norm(reference - approximation, axis=0)
    denominator = np.max(np.abs(reference), axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = numerator / denominator
    return np.where(denominator > 0, ratio, np.where(numerator > 0, np.inf, 0.0))


def paper_rms(errors: np.ndarray) -> float:
    """Return the paper's RMS_i{a_i} := sqrt(Σ_i a_i²).

    Parameters
    ----------
    errors : ndarray
        The per-entry or per-state errors a_i.

    Returns
    -------
    float
        sqrt(Σ_i a_i²) (no mean over i).
    """
    return float(np.sqrt(np.sum(np.square(errors))))


@dataclass(frozen=True)
class ErrorMeasures:
    """e_Π (per entry) and e_ẋ (per state) on N validation samples, with their max and RMS.

    Parameters
    ----------
    per_entry : ndarray, shape (n_Π,)
        e_Π,i of every scheduling entry (eq. 13).
    per_state : ndarray, shape (n_x,)
        e_ẋ,i of every state (eq. 14).
    n_samples : int
        N, the number of validation samples.
    """

    per_entry: np.ndarray
    per_state: np.ndarray
    n_samples: int

    @property
    def max_pi(self) -> float:
        return float(np.max(self.per_entry))

    @property
    def rms_pi(self) -> float:
        return paper_rms(self.per_entry)

    @property
    def max_xdot(self) -> float:
        return float(np.max(self.per_state))

    @property
    def rms_xdot(self) -> float:
        return paper_rms(self.per_state)

    def summary(self) -> dict[str, float]:
        """Return every scalar measure, also divided by √N (per-sample forms that compare across N).

        Returns
        -------
        dict of str to float
            "n_samples", "max_e_pi", "rms_e_pi", "max_e_xdot", "rms_e_xdot" and their "_per_sample" forms.
        """
        root_n = np.sqrt(self.n_samples)
        scalars = {"max_e_pi": self.max_pi, "rms_e_pi": self.rms_pi, "max_e_xdot": self.max_xdot, "rms_e_xdot": self.rms_xdot}
        return {"n_samples": self.n_samples, **scalars, **{f"{k}_per_sample": v / root_n for k, v in scalars.items()}}


def error_measures(gamma: np.ndarray, gamma_hat: np.ndarray, xdot: np.ndarray, xdot_hat: np.ndarray) -> ErrorMeasures:
    """Return both measures from Γ and Γ̂ and from f^N and f̂^N on the same samples.

    Parameters
    ----------
    gamma : ndarray, shape (N, n_Π)
        The true scheduling Γ.
    gamma_hat : ndarray, shape (N, n_Π)
        The reduced model's Γ̂.
    xdot : ndarray, shape (N, n_x)
        The nonlinear model's f^N = f(x, u, w).
    xdot_hat : ndarray, shape (N, n_x)
        The reduced model's f̂^N.

    Returns
    -------
    ErrorMeasures
        e_Π and e_ẋ with N.

    Raises
    ------
    ValueError
        If Γ and f^N have different numbers of samples.
    """
    if gamma.shape[0] != xdot.shape[0]:
        raise ValueError(f"Γ and f^N must have the same samples, got {gamma.shape[0]} and {xdot.shape[0]}")
    return ErrorMeasures(normalized_row_errors(gamma, gamma_hat), normalized_row_errors(xdot, xdot_hat), int(gamma.shape[0]))

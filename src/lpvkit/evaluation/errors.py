"""The paper's error measures (eqs. 13-14) on validation data, with aggregates that compare across N.

e_Π,i = ‖Π_N,i − Π̂_N,i‖₂ / ‖Π_N,i‖_∞ per scheduling entry, e_ẋ,i = ‖f^N_i − f̂^N_i‖₂ / ‖f^N_i‖_∞ per
state. The paper's "RMS" is sqrt(Σ_i e_i²) (no mean); both grow like √N, so the per-sample forms divide
by √N.

e_Π in the metric of each normalization (`PI_METRICS`), so that cells of different normalizations compare
in one metric: e_Π^k,i = ‖Π_N,i − Π̂_N,i‖₂ · S^k_i with the normalization's scale S^k (`Normalizer`) taken
on the reference Γ (the validation data, the same for every cell): S = 1 for "none" (the raw metric,
e_Π^raw,i in entry i's own units, RMS = ‖Γ − Γ̂‖_F), 1/std (ddof 1) for "std", 1/(max − min) for "minmax".
Its RMS is ‖(Γ − Γ̂) S^k‖_F, what the PCA of normalization k minimizes (on its training data, with the
training data's scale). The paper's e_Π (÷ ‖Π_N,i‖_∞) is none of these and stays as it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

PI_METRICS = {"none": "raw", "std": "std", "minmax": "minmax"}
"""The metrics e_Π is also reported in: normalization kind -> key suffix (max_e_pi_raw, rms_e_pi_std, ...)."""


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


def metric_row_errors(reference: np.ndarray, approximation: np.ndarray, kind: str) -> np.ndarray:
    """Return ‖a_i − â_i‖₂ · S_i for every column i, S the scale of normalization `kind` on the reference.

    S_i = 1 ("none": the raw error, in column i's units), 1/std(a_i) (ddof 1, "std") or 1/(max − min)(a_i)
    ("minmax"). A column that does not vary in the reference ("std", "minmax") gives 0 if it is
    reproduced exactly, else inf.

    Parameters
    ----------
    reference : ndarray, shape (N, n)
        The reference values a (Γ), one sample per row.
    approximation : ndarray, shape (N, n)
        The approximation â, same shape and units.
    kind : {"none", "std", "minmax"}
        The normalization whose metric is used.

    Returns
    -------
    ndarray, shape (n,)
        The error of each column in that metric.

    Raises
    ------
    ValueError
        If the arrays are not 2-D of equal shape, or `kind` is unknown.
    """
    reference = np.asarray(reference, dtype=float)
    approximation = np.asarray(approximation, dtype=float)
    if reference.shape != approximation.shape or reference.ndim != 2:
        raise ValueError(f"reference and approximation must be equal (N, n) arrays, got {reference.shape} and {approximation.shape}")
    if kind not in PI_METRICS:
        raise ValueError(f"unknown metric {kind!r}; allowed: {', '.join(map(repr, PI_METRICS))}")
    numerator = np.linalg.norm(reference - approximation, axis=0)
    if kind == "none":
        return numerator
    if reference.shape[0] < 2:
        size = np.zeros(reference.shape[1])
    elif kind == "std":
        size = reference.std(axis=0, ddof=1)
    else:
        size = reference.max(axis=0) - reference.min(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = numerator / size
    return np.where(size > 0, ratio, np.where(numerator > 0, np.inf, 0.0))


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
    per_entry_in : dict of str to ndarray, optional
        e_Π,i in the metric of each normalization (`PI_METRICS` keys, `metric_row_errors`).
    """

    per_entry: np.ndarray
    per_state: np.ndarray
    n_samples: int
    per_entry_in: dict[str, np.ndarray] = field(default_factory=dict)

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
            "n_samples", "max_e_pi", "rms_e_pi", "max_e_xdot", "rms_e_xdot" and their "_per_sample" forms,
            then "max_e_pi_{metric}", "rms_e_pi_{metric}" and theirs for each metric of `per_entry_in`
            (metric: the `PI_METRICS` suffix, e.g. rms_e_pi_raw = ‖Γ − Γ̂‖_F).
        """
        root_n = np.sqrt(self.n_samples)
        scalars = {"max_e_pi": self.max_pi, "rms_e_pi": self.rms_pi, "max_e_xdot": self.max_xdot, "rms_e_xdot": self.rms_xdot}
        record = {"n_samples": self.n_samples, **scalars, **{f"{k}_per_sample": v / root_n for k, v in scalars.items()}}
        for kind, errors in self.per_entry_in.items():
            label = PI_METRICS[kind]
            pair = {f"max_e_pi_{label}": float(np.max(errors)), f"rms_e_pi_{label}": paper_rms(errors)}
            record.update({**pair, **{f"{k}_per_sample": v / root_n for k, v in pair.items()}})
        return record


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
        e_Π and e_ẋ with N, and e_Π in the metric of every normalization (`PI_METRICS`).

    Raises
    ------
    ValueError
        If Γ and f^N have different numbers of samples.
    """
    if gamma.shape[0] != xdot.shape[0]:
        raise ValueError(f"Γ and f^N must have the same samples, got {gamma.shape[0]} and {xdot.shape[0]}")
    in_metric = {kind: metric_row_errors(gamma, gamma_hat, kind) for kind in PI_METRICS}
    return ErrorMeasures(normalized_row_errors(gamma, gamma_hat), normalized_row_errors(xdot, xdot_hat), int(gamma.shape[0]),
                         in_metric)

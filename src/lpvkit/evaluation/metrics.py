"""A sweep cell's error measures (paper eqs. 13-14) on the validation Π table, as written to metrics.json.

f^N = A(θ)x + B_u(θ)u is built from the table's true Γ columns, f̂^N = Â(θ̂)x + B̂_u(θ̂)u from
θ̂ = ψ̂(x, u) (the cell's own scheduling map), Π̂ = Γ̂(θ̂); samples are the table's rows.

Beside the paper's e_Π, e_Π in the metric of each normalization (`errors.PI_METRICS`): e_pi_raw (the raw
‖Π_i − Π̂_i‖₂, RMS = ‖Γ − Γ̂‖_F), e_pi_std and e_pi_minmax (× the normalization's scale of the validation
Γ), the same for every cell, so that cells of different normalizations compare in one metric.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from lpvkit.data.pi import PiTable
from lpvkit.evaluation.dynamics_metrics import dynamics_record
from lpvkit.evaluation.errors import PI_METRICS, ErrorMeasures, error_measures
from lpvkit.reduction.lpv_model import AffineLPV, derivative_from_gamma
from lpvkit.systems.base import System

DEFINITIONS = (
    "e_pi[i] = ||Pi_i - Pi_hat_i||_2 / ||Pi_i||_inf per scheduling entry (eq. 13); "
    "e_xdot[i] = ||f_i - f_hat_i||_2 / ||f_i||_inf per state with f = A(theta)x + B_u(theta)u from the true Gamma and "
    "f_hat = A_hat(theta_hat)x + B_hat(theta_hat)u, theta_hat = psi_hat(x, u) (eq. 14); rms = sqrt(sum_i e_i^2) "
    "(the paper's RMS); *_per_sample = value / sqrt(N); "
    "e_pi_raw[i] = ||Pi_i - Pi_hat_i||_2 in the entry's own units (rms_e_pi_raw = ||Gamma - Gamma_hat||_F, the metric of "
    "normalization none); e_pi_std[i] = ||Pi_i - Pi_hat_i||_2 / std(Pi_i) (ddof 1) and e_pi_minmax[i] = "
    "||Pi_i - Pi_hat_i||_2 / (max - min)(Pi_i), std and range of the validation Pi (the metrics of normalizations std and minmax)"
)


def table_signals(table: PiTable, system: System) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The sampled x (N, n_x), u (N, n_u) and w (N, n_w, None without wind) columns of a Π table."""
    stack = lambda names: np.column_stack([np.asarray(table.columns[n], dtype=np.float64) for n in names])  # noqa: E731
    wind = bool(table.metadata.get("wind", False))
    return stack(system.state_names), stack(system.input_names), stack(system.disturbance_names) if wind else None


def cell_error_measures(model: AffineLPV, table: PiTable, system: System, constant: np.ndarray) -> ErrorMeasures:
    """e_Π and e_ẋ of ``model`` on every row of the Π table (its Γ columns in the model's Γ order)."""
    names = list(table.metadata.get("gamma_names", model.names))
    if tuple(names) != model.names:
        raise ValueError("the Π table's Γ entries differ from the model's (other embedding or order): rebuild one of them")
    x, u, w = table_signals(table, system)
    gamma = table.gamma()
    theta = model.schedule(x, u, w)
    xdot = derivative_from_gamma(model.entries, gamma, x, u, constant, model.copies)
    return error_measures(gamma, model.gamma_hat(theta), xdot, model.derivative(x, u, theta_hat=theta))


def metrics_record(measures: ErrorMeasures, model: AffineLPV, system: System, **context: Any) -> dict[str, Any]:
    """The metrics.json content: N, every scalar measure, the per-entry and per-state arrays with their names."""
    summary = measures.summary()
    return {
        **context,
        **summary,
        "log10_n_samples": math.log10(measures.n_samples),
        "argmax_e_pi": model.names[int(np.argmax(measures.per_entry))],
        "argmax_e_xdot": system.state_names[int(np.argmax(measures.per_state))],
        "entries": list(model.names),
        "e_pi": measures.per_entry.tolist(),
        "states": list(system.state_names),
        "e_xdot": measures.per_state.tolist(),
        **{f"e_pi_{PI_METRICS[kind]}": errors.tolist() for kind, errors in measures.per_entry_in.items()},
        "definitions": DEFINITIONS,
    }


def evaluate_model(model: AffineLPV, table: PiTable, system: System, constant: np.ndarray, **context: Any) -> dict[str, Any]:
    """Compute the measures and return the metrics.json record: e_Π, e_ẋ, the "dynamics" block, the evaluation time [s]."""
    start = time.perf_counter()
    measures = cell_error_measures(model, table, system, constant)
    dynamics = dynamics_record(model, system, table)
    return metrics_record(measures, model, system, **context, dynamics=dynamics, seconds=time.perf_counter() - start)

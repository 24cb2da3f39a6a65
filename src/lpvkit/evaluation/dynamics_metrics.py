"""Can a reduced model fly? Its rest at the trims and its spurious unstable modes, beside the exact model's.

The reduced model is taken as the self-scheduled vector field f̂(x, u) = Â(ψ̂(x, u))x + B̂_u(ψ̂(x, u))u,
the model a flight integrates, so its Jacobian ∂f̂/∂x includes how θ̂ = ψ̂(x, u) moves with x (the frozen
Â(θ̂) alone can look fine while f̂ is unstable). Both Jacobians are central differences
(`lpvkit.evaluation.jacobian`, with its error estimate), evaluated at:

* the system's trim points (`System.trim_points`; for the GPRV the unbraked glides at 5.5 km and 500 m):
  the residual f̂(x*, u*) of the states at rest there (those whose exact |ẋ_i| ≤ `REST_TOL`), grouped by
  unit (the GPRV's v̇ in m/s², ω̇ in rad/s², φ̇, ϑ̇ in rad/s), and the largest real eigenvalue;
* `points_per_descent` rows of each validation descent in the Π table, evenly spaced in time: the largest
  real eigenvalue of each Jacobian, the reduced model's excess over the exact one's at the same row, and
  the fraction of rows where that excess is above `EXCESS_TOL` (a spurious unstable mode).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lpvkit.data.pi import PiTable
from lpvkit.evaluation.jacobian import jacobian, max_real_eigenvalue
from lpvkit.systems.base import System

REST_TOL = 1e-6
EXCESS_TOL = 0.01
POINTS_PER_DESCENT = 50
METHOD = ("central differences, step h_j = eps^(1/3) max(|x_j|, 1); error estimated as |D(h) - D(2h)|/3 "
          "(Richardson), reported relative to the largest |J| entry")


def derivative_unit(unit: str) -> str:
    """The unit of a state's derivative, as a key part: "m/s" -> "m_s2", "rad/s" -> "rad_s2", "rad" -> "rad_s"."""
    return unit.replace("/s", "_s2") if unit.endswith("/s") else f"{unit}_s"


def descent_rows(table: PiTable, per_descent: int = POINTS_PER_DESCENT) -> np.ndarray:
    """Indices of up to ``per_descent`` rows of each descent in the table, evenly spaced in time (deterministic).

    Parameters
    ----------
    table : PiTable
        A Π table with its "t" [s] and "descent_id" columns.
    per_descent : int
        Rows per descent (every row of a descent with fewer).

    Returns
    -------
    ndarray of intp
        Row indices, descent by descent, in time order.
    """
    t, ids = np.asarray(table.columns["t"]), np.asarray(table.columns["descent_id"])
    picked = []
    for descent in np.unique(ids):
        rows = np.flatnonzero(ids == descent)
        rows = rows[np.argsort(t[rows], kind="stable")]
        picked.append(rows[np.unique(np.linspace(0, rows.size - 1, min(per_descent, rows.size)).round().astype(int))])
    return np.concatenate(picked) if picked else np.zeros(0, dtype=np.intp)


def _relative_error(error: np.ndarray, J: np.ndarray) -> float:
    """The largest error estimate relative to the largest finite |J| entry of its row."""
    scale = np.nanmax(np.where(np.isfinite(J), np.abs(J), np.nan), axis=(1, 2), keepdims=True)
    with np.errstate(all="ignore"):
        return float(np.nanmax(error / np.where(scale > 0, scale, 1.0))) if np.isfinite(error).any() else float("nan")


def trim_record(model: Any, system: System) -> dict[str, dict[str, float]]:
    """At each trim point: the reduced and exact residuals of the states at rest per unit, and both largest real eigenvalues."""
    if system.trim_points is None:
        return {}
    record = {}
    for name, (x, u) in system.trim_points(system).items():
        x, u = np.atleast_2d(x), np.atleast_2d(u)
        exact, reduced = system.f(x, u)[0], model.derivative(x, u)[0]
        entry: dict[str, float] = {}
        at_rest = np.abs(exact) <= REST_TOL
        for unit in dict.fromkeys(s.unit for s, rest in zip(system.states, at_rest) if rest):
            states = np.array([s.unit == unit for s in system.states]) & at_rest
            key = derivative_unit(unit)
            entry[f"residual_{key}"] = float(np.linalg.norm(reduced[states]))
            entry[f"exact_residual_{key}"] = float(np.linalg.norm(exact[states]))
        entry["max_real_eig"] = float(max_real_eigenvalue(jacobian(model.derivative, x, u).J)[0])
        entry["exact_max_real_eig"] = float(max_real_eigenvalue(jacobian(system.f, x, u).J)[0])
        record[name] = entry
    return record


def descent_record(model: Any, system: System, x: np.ndarray, u: np.ndarray) -> dict[str, Any]:
    """Largest real eigenvalues of ∂f̂/∂x and ∂f/∂x on rows (x, u) of the validation descents, and the reduced model's excess."""
    reduced, exact = jacobian(model.derivative, x, u), jacobian(system.f, x, u)
    lam_hat, lam = max_real_eigenvalue(reduced.J), max_real_eigenvalue(exact.J)
    excess = lam_hat - lam
    finite = np.isfinite(excess)
    return {
        "points": int(x.shape[0]),
        "max_real_eig": float(np.nanmax(lam_hat)) if finite.any() else float("nan"),
        "exact_max_real_eig": float(np.nanmax(lam)),
        "eig_excess_max": float(np.nanmax(excess)) if finite.any() else float("nan"),
        "eig_excess_fraction": float(np.mean(~finite | (excess > EXCESS_TOL))),
        "jacobian_relative_error": max(_relative_error(reduced.error, reduced.J), _relative_error(exact.error, exact.J)),
    }


def dynamics_record(model: Any, system: System, table: PiTable, per_descent: int = POINTS_PER_DESCENT) -> dict[str, Any]:
    """The metrics.json block "dynamics": rest at the trims and spurious unstable modes along the validation descents.

    Parameters
    ----------
    model : AffineLPV
        A reduced model with its scheduling map.
    system : System
        The system it reduces (f, state units, trim points).
    table : PiTable
        The validation Π table (its x, u, t and descent_id columns).
    per_descent : int
        Rows per validation descent at which the Jacobians are compared.

    Returns
    -------
    dict
        "trims" (per trim point: residuals per unit [m/s², rad/s², rad/s], largest real eigenvalues [1/s]),
        "descents" (largest real eigenvalues [1/s], excess and its fraction above `EXCESS_TOL`), "method".
    """
    rows = descent_rows(table, per_descent)
    x, u = table.signals(system)
    with np.errstate(all="ignore"):
        return {"trims": trim_record(model, system), "descents": descent_record(model, system, x[rows], u[rows]),
                "excess_tol": EXCESS_TOL, "method": METHOD}

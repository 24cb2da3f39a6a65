"""How far a reduced-model flight strays from the nonlinear one flown with the same inputs.

Compared on the common step grid t = k·dt (until the first of the two ends): the position error
‖r_LPV − r_NL‖ [m] over time, the altitude error [m], and the RMS difference of every state (angle
differences wrapped to (−π, π]); at touchdown, the distance between the two touchdown points [m] and
the difference of the touchdown times [s].
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lpvkit.evaluation.flight import Flight
from lpvkit.systems.base import System

CHECKPOINTS_S = (60.0, 120.0, 300.0, 600.0, 1200.0)


def state_differences(reference: Flight, flight: Flight, system: System) -> np.ndarray:
    """x_LPV − x_NL (k, n_x) on the common step grid, angle states wrapped to (−π, π]."""
    k = min(reference.grid_rows, flight.grid_rows)
    difference = flight.x[:k] - reference.x[:k]
    angles = np.array([s.unit == "rad" for s in system.states])
    difference[:, angles] = np.angle(np.exp(1j * difference[:, angles]))
    return difference


def position_error(reference: Flight, flight: Flight) -> tuple[np.ndarray, np.ndarray]:
    """(t, ‖r_LPV − r_NL‖) [s, m] on the common step grid."""
    k = min(reference.grid_rows, flight.grid_rows)
    return reference.t[:k], np.linalg.norm(flight.x[:k, :3] - reference.x[:k, :3], axis=1)


def altitude(x: np.ndarray, radius: float) -> np.ndarray:
    """Altitude h = |r| − R [m] of state rows."""
    return np.linalg.norm(x[:, :3], axis=1) - radius


def compare_flights(reference: Flight, flight: Flight, system: System, radius: float) -> dict[str, Any]:
    """The flight metrics of flight.json: position and altitude errors, state RMS differences, touchdown errors."""
    t, error = position_error(reference, flight)
    k = t.size
    difference = state_differences(reference, flight, system)
    h_error = altitude(flight.x[:k], radius) - altitude(reference.x[:k], radius)
    record: dict[str, Any] = {
        "status": flight.status,
        "diverged": flight.diverged,
        "landed": flight.landed,
        "end_s": float(flight.t[-1]),
        "reference_end_s": float(reference.t[-1]),
        "compared_until_s": float(t[-1]),
        "position_error_max_m": float(error.max()),
        "position_error_final_m": float(error[-1]),
        "position_error_rms_m": float(np.sqrt(np.mean(error**2))),
        "altitude_error_max_m": float(np.abs(h_error).max()),
        "position_error_at_s": {f"{c:g}": float(np.interp(c, t, error)) for c in CHECKPOINTS_S if c <= t[-1]},
        "state_rms": dict(zip(system.state_names, np.sqrt(np.mean(difference**2, axis=0)).tolist())),
        "state_units": {s.name: s.unit for s in system.states},
        "touchdown_distance_m": None,
        "touchdown_time_error_s": None,
    }
    if flight.landed and reference.landed:
        record["touchdown_distance_m"] = float(np.linalg.norm(flight.x[-1, :3] - reference.x[-1, :3]))
        record["touchdown_time_error_s"] = float(flight.t[-1] - reference.t[-1])
    return record


OUTCOME_FIELDS = ("status", "landed", "diverged", "end_s", "reference_end_s", "compared_until_s", "position_error_max_m",
                  "touchdown_distance_m", "touchdown_time_error_s")


def descent_outcome(source: str, comparison: dict[str, Any]) -> dict[str, Any]:
    """How one reference's flight went (its source and `OUTCOME_FIELDS` of `compare_flights`), for flight.json's "descents"."""
    return {"source": source, **{name: comparison[name] for name in OUTCOME_FIELDS}}


def descents_record(outcomes: list[dict[str, Any]]) -> dict[str, Any]:
    """The aggregates over every flown descent: counts, the shortest flight, the worst touchdown and position errors.

    Parameters
    ----------
    outcomes : list of dict
        `descent_outcome` of each descent flown.

    Returns
    -------
    dict
        "descents" (the outcomes), "descents_flown", "descents_landed", "all_landed", "survival_min_s" (the
        shortest reduced-model flight [s]), "position_error_max_all_m" [m] and "touchdown_distance_max_m"
        [m] (None unless every descent landed).
    """
    landed = [o for o in outcomes if o["landed"] and o["touchdown_distance_m"] is not None]
    every = len(landed) == len(outcomes)
    return {
        "descents": outcomes,
        "descents_flown": len(outcomes),
        "descents_landed": len(landed),
        "all_landed": every,
        "survival_min_s": min(o["end_s"] for o in outcomes),
        "position_error_max_all_m": max(o["position_error_max_m"] for o in outcomes),
        "touchdown_distance_max_m": max(o["touchdown_distance_m"] for o in landed) if every else None,
    }


def flight_summary(flight: Flight, radius: float) -> dict[str, Any]:
    """How a single flight went: status, duration, touchdown point and the compiled loop's speed."""
    return {
        "status": flight.status,
        "landed": flight.landed,
        "diverged": flight.diverged,
        "end_s": float(flight.t[-1]),
        "final_altitude_m": float(altitude(flight.x[-1:], radius)[0]),
        "final_position_m": flight.x[-1, :3].tolist(),
        "steps": flight.steps,
        "wall_s": flight.wall_s,
        "compile_s": flight.compile_s,
        "steps_per_s": flight.steps_per_s,
        "real_time_factor": float(flight.t[min(flight.steps, flight.t.size - 1)] / flight.wall_s) if flight.wall_s > 0 else None,
    }

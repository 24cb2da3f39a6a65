"""How far a reduced-model flight strays from the nonlinear one flown with the same inputs.

Compared on the common step grid t = k·dt (until the first of the two ends): the position error (the
norm of the difference of the system's position states, `lpvkit.systems.base.FlightSpec.position`:
‖r_LPV − r_NL‖ [m] for the GPRV, ‖q_LPV − q_NL‖ [rad] for the arm) over time, and the RMS difference of
every state (angle differences wrapped to (−π, π]); for a descent system also the altitude error [m] and,
at touchdown, the distance between the two touchdown points [m] and the difference of the touchdown
times [s]. The position keys carry the position's unit: position_error_max_m, position_error_max_rad.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lpvkit.evaluation.flight import Flight
from lpvkit.systems.base import System

CHECKPOINTS_S = (60.0, 120.0, 300.0, 600.0, 1200.0)
OUTCOME_FIELDS = ("status", "landed", "diverged", "end_s", "reference_end_s", "compared_until_s")
"""The fields of `compare_flights` every descent's outcome keeps, besides its largest position error and touchdown errors."""
TOUCHDOWN_FIELDS = ("touchdown_distance_m", "touchdown_time_error_s")


def _position(system: System) -> list[int]:
    """The indices of the system's position states."""
    return [system.state_names.index(name) for name in system.flight.position]


def position_unit(system: System) -> str:
    """The unit of the system's flight position (the keys' suffix: position_error_max_<unit>)."""
    if not system.flight.position:
        raise ValueError(f"system {system.name!r} declares no flight position (System.flight.position): flights cannot be compared")
    return system.states[_position(system)[0]].unit


def state_differences(reference: Flight, flight: Flight, system: System) -> np.ndarray:
    """x_LPV − x_NL (k, n_x) on the common step grid, angle states wrapped to (−π, π]."""
    k = min(reference.grid_rows, flight.grid_rows)
    difference = flight.x[:k] - reference.x[:k]
    angles = np.array([s.unit == "rad" for s in system.states])
    difference[:, angles] = np.angle(np.exp(1j * difference[:, angles]))
    return difference


def position_error(reference: Flight, flight: Flight, system: System) -> tuple[np.ndarray, np.ndarray]:
    """(t, position error) [s, position unit] on the common step grid (angles wrapped, as `state_differences`)."""
    difference = state_differences(reference, flight, system)
    return reference.t[: difference.shape[0]], np.linalg.norm(difference[:, _position(system)], axis=1)


def altitude(x: np.ndarray, radius: float, system: System) -> np.ndarray:
    """Altitude h = |r| − R [m] of state rows, r the descent system's position states."""
    return np.linalg.norm(x[:, _position(system)], axis=1) - radius


def compare_flights(reference: Flight, flight: Flight, system: System, radius: float = 0.0) -> dict[str, Any]:
    """The flight metrics of flight.json: position errors, state RMS differences and, for a descent system, altitude and touchdown errors.

    Parameters
    ----------
    reference, flight : Flight
        The nonlinear flight and the reduced model's, flown with the same inputs.
    system : System
        The flown system (its states and flight spec).
    radius : float
        The touchdown radius R [m] of a descent system (`FlightStops.radius`); unused otherwise.

    Returns
    -------
    dict
        How the flight ended, position_error_{max,final,rms}_<unit> and position_error_at_s, state_rms
        (in the states' units); with touchdown, altitude_error_max_m and the touchdown errors (None
        unless both flights landed).
    """
    unit = position_unit(system)
    t, error = position_error(reference, flight, system)
    difference = state_differences(reference, flight, system)
    record: dict[str, Any] = {
        "status": flight.status,
        "diverged": flight.diverged,
        "landed": flight.landed,
        "end_s": float(flight.t[-1]),
        "reference_end_s": float(reference.t[-1]),
        "compared_until_s": float(t[-1]),
        f"position_error_max_{unit}": float(error.max()),
        f"position_error_final_{unit}": float(error[-1]),
        f"position_error_rms_{unit}": float(np.sqrt(np.mean(error**2))),
        "position_error_at_s": {f"{c:g}": float(np.interp(c, t, error)) for c in CHECKPOINTS_S if c <= t[-1]},
        "state_rms": dict(zip(system.state_names, np.sqrt(np.mean(difference**2, axis=0)).tolist())),
        "state_units": {s.name: s.unit for s in system.states},
    }
    if system.flight.touchdown:
        h_error = altitude(flight.x[: t.size], radius, system) - altitude(reference.x[: t.size], radius, system)
        record["altitude_error_max_m"] = float(np.abs(h_error).max())
        both = flight.landed and reference.landed
        position = _position(system)
        record["touchdown_distance_m"] = float(np.linalg.norm(flight.x[-1, position] - reference.x[-1, position])) if both else None
        record["touchdown_time_error_s"] = float(flight.t[-1] - reference.t[-1]) if both else None
    return record


def descent_outcome(source: str, comparison: dict[str, Any]) -> dict[str, Any]:
    """How one reference's flight went, for flight.json's "descents": its source, `OUTCOME_FIELDS`, the largest position error and the touchdown errors of `compare_flights`."""
    kept = [*OUTCOME_FIELDS, *(k for k in comparison if k.startswith("position_error_max_")), *TOUCHDOWN_FIELDS]
    return {"source": source, **{name: comparison[name] for name in kept if name in comparison}}


def descents_record(outcomes: list[dict[str, Any]]) -> dict[str, Any]:
    """The aggregates over every flown descent (or trajectory): counts, the shortest flight, the worst errors.

    Parameters
    ----------
    outcomes : list of dict
        `descent_outcome` of each descent flown.

    Returns
    -------
    dict
        "descents" (the outcomes), "descents_flown", "descents_diverged", "survival_min_s" (the shortest
        reduced-model flight [s]) and "position_error_max_all_<unit>"; for a descent system also
        "descents_landed", "all_landed" and "touchdown_distance_max_m" [m] (None unless every descent landed);
        when every descent carries its first-order budget (`TouchdownBudget.outcome`: `lpvkit fly` adds it to
        each landed one), "touchdown_first_order_max_m" [m] and "touchdown_budget_m" (each row's largest share [m]).
    """
    record: dict[str, Any] = {
        "descents": outcomes,
        "descents_flown": len(outcomes),
        "descents_diverged": sum(bool(o["diverged"]) for o in outcomes),
        "survival_min_s": min(o["end_s"] for o in outcomes),
    }
    for key in (k for k in outcomes[0] if k.startswith("position_error_max_")):
        record[key.replace("position_error_max_", "position_error_max_all_")] = max(o[key] for o in outcomes)
    if "touchdown_distance_m" in outcomes[0]:
        landed = [o for o in outcomes if o["landed"] and o["touchdown_distance_m"] is not None]
        every = len(landed) == len(outcomes)
        record.update(descents_landed=len(landed), all_landed=every,
                      touchdown_distance_max_m=max(o["touchdown_distance_m"] for o in landed) if every else None)
    budgets = [o for o in outcomes if "touchdown_budget_m" in o]
    if budgets and len(budgets) == len(outcomes):  # every flight landed with its budget (as touchdown_distance_max_m)
        record["touchdown_first_order_max_m"] = max(o["touchdown_first_order_m"] for o in budgets)
        record["touchdown_budget_m"] = {row: max(o["touchdown_budget_m"][row] for o in budgets) for row in budgets[0]["touchdown_budget_m"]}
    return record


def flight_summary(flight: Flight, system: System, radius: float = 0.0) -> dict[str, Any]:
    """How a single flight went: status, duration, final position (and altitude, for a descent) and the compiled loop's speed."""
    final = {f"final_position_{position_unit(system)}": flight.x[-1, _position(system)].tolist()}
    if system.flight.touchdown:
        final["final_altitude_m"] = float(altitude(flight.x[-1:], radius, system)[0])
    return {
        "status": flight.status,
        "landed": flight.landed,
        "diverged": flight.diverged,
        "end_s": float(flight.t[-1]),
        **final,
        "steps": flight.steps,
        "wall_s": flight.wall_s,
        "compile_s": flight.compile_s,
        "steps_per_s": flight.steps_per_s,
        "real_time_factor": float(flight.t[min(flight.steps, flight.t.size - 1)] / flight.wall_s) if flight.wall_s > 0 else None,
    }

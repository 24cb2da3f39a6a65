"""Closed-loop landings in wind for the wind study: one controller on the nonlinear GPRV and on each formulation's model.

The paper expects a reduced model's open-loop deviation to "vanish in the case of closed-loop operation" and
the GNC "to reject the disturbance" that scheduling at w = 0 leaves out. The study measures both with the
controller held fixed, so that what differs between the flights is the model:

* the exact trim LQR (`lqr-trim` of `lpvkit.control`: the LQR of the exact Jacobian at the control
  section's braked trim, the inner loop's weights) lands the nonlinear GPRV under the landing guidance
  (`lpvkit.control.guidance`) from every windy validation start, in the start's §6 wind field, and from
  every calm one in calm air (the control: what the controller makes of the model without wind);
* the same controller and guidance fly each formulation's model (a model of a wind-as-input view, behind
  `lpvkit.evaluation.compiled.with_disturbance_input`) from the same starts in the same wind field, the
  wind entering the model as it enters the formulation (through B_w(x, u, 0) for the paper's).

Per model and condition: how many flights land, the largest miss from the target, and how far its
closed-loop track parts from the nonlinear one (the largest horizontal gap along the common time grid,
and at touchdown).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

CONDITIONS = ("wind", "calm")
"""The closed loop flies every start in its §6 wind and, as the control, in calm air (the calm descents' starts)."""


@dataclass(frozen=True)
class ClosedLoopSetup:
    """The fixed controller, guidance and validation starts the study's closed-loop flights share, and the nonlinear landings.

    Built by `closed_loop_setup`. ``starts`` and ``references`` hold, per condition of `CONDITIONS`, the
    validation scenarios and the nonlinear GPRV's landings from them.
    """

    system: Any
    controller: Any
    guidance: np.ndarray
    starts: dict[str, Sequence[Any]]
    stops: Any
    dt: float
    max_seconds: float
    references: dict[str, Sequence[Any]]

    def fly(self, compiled: Any, condition: str) -> list[Any]:
        """Land ``compiled`` (a model of the base system, wind as w) from every start of a condition; each `Landing`."""
        from lpvkit.control.landing import fly_landing

        return [fly_landing(compiled, start.x0, self.controller, self.guidance, self.stops, self.system.state_names,
                            wind=start.wind, dt=self.dt, max_seconds=self.max_seconds) for start in self.starts[condition]]

    def summary(self) -> dict[str, Any]:
        """The controller, trim and the nonlinear landings' figures per condition (JSON-ready)."""
        return {"controller": self.controller.name, "trim_altitude_m": float(self.controller.trim_altitude),
                "trim_brakes": [float(v) for v in self.controller.u_trim], "dt": self.dt,
                "nonlinear": {condition: [{"descent": start.name, **landing.to_record()}
                                          for start, landing in zip(self.starts[condition], self.references[condition])]
                              for condition in CONDITIONS}}


def closed_loop_setup(system: Any, section: dict, seed: int, descents: int, guidance: dict | None, trim_altitude: float,
                      trim_brake: float) -> ClosedLoopSetup:
    """The trim LQR, the guidance and the validation starts, and the nonlinear GPRV's landings from them, in wind and calm.

    Parameters
    ----------
    system : System
        The GPRV (with its disturbances).
    section : dict
        The config's simulation section (the starts and wind fields: the descents' seeds).
    seed : int
        The master seed of the descents.
    descents : int
        The validation starts flown.
    guidance : dict or None
        Landing guidance settings (`lpvkit.control.guidance.GuidanceConfig`); None: its defaults.
    trim_altitude : float
        The braked trim's altitude [m] (control.trim_altitude).
    trim_brake : float
        Its symmetric brake deflection (control.trim_brake).

    Returns
    -------
    ClosedLoopSetup
    """
    from lpvkit.control.cli import inner_loop_of
    from lpvkit.control.design import trim_lqr_at
    from lpvkit.control.guidance import GuidanceConfig
    from lpvkit.control.landing import Controller
    from lpvkit.control.landings import TRIM, validation_scenarios
    from lpvkit.evaluation.compiled import compile_nonlinear
    from lpvkit.evaluation.flight import flight_stops

    loop, trim = inner_loop_of(system)
    point = trim(system, trim_altitude, delta=(trim_brake, trim_brake))
    K, _ = trim_lqr_at(system, point, loop)
    controller = Controller(TRIM, K, loop, point.x, point.u, trim_altitude, np.asarray(system.input_bounds, dtype=float))
    radius = float(system.parameters["earth_radius"].value)
    vector = GuidanceConfig(**(guidance or {})).vector(radius, point.glide_ratio, point.sink_rate, trim_altitude)
    starts = {condition: validation_scenarios(system, section, seed, descents, condition == "wind") for condition in CONDITIONS}
    setup = ClosedLoopSetup(system, controller, vector, starts, flight_stops(system), float(starts["wind"][0].dt),
                            float(starts["wind"][0].max_duration), {})
    nonlinear = compile_nonlinear(system)
    return dataclasses.replace(setup, references={condition: setup.fly(nonlinear, condition) for condition in CONDITIONS})


def closed_loop_record(compiled_view: Any, setup: ClosedLoopSetup) -> dict[str, Any]:
    """Land a formulation's model (compiled, of a wind-as-input view) under the setup's controller; the study's fields.

    Parameters
    ----------
    compiled_view : CompiledDerivative
        The model of the view (u' = [u; w], n_w = 0), compiled.
    setup : ClosedLoopSetup
        The controller, guidance, starts and the nonlinear landings.

    Returns
    -------
    dict
        For each condition c of `CONDITIONS` (``closed_loop_{c}_``): flights, landed, miss_max_m [m] (None
        unless every flight landed), misses_m (each flight's), deviation_max_m [m] (the largest horizontal gap
        from the nonlinear track on their common time grid), touchdown_deviation_max_m [m] (None unless both
        landed every time) and status (why each flight stopped).
    """
    from lpvkit.control.landings import track_deviation
    from lpvkit.evaluation.compiled import with_disturbance_input

    flown = with_disturbance_input(compiled_view, setup.system.n_u)
    record: dict[str, Any] = {}
    for condition in CONDITIONS:
        landings = setup.fly(flown, condition)
        deviations = [track_deviation(reference, landing) for reference, landing in zip(setup.references[condition], landings)]
        misses = [landing.miss if landing.landed else None for landing in landings]
        gaps = [d["max_m"] for d in deviations]
        touchdowns = [d["touchdown_m"] for d in deviations]
        record.update({f"closed_loop_{condition}_{key}": value for key, value in {
            "flights": len(landings),
            "landed": sum(landing.landed for landing in landings),
            "miss_max_m": max(misses) if None not in misses else None,
            "misses_m": misses,
            "deviation_max_m": max(gaps) if None not in gaps else None,
            "touchdown_deviation_max_m": max(touchdowns) if None not in touchdowns else None,
            "status": [landing.status for landing in landings],
        }.items()})
    return record

"""Descent-simulation settings as frozen dataclasses: the ``simulation`` section of the workflow config.

Defaults are the paper protocol (gprv-model.md §6): 5.5 km start, 400 Hz RK4, guided brake programme,
no wind. Ranges are ``(low, high)`` pairs drawn uniformly per descent. Units are SI; the two angles
carry a ``_deg`` suffix because degrees read better in a config file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

Range = tuple[float, float]


@dataclass(frozen=True)
class ProgrammeConfig:
    """Brake programme of a guided descent: homing, energy management, final approach, flare."""

    homing_duration: Range = (30.0, 120.0)  # s, from release
    dither: float = 0.05  # max brake dither while homing
    dither_hold: Range = (2.0, 8.0)  # s per dither level
    hold: Range = (5.0, 40.0)  # s per energy-management segment
    straight_fraction: float = 0.35  # share of straight segments
    turn_delta_a: Range = (0.1, 0.5)  # |δ_a| of an energy-management turn
    spiral_probability: float = 0.1  # share of turning segments that are spirals
    spiral_duration: Range = (60.0, 180.0)  # s
    spiral_delta_a: Range = (0.4, 0.6)  # |δ_a| of a spiral
    symmetric_fraction: float = 0.3  # share of segments with symmetric brake
    symmetric_delta_s: Range = (0.0, 0.4)  # δ_s of those segments
    guidance_delta_a: Range = (0.3, 0.5)  # |δ_a| of homing, corrective and final turns
    guard_radius: float = 1500.0  # m from the landing site: beyond it, turn back when heading away
    guard_angle_deg: float = 90.0  # heading error that counts as "heading away"
    min_turn_deg: float = 10.0  # heading errors below this need no guidance turn
    max_turn_duration: float = 90.0  # s, longest guidance turn
    max_turn_rate: float = 0.09  # rad/s, yaw-rate cap of every command (paper box: |ω| ≤ 0.1)
    turn_rate_per_delta_a: float = 0.15  # rad/s per unit δ_a at sea level (scales with 1/sqrt(ρ))
    rate_limit: float = 0.3  # 1/s, brake rate limit (the model has no actuator state)
    final_approach_altitude: Range = (300.0, 500.0)  # m
    flare_altitude: Range = (6.0, 12.0)  # m
    flare_rate: float = 0.5  # 1/s, brake ramp to full in the flare (1/s in gprv-model.md §6 overshoots q ≤ 0.1 rad/s)


@dataclass(frozen=True)
class WindConfig:
    """The §6 wind model: mean profile with veer and log law, Gauss–Markov turbulence, 1-cosine gusts."""

    enabled: bool = False
    ground_speed: Range = (0.0, 8.0)  # m/s, mean wind at the bottom of the linear profile
    top_speed: Range = (0.0, 15.0)  # m/s, mean wind at top_altitude
    top_altitude: float = 5500.0  # m
    veer_deg: float = 45.0  # max direction change from ground to top (either sign)
    log_law_height: float = 100.0  # m, below it the speed follows the log law
    roughness: float = 0.05  # m, log-law roughness length z0
    turbulence_sigma: tuple[float, float, float] = (1.0, 1.0, 0.5)  # m/s per inertial axis
    turbulence_tau: Range = (10.0, 30.0)  # s, Gauss–Markov correlation time (L/V)
    turbulence_dt: float = 0.1  # s, grid of the turbulence samples (interpolated linearly)
    gust_amplitude: Range = (3.0, 8.0)  # m/s
    gust_duration: Range = (10.0, 30.0)  # s (>= 10 s keeps |ω| inside the paper's box)
    gust_interval: float = 120.0  # s, mean time between gusts (Poisson)
    max_horizontal: float = 18.0  # m/s, clip of the horizontal wind
    max_vertical: float = 2.0  # m/s, clip of |w_z|


@dataclass(frozen=True)
class SimulationConfig:
    """Everything a descent needs besides its seed: integrator, initial-condition ranges, programme, wind."""

    dt: float = 0.0025  # s (400 Hz, the paper's ODE4 rate)
    start_altitude: float = 5500.0  # m, parafoil opening
    start_offset: float = 2000.0  # m, x0, y0 ~ U(±start_offset) from the landing site
    max_duration: float = 2400.0  # s, a descent not landed by then is an error
    programme: ProgrammeConfig = field(default_factory=ProgrammeConfig)
    wind: WindConfig = field(default_factory=WindConfig)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any] | None) -> SimulationConfig:
        """Build from the config section; missing keys take the defaults, unknown keys are an error."""
        return _from_mapping(cls, mapping or {}, "simulation")

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (JSON-ready), the inverse of ``from_mapping``."""
        return dataclasses.asdict(self)


# Keys of the config section that select descents rather than describe one.
COUNT_KEYS = ("train_descents", "validation_descents")


def _from_mapping(cls, mapping: Mapping[str, Any], where: str):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - set(fields) - (set(COUNT_KEYS) | {"excitation"} if cls is SimulationConfig else set()))
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in {where}; allowed: {sorted(fields)}")
    values = {}
    for name, value in mapping.items():
        if name not in fields:
            continue
        default = fields[name].default_factory() if fields[name].default_factory is not dataclasses.MISSING else fields[name].default
        if dataclasses.is_dataclass(default):
            values[name] = _from_mapping(type(default), value, f"{where}.{name}")
        elif isinstance(default, tuple):
            if len(value) != len(default):
                raise ValueError(f"{where}.{name} needs {len(default)} numbers, got {value!r}")
            values[name] = tuple(float(v) for v in value)
            if len(default) == 2 and values[name][0] > values[name][1]:
                raise ValueError(f"{where}.{name} is a [low, high] range, got {value!r}")
        elif isinstance(default, bool):
            values[name] = bool(value)
        else:
            values[name] = float(value)
    return cls(**values)

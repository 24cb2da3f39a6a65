"""The brake programme of a guided descent, evaluated inside the compiled RK4 loop at every step start.

Phases (after Rimani 2022 and Figueroa-González 2021, gprv-model.md §6):
  homing turn → homing (straight, small dither) → energy management (straight / turn / spiral segments,
  optional symmetric brake; a corrective turn back to the landing site when beyond the guard radius and
  heading away) → final approach below h_fa (last turn into the wind, or to the site without wind,
  then straight) → flare below h_f (both brakes to 1 at the flare rate).
Guidance turns fly to a heading fixed when the turn starts (the bearing to the site, or into the
surface wind on final). Time-based decisions use a pre-drawn table of uniforms (one row per decision),
altitude- and heading-based ones the current state; every decision is appended to the event log (see ``brakes``),
which replays δ(t) exactly. Every |δ_a| is capped so that the expected yaw rate stays below
``max_turn_rate``: the rate per unit δ_a grows with airspeed, i.e. with 1/sqrt(ρ(h)).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from lpvkit.simulation.brakes import EV_RATE, EV_T0, EV_TL, EV_TR, EV_V0L, EV_V0R, mix, ramp
from lpvkit.simulation.config import ProgrammeConfig
from lpvkit.simulation.wind import wind_at
from lpvkit.systems.atmosphere import (
    DENSITY_EXPONENT,
    GEOPOTENTIAL_EARTH_RADIUS,
    LAPSE_RATE,
    SEA_LEVEL_TEMPERATURE,
)

# Phases (also stored in the event log).
PH_HOMING_TURN, PH_HOMING, PH_ENERGY, PH_CORRECTIVE, PH_FINAL_TURN, PH_FINAL, PH_FLARE = range(7)
PHASES = ("homing-turn", "homing", "energy", "corrective-turn", "final-turn", "final", "flare")

# Layout of the programme vector.
(
    P_EARTH_RADIUS, P_HOMING_END, P_DITHER, P_DITHER_HOLD_LO, P_DITHER_HOLD_HI, P_HOLD_LO, P_HOLD_HI,
    P_STRAIGHT, P_TURN_LO, P_TURN_HI, P_SPIRAL_P, P_SPIRAL_DUR_LO, P_SPIRAL_DUR_HI, P_SPIRAL_LO, P_SPIRAL_HI,
    P_SYM_P, P_SYM_LO, P_SYM_HI, P_GUIDE_LO, P_GUIDE_HI, P_GUARD_RADIUS, P_GUARD_ANGLE, P_MIN_TURN,
    P_MAX_TURN_DUR, P_MAX_TURN_RATE, P_TURN_GAIN, P_RATE, P_H_FINAL, P_H_FLARE, P_FLARE_RATE,
    P_HOMING_DA, P_FINAL_DA, P_TARGET_X, P_TARGET_Y,
) = range(34)
N_PROGRAMME = 34
DRAW_COLUMNS = 8  # uniforms per decision

# Layout of the mutable guidance state.
G_PHASE, G_PHASE_START, G_NEXT, G_ROW, G_NEV, G_SIGN, G_HEADING = range(7)
N_GUIDANCE = 7

STATUS_OK, STATUS_EVENTS_FULL, STATUS_DRAWS_EXHAUSTED = 0, 5, 6


def programme_vector(config: ProgrammeConfig, earth_radius: float, draws: dict[str, float]) -> np.ndarray:
    """The float vector the compiled programme reads: config values plus per-descent draws."""
    p = np.zeros(N_PROGRAMME)
    p[P_EARTH_RADIUS] = earth_radius
    p[P_DITHER] = config.dither
    p[P_DITHER_HOLD_LO], p[P_DITHER_HOLD_HI] = config.dither_hold
    p[P_HOLD_LO], p[P_HOLD_HI] = config.hold
    p[P_STRAIGHT] = config.straight_fraction
    p[P_TURN_LO], p[P_TURN_HI] = config.turn_delta_a
    p[P_SPIRAL_P] = config.spiral_probability
    p[P_SPIRAL_DUR_LO], p[P_SPIRAL_DUR_HI] = config.spiral_duration
    p[P_SPIRAL_LO], p[P_SPIRAL_HI] = config.spiral_delta_a
    p[P_SYM_P] = config.symmetric_fraction
    p[P_SYM_LO], p[P_SYM_HI] = config.symmetric_delta_s
    p[P_GUIDE_LO], p[P_GUIDE_HI] = config.guidance_delta_a
    p[P_GUARD_RADIUS] = config.guard_radius
    p[P_GUARD_ANGLE] = math.radians(config.guard_angle_deg)
    p[P_MIN_TURN] = math.radians(config.min_turn_deg)
    p[P_MAX_TURN_DUR] = config.max_turn_duration
    p[P_MAX_TURN_RATE] = config.max_turn_rate
    p[P_TURN_GAIN] = config.turn_rate_per_delta_a
    p[P_RATE] = config.rate_limit
    p[P_FLARE_RATE] = config.flare_rate
    p[P_HOMING_END] = draws["homing_end"]
    p[P_H_FINAL] = draws["final_approach_altitude"]
    p[P_H_FLARE] = draws["flare_altitude"]
    p[P_HOMING_DA] = draws["homing_delta_a"]
    p[P_FINAL_DA] = draws["final_delta_a"]
    return p


@numba.njit(cache=True, inline="always")
def wrap_angle(a: float) -> float:
    """a wrapped to [−π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True, inline="always")
def _uniform(lo: float, hi: float, z: float) -> float:
    return lo + (hi - lo) * z


@numba.njit(cache=True, inline="always")
def density_ratio(h: float) -> float:
    """ρ(h) / ρ(0) of the standard troposphere (`lpvkit.systems.atmosphere.density`) at altitude h [m]."""
    hg = GEOPOTENTIAL_EARTH_RADIUS * h / (GEOPOTENTIAL_EARTH_RADIUS + h)
    return ((SEA_LEVEL_TEMPERATURE - LAPSE_RATE * hg) / SEA_LEVEL_TEMPERATURE) ** DENSITY_EXPONENT


@numba.njit(cache=True)
def delta_a_cap(h: float, prog: np.ndarray) -> float:
    """Largest |δ_a| whose expected yaw rate at altitude h [m] stays below max_turn_rate."""
    return min(1.0, prog[P_MAX_TURN_RATE] / (prog[P_TURN_GAIN] / math.sqrt(density_ratio(h))))


@numba.njit(cache=True, inline="always")
def bearing_to_site(x: np.ndarray, prog: np.ndarray) -> float:
    """Heading ψ [rad] (clockwise from north) from the vehicle to the landing site; NWU positions."""
    return math.atan2(x[1] - prog[P_TARGET_Y], prog[P_TARGET_X] - x[0])


@numba.njit(cache=True, inline="always")
def brakes_now(t: float, events: np.ndarray, n_events: int, out: np.ndarray) -> None:
    """δ(t) from the latest command (or 0 before the first)."""
    if n_events == 0:
        out[0] = 0.0
        out[1] = 0.0
        return
    k = n_events - 1
    out[0] = ramp(t, events[k, EV_T0], events[k, EV_V0L], events[k, EV_TL], events[k, EV_RATE])
    out[1] = ramp(t, events[k, EV_T0], events[k, EV_V0R], events[k, EV_TR], events[k, EV_RATE])


@numba.njit(cache=True)
def _command(t, target_l, target_r, rate, phase, g, events, u_buf):
    k = int(g[G_NEV])
    if k >= events.shape[0]:
        return STATUS_EVENTS_FULL
    brakes_now(t, events, k, u_buf)
    events[k, 0] = t
    events[k, 1] = u_buf[0]
    events[k, 2] = u_buf[1]
    events[k, 3] = target_l
    events[k, 4] = target_r
    events[k, 5] = rate
    events[k, 6] = phase
    g[G_NEV] = k + 1
    g[G_PHASE] = phase
    return STATUS_OK


@numba.njit(cache=True)
def _start_turn(t, heading, delta_a, phase, x, prog, g, events, u_buf):
    """Turn towards the fixed ``heading`` [rad] at |δ_a|; returns −1 (no command) if already aligned."""
    err = wrap_angle(heading - x[5])
    g[G_PHASE_START] = t
    g[G_HEADING] = heading
    if abs(err) < prog[P_MIN_TURN]:
        return -1
    g[G_SIGN] = 1.0 if err > 0.0 else -1.0
    left, right = mix(0.0, g[G_SIGN] * delta_a)
    return _command(t, left, right, prog[P_RATE], phase, g, events, u_buf)


@numba.njit(cache=True)
def _turn_done(t, x, prog, g, events):
    """A guidance turn ends when the heading error is within the ramp-down lead, overshot, or timed out."""
    err = wrap_angle(g[G_HEADING] - x[5])
    k = int(g[G_NEV]) - 1
    delta_a = abs(events[k, EV_TR] - events[k, EV_TL])
    lead = abs(x[11]) * delta_a / (2.0 * prog[P_RATE])
    return err * g[G_SIGN] <= lead or t - g[G_PHASE_START] > prog[P_MAX_TURN_DUR]


@numba.njit(cache=True)
def _row(g, draws):
    k = int(g[G_ROW])
    if k >= draws.shape[0]:
        return -1
    g[G_ROW] = k + 1
    return k


@numba.njit(cache=True)
def _dither(t, prog, g, draws, events, u_buf):
    k = _row(g, draws)
    if k < 0:
        return STATUS_DRAWS_EXHAUSTED
    z = draws[k]
    g[G_NEXT] = t + _uniform(prog[P_DITHER_HOLD_LO], prog[P_DITHER_HOLD_HI], z[0])
    return _command(t, prog[P_DITHER] * z[1], prog[P_DITHER] * z[2], prog[P_RATE], PH_HOMING, g, events, u_buf)


@numba.njit(cache=True)
def _segment(t, x, h, prog, g, draws, events, u_buf):
    """One energy-management segment: corrective turn, straight, turn or spiral, with optional δ_s."""
    k = _row(g, draws)
    if k < 0:
        return STATUS_DRAWS_EXHAUSTED
    z = draws[k]
    cap = delta_a_cap(h, prog)
    bearing = bearing_to_site(x, prog)
    distance = math.hypot(x[0] - prog[P_TARGET_X], x[1] - prog[P_TARGET_Y])
    if distance > prog[P_GUARD_RADIUS] and abs(wrap_angle(bearing - x[5])) > prog[P_GUARD_ANGLE]:
        da = min(_uniform(prog[P_GUIDE_LO], prog[P_GUIDE_HI], z[2]), cap)
        status = _start_turn(t, bearing, da, PH_CORRECTIVE, x, prog, g, events, u_buf)
        if status >= 0:
            return status
    sign = 1.0 if z[1] < 0.5 else -1.0
    if z[0] < prog[P_STRAIGHT]:
        da = 0.0
        hold = _uniform(prog[P_HOLD_LO], prog[P_HOLD_HI], z[4])
    elif z[3] < prog[P_SPIRAL_P]:
        da = sign * min(_uniform(prog[P_SPIRAL_LO], prog[P_SPIRAL_HI], z[2]), cap)
        hold = _uniform(prog[P_SPIRAL_DUR_LO], prog[P_SPIRAL_DUR_HI], z[4])
    else:
        da = sign * min(_uniform(prog[P_TURN_LO], prog[P_TURN_HI], z[2]), cap)
        hold = _uniform(prog[P_HOLD_LO], prog[P_HOLD_HI], z[4])
    ds = _uniform(prog[P_SYM_LO], prog[P_SYM_HI], z[6]) if z[5] < prog[P_SYM_P] else 0.0
    g[G_NEXT] = t + hold
    left, right = mix(ds, da)
    return _command(t, left, right, prog[P_RATE], PH_ENERGY, g, events, u_buf)


@numba.njit(cache=True)
def _final_heading(t, prog, wind_params, turbulence, gusts, w_buf):
    """Into the surface wind if there is any (> 0.5 m/s), else NaN (meaning: towards the site)."""
    wind_at(t, 10.0, wind_params, turbulence, gusts, w_buf)
    if math.hypot(w_buf[0], w_buf[1]) < 0.5:
        return math.nan
    return math.atan2(w_buf[1], -w_buf[0])


@numba.njit(cache=True, inline="always")
def needs_decision(t: float, h: float, prog: np.ndarray, g: np.ndarray) -> bool:
    """Whether ``decide`` could act at (t, h): a cheap gate, so the loop calls it only when needed."""
    phase = g[G_PHASE]
    if (phase < PH_FLARE and h <= prog[P_H_FLARE]) or (phase < PH_FINAL_TURN and h <= prog[P_H_FINAL]):
        return True
    if phase < 0 or phase == PH_HOMING_TURN or phase == PH_CORRECTIVE or phase == PH_FINAL_TURN:
        return True
    if phase == PH_HOMING:
        return t >= g[G_NEXT] or t >= prog[P_HOMING_END]
    return phase == PH_ENERGY and t >= g[G_NEXT]


@numba.njit(cache=True)
def decide(t, x, h, prog, draws, g, events, wind_params, turbulence, gusts, u_buf, w_buf):
    """Apply the programme at step start t [s] for state x at altitude h [m]; returns a status code."""
    phase = int(g[G_PHASE])
    if phase < PH_FLARE and h <= prog[P_H_FLARE]:
        return _command(t, 1.0, 1.0, prog[P_FLARE_RATE], PH_FLARE, g, events, u_buf)
    if phase < PH_FINAL_TURN and h <= prog[P_H_FINAL]:
        heading = _final_heading(t, prog, wind_params, turbulence, gusts, w_buf)
        if math.isnan(heading):
            heading = bearing_to_site(x, prog)
        status = _start_turn(t, heading, min(prog[P_FINAL_DA], delta_a_cap(h, prog)), PH_FINAL_TURN, x, prog, g, events, u_buf)
        if status < 0:
            return _command(t, 0.0, 0.0, prog[P_RATE], PH_FINAL, g, events, u_buf)
        return status
    if phase < 0:
        status = _start_turn(t, bearing_to_site(x, prog), min(prog[P_HOMING_DA], delta_a_cap(h, prog)),
                             PH_HOMING_TURN, x, prog, g, events, u_buf)
        if status < 0:
            return _dither(t, prog, g, draws, events, u_buf)
        return status
    if phase == PH_HOMING_TURN or phase == PH_CORRECTIVE or phase == PH_FINAL_TURN:
        if not _turn_done(t, x, prog, g, events):
            return STATUS_OK
        if phase == PH_FINAL_TURN:
            return _command(t, 0.0, 0.0, prog[P_RATE], PH_FINAL, g, events, u_buf)
        if phase == PH_HOMING_TURN:
            return _dither(t, prog, g, draws, events, u_buf)
        k = _row(g, draws)
        if k < 0:
            return STATUS_DRAWS_EXHAUSTED
        g[G_NEXT] = t + _uniform(prog[P_HOLD_LO], prog[P_HOLD_HI], draws[k, 4])
        return _command(t, 0.0, 0.0, prog[P_RATE], PH_ENERGY, g, events, u_buf)
    if phase == PH_HOMING:
        if t >= prog[P_HOMING_END]:
            return _segment(t, x, h, prog, g, draws, events, u_buf)
        if t >= g[G_NEXT]:
            return _dither(t, prog, g, draws, events, u_buf)
        return STATUS_OK
    if phase == PH_ENERGY and t >= g[G_NEXT]:
        return _segment(t, x, h, prog, g, draws, events, u_buf)
    return STATUS_OK

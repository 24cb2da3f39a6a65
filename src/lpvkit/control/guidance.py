"""Landing guidance of the GPRV: the heading reference the inner loop tracks, from homing to the flare.

The guidance knows the vehicle's position, altitude and the horizontal wind at it (measured or estimated
on board, as GPS-based parafoil guidance does), and the braked trim's glide: sink rate V_z(h) and airspeed
V_h(h) = E·V_z(h), both scaling with 1/sqrt(ρ(h)) (the glide ratio E does not). It gives the inner loop an
air-relative heading reference ψ_ref [rad]; it never touches the brakes except in the flare. Phases:

* **homing**: towards the final-approach point A, crabbed against the crosswind, until within
  ``home_radius`` of A. A lies ``h_final · E_g`` before the target on the final approach line (downwind
  of it: final flies into the surface wind; in calm air, along the start's bearing to the target),
  E_g = (V_h − headwind) / V_z being the glide over ground on final, so a glide from A at h_final ends
  at the target.
* **energy management**: the closing law towards A with the height budget h − h_final: fly at the
  angle Δ off the crabbed bearing whose closing speed V_g cos Δ equals the one that uses the budget up on
  arrival, d·V_z / (h − h_final). Far too high (Δ → 90°) it orbits A; just high enough (Δ → 0) it flies
  straight at it. One law, no waypoints; the side of Δ is fixed when the phase starts.
* **final approach** below h_final, or earlier once the target is only just in reach (the height a
  glide to it takes, its turn included, within ``reach_margin``): the same law towards the target with the
  budget h − h_flare, aiming the flare's own glide short of it: into the wind by construction of A,
  S-turning off a surplus.
* **flare** below h_flare: both brakes from the trim's δ* to 1 at the flare rate (`flare_brakes`), the heading held.

Everything runs inside the compiled closed-loop flight (`lpvkit.control.landing`) at every step.
Guidance and control are apart: the loop calls `guide` for ψ_ref and the controller for δ; either can be
swapped without the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

import lpvkit.numba_cache  # noqa: F401  (before the decorators below: numba keeps their code per import closure)
from lpvkit.simulation.programme import density_ratio, wrap_angle

PH_INIT, PH_HOMING, PH_ENERGY, PH_FINAL, PH_FLARE = -1, 0, 1, 2, 3
PHASES = ("homing", "energy", "final", "flare")

# Layout of the guidance parameter vector.
(GP_TARGET_X, GP_TARGET_Y, GP_EARTH_RADIUS, GP_GLIDE_RATIO, GP_SINK, GP_SINK_ALTITUDE, GP_HOME_RADIUS, GP_H_FINAL,
 GP_H_FLARE, GP_FLARE_RATE, GP_MARGIN, GP_TURN_RATE) = range(12)
N_GUIDANCE_PARAMS = 12

# Layout of the mutable guidance state.
GS_PHASE, GS_SIDE, GS_AIM_X, GS_AIM_Y, GS_FINAL_X, GS_FINAL_Y, GS_FLARE_T, GS_FLARE_L, GS_FLARE_R = range(9)
N_GUIDANCE_STATE = 9
CALM_WIND = 0.5  # m/s: below this surface wind the final approach follows the start's bearing to the target


@dataclass(frozen=True)
class GuidanceConfig:
    """The landing guidance's settings.

    Parameters
    ----------
    target : tuple of float
        The landing target (x, y) [m], inertial NWU (the descents' landing site is (0, 0)).
    home_radius : float
        Homing ends within this distance of the final-approach point [m].
    final_altitude : float
        The final approach starts at this altitude [m].
    flare_altitude : float
        The flare starts at this altitude [m].
    flare_rate : float
        Both brakes ramp to 1 at this rate in the flare [1/s].
    reach_margin : float
        Energy management ends early, above the final altitude, once the height left is within this fraction
        above what a glide to the target takes [1].
    turn_rate : float
        The turn rate the reach check plans the turn onto the target's track with [rad/s].
    """

    target: tuple[float, float] = (0.0, 0.0)
    home_radius: float = 600.0
    final_altitude: float = 250.0
    flare_altitude: float = 8.0
    flare_rate: float = 0.5
    reach_margin: float = 0.15
    turn_rate: float = 0.08

    def __post_init__(self):
        if not (self.final_altitude > self.flare_altitude >= 0.0 and self.home_radius > 0.0 and self.flare_rate > 0.0
                and self.reach_margin >= 0.0 and self.turn_rate > 0.0):
            raise ValueError("guidance needs final_altitude > flare_altitude >= 0, home_radius > 0, flare_rate > 0, "
                             f"reach_margin >= 0 and turn_rate > 0; got {self}")

    def vector(self, earth_radius: float, glide_ratio: float, sink_rate: float, sink_altitude: float) -> np.ndarray:
        """The parameter vector `guide` reads, with the trim's glide.

        Parameters
        ----------
        earth_radius : float
            R [m]: h = |r| − R.
        glide_ratio : float
            The trim's horizontal over vertical air speed E [1].
        sink_rate : float
            The trim's sink rate [m/s] at ``sink_altitude``.
        sink_altitude : float
            The trim's altitude [m].

        Returns
        -------
        ndarray, shape (N_GUIDANCE_PARAMS,)
        """
        p = np.zeros(N_GUIDANCE_PARAMS)
        p[GP_TARGET_X], p[GP_TARGET_Y] = self.target
        p[GP_EARTH_RADIUS], p[GP_GLIDE_RATIO], p[GP_SINK], p[GP_SINK_ALTITUDE] = earth_radius, glide_ratio, sink_rate, sink_altitude
        p[GP_HOME_RADIUS], p[GP_H_FINAL], p[GP_H_FLARE], p[GP_FLARE_RATE] = (self.home_radius, self.final_altitude,
                                                                             self.flare_altitude, self.flare_rate)
        p[GP_MARGIN], p[GP_TURN_RATE] = self.reach_margin, self.turn_rate
        return p


def initial_state() -> np.ndarray:
    """A fresh guidance state (phase not started)."""
    g = np.zeros(N_GUIDANCE_STATE)
    g[GS_PHASE] = PH_INIT
    return g


@numba.njit(cache=True, inline="always")
def sink_rate_at(h: float, gp: np.ndarray) -> float:
    """The trim's sink rate at altitude h [m]: V_z ∝ 1/sqrt(ρ(h)) [m/s]."""
    return gp[GP_SINK] * math.sqrt(density_ratio(gp[GP_SINK_ALTITUDE]) / density_ratio(max(h, 0.0)))


@numba.njit(cache=True, inline="always")
def _bearing(x: float, y: float, to_x: float, to_y: float) -> float:
    """Heading [rad, clockwise from north] from (x, y) to (to_x, to_y), NWU positions."""
    return math.atan2(y - to_y, to_x - x)


@numba.njit(cache=True)
def _crabbed(beta: float, wind_x: float, wind_y: float, airspeed: float) -> tuple[float, float]:
    """The air heading whose ground track is ``beta`` against the wind, and the ground speed along it [m/s]."""
    along = wind_x * math.cos(beta) - wind_y * math.sin(beta)
    cross = -wind_x * math.sin(beta) - wind_y * math.cos(beta)  # positive: pushes the track clockwise
    ratio = min(max(cross / airspeed, -1.0), 1.0)
    crab = math.asin(ratio)
    return beta - crab, airspeed * math.cos(crab) + along


@numba.njit(cache=True)
def _closing(x, y, aim_x, aim_y, budget, short_height, side, wind_x, wind_y, sink, airspeed) -> float:
    """The closing law: the air heading whose closing speed on the aim point spends the height budget [m] on arrival
    the glide of ``short_height`` [m] (over ground, along the crabbed track) before it."""
    d = math.hypot(aim_x - x, aim_y - y)
    heading, ground = _crabbed(_bearing(x, y, aim_x, aim_y), wind_x, wind_y, airspeed)
    if ground <= 0.0 or budget <= 0.0:  # cannot make way (wind stronger than airspeed) or no height left
        return heading
    needed = max(d - short_height * ground / sink, 0.0) * sink / budget
    return heading + side * math.acos(min(max(needed / ground, -1.0), 1.0))


@numba.njit(cache=True)
def _glide_height(x, y, psi, wind_x, wind_y, sink, airspeed, gp) -> float:
    """The height a glide to the target takes from (x, y) heading ψ [m]: the turn onto the crabbed track at the
    planning turn rate, then d · V_z / (ground speed along it)."""
    heading, ground = _crabbed(_bearing(x, y, gp[GP_TARGET_X], gp[GP_TARGET_Y]), wind_x, wind_y, airspeed)
    if ground <= 0.0:
        return math.inf
    d = math.hypot(gp[GP_TARGET_X] - x, gp[GP_TARGET_Y] - y)
    return (d / ground + abs(wrap_angle(heading - psi)) / gp[GP_TURN_RATE]) * sink


@numba.njit(cache=True)
def _side(psi: float, x: float, y: float, aim_x: float, aim_y: float) -> float:
    """+1 when the vehicle heads clockwise of the aim point's bearing, else −1: the closing law keeps that side."""
    return 1.0 if wrap_angle(psi - _bearing(x, y, aim_x, aim_y)) >= 0.0 else -1.0


@numba.njit(cache=True)
def guide(t: float, x: np.ndarray, h: float, wind_x: float, wind_y: float, surface_x: float, surface_y: float,
          gp: np.ndarray, g: np.ndarray) -> float:
    """ψ_ref [rad] at time t [s] for state x at altitude h [m], with the wind (wind_x, wind_y) [m/s] at the vehicle
    and (surface_x, surface_y) near the ground; advances the phase in ``g``."""
    px, py, psi = x[0], x[1], x[5]
    sink = sink_rate_at(h, gp)
    airspeed = gp[GP_GLIDE_RATIO] * sink
    if g[GS_PHASE] == PH_INIT:
        if math.hypot(surface_x, surface_y) >= CALM_WIND:  # fly final into the surface wind
            norm = math.hypot(surface_x, surface_y)
            g[GS_FINAL_X], g[GS_FINAL_Y] = -surface_x / norm, -surface_y / norm
            wind_along = -norm
        else:  # along the start's bearing to the target
            d = max(math.hypot(gp[GP_TARGET_X] - px, gp[GP_TARGET_Y] - py), 1e-9)
            g[GS_FINAL_X], g[GS_FINAL_Y] = (gp[GP_TARGET_X] - px) / d, (gp[GP_TARGET_Y] - py) / d
            wind_along = 0.0
        sink_final = sink_rate_at(gp[GP_H_FINAL], gp)
        leg = gp[GP_H_FINAL] * max(gp[GP_GLIDE_RATIO] * sink_final + wind_along, 0.0) / sink_final
        g[GS_AIM_X] = gp[GP_TARGET_X] - leg * g[GS_FINAL_X]
        g[GS_AIM_Y] = gp[GP_TARGET_Y] - leg * g[GS_FINAL_Y]
        g[GS_PHASE] = PH_HOMING
    phase = g[GS_PHASE]
    if phase < PH_FLARE and h <= gp[GP_H_FLARE]:
        g[GS_PHASE] = PH_FLARE
        return psi
    if phase == PH_FLARE:
        return psi
    reach = phase == PH_ENERGY and h <= (1.0 + gp[GP_MARGIN]) * _glide_height(px, py, psi, wind_x, wind_y, sink, airspeed, gp)
    if phase < PH_FINAL and (h <= gp[GP_H_FINAL] or reach):  # at the final altitude, or the target only just in reach
        g[GS_PHASE] = phase = PH_FINAL
        g[GS_AIM_X], g[GS_AIM_Y] = gp[GP_TARGET_X], gp[GP_TARGET_Y]
        g[GS_SIDE] = _side(psi, px, py, gp[GP_TARGET_X], gp[GP_TARGET_Y])
    aim_x, aim_y = g[GS_AIM_X], g[GS_AIM_Y]
    if phase == PH_HOMING:
        if math.hypot(aim_x - px, aim_y - py) > gp[GP_HOME_RADIUS]:
            return _crabbed(_bearing(px, py, aim_x, aim_y), wind_x, wind_y, airspeed)[0]
        g[GS_PHASE] = PH_ENERGY
        g[GS_SIDE] = _side(psi, px, py, aim_x, aim_y)
    if g[GS_PHASE] == PH_ENERGY:
        return _closing(px, py, aim_x, aim_y, h - gp[GP_H_FINAL], 0.0, g[GS_SIDE], wind_x, wind_y, sink, airspeed)
    # final: reach the flare altitude the flare's glide (at the trim's ratio over ground) short of the target
    return _closing(px, py, aim_x, aim_y, h - gp[GP_H_FLARE], gp[GP_H_FLARE], g[GS_SIDE], wind_x, wind_y, sink, airspeed)


@numba.njit(cache=True)
def flare_brakes(t: float, gp: np.ndarray, g: np.ndarray, u: np.ndarray) -> None:
    """The flare's brakes at time t [s]: from u's values at its first call (the landing loop passes the trim's δ*),
    ramping to 1 at the flare rate (u (2,) in place)."""
    if g[GS_FLARE_T] <= 0.0:
        g[GS_FLARE_T], g[GS_FLARE_L], g[GS_FLARE_R] = t if t > 0.0 else 1e-12, u[0], u[1]
    ramp = gp[GP_FLARE_RATE] * (t - g[GS_FLARE_T])
    u[0] = min(g[GS_FLARE_L] + ramp, 1.0)
    u[1] = min(g[GS_FLARE_R] + ramp, 1.0)

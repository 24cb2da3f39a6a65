"""One guided descent: the compiled 400 Hz RK4 loop with brake programme, wind and touchdown detection.

The loop runs until touchdown (h ≤ 0; the last sample is the state interpolated linearly to h = 0
within the last step), or for a requested duration. It checks every step for non-finite values,
blow-up and the Euler-angle singularity, and stops with a status code that ``simulate_descent`` turns
into an error naming the descent.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numba
import numpy as np

import lpvkit.numba_cache  # noqa: F401  (before the decorators below: numba keeps their code per import closure)
from lpvkit.rk4 import bind, rk4_scratch, rk4_step
from lpvkit.simulation.brakes import EVENT_COLUMNS
from lpvkit.simulation.programme import (
    G_NEV,
    G_PHASE,
    N_GUIDANCE,
    P_EARTH_RADIUS,
    PHASES,
    STATUS_DRAWS_EXHAUSTED,
    STATUS_EVENTS_FULL,
    STATUS_OK,
    brakes_now,
    decide,
    needs_decision,
    wrap_angle,
)
from lpvkit.simulation.scenarios import Scenario
from lpvkit.simulation.wind import W_ENABLED, wind_at
from lpvkit.systems.base import System
from lpvkit.systems.gprv import PITCH_LIMIT, RATE_LIMIT, SPEED_LIMIT

STATUS_LANDED, STATUS_TIME_UP, STATUS_NONFINITE, STATUS_BLOWUP, STATUS_EULER = 0, 1, 2, 3, 4
MAX_EVENTS = 8192


class SimulationError(ValueError):
    """A descent could not be simulated (non-finite state, blow-up, no touchdown): the message names it."""


@numba.njit(cache=True, inline="always")
def _inputs(s, xs, source, u, w):
    """Brakes u and wind w at time s [s] and state xs; source = (programme, events, event count, wind arrays)."""
    prog, events, n_ev, wind_params, turbulence, gusts = source
    brakes_now(s, events, n_ev, u)
    if wind_params[W_ENABLED] != 0.0:
        h = math.sqrt(xs[0] * xs[0] + xs[1] * xs[1] + xs[2] * xs[2]) - prog[P_EARTH_RADIUS]
        wind_at(s, h, wind_params, turbulence, gusts, w)


@numba.njit(cache=True, inline="always")
def _record(n, t, x, u, w, out_t, out_x, out_u, out_w):
    out_t[n] = t
    for j in range(x.size):
        out_x[n, j] = x[j]
    out_x[n, 5] = wrap_angle(x[5])
    for j in range(u.size):
        out_u[n, j] = u[j]
    for j in range(w.size):
        out_w[n, j] = w[j]


def _descent_loop(x0, dt, n_steps, stop_at_ground, prog, draws, wind_params, turbulence, gusts,
                  out_t, out_x, out_u, out_w, events, g):
    n_x = x0.size
    x = x0.copy()
    x_new = np.empty(n_x)
    k1, k2, k3, k4, tmp = rk4_scratch(n_x)
    u, w = np.empty(2), np.zeros(3)
    u_buf, w_buf = np.empty(2), np.empty(3)
    radius = prog[P_EARTH_RADIUS]
    for n in range(n_steps):
        t = n * dt
        h = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) - radius
        if needs_decision(t, h, prog, g):
            status = decide(t, x, h, prog, draws, g, events, wind_params, turbulence, gusts, u_buf, w_buf)
            if status != STATUS_OK:
                return n, status
        source = (prog, events, int(g[G_NEV]), wind_params, turbulence, gusts)
        _inputs(t, x, source, u, w)
        _record(n, t, x, u, w, out_t, out_x, out_u, out_w)
        rk4_step(t, dt, x, u, w, (), source, k1, k2, k3, k4, tmp, x_new)
        for j in range(n_x):
            if not math.isfinite(x_new[j]):
                return n + 1, STATUS_NONFINITE
        for j in range(6, 9):
            if abs(x_new[j]) > SPEED_LIMIT:
                return n + 1, STATUS_BLOWUP
        for j in range(9, 12):
            if abs(x_new[j]) > RATE_LIMIT:
                return n + 1, STATUS_BLOWUP
        if abs(x_new[4]) > PITCH_LIMIT:
            return n + 1, STATUS_EULER
        h_new = math.sqrt(x_new[0] * x_new[0] + x_new[1] * x_new[1] + x_new[2] * x_new[2]) - radius
        if stop_at_ground and h_new <= 0.0:
            a = h / (h - h_new)
            for j in range(n_x):
                x_new[j] = x[j] + a * (x_new[j] - x[j])
            t_td = t + a * dt
            _inputs(t_td, x_new, source, u, w)
            _record(n + 1, t_td, x_new, u, w, out_t, out_x, out_u, out_w)
            return n + 2, STATUS_LANDED
        x, x_new = x_new, x
    n = n_steps
    h = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) - radius
    _inputs(n * dt, x, (prog, events, int(g[G_NEV]), wind_params, turbulence, gusts), u, w)
    _record(n, n * dt, x, u, w, out_t, out_x, out_u, out_w)
    return n + 1, STATUS_TIME_UP


@dataclass(frozen=True)
class Descent:
    """A simulated descent: samples t (N,) [s], x (N, 12), u (N, 2), w (N, 3), the brake event log, timing."""

    scenario: Scenario
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    w: np.ndarray
    events: np.ndarray
    landed: bool
    wall_time: float

    @property
    def samples(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        return float(self.t[-1])

    @property
    def name(self) -> str:
        return self.scenario.name

    def event_table(self) -> list[dict]:
        """The brake commands as dicts (JSON-ready), with the phase by name.

        Returns
        -------
        list of dict
            One dict per command: t0 [s], start and target brake levels, rate [1/s] and ``phase``.
        """
        return [{**dict(zip(EVENT_COLUMNS[:-1], map(float, row[:-1]))), "phase": PHASES[int(row[-1])]} for row in self.events]


def simulate_descent(system: System, scenario: Scenario, duration: float | None = None) -> Descent:
    """Fly ``scenario`` with RK4 at scenario.dt until touchdown (or for ``duration`` if given).

    Parameters
    ----------
    system : System
        The descent model (the GPRV); its scalar kernel ``f_point`` is compiled into the loop.
    scenario : Scenario
        Initial state, step dt [s], brake programme and its pre-drawn decisions, wind field and
        max_duration [s] of the descent.
    duration : float or None
        Fly exactly this long [s] without stopping at the ground; None: until touchdown.

    Returns
    -------
    Descent
        The samples on the grid t = k·dt [s] (the last one interpolated to h = 0 m at touchdown), the
        brake event log and the wall time [s].

    Raises
    ------
    SimulationError
        Naming the descent, on non-finite states, blow-up, the Euler singularity, a full event log, an
        exhausted decision table, or no touchdown within scenario.max_duration.
    """
    dt = scenario.dt
    limit = scenario.max_duration if duration is None else duration
    n_steps = int(math.ceil(limit / dt - 1e-9))
    rows = n_steps + 2
    out_t, out_x = np.empty(rows), np.empty((rows, system.n_x))
    out_u, out_w = np.empty((rows, system.n_u)), np.empty((rows, system.n_w))
    events = np.zeros((MAX_EVENTS, len(EVENT_COLUMNS)))
    g = np.zeros(N_GUIDANCE)
    g[G_PHASE] = -1.0
    wind = scenario.wind
    start = time.perf_counter()
    loop = bind(_descent_loop, rhs=system.f_point, inputs=_inputs)
    n, status = loop(scenario.x0, dt, n_steps, duration is None, scenario.programme, scenario.draws,
                              wind.params, wind.turbulence, wind.gusts, out_t, out_x, out_u, out_w, events, g)
    wall = time.perf_counter() - start
    where = f"descent {scenario.name}"
    if status in (STATUS_NONFINITE, STATUS_BLOWUP, STATUS_EULER):
        what = {STATUS_NONFINITE: "non-finite state", STATUS_BLOWUP: "blow-up (|v| > 500 m/s or |ω| > 10 rad/s)",
                STATUS_EULER: "pitch near ±90° (Euler singularity)"}[status]
        last = out_x[n - 1]
        raise SimulationError(f"{where}: {what} at t ≈ {n * dt:.4f} s (step {n}); last finite state "
                              + ", ".join(f"{name}={value:.6g}" for name, value in zip(system.state_names, last)))
    if status == STATUS_EVENTS_FULL:
        raise SimulationError(f"{where}: more than {MAX_EVENTS} brake commands by t = {n * dt:.1f} s")
    if status == STATUS_DRAWS_EXHAUSTED:
        raise SimulationError(f"{where}: the pre-drawn decision table ({scenario.draws.shape[0]} rows) ran out at t = {n * dt:.1f} s")
    if status == STATUS_TIME_UP and duration is None:
        h = float(np.linalg.norm(out_x[n - 1, :3]) - scenario.programme[P_EARTH_RADIUS])
        raise SimulationError(f"{where}: no touchdown within max_duration = {limit:.0f} s (still at h = {h:.1f} m); "
                              "raise simulation.max_duration or check the programme")
    n_ev = int(g[G_NEV])
    return Descent(scenario=scenario, t=out_t[:n].copy(), x=out_x[:n].copy(), u=out_u[:n].copy(), w=out_w[:n].copy(),
                   events=events[:n_ev].copy(), landed=status == STATUS_LANDED, wall_time=wall)


__all__ = ["Descent", "SimulationError", "simulate_descent"]

"""Guided closed-loop landings of the GPRV, compiled: guidance, inner loop and RK4 at the descent's 400 Hz.

One loop template, ``_landing_loop``, flies any model family of `lpvkit.evaluation.kernels` (the
nonlinear f, or a reduced LPV model self-scheduled by its map) under the landing guidance
(`lpvkit.control.guidance`) and a state feedback about a braked trim (`Controller`), until touchdown.
At each step start (a sampled controller at the integration rate, inputs held over the step):

1. the wind w_I(t, h) at the vehicle (`lpvkit.simulation.wind.wind_at`; zero in calm air) and near the
   ground; the guidance's ψ_ref;
2. the controller's deviation z = [x_s − x*_s(h); ∫ e_ψ dt], with the air-relative body velocity
   v − Rᵀ w_I in place of v (the inner loop regulates the glide through the air, not over ground), the
   trim's velocities scaled by sqrt(ρ(h*)/ρ(h)) to the current altitude (a glide's airspeed scales so;
   attitude does not), and the heading error e_ψ = ψ − ψ_ref wrapped in place of ψ;
3. δ = clip(δ* + K z, 0, 1); the integral stops while δ is clipped (conditional integration, the
   anti-windup); in the flare both brakes ramp to 1 instead.

Gain scheduling: `fly_landing` runs the loop in chunks and lets a ``schedule`` callback replace K between
them (the exact-model LQR recomputes its gain every ``schedule_every`` seconds of flight).

Air-relative velocities need the GPRV's state layout: r (0:3), η = (φ, θ, ψ) (3:6), v (6:9), ω (9:12).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

import lpvkit.numba_cache  # noqa: F401  (before the decorators below: numba keeps their code per import closure)
from lpvkit.control.design import InnerLoop
from lpvkit.control.guidance import (
    GP_TARGET_X,
    GP_TARGET_Y,
    GS_PHASE,
    PH_FLARE,
    PHASES,
    flare_brakes,
    guide,
)
from lpvkit.control.guidance import initial_state as guidance_state
from lpvkit.evaluation.compiled import CompiledDerivative
from lpvkit.evaluation.kernels import (
    STATUS_LANDED,
    STATUS_NAMES,
    STATUS_RUNNING,
    family_parts,
    step_stop,
)
from lpvkit.rk4 import bind, rk4_scratch, rk4_step
from lpvkit.simulation.programme import density_ratio, wrap_angle
from lpvkit.simulation.wind import W_ENABLED, WindField, calm, wind_at

HEADING, VELOCITY = 5, (6, 7, 8)  # the GPRV's ψ and body velocity u, v, w
SURFACE_ALTITUDE = 10.0  # m: where the guidance reads the surface wind
CHUNK_SECONDS = 50.0  # flight time per compiled call when no schedule asks for less

make_work = None  # bound per model family: make_work(params, n_w) -> scratch buffers


@dataclass(frozen=True)
class Controller:
    """A state feedback about a braked trim, as the landing loop flies it: δ = clip(δ* + K z, limits).

    Parameters
    ----------
    name : str
        The controller's label ("lqr-trim", "hypercube", ...).
    K : ndarray, shape (n_u, n_z)
        The gain on z = [x_s − x*_s; ∫ e_ψ dt], z in the loop's `InnerLoop.names` order.
    loop : InnerLoop
        The controlled states and the integrated heading.
    x_trim : ndarray, shape (n_x,)
        The trim state (its velocities at ``trim_altitude``).
    u_trim : ndarray, shape (n_u,)
        The trim's brakes δ*.
    trim_altitude : float
        The trim's altitude [m].
    limits : ndarray, shape (n_u, 2)
        Each input's range (the brakes: [0, 1]).
    """

    name: str
    K: NDArray
    loop: InnerLoop
    x_trim: NDArray
    u_trim: NDArray
    trim_altitude: float
    limits: NDArray

    def law(self, state_names: tuple[str, ...]) -> tuple:
        """The loop's ``law`` argument: (controlled indices, x*, δ*, limits, trim altitude, ψ's index in z)."""
        names = list(state_names)
        controlled = np.array([names.index(s) for s in self.loop.states], dtype=np.int64)
        if self.loop.integral != (state_names[HEADING],) or tuple(names[j] for j in VELOCITY) != ("u", "v", "w"):
            raise ValueError(f"the landing loop flies the GPRV's heading loop (integral on psi, velocities u, v, w); got {self.loop}")
        return (controlled, np.ascontiguousarray(self.x_trim, dtype=float), np.ascontiguousarray(self.u_trim, dtype=float),
                np.ascontiguousarray(self.limits, dtype=float), float(self.trim_altitude),
                int(self.loop.states.index(state_names[HEADING])))



@numba.njit(cache=True)
def _air_velocity(x: np.ndarray, w: np.ndarray, out: np.ndarray) -> None:
    """out = v − Rᵀ(η) w_I: the body velocity through the air (R body FRD → inertial NWU, `gprv.rotation_body_to_inertial`)."""
    cf, sf = math.cos(x[3]), math.sin(x[3])
    ct, st = math.cos(x[4]), math.sin(x[4])
    cs, ss = math.cos(x[5]), math.sin(x[5])
    n, e, d = w[0], -w[1], -w[2]  # NWU → NED
    out[0] = x[6] - (ct * cs * n + ct * ss * e - st * d)
    out[1] = x[7] - ((sf * st * cs - cf * ss) * n + (sf * st * ss + cf * cs) * e + sf * ct * d)
    out[2] = x[8] - ((cf * st * cs + sf * ss) * n + (cf * st * ss - sf * cs) * e + cf * ct * d)


@numba.njit(cache=True)
def control(t, x, h, w, psi_ref, dt, K, law, c, gp, g, air, z, u) -> bool:
    """δ into u at time t [s] for state x at altitude h [m] in wind w: the inner loop, or the flare's ramp.

    ``c`` holds the controller's integral of e_ψ [rad·s]; ``air`` and ``z`` are scratch. Returns whether an
    input was clipped (the integral then holds)."""
    controlled, x_trim, u_trim, limits, trim_altitude, heading_z = law
    if g[GS_PHASE] == PH_FLARE:
        for j in range(u.size):
            u[j] = u_trim[j]
        flare_brakes(t, gp, g, u)
        return False
    speed = math.sqrt(density_ratio(trim_altitude) / density_ratio(max(h, 0.0)))
    _air_velocity(x, w, air)
    for k in range(controlled.size):
        j = controlled[k]
        if j >= 6 and j <= 8:
            z[k] = air[j - 6] - speed * x_trim[j]
        else:
            z[k] = x[j] - x_trim[j]
    error = wrap_angle(x[5] - psi_ref)
    z[heading_z] = error
    z[controlled.size] = c[0]
    clipped = False
    for i in range(u.size):
        value = u_trim[i]
        for k in range(z.size):
            value += K[i, k] * z[k]
        bounded = min(max(value, limits[i, 0]), limits[i, 1])
        clipped = clipped or bounded != value
        u[i] = bounded
    if not clipped:
        c[0] += error * dt
    return clipped


@numba.njit(cache=True, inline="always")
def _wind_inputs(s, xs, source, u, w):
    """The wind at stage time s [s] and stage state xs (brakes held); source = (wind params, turbulence, gusts, R)."""
    wind_params, turbulence, gusts, radius = source
    if wind_params[W_ENABLED] != 0.0:
        h = math.sqrt(xs[0] * xs[0] + xs[1] * xs[1] + xs[2] * xs[2]) - radius
        wind_at(s, h, wind_params, turbulence, gusts, w)


def _landing_loop(X, U, REF, PHASE, CLIPPED, dt, start, stop, K, law, c, gp, g, wind, stops, params):
    """RK4 rows start+1..stop of X under guidance and control; returns (last row, status, fraction) as `_flight_loop`."""
    wind_params, turbulence, gusts = wind
    radius = stops[4]
    work = make_work(params, 3)
    n_x = X.shape[1]
    k1, k2, k3, k4, tmp = rk4_scratch(n_x)
    w, surface = np.zeros(3), np.zeros(3)
    air, z = np.empty(3), np.empty(K.shape[1])
    source = (wind_params, turbulence, gusts, radius)
    for n in range(start, stop):
        t = n * dt
        x, u, x_new = X[n], U[n], X[n + 1]
        h = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) - radius
        wind_at(t, h, wind_params, turbulence, gusts, w)
        wind_at(t, SURFACE_ALTITUDE, wind_params, turbulence, gusts, surface)
        REF[n] = guide(t, x, h, w[0], w[1], surface[0], surface[1], gp, g)
        CLIPPED[n] = control(t, x, h, w, REF[n], dt, K, law, c, gp, g, air, z, u)
        PHASE[n] = g[GS_PHASE]
        rk4_step(t, dt, x, u, w, (params, work), source, k1, k2, k3, k4, tmp, x_new)
        status, fraction = step_stop(x, x_new, stops)
        if status != STATUS_RUNNING:
            return n + 1, status, fraction
    return stop, STATUS_RUNNING, 0.0


def landing_loop(compiled: CompiledDerivative):
    """The compiled landing loop of a model family (nonlinear, pca, mlp), bound once per process and cached on disk."""
    parts = family_parts(compiled.family, compiled.kernel)
    return bind(_landing_loop, error_model="numpy", rhs=parts["derivative"], inputs=_wind_inputs,
                make_work=parts["make_work"])


@dataclass(frozen=True)
class Landing:
    """A guided closed-loop flight, at the loop's full rate.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times [s] (the last one interpolated to touchdown when landed).
    x : ndarray, shape (N, n_x)
        States.
    u : ndarray, shape (N, n_u)
        Brakes applied at each step (the last row repeats the one before).
    psi_ref : ndarray, shape (N,)
        The guidance's heading reference [rad].
    phase : ndarray of int, shape (N,)
        The guidance phase (`lpvkit.control.guidance.PHASES`).
    clipped : ndarray of bool, shape (N,)
        Whether the controller's command was clipped at that step.
    status : str
        "landed", or why the flight stopped ("time-up", "non-finite", "blow-up", ...).
    target : tuple of float
        The landing target (x, y) [m].
    wall_s : float
        Wall time of the flight [s] (compilation excluded).
    """

    t: NDArray
    x: NDArray
    u: NDArray
    psi_ref: NDArray
    phase: NDArray
    clipped: NDArray
    status: str
    target: tuple[float, float]
    wall_s: float

    @property
    def landed(self) -> bool:
        """Whether the flight ended at touchdown."""
        return self.status == STATUS_NAMES[STATUS_LANDED]

    @property
    def miss(self) -> float:
        """Horizontal distance from the touchdown point to the target [m]; inf if it did not land."""
        if not self.landed:
            return math.inf
        return float(math.hypot(self.x[-1, 0] - self.target[0], self.x[-1, 1] - self.target[1]))

    def _guided(self) -> NDArray:
        return self.phase[:-1] < PH_FLARE

    @property
    def heading_rms(self) -> float:
        """RMS of the heading error ψ − ψ_ref before the flare [rad]."""
        guided = self._guided()
        error = (self.x[:-1, HEADING] - self.psi_ref[:-1] + np.pi) % (2 * np.pi) - np.pi
        return float(np.sqrt(np.mean(error[guided] ** 2))) if guided.any() else math.nan

    @property
    def saturation_fraction(self) -> float:
        """The fraction of steps before the flare whose command was clipped to [0, 1]."""
        guided = self._guided()
        return float(np.mean(self.clipped[:-1][guided])) if guided.any() else math.nan

    def phase_times(self) -> dict[str, float]:
        """The time each guidance phase began [s] (phases never reached are left out)."""
        out = {}
        for k, name in enumerate(PHASES):
            hit = np.flatnonzero(self.phase == k)
            if hit.size:
                out[name] = float(self.t[hit[0]])
        return out

    def to_record(self) -> dict[str, Any]:
        """JSON-ready figures: status, miss [m], touchdown point and time, heading RMS, saturation, phases."""
        return {"status": self.status, "landed": self.landed, "miss_m": self.miss if self.landed else None,
                "touchdown_xy": [float(self.x[-1, 0]), float(self.x[-1, 1])], "duration_s": float(self.t[-1]),
                "heading_rms_rad": self.heading_rms, "saturation_fraction": self.saturation_fraction,
                "phases_s": self.phase_times(), "wall_s": self.wall_s}


Schedule = Callable[[NDArray, NDArray], NDArray]


def fly_landing(compiled: CompiledDerivative, x0: ArrayLike, controller: Controller, guidance: NDArray, stops: Any,
                state_names: tuple[str, ...], *, wind: WindField | None = None, dt: float = 0.0025,
                max_seconds: float = 2400.0, schedule: Schedule | None = None, schedule_every: float = 1.0) -> Landing:
    """Fly the guided closed loop from x0 on ``compiled`` until touchdown (or ``max_seconds``, or a divergence).

    Parameters
    ----------
    compiled : CompiledDerivative
        The model flown: the nonlinear f (`lpvkit.evaluation.compiled.compile_nonlinear`) or a reduced model
        self-scheduled by its map (`compile_model`).
    x0 : array_like, shape (n_x,)
        Initial state.
    controller : Controller
        The inner loop's gain, trim and limits; its K is copied (a schedule changes the copy).
    guidance : ndarray
        The guidance's parameter vector (`lpvkit.control.guidance.GuidanceConfig.vector`).
    stops : FlightStops
        The system's state limits and touchdown radius (`lpvkit.evaluation.flight.flight_stops`).
    state_names : tuple of str
        The system's states, in order.
    wind : WindField or None
        The wind field (`lpvkit.simulation.scenarios.draw_scenario`'s); None: calm.
    dt : float
        RK4 step and controller sample time [s].
    max_seconds : float
        Flight time limit [s].
    schedule : callable or None
        ``schedule(x, u) -> K`` called every ``schedule_every`` seconds of flight with the current state and
        brakes: gain scheduling (the exact-model LQR). None: K fixed.
    schedule_every : float
        Seconds of flight between gain updates [s].

    Returns
    -------
    Landing
    """
    wind = wind if wind is not None else calm()
    steps = math.ceil(max_seconds / dt)
    X = np.empty((steps + 1, compiled.n_x))
    X[0] = np.asarray(x0, dtype=float)
    U = np.zeros((steps + 1, compiled.n_u))
    ref, phase, clipped = np.zeros(steps + 1), np.zeros(steps + 1, dtype=np.int64), np.zeros(steps + 1, dtype=np.bool_)
    K = np.ascontiguousarray(controller.K, dtype=float).copy()
    law, c, g = controller.law(state_names), np.zeros(1), guidance_state()
    arguments = (K, law, c, guidance, g, (wind.params, wind.turbulence, wind.gusts), stops.arguments, compiled.params)
    loop = landing_loop(compiled)
    chunk = max(1, round((schedule_every if schedule is not None else CHUNK_SECONDS) / dt))
    begin = time.perf_counter()
    start, last, status, fraction = 0, 0, STATUS_RUNNING, 0.0
    while start < steps:
        if schedule is not None:
            K[:] = schedule(X[start], U[start - 1] if start else controller.u_trim)
        stop = min(start + chunk, steps)
        last, status, fraction = loop(X, U, ref, phase, clipped, dt, start, stop, *arguments)
        if status != STATUS_RUNNING:
            break
        start = stop
    wall = time.perf_counter() - begin
    rows = last + 1 if status in (STATUS_RUNNING, STATUS_LANDED) else last
    t = dt * np.arange(rows, dtype=float)
    if status == STATUS_LANDED:
        t[-1] = (last - 1 + fraction) * dt
        U[last], ref[last], phase[last], clipped[last] = U[last - 1], ref[last - 1], phase[last - 1], clipped[last - 1]
    target = (float(guidance[GP_TARGET_X]), float(guidance[GP_TARGET_Y]))
    return Landing(t, X[:rows].copy(), U[:rows].copy(), ref[:rows].copy(), phase[:rows].copy(), clipped[:rows].copy(),
                   STATUS_NAMES[int(status)], target, wall)

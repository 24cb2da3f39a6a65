"""The inner loop flown on the nonlinear model: a tracked-output step from the trim, with saturation and anti-windup.

u = clip(u* + K z, lower, upper), z = [x_s − x*_s; ∫ e dt], e = y − y_ref the tracking error of the loop's
integrated outputs (an angle's error wrapped to [−π, π)); the integrators stop while an input saturates
(conditional integration, the anti-windup). Classical RK4 at a fixed step on f(x, u) of the system
itself. This is the reference check of a synthesized gain on the real vehicle (one step response);
guided flights to a landing target are the closed-loop stage's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpvkit.control.design import InnerLoop


@dataclass(frozen=True)
class StepResponse:
    """A closed-loop step response on the nonlinear model.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times [s].
    x : ndarray, shape (N, n_x)
        States.
    u : ndarray, shape (N, n_u)
        Inputs applied (after saturation).
    error : ndarray, shape (N, n_i)
        Tracking errors of the integrated outputs [their units].
    saturated : ndarray of bool, shape (N,)
        Whether any input was clipped at that step.
    diverged : bool
        Whether the flight left the finite numbers before its end.
    """

    t: NDArray
    x: NDArray
    u: NDArray
    error: NDArray
    saturated: NDArray
    diverged: bool

    @property
    def saturation_fraction(self) -> float:
        """The fraction of steps with a clipped input."""
        return float(np.mean(self.saturated))

    def settling_time(self, band: float) -> float:
        """The first time after which every tracking error stays within ``band`` [s]; inf if never."""
        outside = np.flatnonzero(np.any(np.abs(self.error) > band, axis=1))
        if outside.size == 0:
            return 0.0
        return float(self.t[outside[-1] + 1]) if outside[-1] + 1 < self.t.size else np.inf

    def to_record(self, band: float) -> dict[str, Any]:
        """JSON-ready figures: final and peak errors, settling time in ``band``, saturation fraction, divergence."""
        return {"final_error": np.abs(self.error[-1]).tolist(), "peak_error": np.abs(self.error).max(axis=0).tolist(),
                "settling_band": band, "settling_time_s": self.settling_time(band),
                "saturation_fraction": self.saturation_fraction, "diverged": self.diverged,
                "duration_s": float(self.t[-1])}


def step_response(system: Any, loop: InnerLoop, K: ArrayLike, x_trim: ArrayLike, u_trim: ArrayLike,
                  reference: ArrayLike, *, seconds: float = 120.0, dt: float = 0.01,
                  input_limits: ArrayLike | None = None) -> StepResponse:
    """Fly u = clip(u* + K z) on the nonlinear model from the trim, with the loop's outputs stepped to ``reference``.

    Parameters
    ----------
    system : System
        The nonlinear model (its ``f``, state names and units).
    loop : InnerLoop
        The controlled states and integrated outputs K acts on.
    K : array_like, shape (n_u, n_z)
        The gain on z = [x_s − x*_s; ∫ e dt] (with the tracking errors in place of the tracked states).
    x_trim, u_trim : array_like, shapes (n_x,) and (n_u,)
        The trim the flight starts from and the deviations are taken about.
    reference : array_like, shape (n_i,)
        The integrated outputs' references [their units].
    seconds : float
        Flight duration [s].
    dt : float
        RK4 step [s].
    input_limits : array_like, shape (n_u, 2), optional
        Each input's (lower, upper) range; default the system's ``input_bounds`` (the GPRV's brakes: [0, 1]).

    Returns
    -------
    StepResponse
    """
    K = np.asarray(K, dtype=float)
    names = list(system.state_names)
    controlled = np.array([names.index(s) for s in loop.states])
    tracked = np.array([names.index(s) for s in loop.integral])
    in_z = np.array([loop.states.index(s) for s in loop.integral])
    angles = np.array([system.states[i].unit == "rad" for i in tracked], dtype=bool)
    x_trim, u_trim = np.asarray(x_trim, dtype=float), np.asarray(u_trim, dtype=float)
    reference = np.asarray(reference, dtype=float)
    limits = input_limits if input_limits is not None else system.input_bounds
    limits = np.full((u_trim.size, 2), [-np.inf, np.inf]) if limits is None else np.asarray(limits, dtype=float)
    steps = round(seconds / dt)
    x = np.empty((steps + 1, x_trim.size))
    u = np.empty((steps + 1, u_trim.size))
    error = np.empty((steps + 1, tracked.size))
    saturated = np.zeros(steps + 1, dtype=bool)
    x[0], integral, last = x_trim, np.zeros(tracked.size), steps

    f_point, calm = system.f_point, np.zeros(system.n_w)  # the compiled f, unchecked: 4 calls a step

    def rhs(state: NDArray, inputs: NDArray) -> NDArray:
        out = np.empty(x_trim.size)
        f_point(state, inputs, calm, out)
        return out

    for k in range(steps + 1):
        e = x[k, tracked] - reference
        e[angles] = (e[angles] + np.pi) % (2 * np.pi) - np.pi
        z = np.concatenate([x[k, controlled] - x_trim[controlled], integral])
        z[in_z] = e
        command = u_trim + K @ z
        u[k] = np.clip(command, limits[:, 0], limits[:, 1])
        error[k], saturated[k] = e, bool(np.any(u[k] != command))
        if k == steps:
            break
        if not saturated[k]:
            integral = integral + e * dt
        k1 = rhs(x[k], u[k])
        k2 = rhs(x[k] + dt / 2 * k1, u[k])
        k3 = rhs(x[k] + dt / 2 * k2, u[k])
        k4 = rhs(x[k] + dt * k3, u[k])
        x[k + 1] = x[k] + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x[k + 1])):
            last = k
            break
    end = last + 1
    return StepResponse(np.arange(end) * dt, x[:end], u[:end], error[:end], saturated[:end], last < steps)

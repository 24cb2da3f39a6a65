"""Fixed-step classical Runge–Kutta ("ODE4") for any System, compiled with numba.

``rk4`` integrates ẋ = f(x, u, w) with the system's scalar kernel ``f_point`` and the one compiled
step of `lpvkit.rk4`. Inputs are either arrays held constant over each step (zero-order hold, as a
sampled controller gives them) or numba functions ``fn(t, out)`` evaluated at the stage times (for
continuous input profiles). The loop runs entirely in compiled code; the output is preallocated.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from lpvkit.rk4 import bind, hold, rk4_scratch, rk4_step
from lpvkit.systems.base import System

INTEGRATOR = "rk4-fixed-step (ODE4)"

inputs = None  # bound per input kind: inputs(t, x, (U, W, n), u, w)
u_signal = None  # bound per input kind: u_signal(U, n, t, out)
w_signal = None  # bound per input kind: w_signal(W, n, t, out)


@numba.njit(cache=True)
def _held(U, n, t, out):
    out[:] = U[n]


def _signal_inputs(t, x, source, u, w):
    """The inputs hook of rk4: u, w from their signals at step n and time t (source = (U, W, n))."""
    U, W, n = source
    u_signal(U, n, t, u)
    w_signal(W, n, t, w)


def _rk4_held(x0, t0, dt, U, W, X):
    """RK4 rows 1.. of X from x0, the inputs of row n of U, W held over step n (read in place, no hook)."""
    k1, k2, k3, k4, tmp = rk4_scratch(x0.size)
    X[0] = x0
    for n in range(X.shape[0] - 1):
        x, x_new, u, w = X[n], X[n + 1], U[n], W[n]
        rk4_step(t0 + n * dt, dt, x, u, w, (), None, k1, k2, k3, k4, tmp, x_new)


def _rk4_loop(x0, t0, dt, U, W, X):
    """RK4 rows 1.. of X from x0, the inputs evaluated at the stage times by the bound signals."""
    k1, k2, k3, k4, tmp = rk4_scratch(x0.size)
    u, w = np.empty(U.shape[1]), np.empty(W.shape[1])
    X[0] = x0
    for n in range(X.shape[0] - 1):
        t = t0 + n * dt
        x, x_new = X[n], X[n + 1]
        source = (U, W, n)
        inputs(t, x, source, u, w)
        rk4_step(t, dt, x, u, w, (), source, k1, k2, k3, k4, tmp, x_new)


@dataclass(frozen=True)
class Trajectory:
    """Sample times t (N,) [s] and states x (N, n_x) of an integration."""

    t: np.ndarray
    x: np.ndarray


def _as_signal(value, steps: int, width: int, name: str):
    """(array (steps, width), function, is_function) for an input given as array, constant or numba function."""
    if isinstance(value, numba.core.registry.CPUDispatcher):
        return np.zeros((1, width)), _call_with_time(value), True
    if callable(value):
        raise TypeError(f"{name} must be an array or a numba-jitted function fn(t, out); got a plain Python callable")
    a = np.asarray(value, dtype=np.float64)
    if a.shape == (width,):
        a = np.broadcast_to(a, (steps, width))
    if a.shape != (steps, width):
        raise ValueError(f"{name} must have shape ({width},) or ({steps}, {width}) (one row per step), got {a.shape}")
    return np.ascontiguousarray(a), _held, False


@functools.cache
def _call_with_time(fn):
    """Adapt a user function fn(t, out) to the (U, n, t, out) convention of the signals (one adapter per fn)."""

    @numba.njit
    def adapted(U, n, t, out):
        fn(t, out)

    return adapted


Signal = np.ndarray | Callable[[float, np.ndarray], None]


def rk4(system: System, x0: np.ndarray, dt: float, steps: int, u: Signal, w: Signal | None = None, t0: float = 0.0) -> Trajectory:
    """Integrate ``steps`` RK4 steps of size dt from x0 at t0 with the system's compiled kernel.

    Parameters
    ----------
    system : System
        The model ẋ = f(x, u, w); its scalar kernel ``f_point`` is compiled into the loop.
    x0 : ndarray, shape (n_x,)
        Initial state (the system's units: m, rad, m/s, rad/s for the GPRV).
    dt : float
        Step size [s], > 0.
    steps : int
        Number of RK4 steps, >= 0.
    u : ndarray or numba function
        Inputs: a constant (n_u,), per-step values (steps, n_u) held over each step, or a numba function
        ``fn(t, out)`` writing the value at time t [s] (evaluated at the stage times).
    w : ndarray or numba function or None
        Disturbances, given like ``u`` with n_w columns; None means no disturbance (w = 0).
    t0 : float
        Time of x0 [s].

    Returns
    -------
    Trajectory
        steps + 1 samples: t [s] and the states.
    """
    x0 = np.ascontiguousarray(x0, dtype=np.float64)
    if x0.shape != (system.n_x,):
        raise ValueError(f"x0 must have shape ({system.n_x},), got {x0.shape}")
    if steps < 0 or not dt > 0:
        raise ValueError(f"need steps >= 0 and dt > 0, got steps={steps}, dt={dt}")
    U, ufn, u_is_fn = _as_signal(u, steps, system.n_u, "u")
    W, wfn, w_is_fn = _as_signal(np.zeros(system.n_w) if w is None else w, steps, system.n_w, "w")
    X = np.empty((steps + 1, system.n_x))
    if u_is_fn or w_is_fn:  # a user function has no stable name to cache under
        signals = bind(_signal_inputs, cache=False, u_signal=ufn, w_signal=wfn)
        loop = bind(_rk4_loop, cache=False, rhs=system.f_point, inputs=signals)
    else:
        loop = bind(_rk4_held, rhs=system.f_point, inputs=hold)
    loop(x0, float(t0), float(dt), U, W, X)
    return Trajectory(t=t0 + dt * np.arange(steps + 1), x=X)


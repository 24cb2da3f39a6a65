"""Fixed-step classical Runge–Kutta ("ODE4") for any System, compiled with numba.

``rk4`` integrates ẋ = f(x, u, w) with the system's scalar kernel ``f_point``. Inputs are either
arrays held constant over each step (zero-order hold, as a sampled controller gives them) or numba
functions ``fn(t, out)`` evaluated at the stage times (for continuous input profiles). The loop runs
entirely in compiled code; the output is preallocated.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from lpvkit.embedding.codegen import source_digest
from lpvkit.systems.base import System

INTEGRATOR = "rk4-fixed-step (ODE4)"
# The modules whose compiled code a bound loop contains: part of the cache key, because numba does not
# invalidate a cached caller when a callee in another file changes.
_LOOP_SOURCES = ("brakes.py", "descent.py", "integrate.py", "programme.py", "wind.py", "../systems/atmosphere.py")
_BOUND: dict[tuple, numba.core.registry.CPUDispatcher] = {}

rhs = None  # the system kernel f_point(x, u, w, out); bind_rhs gives each compiled copy its own


def bind_rhs(template: types.FunctionType, f_point: numba.core.registry.CPUDispatcher, *, cache: bool = True) -> numba.core.registry.CPUDispatcher:
    """Compile ``template`` (a plain function calling the global ``rhs``) with rhs = ``f_point``.

    The system kernel becomes a compile-time global instead of an argument, so numba can cache the
    compiled loop on disk; the cache name carries the kernel's module (system, parameters, codegen
    digest) and a digest of the loop's source files, so a changed model or loop never loads stale code.
    """
    key = (template.__module__, template.__qualname__, f_point.__module__, cache)
    if key not in _BOUND:
        name = f"{template.__name__}__{f_point.__module__.replace('.', '_')}_{source_digest(Path(__file__).parent, _LOOP_SOURCES)}"
        namespace = dict(template.__globals__)
        namespace["rhs"] = f_point
        function = types.FunctionType(template.__code__, namespace, name, template.__defaults__, template.__closure__)
        function.__qualname__ = name
        _BOUND[key] = numba.njit(cache=cache)(function)
    return _BOUND[key]


@numba.njit(cache=True, inline="always")
def stage(x: np.ndarray, a: float, k: np.ndarray, out: np.ndarray) -> None:
    """out = x + a·k (one RK4 stage state)."""
    for j in range(x.size):
        out[j] = x[j] + a * k[j]


@numba.njit(cache=True, inline="always")
def combine(x: np.ndarray, dt: float, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray, out: np.ndarray) -> None:
    """out = x + dt/6 (k1 + 2 k2 + 2 k3 + k4) (the RK4 update)."""
    c = dt / 6.0
    for j in range(x.size):
        out[j] = x[j] + c * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


def _rk4_held(x0, dt, U, W, X):
    """RK4 with u, w held constant over each step (zero-order hold)."""
    n_x = x0.size
    k1, k2, k3, k4, tmp = np.empty(n_x), np.empty(n_x), np.empty(n_x), np.empty(n_x), np.empty(n_x)
    X[0] = x0
    for n in range(X.shape[0] - 1):
        x, u, w = X[n], U[n], W[n]
        rhs(x, u, w, k1)
        stage(x, 0.5 * dt, k1, tmp)
        rhs(tmp, u, w, k2)
        stage(x, 0.5 * dt, k2, tmp)
        rhs(tmp, u, w, k3)
        stage(x, dt, k3, tmp)
        rhs(tmp, u, w, k4)
        combine(x, dt, k1, k2, k3, k4, X[n + 1])


@numba.njit(cache=True)
def _held(U, n, t, out):
    out[:] = U[n]


def _rk4_timed(x0, t0, dt, U, W, ufn, wfn, X):
    """RK4 with u, w from functions of time at the stage times (ufn/wfn = _held for arrays)."""
    n_x = x0.size
    k1, k2, k3, k4, tmp = np.empty(n_x), np.empty(n_x), np.empty(n_x), np.empty(n_x), np.empty(n_x)
    u, w = np.empty(U.shape[1]), np.empty(W.shape[1])
    X[0] = x0
    for n in range(X.shape[0] - 1):
        t = t0 + n * dt
        x = X[n]
        ufn(U, n, t, u)
        wfn(W, n, t, w)
        rhs(x, u, w, k1)
        stage(x, 0.5 * dt, k1, tmp)
        ufn(U, n, t + 0.5 * dt, u)
        wfn(W, n, t + 0.5 * dt, w)
        rhs(tmp, u, w, k2)
        stage(x, 0.5 * dt, k2, tmp)
        rhs(tmp, u, w, k3)
        stage(x, dt, k3, tmp)
        ufn(U, n, t + dt, u)
        wfn(W, n, t + dt, w)
        rhs(tmp, u, w, k4)
        combine(x, dt, k1, k2, k3, k4, X[n + 1])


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


def _call_with_time(fn):
    """Adapt a user function fn(t, out) to the (U, n, t, out) convention of the timed loop."""

    @numba.njit
    def adapted(U, n, t, out):
        fn(t, out)

    return adapted


Signal = np.ndarray | Callable[[float, np.ndarray], None]


def rk4(system: System, x0: np.ndarray, dt: float, steps: int, u: Signal, w: Signal | None = None, t0: float = 0.0) -> Trajectory:
    """Integrate ``steps`` RK4 steps of size dt [s] from x0 at t0; returns steps + 1 samples.

    ``u`` / ``w``: a constant (n,), per-step values (steps, n) held over each step, or a numba function
    ``fn(t, out)`` writing the value at time t. ``w=None`` means no disturbance.
    """
    x0 = np.ascontiguousarray(x0, dtype=np.float64)
    if x0.shape != (system.n_x,):
        raise ValueError(f"x0 must have shape ({system.n_x},), got {x0.shape}")
    if steps < 0 or not dt > 0:
        raise ValueError(f"need steps >= 0 and dt > 0, got steps={steps}, dt={dt}")
    U, ufn, u_is_fn = _as_signal(u, steps, system.n_u, "u")
    W, wfn, w_is_fn = _as_signal(np.zeros(system.n_w) if w is None else w, steps, system.n_w, "w")
    X = np.empty((steps + 1, system.n_x))
    if u_is_fn or w_is_fn:
        bind_rhs(_rk4_timed, system.f_point, cache=False)(x0, float(t0), float(dt), U, W, ufn, wfn, X)
    else:
        bind_rhs(_rk4_held, system.f_point)(x0, float(dt), U, W, X)
    return Trajectory(t=t0 + dt * np.arange(steps + 1), x=X)


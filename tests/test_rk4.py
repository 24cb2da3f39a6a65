"""The one compiled RK4 step (lpvkit.rk4): known answers, the flight loop against rk4, and the cache key of a bound loop."""

from __future__ import annotations

import importlib.util
import sys

import numba
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lpvkit.evaluation.compiled import compile_nonlinear
from lpvkit.evaluation.flight import flight_stops
from lpvkit.rk4 import bind, cache_name, hold, rk4_scratch, rk4_step, source_files
from lpvkit.simulation.integrate import rk4
from lpvkit.simulation.scenarios import trim_point

OMEGA = 2.0  # rad/s
start_inputs = None  # bound per test loop: the inputs at the step's start
inputs = None  # bound per test loop: the inputs at the stage times


@numba.njit
def _oscillator(x, u, w, out):
    """ẍ = −ω² x + u (u: a forcing), as a first-order system."""
    out[0] = x[1]
    out[1] = -OMEGA * OMEGA * x[0] + u[0]


@numba.njit
def _cosine_forcing(t, x, source, u, w):
    """u(t) = cos t at time t."""
    u[0] = np.cos(t)


@numba.njit
def _no_forcing(t, x, source, u, w):
    """u = 0."""
    u[0] = 0.0


def _oscillator_loop(x0, dt, X):
    """RK4 rows 1.. of X from x0 with the bound hooks (the shape of every lpvkit loop)."""
    k1, k2, k3, k4, tmp = rk4_scratch(x0.size)
    u, w = np.empty(1), np.zeros(0)
    X[0] = x0
    for n in range(X.shape[0] - 1):
        t = n * dt
        x, x_new = X[n], X[n + 1]
        start_inputs(t, x, None, u, w)
        rk4_step(t, dt, x, u, w, (), None, k1, k2, k3, k4, tmp, x_new)


def _fly(x0, dt, steps, start, stages):
    """The oscillator's state after ``steps`` RK4 steps of dt [s] from x0 at t = 0."""
    X = np.empty((steps + 1, 2))
    bind(_oscillator_loop, cache=False, rhs=_oscillator, start_inputs=start, inputs=stages)(x0, dt, X)
    return X[-1]


@pytest.mark.slow
def test_step_matches_the_exact_oscillator_and_solve_ivp():
    """Free oscillation from (1, 0) over 5 s at dt = 0.01 s: x = cos ωt, ẋ = −ω sin ωt.

    RK4's global error is O(dt⁴): it stays below 1e-7 against the exact solution and against DOP853 at
    rtol 1e-12 (which agrees with the exact solution to 1e-10).
    """
    dt, steps = 0.01, 500
    x = _fly(np.array([1.0, 0.0]), dt, steps, _no_forcing, _no_forcing)
    T = dt * steps
    exact = np.array([np.cos(OMEGA * T), -OMEGA * np.sin(OMEGA * T)])
    reference = solve_ivp(lambda t, y: [y[1], -OMEGA**2 * y[0]], (0.0, T), [1.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-14)
    assert np.abs(reference.y[:, -1] - exact).max() < 1e-10
    assert np.abs(x - exact).max() < 1e-7
    assert np.abs(x - reference.y[:, -1]).max() < 1e-7


def test_step_evaluates_inputs_at_the_stage_times():
    """Forced by u(t) = cos t from rest, x = (cos t − cos ωt)/(ω² − 1): with the inputs hook at t, t + dt/2 and
    t + dt the error is RK4's O(dt⁴) (< 1e-7 at dt = 0.01 s over 5 s); held over the step it is O(dt) (> 1e-4)."""
    dt, steps = 0.01, 500
    T = dt * steps
    exact = (np.cos(T) - np.cos(OMEGA * T)) / (OMEGA**2 - 1.0)
    timed = _fly(np.zeros(2), dt, steps, _cosine_forcing, _cosine_forcing)
    held = _fly(np.zeros(2), dt, steps, _cosine_forcing, hold)
    assert abs(timed[0] - exact) < 1e-7
    assert abs(held[0] - exact) > 1e-4


def test_a_misused_step_is_refused():
    """rk4_step in a template takes exactly its 13 arguments, positionally."""

    def wrong(x, out):
        rk4_step(x, out)

    with pytest.raises(TypeError, match="13 arguments"):
        bind(wrong, cache=False, rhs=_oscillator, inputs=hold)


def test_flight_loop_equals_plain_rk4_on_the_nonlinear_model(gprv_system):
    """The flight loop and rk4 share the step: 2000 steps of the GPRV from trim with per-step held brakes
    give identical states (bit for bit), also when the flight is run in chunks."""
    system = gprv_system
    x0 = trim_point(system, 1000.0).x
    dt, steps = 0.0025, 2000
    U = np.ascontiguousarray(np.random.default_rng(3).uniform(0.0, 0.6, (steps, system.n_u)))
    plain = rk4(system, x0, dt, steps, U).x
    compiled = compile_nonlinear(system)
    X = np.empty((steps + 1, system.n_x))
    X[0] = x0
    w = np.zeros(system.n_w)
    for start in range(0, steps, 700):
        last, status, _ = compiled.loop(X, U, w, dt, start, min(start + 700, steps), flight_stops(system).arguments, compiled.params)
        assert status == -1 and last == min(start + 700, steps)
    np.testing.assert_array_equal(X, plain)


def _import(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture()
def toy_modules(tmp_path):
    """A template module calling a bound kernel and a helper from a second module, both written to tmp_path."""
    (tmp_path / "toy_helper.py").write_text(
        "import numba\n\nGAIN = 2.0\n\n\n@numba.njit\ndef helper(x):\n    return GAIN * x\n")
    (tmp_path / "toy_template.py").write_text(
        "from toy_helper import helper\n\nkernel = None\n\n\ndef template(x):\n    return kernel(x) + helper(x)\n")
    (tmp_path / "toy_kernels.py").write_text(
        "import numba\n\n\n@numba.njit\ndef one(x):\n    return x + 1.0\n\n\n@numba.njit\ndef two(x):\n    return x + 2.0\n")
    helper, kernels = _import(tmp_path / "toy_helper.py", "toy_helper"), _import(tmp_path / "toy_kernels.py", "toy_kernels")
    template = _import(tmp_path / "toy_template.py", "toy_template")
    yield tmp_path, helper, template, kernels
    for name in ("toy_helper", "toy_template", "toy_kernels"):
        sys.modules.pop(name, None)


def test_cache_name_changes_with_every_reached_source_and_constant(toy_modules):
    """The disk-cache name of a bound template covers the template, the bound kernel's file, the helper's
    file it reaches only through an import, and the constants the helper names; it is stable otherwise."""
    folder, helper, template, kernels = toy_modules
    name = cache_name(template.template, {"kernel": kernels.one})
    assert name == cache_name(template.template, {"kernel": kernels.one})
    assert name != cache_name(template.template, {"kernel": kernels.two})
    assert {p.name for p in source_files(bind(template.template, cache=False, kernel=kernels.one))} == {
        "toy_template.py", "toy_helper.py", "toy_kernels.py"}
    assert bind(template.template, cache=False, kernel=kernels.one)(1.0) == 4.0
    helper.GAIN = 3.0  # a constant numba would freeze in: the name changes with its value
    assert cache_name(template.template, {"kernel": kernels.one}) != name
    helper.GAIN = 2.0
    assert cache_name(template.template, {"kernel": kernels.one}) == name
    source = folder / "toy_helper.py"
    source.write_text(source.read_text() + "# edited\n")  # a callee's file changed: a different name
    assert cache_name(template.template, {"kernel": kernels.one}) != name
    kernel_source = folder / "toy_kernels.py"
    edited = cache_name(template.template, {"kernel": kernels.one})
    kernel_source.write_text(kernel_source.read_text() + "# edited\n")
    assert cache_name(template.template, {"kernel": kernels.one}) != edited


def test_bind_compiles_once_per_template_kernels_and_options(toy_modules):
    """The same template, kernels and options give the same compiled object; another kernel gives another."""
    _, _, template, kernels = toy_modules
    first = bind(template.template, cache=False, kernel=kernels.one)
    assert bind(template.template, cache=False, kernel=kernels.one) is first
    other = bind(template.template, cache=False, kernel=kernels.two)
    assert other is not first and other(1.0) == 5.0

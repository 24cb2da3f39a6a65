"""RK4 integrator: accuracy against scipy, order of convergence, input paths, touchdown and failure reporting."""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
import pytest

from lpvkit.simulation.config import SimulationConfig
from lpvkit.simulation.descent import SimulationError, simulate_descent
from lpvkit.simulation.integrate import rk4
from lpvkit.simulation.programme import PH_ENERGY, PH_FINAL_TURN, PH_FLARE, PH_HOMING_TURN
from lpvkit.simulation.reference import integrate_reference, max_errors
from lpvkit.simulation.scenarios import draw_scenario, trim_point
from lpvkit.systems import gprv

# A shortened descent: 400 m start, 3-5 s homing, 5-10 s segments, so ~110 s of flight with turns.
SHORT = SimulationConfig.from_mapping({
    "start_altitude": 400.0, "start_offset": 500.0, "max_duration": 600.0,
    "programme": {"homing_duration": [3.0, 5.0], "hold": [5.0, 10.0], "spiral_duration": [10.0, 20.0],
                  "final_approach_altitude": [100.0, 150.0], "straight_fraction": 0.2},
})


@pytest.fixture(scope="module")
def system(gprv_system):
    return gprv_system


@pytest.fixture(scope="module")
def short_descent(system):
    return simulate_descent(system, draw_scenario(system, SHORT, 11, "train", 0))


def test_rk4_matches_solve_ivp_on_short_descent(system, short_descent):
    """A shortened descent (~110 s from 400 m, homing turn, energy turns, final turn, flare) against DOP853.

    solve_ivp (rtol 1e-10, atol 1e-9) flies the same replayed brake profile; tolerances: position < 1 m,
    attitude < 1e-3 rad (the issue's limits; measured about 1e-5 m and 1e-7 rad).
    """
    phases = set(short_descent.events[:, 6].astype(int))
    assert {PH_HOMING_TURN, PH_ENERGY, PH_FINAL_TURN, PH_FLARE} <= phases
    assert short_descent.duration > 60.0
    reference = integrate_reference(system, short_descent)
    errors = max_errors(short_descent, reference)
    assert errors["position"] < 1.0
    assert errors["attitude"] < 1e-3
    assert errors["velocity"] < 1e-2


def test_rk4_is_fourth_order(system):
    """Halving dt divides the error by about 16 (ratio in [12, 20]) for a 20 s braked turn from trim at 1 km."""
    x0 = trim_point(system, 1000.0).x
    u = np.array([0.0, 0.3])
    final = {dt: rk4(system, x0, dt, int(round(20.0 / dt)), u).x[-1] for dt in (0.04, 0.02, 0.00125)}
    e1 = np.abs(final[0.04] - final[0.00125]).max()
    e2 = np.abs(final[0.02] - final[0.00125]).max()
    assert 12.0 < e1 / e2 < 20.0


@pytest.mark.slow
def test_rk4_function_inputs_match_held_inputs(system):
    """A numba input function u(t) that is constant gives the same trajectory as the held array (to 1e-12)."""
    x0 = trim_point(system, 1000.0).x

    @numba.njit
    def brakes(t, out):
        out[0] = 0.1
        out[1] = 0.2

    held = rk4(system, x0, 0.01, 200, np.array([0.1, 0.2]))
    timed = rk4(system, x0, 0.01, 200, brakes)
    np.testing.assert_allclose(timed.x, held.x, rtol=0, atol=1e-12)
    assert held.t[-1] == pytest.approx(2.0)
    with pytest.raises(ValueError, match="shape"):
        rk4(system, x0, 0.01, 10, np.zeros((3, 2)))


def test_rk4_is_generic_robot_arm_against_solve_ivp(arm_system):
    """The same rk4 integrates the two-link arm (no disturbance channels): 5 s of a held torque input
    against DOP853 (rtol 1e-11), max state error < 1e-7."""
    from scipy.integrate import solve_ivp

    x0 = np.array([0.3, -0.2, 0.0, 0.1])
    u = np.array([0.5, -0.2])
    trajectory = rk4(arm_system, x0, 0.0025, 2000, u)
    reference = solve_ivp(lambda t, x: arm_system.f(x, u), (0.0, 5.0), x0, method="DOP853", rtol=1e-11, atol=1e-12,
                          t_eval=trajectory.t)
    assert np.abs(trajectory.x - reference.y.T).max() < 1e-7


def test_touchdown_is_interpolated_to_ground(system, short_descent):
    """The last sample lies at h = 0 (|h| < 1e-6 m), less than one step after the previous one."""
    h = np.linalg.norm(short_descent.x[:, :3], axis=1) - gprv.EARTH_RADIUS
    assert short_descent.landed
    assert abs(h[-1]) < 1e-6
    assert np.all(h[:-1] > 0)
    assert 0 < short_descent.t[-1] - short_descent.t[-2] <= SHORT.dt


def test_grid_and_psi_wrapping(short_descent):
    """Samples sit on the 400 Hz grid (t = k·dt) and ψ is wrapped to [−π, π)."""
    k = np.arange(short_descent.samples - 1)
    np.testing.assert_array_equal(short_descent.t[:-1], k * SHORT.dt)
    assert np.all(np.abs(short_descent.x[:, 5]) <= np.pi)


def test_failures_name_the_descent(system):
    """Blow-up, non-finite states and missing touchdown raise SimulationError naming descent and time."""
    scenario = draw_scenario(system, SHORT, 11, "validation", 7)
    wild = scenario.x0.copy()
    wild[9] = 50.0
    with pytest.raises(SimulationError, match=r"validation/0007: blow-up"):
        simulate_descent(system, dataclasses.replace(scenario, x0=wild))
    broken = scenario.x0.copy()
    broken[6] = np.nan
    with pytest.raises(SimulationError, match=r"validation/0007: non-finite state at t"):
        simulate_descent(system, dataclasses.replace(scenario, x0=broken))
    with pytest.raises(SimulationError, match=r"validation/0007: no touchdown within max_duration = 5 s"):
        simulate_descent(system, dataclasses.replace(scenario, max_duration=5.0))

"""The landing guidance and the compiled closed loop: each piece against an independent NumPy reference, then landings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lpvkit.control.design import GPRV_INNER_LOOP, linearization, trim_lqr
from lpvkit.control.guidance import (
    PH_FINAL,
    PH_FLARE,
    GuidanceConfig,
    _closing,
    _crabbed,
)
from lpvkit.control.landing import Controller, _air_velocity, fly_landing
from lpvkit.evaluation.compiled import compile_nonlinear
from lpvkit.evaluation.flight import flight_stops
from lpvkit.simulation.config import SimulationConfig
from lpvkit.simulation.scenarios import draw_scenario
from lpvkit.systems import get_system
from lpvkit.systems.gprv import rotation_body_to_inertial_numeric, trim

TRIM_ALTITUDE, TRIM_BRAKE = 1000.0, 0.25


@pytest.fixture(scope="module")
def gprv():
    return get_system("gprv")


@pytest.fixture(scope="module")
def lqr_controller(gprv):
    point = trim(gprv, TRIM_ALTITUDE, delta=(TRIM_BRAKE, TRIM_BRAKE))
    A, B = linearization(gprv, point.x, point.u)
    K, _ = trim_lqr(A, B, gprv.state_names, GPRV_INNER_LOOP)
    controller = Controller("lqr-trim", K, GPRV_INNER_LOOP, point.x, point.u, TRIM_ALTITUDE, np.array(gprv.input_bounds))
    return controller, point


def _direction(psi: float) -> np.ndarray:
    """The NWU (x, y) unit vector of heading ψ (clockwise from north)."""
    return np.array([math.cos(psi), -math.sin(psi)])


def test_air_velocity_is_v_minus_the_wind_in_body_axes(gprv) -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = rng.normal(size=12)
        x[3:6] = rng.uniform(-1.2, 1.2, 3)
        w = rng.normal(scale=8.0, size=3)
        out = np.empty(3)
        _air_velocity(x, w, out)
        R = rotation_body_to_inertial_numeric(*x[3:6])
        np.testing.assert_allclose(out, x[6:9] - R.T @ w, rtol=0, atol=1e-12)


def test_a_crabbed_heading_makes_good_the_bearing_at_the_speed_it_reports() -> None:
    rng = np.random.default_rng(2)
    for _ in range(50):
        beta, airspeed = rng.uniform(-np.pi, np.pi), rng.uniform(10.0, 20.0)
        wind = rng.uniform(-8.0, 8.0, 2)
        heading, ground = _crabbed(beta, wind[0], wind[1], airspeed)
        velocity = airspeed * _direction(heading) + wind
        np.testing.assert_allclose(velocity, ground * _direction(beta), atol=1e-9)


def test_the_closing_law_spends_the_height_budget_on_arrival() -> None:
    """Calm air: the closing speed V_h cos(ψ − β) is d·V_z / budget wherever that is below V_h; else straight at it."""
    sink, airspeed = 3.8, 13.7
    for d, budget in ((300.0, 500.0), (800.0, 400.0), (100.0, 2000.0), (2000.0, 100.0)):
        for side in (-1.0, 1.0):
            psi = _closing(0.0, 0.0, d, 0.0, budget, 0.0, side, 0.0, 0.0, sink, airspeed)
            closing = airspeed * math.cos(psi)  # the aim point lies due north (β = 0)
            assert closing == pytest.approx(min(d * sink / budget, airspeed), rel=1e-12)
            assert side * psi >= 0.0


@pytest.mark.slow
def test_the_compiled_closed_loop_matches_a_numpy_loop_of_the_documented_law(gprv, lqr_controller) -> None:
    """20 s from a windy start: the compiled guidance, inner loop and RK4 against a step-by-step NumPy re-implementation."""
    controller, point = lqr_controller
    config = SimulationConfig.from_mapping({"start_altitude": 1000.0, "start_offset": 800.0, "wind": {"enabled": True}})
    scenario = draw_scenario(gprv, config, 7, "validation", 0)
    radius = float(gprv.parameters["earth_radius"].value)
    guidance = GuidanceConfig().vector(radius, point.glide_ratio, point.sink_rate, TRIM_ALTITUDE)
    dt, seconds = 0.0025, 20.0
    flight = fly_landing(compile_nonlinear(gprv), scenario.x0, controller, guidance, flight_stops(gprv), gprv.state_names,
                         wind=scenario.wind, dt=dt, max_seconds=seconds)
    # the NumPy loop takes the compiled guidance's ψ_ref (guidance is tested above) and re-does the rest
    from lpvkit.systems.atmosphere import density

    names = list(gprv.state_names)
    controlled = [names.index(s) for s in GPRV_INNER_LOOP.states]
    x, integral = scenario.x0.copy(), 0.0
    for n in range(round(seconds / dt)):
        t = n * dt
        h = np.linalg.norm(x[:3]) - radius
        w = scenario.wind.at(np.array([t]), np.array([h]))[0]
        R = rotation_body_to_inertial_numeric(*x[3:6])
        air = x[6:9] - R.T @ w
        speed = math.sqrt(density(TRIM_ALTITUDE) / density(h))
        z = np.array([air[j - 6] - speed * point.x[j] if 6 <= j <= 8 else x[j] - point.x[j] for j in controlled] + [integral])
        error = (x[5] - flight.psi_ref[n] + np.pi) % (2 * np.pi) - np.pi
        z[GPRV_INNER_LOOP.states.index("psi")] = error
        command = point.u + controller.K @ z
        u = np.clip(command, 0.0, 1.0)
        assert np.allclose(u, flight.u[n], atol=1e-9), (n, u, flight.u[n])
        if np.all(u == command):
            integral += error * dt

        def rhs(s: float, state: np.ndarray, u: np.ndarray = u) -> np.ndarray:
            h_s = np.linalg.norm(state[:3]) - radius
            return gprv.f(state, u, scenario.wind.at(np.array([s]), np.array([h_s]))[0])

        k1 = rhs(t, x)
        k2 = rhs(t + dt / 2, x + dt / 2 * k1)
        k3 = rhs(t + dt / 2, x + dt / 2 * k2)
        k4 = rhs(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(x, flight.x[-1], rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("windy, limit", [(False, 50.0), (True, 150.0)])
def test_the_trim_lqr_lands_near_the_target_from_1000_m(gprv, lqr_controller, windy, limit) -> None:
    """The guided closed loop from 1 km and up to 800 m off, calm and in the §6 wind: lands, within the issue's goals."""
    controller, point = lqr_controller
    config = SimulationConfig.from_mapping({"start_altitude": 1000.0, "start_offset": 800.0, "wind": {"enabled": windy}})
    radius = float(gprv.parameters["earth_radius"].value)
    guidance = GuidanceConfig().vector(radius, point.glide_ratio, point.sink_rate, TRIM_ALTITUDE)
    compiled, stops = compile_nonlinear(gprv), flight_stops(gprv)
    for descent in range(3):
        scenario = draw_scenario(gprv, config, 11, "validation", descent)
        flight = fly_landing(compiled, scenario.x0, controller, guidance, stops, gprv.state_names, wind=scenario.wind)
        assert flight.landed, flight.status
        assert flight.miss < limit, (descent, flight.to_record())
        assert set(np.unique(flight.phase)) >= {PH_FINAL, PH_FLARE}
        h = np.linalg.norm(flight.x[:, :3], axis=1) - radius
        assert abs(h[-1]) < 1e-6 and np.all(flight.u[flight.phase == PH_FLARE] >= controller.u_trim.min() - 1e-12)
        assert 0.0 <= flight.saturation_fraction < 0.5


def test_the_baselines_flown_once_stand_in_for_a_cells_own_and_only_for_its_setup(gprv, tmp_path) -> None:
    """control-baselines' files give back exactly the flights that control-landings would fly itself (same records
    but the wall time, same tracks), and are refused, in one line naming the file and what differs, for another
    seed, trim or guidance, or another trim LQR gain."""
    import json

    from lpvkit.cli import main
    from lpvkit.control.landings import BASELINES, LandingSetup, fly_baselines, load_baselines

    section = {"validation_descents": 1, "start_altitude": 300.0, "max_duration": 600.0}
    guidance = {"home_radius": 300.0, "final_altitude": 100.0}
    output = tmp_path / "baselines.json"
    assert main(["control-baselines", "--settings", json.dumps(section), "--seed", "7", "--descents", "1",
                 "--guidance", json.dumps(guidance), "--trim-altitude", "200", "--trim-brake", "0.25",
                 "--output", str(output)]) == 0
    setup = LandingSetup.build(gprv, section, 7, 1, guidance, 200.0, 0.25, calm_only=False)
    K = np.load(tmp_path / "baselines.npz")["lqr_K"]
    point = setup.point
    K_here, _ = trim_lqr(*linearization(gprv, point.x, point.u), gprv.state_names, GPRV_INNER_LOOP)
    np.testing.assert_allclose(K, K_here, rtol=1e-9, atol=0.0)
    loaded, tracks, failures = load_baselines(output, setup, K_here, "a/minmax/n1")
    flown, flown_tracks, flown_failures = fly_baselines(setup, compile_nonlinear(gprv), K, "test")
    assert set(loaded) == set(BASELINES) and failures == flown_failures
    for name in BASELINES:
        for condition in ("calm", "wind"):
            (mine,), (theirs,) = loaded[name][condition], flown[name][condition]
            assert mine["landed"], (name, condition, mine["status"])
            mine.pop("wall_s"), theirs.pop("wall_s")
            assert mine == json.loads(json.dumps(theirs))
    assert tracks.keys() == flown_tracks.keys()
    for key, track in tracks.items():
        np.testing.assert_array_equal(track, flown_tracks[key])
    others = {"seed": LandingSetup.build(gprv, section, 8, 1, guidance, 200.0, 0.25, calm_only=False),
              "trim": LandingSetup.build(gprv, section, 7, 1, guidance, 200.0, 0.3, calm_only=False),
              "guidance": LandingSetup.build(gprv, section, 7, 1, {"home_radius": 250.0}, 200.0, 0.25, calm_only=False),
              "conditions": LandingSetup.build(gprv, section, 7, 1, guidance, 200.0, 0.25, calm_only=True)}
    for what, other in others.items():
        with pytest.raises(ValueError, match=f"{output}.*{what}.*a/minmax/n1") as error:
            load_baselines(output, other, K, "a/minmax/n1")
        assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="lqr_K"):
        load_baselines(output, setup, K * (1 + 1e-6), "a/minmax/n1")

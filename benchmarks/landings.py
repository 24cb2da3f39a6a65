"""Benchmark: the compiled guided closed loop (lpvkit.control.landing) beside a NumPy loop of the same law, and the
exact-model baselines' landings from the default config's validation starts.

    python benchmarks/landings.py                 # 4 validation starts, calm and in the §6 wind
    python benchmarks/landings.py --descents 2    # fewer

Speed: steps/s of the compiled 400 Hz loop (guidance, inner loop, RK4 on the nonlinear f; compilation
excluded) against a plain NumPy loop of the same law (gprv.f per RK4 stage) over the first 30 s of the first
start. Landings: the trim LQR (`lqr-trim`) and the LQR of the exact frozen A(θ), B_u(θ) recomputed every
second (`lqr-scheduled`), with the config's guidance, from each validation start of the config's descents.
These are the references the controllers synthesized on reduced models are measured against.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from lpvkit.configuration import load_config
from lpvkit.control.design import GPRV_INNER_LOOP, linearization, trim_lqr
from lpvkit.control.guidance import GuidanceConfig
from lpvkit.control.landing import Controller, fly_landing
from lpvkit.control.landings import ScheduledLQR, validation_scenarios
from lpvkit.evaluation.compiled import compile_nonlinear
from lpvkit.evaluation.flight import flight_stops
from lpvkit.systems import get_system
from lpvkit.systems.atmosphere import density
from lpvkit.systems.gprv import rotation_body_to_inertial_numeric, trim

ROOT = Path(__file__).resolve().parents[1]


def numpy_loop(system, controller: Controller, x0: np.ndarray, psi_ref: np.ndarray, dt: float, steps: int) -> float:
    """Wall time [s] of ``steps`` steps of the inner loop and RK4 in NumPy, calm air, the compiled run's ψ_ref."""
    radius = float(system.parameters["earth_radius"].value)
    index = [system.state_names.index(s) for s in controller.loop.states]
    heading = controller.loop.states.index("psi")
    x, integral, zero = x0.copy(), 0.0, np.zeros(3)
    start = time.perf_counter()
    for n in range(steps):
        h = np.linalg.norm(x[:3]) - radius
        air = x[6:9] - rotation_body_to_inertial_numeric(*x[3:6]).T @ zero
        speed = math.sqrt(density(controller.trim_altitude) / density(h))
        z = np.array([air[j - 6] - speed * controller.x_trim[j] if 6 <= j <= 8 else x[j] - controller.x_trim[j]
                      for j in index] + [integral])
        z[heading] = (x[5] - psi_ref[n] + np.pi) % (2 * np.pi) - np.pi
        command = controller.u_trim + controller.K @ z
        u = np.clip(command, 0.0, 1.0)
        if np.all(u == command):
            integral += z[heading] * dt
        k1 = system.f(x, u, zero)
        k2 = system.f(x + dt / 2 * k1, u, zero)
        k3 = system.f(x + dt / 2 * k2, u, zero)
        k4 = system.f(x + dt * k3, u, zero)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default=str(ROOT / "config" / "config.yaml"))
    parser.add_argument("--descents", type=int, default=4)
    args = parser.parse_args()
    config = load_config(args.config)
    system = get_system("gprv")
    control = config["control"]
    point = trim(system, control["trim_altitude"], delta=(control["trim_brake"],) * 2)
    A, B = linearization(system, point.x, point.u)
    K, _ = trim_lqr(A, B, system.state_names, GPRV_INNER_LOOP)
    trim_controller = Controller("lqr-trim", K, GPRV_INNER_LOOP, point.x, point.u, control["trim_altitude"],
                                 np.asarray(system.input_bounds, dtype=float))
    radius = float(system.parameters["earth_radius"].value)
    guidance = GuidanceConfig(**control["landing"]["guidance"]).vector(radius, point.glide_ratio, point.sink_rate,
                                                                       control["trim_altitude"])
    compiled, stops = compile_nonlinear(system), flight_stops(system)
    section = config["simulation"]
    calm = validation_scenarios(system, section, config["seed"], args.descents, False)
    fly_landing(compiled, calm[0].x0, trim_controller, guidance, stops, system.state_names)  # compiles (or loads the cache)
    first = min((fly_landing(compiled, calm[0].x0, trim_controller, guidance, stops, system.state_names) for _ in range(3)),
                key=lambda flight: flight.wall_s)
    steps = first.t.size - 1
    dt = calm[0].dt
    span = round(30.0 / dt)
    numpy_s = numpy_loop(system, trim_controller, calm[0].x0, first.psi_ref, dt, span)
    print(f"closed-loop flight {calm[0].name}, {first.t[-1]:.0f} s at {1 / dt:.0f} Hz ({steps:,} steps):")
    print(f"  compiled loop (numba)   {first.wall_s:8.3f} s   {steps / first.wall_s:>12,.0f} steps/s")
    print(f"  NumPy loop (first 30 s) {numpy_s:8.3f} s   {span / numpy_s:>12,.0f} steps/s   "
          f"(×{steps / first.wall_s / (span / numpy_s):,.0f} slower; the whole flight would take {steps * numpy_s / span:,.0f} s)")
    print(f"landings from {args.descents} validation starts of {args.config} (miss distance [m]):")
    for condition in ("calm", "wind"):
        starts = calm if condition == "calm" else validation_scenarios(system, section, config["seed"], args.descents, True)
        for name, schedule in (("lqr-trim", None), ("lqr-scheduled", ScheduledLQR(system, GPRV_INNER_LOOP, K))):
            controller = dataclasses.replace(trim_controller, name=name)
            begin = time.perf_counter()
            flights = [fly_landing(compiled, s.x0, controller, guidance, stops, system.state_names, wind=s.wind,
                                   schedule=schedule) for s in starts]
            misses = ", ".join(f"{f.miss:6.1f}" if f.landed else f"{f.status:>6}" for f in flights)
            print(f"  {condition:<5} {name:<14} {misses}   max {max(f.miss for f in flights):6.1f}   "
                  f"saturated {np.mean([f.saturation_fraction for f in flights]):.3f}   {time.perf_counter() - begin:5.1f} s")


if __name__ == "__main__":
    main()

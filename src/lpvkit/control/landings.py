"""``lpvkit control-landings``: a cell's controllers land the nonlinear GPRV, and its own reduced model, from every
validation descent's start.

For a cell with its controller (controller.npz from ``control-cell``): the validation descents' initial states
and winds (`lpvkit.simulation.scenarios.draw_scenario`, the same seeds as the data), flown to the landing
target by the guidance (`lpvkit.control.guidance`) with each controller in the compiled 400 Hz loop
(`lpvkit.control.landing`):

* ``lqr-trim``: the LTI LQR of the exact Jacobian at the braked trim (the baseline);
* ``lqr-scheduled``: the LQR of the exact frozen A(θ), B_u(θ) (the GPRV's "gravity-attitude" embedding, whose
  gravity runs through the attitude, so the inner-loop subsystem keeps it) at the current state, recomputed
  every second of flight: the exact-model gain-scheduled reference;
* each box's guaranteed-cost LPV gain, synthesized on the reduced model.

Calm air always; the §6 wind too unless ``--calm-only``. Each box's gain also flies the reduced model itself
(self-scheduled by its map, calm): the paper's claim that the open-loop deviation "will likely vanish in
closed-loop operation" is measured as the deviation between the nonlinear and the LPV closed-loop flights.
Writes landings.json (figures per flight and per controller), landings.npz (tracks at 1 Hz) and
landings.png (ground tracks and altitude) into the cell folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from lpvkit.cli_options import add_log_option
from lpvkit.control.cli import CONTROLLER_JSON, CONTROLLER_NPZ

LANDINGS_JSON, LANDINGS_NPZ, LANDINGS_STEM = "landings.json", "landings.npz", "landings"  # the figure: landings.png
TRACK_HZ = 1.0  # samples per second kept in landings.npz
SCHEDULED, TRIM = "lqr-scheduled", "lqr-trim"
SCHEDULE_ROUTE = "gravity-attitude"  # the embedding route whose frozen A(θ) keeps gravity in the inner loop
CONDITIONS = ("calm", "wind")


def validation_scenarios(system, section: dict, seed: int, descents: int, windy: bool) -> list:
    """The first ``descents`` validation scenarios of a simulation section (the data's seeds), in the §6 wind or calm.

    Parameters
    ----------
    system : System
        The GPRV.
    section : dict
        The config's simulation section.
    seed : int
        The master seed of the descents.
    descents : int
        How many validation starts.
    windy : bool
        Whether the scenarios fly in the §6 wind (simulation.wind with enabled set so) or calm.

    Returns
    -------
    list of Scenario
        Their starts x0, winds, dt and max_duration (`lpvkit.simulation.scenarios.draw_scenario`).
    """
    from lpvkit.simulation.config import SimulationConfig
    from lpvkit.simulation.scenarios import draw_scenario

    config = SimulationConfig.from_mapping(section)
    config = dataclasses.replace(config, wind=dataclasses.replace(config.wind, enabled=windy))
    return [draw_scenario(system, config, seed, "validation", k) for k in range(descents)]


class ScheduledLQR:
    """The exact-model gain schedule: K(x, u) the LQR of the frozen A(θ), B_u(θ) of the `SCHEDULE_ROUTE` embedding.

    Called as ``schedule(x, u)`` by `lpvkit.control.landing.fly_landing`; where the frozen model has no
    stabilizing LQR the last gain is returned again and ``failures`` counts it.

    Parameters
    ----------
    system : System
        The GPRV.
    loop : InnerLoop
        The controlled states, integrals and Bryson weights.
    K : ndarray, shape (n_u, n_z)
        The gain before the first solve (the trim LQR's).
    """

    def __init__(self, system: Any, loop: Any, K: np.ndarray):
        self.system, self.loop, self.K, self.failures = system, loop, K, 0
        self.embedding = system.embedding(route=SCHEDULE_ROUTE)
        self.Q, self.R = loop.weights()

    def __call__(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        from lpvkit.control.design import augment
        from lpvkit.control.lqr import lqr

        A, B, _ = self.embedding.matrices(x, u)
        try:
            self.K = lqr(*augment(A, B, self.system.state_names, self.loop), self.Q, self.R)[0]
        except ValueError:
            self.failures += 1
        return self.K


def track_deviation(nonlinear, lpv) -> dict[str, float | None]:
    """The horizontal-position deviation [m] between two closed-loop flights on their common time grid, and at touchdown."""
    rows = min(nonlinear.t.size, lpv.t.size) - 1
    gap = np.hypot(*(nonlinear.x[:rows, :2] - lpv.x[:rows, :2]).T)
    both = nonlinear.landed and lpv.landed
    return {"max_m": float(gap.max()) if rows > 0 else None,
            "final_m": float(gap[-1]) if rows > 0 else None,
            "touchdown_m": float(np.hypot(*(nonlinear.x[-1, :2] - lpv.x[-1, :2]))) if both else None}


def _aggregate(records: list[dict]) -> dict[str, Any]:
    misses = [r["miss_m"] for r in records if r["landed"]]
    return {"flights": len(records), "landed": sum(r["landed"] for r in records),
            "miss_max_m": max(misses) if len(misses) == len(records) and misses else None,
            "miss_mean_m": float(np.mean(misses)) if misses else None,
            "heading_rms_rad": float(np.mean([r["heading_rms_rad"] for r in records])),
            "saturation_fraction": float(np.mean([r["saturation_fraction"] for r in records]))}


def control_landings(args: argparse.Namespace) -> int:
    """Fly every controller of a cell from every validation start to the target; write the figures, tracks and plot."""
    from lpvkit.cells import CellKey
    from lpvkit.control.design import GPRV_INNER_LOOP
    from lpvkit.control.guidance import GuidanceConfig
    from lpvkit.control.landing import Controller, fly_landing
    from lpvkit.evaluation.compiled import compile_model, compile_nonlinear
    from lpvkit.evaluation.flight import flight_stops
    from lpvkit.io import json_argument, write_json, write_npz
    from lpvkit.plots.landings import landings_figure
    from lpvkit.plots.style import save_figure
    from lpvkit.progress import Progress
    from lpvkit.reduction import load_model
    from lpvkit.regions.scheduling import box_key
    from lpvkit.systems import get_system
    from lpvkit.systems.gprv import trim

    folder = Path(args.cell)
    key = CellKey.from_folder(folder)
    if not (folder / CONTROLLER_NPZ).is_file():
        raise FileNotFoundError(f"no {CONTROLLER_NPZ} in {folder}: run snakemake --cores 2 {folder / CONTROLLER_JSON} first")
    summary = json.loads((folder / CONTROLLER_JSON).read_text())
    model = load_model(folder)
    system = get_system(model.system_name)
    loop = GPRV_INNER_LOOP
    section = json_argument(args.settings, "--settings") or {}
    guidance_settings = GuidanceConfig(**(json_argument(args.guidance, "--guidance") or {}))
    altitude, brake = summary["trim"]["altitude_m"], summary["trim"]["brake"]
    point = trim(system, altitude, delta=(brake, brake))
    radius = float(system.parameters["earth_radius"].value)
    guidance = guidance_settings.vector(radius, point.glide_ratio, point.sink_rate, altitude)
    limits = np.asarray(system.input_bounds, dtype=float)
    with np.load(folder / CONTROLLER_NPZ) as arrays:
        gains = {TRIM: arrays["lqr_K"]}
        gains.update({box: arrays[f"{box_key(box)}.K"] for box in summary["boxes"] if f"{box_key(box)}.K" in arrays.files})
    controllers = {name: Controller(name, K, loop, point.x, point.u, altitude, limits) for name, K in gains.items()}
    controllers[SCHEDULED] = dataclasses.replace(controllers[TRIM], name=SCHEDULED)
    scheduled_gain = ScheduledLQR(system, loop, gains[TRIM])
    stops = flight_stops(system)
    nonlinear = compile_nonlinear(system)
    reduced = compile_model(model)
    conditions = CONDITIONS[:1] if args.calm_only else CONDITIONS
    starts = {c: validation_scenarios(system, section, args.seed, args.descents, c == "wind") for c in conditions}
    dt = starts["calm"][0].dt
    options = {"dt": dt, "max_seconds": float(starts["calm"][0].max_duration)}
    flights: dict[str, dict[str, list[dict]]] = {name: {c: [] for c in conditions} for name in controllers}
    lpv: dict[str, list[dict]] = {box: [] for box in gains if box != TRIM}
    tracks: dict[str, np.ndarray] = {}
    every = max(1, round(1.0 / (TRACK_HZ * dt)))
    start = time.perf_counter()
    landings = sum(len(starts[c]) for c in conditions) * len(controllers) + len(starts["calm"]) * len(lpv)
    progress = Progress(f"control_landings {key.name}", landings, "landings", args.terminal)
    flown = 0
    for condition in conditions:
        for k, scenario in enumerate(starts[condition]):
            for name, controller in controllers.items():
                schedule = scheduled_gain if name == SCHEDULED else None
                flight = fly_landing(nonlinear, scenario.x0, controller, guidance, stops, system.state_names,
                                     wind=scenario.wind, schedule=schedule, **options)
                record = {"descent": scenario.name, **flight.to_record()}
                flights[name][condition].append(record)
                tracks[f"{condition}.{k}.{name}"] = np.column_stack([flight.t, flight.x[:, :3]])[::every]
                if condition == "calm" and name in lpv:
                    on_model = fly_landing(reduced, scenario.x0, controller, guidance, stops, system.state_names, **options)
                    lpv[name].append({"descent": scenario.name, **on_model.to_record(),
                                      "deviation": track_deviation(flight, on_model)})
                    tracks[f"lpv.{k}.{name}"] = np.column_stack([on_model.t, on_model.x[:, :3]])[::every]
                miss = "diverged" if not flight.landed else f"miss {flight.miss:.1f} m"
                print(f"{key.name} {condition} {scenario.name} {name}: {flight.status}, {miss}, "
                      f"{flight.t[-1]:.0f} s of flight in {flight.wall_s:.1f} s", flush=True)
                flown += 2 if condition == "calm" and name in lpv else 1  # on the nonlinear GPRV, and on the LPV model
                progress.update(flown, f"{condition} {scenario.name} {name}")
    reference = {c: [r["miss_m"] for r in flights[SCHEDULED][c]] for c in conditions}
    controllers_out = {}
    for name in controllers:
        controllers_out[name] = {}
        for c in conditions:
            figures = _aggregate(flights[name][c])
            ratios = [r["miss_m"] / ref for r, ref in zip(flights[name][c], reference[c])
                      if r["landed"] and ref is not None and ref > 0]
            figures["miss_over_scheduled_max"] = max(ratios) if len(ratios) == len(flights[name][c]) else None
            controllers_out[name][c] = figures
    lpv_out = {box: {**_aggregate(records),
                     "deviation_max_m": max((r["deviation"]["max_m"] or np.inf) for r in records) if records else None,
                     "touchdown_deviation_max_m": max((r["deviation"]["touchdown_m"] or np.inf) for r in records)
                     if records else None}
               for box, records in lpv.items()}
    result = {"cell": key.name, "trim": summary["trim"], "guidance": dataclasses.asdict(guidance_settings),
              "descents": args.descents, "conditions": list(conditions), "dt": dt,
              "controllers": controllers_out, "lpv_model": lpv_out, "flights": flights, "lpv_flights": lpv,
              "scheduled_gain_failures": scheduled_gain.failures,
              "seconds": time.perf_counter() - start}
    write_npz(folder / LANDINGS_NPZ, radius=np.float64(radius), target=np.asarray(guidance_settings.target), **tracks)
    save_figure(landings_figure(tracks, radius, guidance_settings.target, title=key.name), folder / LANDINGS_STEM, ("png",))
    write_json(Path(args.output), result)  # last: its presence marks the others complete
    return 0


def register(subparsers) -> None:
    """Add ``control-landings`` to the lpvkit command line."""
    parser = subparsers.add_parser("control-landings",
                                   help="land the nonlinear GPRV and the cell's LPV model with the cell's controllers")
    parser.add_argument("--cell", required=True, help="cell folder with its controller, e.g. results/sweep/pca/minmax/n3")
    parser.add_argument("--settings", required=True, help="the simulation section (JSON file or inline): starts and winds")
    parser.add_argument("--seed", type=int, required=True, help="the master seed of the descents")
    parser.add_argument("--descents", type=int, required=True, help="validation descents to start from (their dt and "
                        "max_duration are the settings')")
    parser.add_argument("--guidance", help="guidance settings (JSON file or inline; lpvkit.control.guidance.GuidanceConfig)")
    parser.add_argument("--calm-only", action="store_true", help="skip the flights in the §6 wind")
    parser.add_argument("--output", required=True, help="the cell's landings.json (landings.npz, .png beside it)")
    add_log_option(parser)
    parser.set_defaults(handler=control_landings)

"""``lpvkit control-landings``: a cell's controllers land the nonlinear GPRV, and its own reduced model, from every
validation descent's start; ``lpvkit control-baselines``: the exact-model baselines, flown once for every cell.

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

The two baselines depend on the trim, the starts and the guidance, not on the cell: ``control-baselines``
flies them once (baselines.json, baselines.npz: their records, tracks and the trim LQR gain), and
``control-landings --baselines`` takes them from there after checking that they were flown with the cell's
trim, gain, seed, starts and guidance; without ``--baselines`` it flies them itself.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lpvkit.cli_options import add_log_option
from lpvkit.control.cli import CONTROLLER_JSON, CONTROLLER_NPZ

LANDINGS_JSON, LANDINGS_NPZ, LANDINGS_STEM = "landings.json", "landings.npz", "landings"  # the figure: landings.png
TRACK_HZ = 1.0  # samples per second kept in landings.npz
SCHEDULED, TRIM = "lqr-scheduled", "lqr-trim"
BASELINES = (TRIM, SCHEDULED)  # the exact-model baselines (control-baselines), flown beside every cell's box gains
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


@dataclass(frozen=True)
class LandingSetup:
    """What every landing from the validation starts shares: the braked trim, the guidance, the starts, the stops.

    Built by `LandingSetup.build`; `identity` is what a baselines file must have been flown with to stand in
    for a cell's own baseline flights.

    Attributes
    ----------
    system, loop : System, InnerLoop
        The GPRV and its inner loop.
    point : Trim
        The braked trim (`lpvkit.systems.gprv.trim`) at ``altitude`` [m] and symmetric ``brake`` [1].
    altitude, brake : float
        The trim's altitude [m] and brake deflection [1].
    guidance_settings, guidance : GuidanceConfig, ndarray
        The guidance's settings and its parameter vector for the loop.
    radius : float
        The Earth's radius [m].
    limits : ndarray, shape (n_u, 2)
        The brakes' range.
    seed : int
        The master seed of the descents.
    starts : dict
        Per condition flown (of `CONDITIONS`), the validation scenarios.
    stops : FlightStops
        The state limits and touchdown radius.
    dt, max_seconds : float
        The loop's step and the longest flight [s].
    """

    system: Any
    loop: Any
    point: Any
    altitude: float
    brake: float
    guidance_settings: Any
    guidance: np.ndarray
    radius: float
    limits: np.ndarray
    seed: int
    starts: dict[str, list]
    stops: Any
    dt: float
    max_seconds: float

    @classmethod
    def build(cls, system: Any, section: dict, seed: int, descents: int, guidance: dict | None, altitude: float,
              brake: float, calm_only: bool) -> LandingSetup:
        """The setup of the system's inner loop about its braked trim at (altitude [m], symmetric brake).

        Parameters
        ----------
        system : System
            The GPRV.
        section : dict
            The config's simulation section (starts and winds).
        seed : int
            The master seed of the descents.
        descents : int
            How many validation starts.
        guidance : dict or None
            Landing guidance settings (`lpvkit.control.guidance.GuidanceConfig`); None: its defaults.
        altitude : float
            The trim's altitude [m].
        brake : float
            The trim's symmetric brake deflection [1].
        calm_only : bool
            Fly calm air only (else calm and the §6 wind, `CONDITIONS`).

        Returns
        -------
        LandingSetup
        """
        from lpvkit.control.cli import inner_loop_of
        from lpvkit.control.guidance import GuidanceConfig
        from lpvkit.evaluation.flight import flight_stops

        loop, trim = inner_loop_of(system)
        settings = GuidanceConfig(**(guidance or {}))
        point = trim(system, altitude, delta=(brake, brake))
        radius = float(system.parameters["earth_radius"].value)
        conditions = CONDITIONS[:1] if calm_only else CONDITIONS
        starts = {c: validation_scenarios(system, section, seed, descents, c == "wind") for c in conditions}
        return cls(system, loop, point, float(altitude), float(brake), settings,
                   settings.vector(radius, point.glide_ratio, point.sink_rate, altitude), radius,
                   np.asarray(system.input_bounds, dtype=float), int(seed), starts, flight_stops(system),
                   float(starts["calm"][0].dt), float(starts["calm"][0].max_duration))

    @property
    def conditions(self) -> tuple[str, ...]:
        """The conditions flown, of `CONDITIONS`."""
        return tuple(self.starts)

    @property
    def flights_per_gain(self) -> int:
        """The landings one gain flies: every start of every condition."""
        return sum(len(scenarios) for scenarios in self.starts.values())

    @property
    def track_stride(self) -> int:
        """The loop steps between two rows of a track at `TRACK_HZ`."""
        return max(1, round(1.0 / (TRACK_HZ * self.dt)))

    def identity(self) -> dict[str, Any]:
        """JSON-ready: the trim, seed, starts, conditions and guidance the flights were made with."""
        return json.loads(json.dumps({
            "trim": {"altitude_m": self.altitude, "brake": self.brake}, "seed": self.seed,
            "descents": len(self.starts["calm"]), "conditions": list(self.conditions),
            "guidance": dataclasses.asdict(self.guidance_settings), "dt": self.dt, "max_seconds": self.max_seconds}))

    def controller(self, name: str, K: np.ndarray) -> Any:
        """The `lpvkit.control.landing.Controller` of gain K about the setup's trim."""
        from lpvkit.control.landing import Controller

        return Controller(name, K, self.loop, self.point.x, self.point.u, self.altitude, self.limits)

    def fly(self, compiled: Any, scenario: Any, controller: Any, *, wind: bool = True, schedule: Any = None) -> Any:
        """Land ``compiled`` from a scenario's start (in its wind unless ``wind`` is False); the `Landing`."""
        from lpvkit.control.landing import fly_landing

        return fly_landing(compiled, scenario.x0, controller, self.guidance, self.stops, self.system.state_names,
                           wind=scenario.wind if wind else None, schedule=schedule, dt=self.dt,
                           max_seconds=self.max_seconds)

    def track(self, flight: Any) -> np.ndarray:
        """A flight's [t, x, y, z] rows at `TRACK_HZ`."""
        return np.column_stack([flight.t, flight.x[:, :3]])[::self.track_stride]


def _report(label: str, condition: str, scenario: Any, name: str, flight: Any) -> None:
    miss = "diverged" if not flight.landed else f"miss {flight.miss:.1f} m"
    print(f"{label} {condition} {scenario.name} {name}: {flight.status}, {miss}, "
          f"{flight.t[-1]:.0f} s of flight in {flight.wall_s:.1f} s", flush=True)


def fly_baselines(setup: LandingSetup, nonlinear: Any, K_trim: np.ndarray, label: str, progress: Any = None,
                  ) -> tuple[dict[str, dict[str, list[dict]]], dict[str, np.ndarray], int]:
    """Land the nonlinear GPRV with the two exact-model baselines (`BASELINES`) from every start of the setup.

    Parameters
    ----------
    setup : LandingSetup
        The trim, guidance and starts.
    nonlinear : CompiledDerivative
        The nonlinear model, compiled.
    K_trim : ndarray
        The LQR gain of the exact Jacobian at the trim (`lpvkit.control.design.trim_lqr`); the scheduled
        LQR starts from it.
    label : str
        Prefix of the line printed per flight.
    progress : Progress or None
        Advanced by one per flight.

    Returns
    -------
    flights : dict
        Per baseline and condition, each flight's record (`Landing.to_record` and its descent).
    tracks : dict
        ``"{condition}.{k}.{name}"``: the flight's [t, x, y, z] at `TRACK_HZ`.
    failures : int
        How often the frozen model had no stabilizing LQR along the scheduled flights (the last gain kept).
    """
    controllers = {name: setup.controller(name, K_trim) for name in BASELINES}
    scheduled_gain = ScheduledLQR(setup.system, setup.loop, K_trim)
    flights: dict[str, dict[str, list[dict]]] = {name: {c: [] for c in setup.conditions} for name in controllers}
    tracks: dict[str, np.ndarray] = {}
    for condition in setup.conditions:
        for k, scenario in enumerate(setup.starts[condition]):
            for name, controller in controllers.items():
                flight = setup.fly(nonlinear, scenario, controller, schedule=scheduled_gain if name == SCHEDULED else None)
                flights[name][condition].append({"descent": scenario.name, **flight.to_record()})
                tracks[f"{condition}.{k}.{name}"] = setup.track(flight)
                _report(label, condition, scenario, name, flight)
                if progress is not None:
                    progress.advance(1, f"{condition} {scenario.name} {name}")
    return flights, tracks, scheduled_gain.failures


def load_baselines(path: Path, setup: LandingSetup, K_trim: np.ndarray, cell: str,
                   ) -> tuple[dict[str, dict[str, list[dict]]], dict[str, np.ndarray], int]:
    """The baselines' flights, tracks and failures from ``control-baselines``' files, checked to be this setup's.

    Raises a one-line ValueError naming the file and what differs (trim, seed, starts, guidance, or the trim
    LQR gain beyond 1e-9 relative) when they were flown for another setup.
    """
    record = json.loads(Path(path).read_text())
    wanted = setup.identity()
    differ = [key for key in wanted if record.get(key) != wanted[key]]
    with np.load(Path(path).with_suffix(".npz")) as arrays:
        tracks = {key: arrays[key] for key in arrays.files if key != "lqr_K"}
        if not differ and not np.allclose(arrays["lqr_K"], K_trim, rtol=1e-9, atol=0.0):
            differ = ["lqr_K"]
    if differ:
        raise ValueError(f"{path} was flown with other {', '.join(differ)} than {cell}'s landings ask "
                         f"({', '.join(f'{k}={wanted[k]}' for k in differ if k in wanted)}): rerun it, "
                         f"snakemake --cores 2 --forcerun control_baselines")
    return record["flights"], tracks, int(record["scheduled_gain_failures"])


def control_baselines(args: argparse.Namespace) -> int:
    """Fly the exact-model baselines from every validation start; write baselines.json and baselines.npz."""
    from lpvkit.control.design import trim_lqr_at
    from lpvkit.evaluation.compiled import compile_nonlinear
    from lpvkit.io import json_argument, write_json, write_npz
    from lpvkit.progress import Progress
    from lpvkit.systems import get_system

    system = get_system(args.system)
    setup = LandingSetup.build(system, json_argument(args.settings, "--settings") or {}, args.seed, args.descents,
                               json_argument(args.guidance, "--guidance"), args.trim_altitude, args.trim_brake,
                               args.calm_only)
    K_trim, _ = trim_lqr_at(system, setup.point, setup.loop)
    start = time.perf_counter()
    progress = Progress("control_baselines", len(BASELINES) * setup.flights_per_gain, "landings", args.terminal)
    flights, tracks, failures = fly_baselines(setup, compile_nonlinear(system), K_trim, "baselines", progress)
    output = Path(args.output)
    write_npz(output.with_suffix(".npz"), lqr_K=K_trim, **tracks)
    write_json(output, {**setup.identity(), "controllers": list(BASELINES), "flights": flights,
                        "scheduled_gain_failures": failures, "seconds": time.perf_counter() - start})  # last
    return 0


def control_landings(args: argparse.Namespace) -> int:
    """Fly every controller of a cell from every validation start to the target; write the figures, tracks and plot."""
    from lpvkit.cells import CellKey
    from lpvkit.evaluation.compiled import compile_model, compile_nonlinear
    from lpvkit.io import json_argument, write_json, write_npz
    from lpvkit.plots.landings import landings_figure
    from lpvkit.plots.style import save_figure
    from lpvkit.progress import Progress
    from lpvkit.reduction import load_model
    from lpvkit.regions.scheduling import box_key
    from lpvkit.systems import get_system

    folder = Path(args.cell)
    key = CellKey.from_folder(folder)
    if not (folder / CONTROLLER_NPZ).is_file():
        raise FileNotFoundError(f"no {CONTROLLER_NPZ} in {folder}: run snakemake --cores 2 {folder / CONTROLLER_JSON} first")
    summary = json.loads((folder / CONTROLLER_JSON).read_text())
    model = load_model(folder)
    system = get_system(model.system_name)
    setup = LandingSetup.build(system, json_argument(args.settings, "--settings") or {}, args.seed, args.descents,
                               json_argument(args.guidance, "--guidance"), summary["trim"]["altitude_m"],
                               summary["trim"]["brake"], args.calm_only)
    with np.load(folder / CONTROLLER_NPZ) as arrays:
        K_trim = arrays["lqr_K"]
        gains = {box: arrays[f"{box_key(box)}.K"] for box in summary["boxes"] if f"{box_key(box)}.K" in arrays.files}
    conditions, starts = setup.conditions, setup.starts
    # every gain flies the nonlinear GPRV from each start, and its own LPV model from each calm start
    landings = (setup.flights_per_gain + len(starts["calm"])) * len(gains)
    if args.baselines is None:
        landings += len(BASELINES) * setup.flights_per_gain
    nonlinear = compile_nonlinear(system) if gains or args.baselines is None else None
    reduced = compile_model(model) if gains else None
    progress = Progress(f"control_landings {key.name}", landings, "landings", args.terminal)
    start = time.perf_counter()
    if args.baselines is None:
        baselines = fly_baselines(setup, nonlinear, K_trim, key.name, progress)
    else:
        baselines = load_baselines(Path(args.baselines), setup, K_trim, key.name)
    baseline_flights, tracks, failures = baselines
    flights: dict[str, dict[str, list[dict]]] = {box: {c: [] for c in conditions} for box in gains}
    lpv: dict[str, list[dict]] = {box: [] for box in gains}
    for condition in conditions:
        for k, scenario in enumerate(starts[condition]):
            for name, K in gains.items():
                controller = setup.controller(name, K)
                flight = setup.fly(nonlinear, scenario, controller)
                flights[name][condition].append({"descent": scenario.name, **flight.to_record()})
                tracks[f"{condition}.{k}.{name}"] = setup.track(flight)
                if condition == "calm":
                    on_model = setup.fly(reduced, scenario, controller, wind=False)
                    lpv[name].append({"descent": scenario.name, **on_model.to_record(),
                                      "deviation": track_deviation(flight, on_model)})
                    tracks[f"lpv.{k}.{name}"] = setup.track(on_model)
                _report(key.name, condition, scenario, name, flight)
                # on the nonlinear GPRV, and in calm air on the LPV model too
                progress.advance(2 if condition == "calm" else 1, f"{condition} {scenario.name} {name}")
    flights = {TRIM: baseline_flights[TRIM], **flights, SCHEDULED: baseline_flights[SCHEDULED]}
    reference = {c: [r["miss_m"] for r in flights[SCHEDULED][c]] for c in conditions}
    controllers_out = {}
    for name in flights:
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
    target = setup.guidance_settings.target
    result = {"cell": key.name, "trim": summary["trim"], "guidance": dataclasses.asdict(setup.guidance_settings),
              "descents": args.descents, "conditions": list(conditions), "dt": setup.dt,
              "baselines": "flown here" if args.baselines is None else str(args.baselines),
              "controllers": controllers_out, "lpv_model": lpv_out, "flights": flights, "lpv_flights": lpv,
              "scheduled_gain_failures": failures, "seconds": time.perf_counter() - start}
    write_npz(folder / LANDINGS_NPZ, radius=np.float64(setup.radius), target=np.asarray(target), **tracks)
    save_figure(landings_figure(tracks, setup.radius, target, title=key.name), folder / LANDINGS_STEM, ("png",))
    write_json(Path(args.output), result)  # last: its presence marks the others complete
    return 0


def _add_landing_options(parser) -> None:
    parser.add_argument("--settings", required=True, help="the simulation section (JSON file or inline): starts and winds")
    parser.add_argument("--seed", type=int, required=True, help="the master seed of the descents")
    parser.add_argument("--descents", type=int, required=True, help="validation descents to start from (their dt and "
                        "max_duration are the settings')")
    parser.add_argument("--guidance", help="guidance settings (JSON file or inline; lpvkit.control.guidance.GuidanceConfig)")
    parser.add_argument("--calm-only", action="store_true", help="skip the flights in the §6 wind")
    add_log_option(parser)


def register(subparsers) -> None:
    """Add ``control-landings`` and ``control-baselines`` to the lpvkit command line."""
    parser = subparsers.add_parser("control-landings",
                                   help="land the nonlinear GPRV and the cell's LPV model with the cell's controllers")
    parser.add_argument("--cell", required=True, help="cell folder with its controller, e.g. results/sweep/pca/minmax/n3")
    parser.add_argument("--baselines", help="the baselines' landings (control-baselines' baselines.json, its .npz beside "
                        "it), flown with the cell's trim and these settings; default: fly them here")
    parser.add_argument("--output", required=True, help="the cell's landings.json (landings.npz, .png beside it)")
    _add_landing_options(parser)
    parser.set_defaults(handler=control_landings)
    parser = subparsers.add_parser("control-baselines",
                                   help="land the nonlinear GPRV with the exact-model baselines (trim and scheduled LQR)")
    parser.add_argument("--system", default="gprv", help="the system (its inner loop and braked trim)")
    parser.add_argument("--trim-altitude", type=float, required=True, help="altitude of the braked trim [m]")
    parser.add_argument("--trim-brake", type=float, required=True, help="symmetric brake of the trim [1]")
    parser.add_argument("--output", required=True, help="baselines.json (baselines.npz beside it)")
    _add_landing_options(parser)
    parser.set_defaults(handler=control_baselines)

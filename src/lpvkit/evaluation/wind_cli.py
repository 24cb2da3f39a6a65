"""``lpvkit wind-reference``, ``wind-cell`` and ``wind-study``: the wind study's stages (`lpvkit.evaluation.wind_study`).

wind-reference flies the nonlinear model through one windy validation descent (its brakes and wind held
over each RK4 step); wind-cell fits one formulation with one method (PCA family, or a DNN trained at every
n in one stack with train-dnn's options) and normalization at every n (or the unreduced exact-w0 row),
measures it, flies it against those references and, with --closed-loop-settings, lands it under the trim
LQR in wind and calm (`lpvkit.evaluation.wind_closed_loop`); wind-study gathers the cells into study.json,
study.csv and the figure.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

from lpvkit.cells import methods
from lpvkit.cli_options import add_embedding_options
from lpvkit.evaluation.wind_closed_loop import CONDITIONS
from lpvkit.evaluation.wind_formulations import DESCRIPTIONS, EXACT
from lpvkit.reduction import NORMALIZATION_KINDS
from lpvkit.reduction.dnn.cli import add_training_options, parse_settings

TABLE_FIELDS = ("formulation", "method", "normalization", "n", "rms_e_xdot_per_sample_calm", "rms_e_xdot_per_sample_windy",
                "max_e_xdot_per_sample_windy", "rms_e_pi_windy_per_sample", "flights", "flights_landed", "flights_diverged",
                "survival_min_s", "touchdown_distance_max_m",
                *(f"closed_loop_{condition}_{key}" for condition in CONDITIONS
                  for key in ("flights", "landed", "miss_max_m", "deviation_max_m", "touchdown_deviation_max_m")))


def table_text(rows: list[dict]) -> str:
    """The study's rows as CSV text, the fields of `TABLE_FIELDS` (empty where a row has none)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=TABLE_FIELDS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row.get(k) is None else row.get(k, "")) for k in TABLE_FIELDS})
    return buffer.getvalue()


def wind_reference(args: argparse.Namespace) -> int:
    """Fly the nonlinear model through a windy descent; write the reference flight."""
    from lpvkit.evaluation.compiled import compile_nonlinear
    from lpvkit.evaluation.flight import flight_stops, fly, save_reference
    from lpvkit.evaluation.wind_study import windy_flight_inputs
    from lpvkit.systems import get_system
    from lpvkit.systems.wind_input import wind_as_input

    system = get_system(args.system)
    inputs = windy_flight_inputs(args.shard, system, args.overrun)
    stops = flight_stops(system)
    flight = fly(compile_nonlinear(wind_as_input(system)), inputs, stops)
    save_reference(args.output, flight, inputs, stops.radius)
    print(f"{inputs.source} in wind: {flight.status} after {flight.t[-1]:.1f} s ({flight.steps_per_s:,.0f} steps/s) -> {args.output}")
    return 0


def wind_cell(args: argparse.Namespace) -> int:
    """Fit, measure and fly one formulation × method × normalization at every n; write its rows."""
    from lpvkit.data.pi import read_pi
    from lpvkit.evaluation.flight import load_reference
    from lpvkit.evaluation.wind_study import DNNSettings, exact_row, formulation_rows, study_data
    from lpvkit.io import write_json
    from lpvkit.systems import get_system

    unknown = [n for n in args.flight_n if n not in args.n]
    if unknown:
        raise ValueError(f"--flight-n {unknown} not in --n {args.n}: a flown n is measured too")
    system = get_system(args.system)
    names = system.embedding(args.route).names
    tables = [read_pi(path, system, names) for path in (args.pi_train, args.pi_validation, args.pi_wind_train, args.pi_wind_validation)]
    data = study_data(system, *tables, route=args.route)
    references = [(flight, inputs) for flight, inputs in map(load_reference, args.references)]
    closed_loop = None
    if args.closed_loop_settings:
        from lpvkit.evaluation.wind_closed_loop import closed_loop_setup
        from lpvkit.io import json_argument

        closed_loop = closed_loop_setup(system, json_argument(args.closed_loop_settings, "--closed-loop-settings"), args.seed,
                                        len(args.references), json_argument(args.guidance, "--guidance"), args.trim_altitude,
                                        args.trim_brake)
    if args.formulation == EXACT:
        rows = [exact_row(data, references, closed_loop)]
    else:
        if args.method is None:
            raise ValueError(f"--method is required for the {args.formulation} formulation")
        dnn = DNNSettings(args.protocol, parse_settings(args.set or []), args.seed, args.max_rows, args.threads, args.device, args.workers)
        rows = formulation_rows(data, args.formulation, args.method, args.normalization, args.n, args.flight_n, references, dnn=dnn,
                                closed_loop=closed_loop)
    record = {"formulation": args.formulation, "data": data.summary(), "rows": rows}
    if closed_loop is not None:
        record["closed_loop"] = closed_loop.summary()
    write_json(args.output, record)
    print(f"wind cell {args.formulation} {args.method or ''}/{args.normalization}: {len(rows)} rows -> {args.output}")
    return 0


def wind_study(args: argparse.Namespace) -> int:
    """Gather the cells' rows into study.json, study.csv and the figure."""
    from lpvkit.io import atomic_write, read_json, write_json
    from lpvkit.plots.style import save_figure
    from lpvkit.plots.wind import wind_figure

    cells = [read_json(path) for path in args.cells]
    rows = [row for cell in cells for row in cell["rows"]]
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    closed_loop = next((cell["closed_loop"] for cell in cells if "closed_loop" in cell), None)
    write_json(out / "study.json", {"formulations": DESCRIPTIONS, "data": cells[0]["data"], "closed_loop": closed_loop, "rows": rows})
    with atomic_write(out / "study.csv") as handle:
        handle.write(table_text(rows))
    save_figure(wind_figure(rows), out / "wind", args.formats)
    print(f"wind study: {len(rows)} rows of {len(cells)} cells -> {out}")
    return 0


def register(subparsers) -> None:
    """Add ``wind-reference``, ``wind-cell`` and ``wind-study`` to the lpvkit command line."""
    parser = subparsers.add_parser("wind-reference", help="fly the nonlinear model through a windy descent (brakes and wind replayed)")
    add_embedding_options(parser)
    parser.add_argument("--shard", required=True, help="a windy validation descent (Parquet)")
    parser.add_argument("--overrun", type=float, default=60.0, help="hold the last input this long after the replay [s]")
    parser.add_argument("--output", required=True, help="reference flight (.npz)")
    parser.set_defaults(handler=wind_reference)

    parser = subparsers.add_parser("wind-cell", help="one formulation of the wind study: fitted, measured and flown in wind")
    add_embedding_options(parser)
    parser.add_argument("--formulation", required=True, choices=tuple(DESCRIPTIONS))
    parser.add_argument("--method", choices=methods(), help="the reduction method, PCA family or DNN (not for exact-w0)")
    parser.add_argument("--normalization", default="minmax", choices=NORMALIZATION_KINDS)
    parser.add_argument("--n", nargs="+", type=int, default=[3, 5, 10], help="n_theta_hat of the rows")
    parser.add_argument("--flight-n", nargs="*", type=int, default=[3, 5, 10], help="n_theta_hat also flown in wind")
    parser.add_argument("--pi-train", required=True, help="calm training Π table")
    parser.add_argument("--pi-validation", required=True, help="calm validation Π table")
    parser.add_argument("--pi-wind-train", required=True, help="windy training Π table")
    parser.add_argument("--pi-wind-validation", required=True, help="windy validation Π table")
    parser.add_argument("--references", nargs="*", default=[], help="reference flights in wind (wind-reference), one per windy "
                        "validation descent, in order")
    parser.add_argument("--output", required=True, help="the cell's rows (JSON)")
    parser.add_argument("--closed-loop-settings", help="the simulation section (JSON file or inline): land the flown n (and the "
                        "nonlinear GPRV) under the trim LQR and the guidance from each validation start, in its wind and calm")
    parser.add_argument("--guidance", help="landing guidance settings (JSON file or inline; lpvkit.control.guidance.GuidanceConfig)")
    parser.add_argument("--trim-altitude", type=float, default=1000.0, help="the controller's braked trim altitude [m]")
    parser.add_argument("--trim-brake", type=float, default=0.25, help="the trim's symmetric brake deflection")
    add_training_options(parser)  # how a DNN method trains, as for train-dnn (its --seed also seeds the closed-loop starts)
    parser.set_defaults(handler=wind_cell)

    parser = subparsers.add_parser("wind-study", help="gather the wind study's cells: study.json, study.csv, figure")
    parser.add_argument("--cells", nargs="+", required=True, help="the cells' JSON files (wind-cell)")
    parser.add_argument("--formats", nargs="+", default=["png"], help="figure formats")
    parser.add_argument("--output", required=True, help="output folder (study.json, study.csv, wind.png)")
    parser.set_defaults(handler=wind_study)

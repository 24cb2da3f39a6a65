"""``lpvkit evaluate-cell``, ``fly-reference``, ``fly``, ``touchdown-budget``, ``summarize``, ``stage-times``, ``results-tables``.

Also runnable as ``python -m lpvkit.evaluation.cli COMMAND ...`` (what the Snakemake rules call, so
they work whether or not this stage is listed in lpvkit.cli.STAGE_MODULES).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from lpvkit.cli_options import add_config_option, add_log_option
from lpvkit.systems import REGISTRY, get_system


def _embedding_of(model):
    """The embedding a model was reduced from (the PCA map carries it; otherwise rebuilt by system and route)."""
    smap = model.scheduling_map
    if smap is not None and getattr(smap, "embedding", None) is not None:
        return smap.embedding
    return get_system(model.system_name).embedding(model.embedding_route or "physical")


def evaluate_cell(args: argparse.Namespace) -> int:
    """Write a cell's metrics.json: e_Π and e_ẋ (paper eqs. 13-14) on the validation Π table."""
    from lpvkit.data.pi import read_pi
    from lpvkit.cells import CellKey
    from lpvkit.reduction import load_model
    from lpvkit.evaluation.metrics import evaluate_model
    from lpvkit.io import write_json

    cell = Path(args.cell)
    key = CellKey.from_folder(cell)
    model = load_model(cell)
    if model.system_name is None:
        raise ValueError(f"{cell}/model.npz names no system: cannot rebuild the embedding it was reduced from")
    system = get_system(model.system_name)
    embedding = _embedding_of(model)
    table = read_pi(args.pi_validation, system).in_route(embedding, system)  # Γ of the model's route
    constant = np.hstack(embedding.constant_part()[:2])
    record = evaluate_model(model, table, system, constant, cell=key.name, method=key.method, normalization=key.normalization,
                            n=key.n, model_method=model.method, pi_validation=str(args.pi_validation))
    output = Path(args.output) if args.output else cell / "metrics.json"
    write_json(output, record)
    print(f"{key.name}: N = {record['n_samples']}, max e_Pi {record['max_e_pi']:.4g} ({record['argmax_e_pi']}), RMS e_Pi "
          f"{record['rms_e_pi']:.4g}, max e_xdot {record['max_e_xdot']:.4g} ({record['argmax_e_xdot']}), RMS e_xdot "
          f"{record['rms_e_xdot']:.4g}; {record['seconds']:.2f} s -> {output}")
    return 0


def fly_reference(args: argparse.Namespace) -> int:
    """Fly the nonlinear model with a validation descent's held inputs; write reference.npz and its summary JSON."""
    from lpvkit.evaluation.compiled import compile_nonlinear
    from lpvkit.evaluation.flight import flight_stops, fly, inputs_from_shard, save_reference
    from lpvkit.evaluation.flight_metrics import flight_summary
    from lpvkit.io import write_json

    system = get_system(args.system)
    inputs = inputs_from_shard(args.shard, system, args.duration, args.overrun)
    stops = flight_stops(system)
    flight = fly(compile_nonlinear(system), inputs, stops, f"nonlinear {inputs.source}", log=lambda s: print(s, flush=True))
    save_reference(args.output, flight, inputs, stops.radius)
    summary = {"source": inputs.source, "shard": str(args.shard), "dt": inputs.dt, "replayed_steps": inputs.replayed_steps,
               "replayed_s": inputs.replayed_steps * inputs.dt, "overrun_s": args.overrun, "duration_limit_s": args.duration,
               "wind": "the descent had wind; the flights replay its inputs at w = 0" if inputs.wind_ignored else "none (w = 0)",
               **flight_summary(flight, system, stops.radius)}
    write_json(args.summary or Path(args.output).with_suffix(".json"), summary)
    print(f"nonlinear {inputs.source}: {flight.status} at t = {flight.t[-1]:.2f} s, {flight.steps:,} steps in "
          f"{flight.wall_s:.2f} s ({flight.steps_per_s:,.0f} steps/s, compile/load {flight.compile_s:.2f} s)")
    return 0


def write_track(path: Path, reference, flight, inputs, system, record_hz: float) -> None:
    """flight.npz: the reduced flight's states and its position error against the reference, decimated to record_hz."""
    from lpvkit.evaluation.flight import decimation
    from lpvkit.evaluation.flight_metrics import position_error
    from lpvkit.io import write_npz

    rows = decimation(flight.t.size, inputs.dt, record_hz)
    t_error, error = position_error(reference, flight, system)
    keep = decimation(t_error.size, inputs.dt, record_hz)
    write_npz(path, t=flight.t[rows], x=flight.x[rows], error_t=t_error[keep], position_error=error[keep],
              status=np.str_(flight.status), source=np.str_(inputs.source))


def fly_cell(args: argparse.Namespace) -> int:
    """Fly a cell's reduced model self-scheduled with each reference's inputs; write flight.json and flight.npz.

    flight.json holds the first reference's comparison at its top level (the flight Fig. 4 and the summary
    show), "descents" with every reference's outcome, and the aggregates over them (`descents_record`); a
    landed descent also gets its first-order touchdown budget (`lpvkit.evaluation.touchdown_budget`).
    flight.npz holds the first reference's trajectory and position error.
    """
    from lpvkit.cells import CellKey
    from lpvkit.reduction import load_model
    from lpvkit.evaluation.compiled import check_against, compile_model
    from lpvkit.evaluation.flight import flight_stops, fly, load_reference
    from lpvkit.evaluation.flight_metrics import compare_flights, descent_outcome, descents_record, flight_summary, position_unit
    from lpvkit.evaluation.touchdown_budget import touchdown_budget
    from lpvkit.io import write_json
    from lpvkit.progress import Progress

    cell = Path(args.cell)
    key = CellKey.from_folder(cell)
    model = load_model(cell)
    system = get_system(model.system_name or args.system)
    stops, unit = flight_stops(system), position_unit(system)
    compiled = compile_model(model)
    record, outcomes = {}, []
    progress = Progress(f"fly_cell {key.name}", len(args.reference), "flights", args.terminal)
    for path in args.reference:
        reference, inputs = load_reference(path)
        if not record:  # the kernel against the model's NumPy derivative, once
            check_against(compiled, model, reference.x[:64:8], inputs.u[:64:8])
        flight = fly(compiled, inputs, stops, f"{key.name} {inputs.source}", log=lambda s: print(s, flush=True))
        comparison = compare_flights(reference, flight, system, stops.radius)
        outcomes.append(descent_outcome(inputs.source, comparison))
        if system.flight.touchdown and flight.landed and reference.landed:  # where its touchdown error comes from
            outcomes[-1].update(touchdown_budget(model, system, reference, inputs).outcome())
        if not record:  # the first reference: the top level of flight.json, and flight.npz
            record = {"cell": key.name, "method": key.method, "normalization": key.normalization, "n": key.n,
                      "source": inputs.source, "reference": str(path), "dt": inputs.dt,
                      "replayed_s": inputs.replayed_steps * inputs.dt, **comparison,
                      "flight": flight_summary(flight, system, stops.radius), "nonlinear": flight_summary(reference, system, stops.radius)}
            write_track(Path(args.output_npz) if args.output_npz else cell / "flight.npz", reference, flight, inputs, system,
                        args.record_hz)
        touchdown, shares = comparison.get("touchdown_distance_m"), outcomes[-1].get("touchdown_budget_m")
        largest = max(shares, key=shares.get) if shares else None
        print(f"{key.name} {inputs.source}: {flight.status} at t = {flight.t[-1]:.2f} s; max position error "
              f"{comparison[f'position_error_max_{unit}']:.4g} {unit} over {comparison['compared_until_s']:.1f} s"
              + (f", touchdown {touchdown:.4g} m apart" if touchdown is not None else "")
              + (f" (first order {outcomes[-1]['touchdown_first_order_m']:.4g} m, most from row {largest}: "
                 f"{shares[largest]:.3g} m)" if shares else "")
              + f"; {flight.steps:,} steps at {flight.steps_per_s:,.0f} steps/s", flush=True)
        progress.update(len(outcomes), f"{inputs.source}: {flight.status}")
    record.update(descents_record(outcomes))
    write_json(Path(args.output_json) if args.output_json else cell / "flight.json", record)
    worst = record.get("touchdown_distance_max_m")
    ended = (f"{record['descents_landed']} of {record['descents_flown']} descents landed" if "descents_landed" in record else
             f"{record['descents_flown'] - record['descents_diverged']} of {record['descents_flown']} flights ran to the end")
    print(f"{key.name}: {ended}; shortest flight {record['survival_min_s']:.1f} s"
          + (f", largest touchdown distance {worst:.4g} m" if worst is not None else ""))
    return 0


def budget_cell(args: argparse.Namespace) -> int:
    """Print a cell's first-order touchdown budget along each reference, beside its flown touchdown; optionally write JSON."""
    from lpvkit.cells import CellKey
    from lpvkit.evaluation.flight import load_reference
    from lpvkit.evaluation.touchdown_budget import touchdown_budget
    from lpvkit.io import read_optional_json, write_json
    from lpvkit.reduction import load_model

    cell = Path(args.cell)
    key = CellKey.from_folder(cell)
    model = load_model(cell)
    system = get_system(model.system_name or args.system)
    flown_file = cell / "flight.json"
    flown = {d["source"]: d for d in read_optional_json(flown_file).get("descents", [])}
    records = []
    for path in args.reference:
        reference, inputs = load_reference(path)
        result = touchdown_budget(model, system, reference, inputs, args.spacing)
        outcome = flown.get(inputs.source)
        if outcome is None:
            flew = f"not flown ({flown_file} has no {inputs.source})"
        elif outcome.get("landed") and outcome.get("touchdown_distance_m") is not None:
            flew = f"flown: {outcome['touchdown_distance_m']:.4g} m"
        else:
            flew = f"flown: {outcome.get('status', 'did not land')} at {outcome.get('end_s', float('nan')):.1f} s"
        print(f"{key.name} {inputs.source}: first-order touchdown shift {result.shift_m:.4g} m; {flew}")
        print(result.table(args.top), flush=True)
        records.append({"reference": str(path), "source": inputs.source, "flown": outcome, **result.record()})
    if args.output:
        write_json(Path(args.output), {"cell": key.name, "descents": records})
        print(f"-> {args.output}")
    return 0


def cell_folders(cells: Sequence[str], sweep: str | None) -> list[Path]:
    """The given cell folders, then every {method}/{norm}/n{n} folder under ``sweep``, each once."""
    folders = [Path(c) for c in cells]
    if sweep:
        folders += sorted(p for p in Path(sweep).glob("*/*/n*") if p.is_dir() and p.name[1:].isdigit())
    return list(dict.fromkeys(folders))


def summarize(args: argparse.Namespace) -> int:
    """Write summary.csv and summary.md over the given (or every found) cell folder."""
    from lpvkit.evaluation.summary import summary_rows, write_summary

    start = time.perf_counter()
    rows = summary_rows(cell_folders(args.cells, args.sweep))
    if not rows:
        raise ValueError("no cell folders found: give --cells or --sweep")
    write_summary(rows, args.csv, args.markdown)
    print(f"summary of {len(rows)} cells -> {args.csv}" + (f", {args.markdown}" if args.markdown else "")
          + f" ({time.perf_counter() - start:.2f} s)")
    return 0


def _in_results(given: str | None, config: Sequence[str], name: str) -> Path:
    """A folder given on the command line, else `name` under the results folder of the config (overlays `config`)."""
    from lpvkit.configuration import config_results

    return Path(given) if given else config_results(*config) / name


def stage_times(args: argparse.Namespace) -> int:
    """Print (and optionally write) the time and peak memory per workflow stage from the benchmark files."""
    from lpvkit.evaluation.stage_times import stage_table_markdown, stage_times as collect
    from lpvkit.io import atomic_write

    table = stage_table_markdown(collect(_in_results(args.benchmarks, args.config, "benchmarks")))
    print(table, end="")
    if args.markdown:
        with atomic_write(Path(args.markdown), "w") as handle:
            handle.write(table)
    return 0


def results_tables(args: argparse.Namespace) -> int:
    """Print (and optionally write) the tables of docs/results.md from the sweep's cell folders."""
    from lpvkit.evaluation.results_tables import results_tables as tables
    from lpvkit.evaluation.summary import summary_rows
    from lpvkit.io import atomic_write

    rows = summary_rows(cell_folders([], _in_results(args.sweep, args.config, "sweep")))
    if args.grid:
        from lpvkit.evaluation.results_tables import grid_table

        text = "".join(f"### {column}\n\n" + grid_table(rows, column, args.n) + "\n" for column in args.grid)
    else:
        text = tables(rows, args.n, args.regions_n)
    print(text, end="")
    if args.markdown:
        with atomic_write(Path(args.markdown), "w") as handle:
            handle.write(text)
    return 0


def register(subparsers) -> None:
    """Add ``evaluate-cell``, ``fly-reference``, ``fly``, ``touchdown-budget``, ``summarize``, ``stage-times``, ``results-tables``."""
    parser = subparsers.add_parser("evaluate-cell", help="error measures e_Pi, e_xdot (paper eqs. 13-14) of one sweep cell")
    parser.add_argument("--cell", required=True, help="cell folder results/sweep/{method}/{norm}/n{n}")
    parser.add_argument("--pi-validation", required=True, help="validation Π table (Parquet)")
    parser.add_argument("--output", help="metrics JSON (default: CELL/metrics.json)")
    parser.set_defaults(handler=evaluate_cell)

    parser = subparsers.add_parser("fly-reference", help="fly the nonlinear model with a validation descent's held inputs")
    parser.add_argument("--system", default="gprv", choices=sorted(REGISTRY))
    parser.add_argument("--shard", required=True, help="the validation descent's shard (Parquet)")
    parser.add_argument("--duration", type=float, default=None, help="replay only the first seconds [s] (default: all)")
    parser.add_argument("--overrun", type=float, default=60.0, help="hold the last input this long after the replay [s]")
    parser.add_argument("--output", required=True, help="reference flight (.npz, full rate, with the inputs)")
    parser.add_argument("--summary", help="summary JSON (default: OUTPUT with .json)")
    parser.set_defaults(handler=fly_reference)

    parser = subparsers.add_parser("fly", help="fly a cell's reduced model self-scheduled against the reference flights")
    parser.add_argument("--system", default="gprv", choices=sorted(REGISTRY), help="used when the model names no system")
    parser.add_argument("--cell", required=True, help="cell folder results/sweep/{method}/{norm}/n{n}")
    parser.add_argument("--reference", required=True, nargs="+",
                        help="reference flights from fly-reference (.npz); the first is the one flight.npz and Fig. 4 show")
    parser.add_argument("--record-hz", type=float, default=10.0, help="sample rate of the stored trajectory [Hz]")
    parser.add_argument("--output-json", help="flight metrics (default: CELL/flight.json)")
    parser.add_argument("--output-npz", help="decimated trajectory and position error (default: CELL/flight.npz)")
    add_log_option(parser)
    parser.set_defaults(handler=fly_cell)

    parser = subparsers.add_parser("touchdown-budget",
                                   help="which ẋ rows of a cell's model move its touchdown, in metres (first order, no flight)")
    parser.add_argument("--system", default="gprv", choices=sorted(REGISTRY), help="used when the model names no system")
    parser.add_argument("--cell", required=True, help="cell folder results/sweep/{method}/{norm}/n{n}")
    parser.add_argument("--reference", required=True, nargs="+", help="reference flights from fly-reference (.npz)")
    parser.add_argument("--spacing", type=float, default=1.0, help="checkpoint spacing along the reference [s]")
    parser.add_argument("--top", type=int, default=None, help="print only the largest TOP rows (default: all)")
    parser.add_argument("--output", help="also write the budgets to this JSON file")
    parser.set_defaults(handler=budget_cell)

    parser = subparsers.add_parser("summarize", help="summary table (CSV and markdown) of every sweep cell")
    parser.add_argument("--cells", nargs="*", default=[], help="cell folders")
    parser.add_argument("--sweep", help="also every cell folder {method}/{norm}/n{n} under this sweep folder")
    parser.add_argument("--csv", required=True, help="output CSV, e.g. results/summary.csv")
    parser.add_argument("--markdown", help="output markdown, e.g. results/summary.md")
    parser.set_defaults(handler=summarize)

    parser = subparsers.add_parser("stage-times", help="time and peak memory per workflow stage (Snakemake benchmark files)")
    add_config_option(parser, "whose benchmark folder to read")
    parser.add_argument("--benchmarks", default=None, help="the workflow's benchmark folder (default: the config's results/benchmarks)")
    parser.add_argument("--markdown", help="also write the table to this markdown file")
    parser.set_defaults(handler=stage_times)

    parser = subparsers.add_parser("results-tables", help="the results page's tables: rank, conservatism, errors at chosen n")
    add_config_option(parser, "whose sweep folder to read")
    parser.add_argument("--sweep", default=None, help="the sweep folder with the cell folders (default: the config's results/sweep)")
    parser.add_argument("--n", type=int, nargs="+", default=[1, 2, 3, 5, 10], help="n_θ̂ of the error table's rows")
    parser.add_argument("--regions-n", type=int, default=3, help="n_θ̂ of the conservatism table")
    parser.add_argument("--grid", nargs="+", metavar="COLUMN",
                        help="instead: each of these summary columns as a method × normalization by n grid (n from --n)")
    parser.add_argument("--markdown", help="also write the tables to this markdown file")
    parser.set_defaults(handler=results_tables)


def standalone(register_commands: Callable, argv: Sequence[str] | None, prog: str) -> int:
    """Parse and run one of ``register_commands``' commands, with lpvkit's error convention (exit 2 on bad input)."""
    from lpvkit.cli import run_command

    parser = argparse.ArgumentParser(prog=prog)
    register_commands(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    return run_command(parser.parse_args(argv), prog)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m lpvkit.evaluation.cli``."""
    return standalone(register, argv, "python -m lpvkit.evaluation.cli")


if __name__ == "__main__":
    sys.exit(main())

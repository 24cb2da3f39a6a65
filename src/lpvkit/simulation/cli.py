"""``lpvkit simulate`` (one descent → one shard) and ``lpvkit check-descents`` (per-descent report)."""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from lpvkit.cli_options import add_config_option
from lpvkit.configuration import load_config, results_folder
from lpvkit.io import atomic_write, json_argument
from lpvkit.simulation.config import SimulationConfig
from lpvkit.simulation.seeds import SPLITS

TRAJECTORY_KINDS = ("guided-descent", "excitation")
from lpvkit.systems import REGISTRY, get_system


def _simulation_settings(args: argparse.Namespace) -> tuple[dict, int, str]:
    config = load_config(*args.config) if args.config else {}
    section = dict(config.get("simulation", {}))
    section.update(json_argument(args.settings, "--settings") or {})
    seed = args.seed if args.seed is not None else config.get("seed")
    if seed is None:
        raise ValueError("give --seed or a --config with a seed")
    return section, int(seed), args.system or config.get("system", "gprv")


def simulate(args: argparse.Namespace) -> int:
    """Simulate one trajectory of the system's kind (a guided descent, an excitation) and write its shard."""
    section, seed, system_name = _simulation_settings(args)
    system = get_system(system_name)
    log = lambda line: print(line, flush=True)  # noqa: E731
    if system.trajectories == "guided-descent":
        from lpvkit.simulation.runner import run_descent

        run_descent(system, SimulationConfig.from_mapping(section), seed, args.split, args.descent, Path(args.output), log=log)
    elif system.trajectories == "excitation":
        from lpvkit.simulation.excitation import ExcitationSettings, run_excitation

        run_excitation(system, ExcitationSettings.from_mapping(section.get("excitation", {})), seed, args.split, args.descent,
                       Path(args.output), log=log)
    else:
        raise ValueError(f"system {system.name!r} declares no typical trajectories (System.trajectories = {system.trajectories!r}): "
                         f"it cannot be simulated; give it one of {TRAJECTORY_KINDS}")
    return 0


def check_descents(args: argparse.Namespace) -> int:
    """Print (and optionally write as CSV) the summary of every descent; with --strict fail on out-of-spec descents."""
    from lpvkit.data.shards import shard_path
    from lpvkit.simulation.runner import summarize_shard, summary_table

    config = load_config(*args.config) if args.config else {}
    system = get_system(args.system or config.get("system", "gprv"))
    paths = [Path(p) for p in args.shards]
    if not paths:
        if not config:
            raise ValueError("give shard paths or --config")
        section = config.get("simulation", {})
        for split in args.split:
            paths += [shard_path(results_folder(config), split, k) for k in range(int(section.get(f"{split}_descents", 0)))]
    if system.trajectories != "guided-descent":
        return _check_trajectories(system, paths, args.output)
    summaries = [summarize_shard(system, p) for p in paths]
    for line in summary_table(summaries):
        print(line)
    for s in summaries:
        for violation in s.violations:
            print(f"{s.name}: {violation.describe()}")
    if args.output:
        _write_rows(Path(args.output), [s.row() for s in summaries])
    failures = []
    for s in summaries:
        omega = s.max_abs_omega_before_flare if args.exclude_flare else s.max_abs_omega
        reasons = [text for bad, text in (
            (not s.landed, "did not land"),
            (s.touchdown_sink > args.max_sink, f"touchdown sink {s.touchdown_sink:.2f} > {args.max_sink} m/s"),
            (not args.duration[0] <= s.duration / 60 <= args.duration[1], f"duration {s.duration / 60:.1f} min outside {args.duration}"),
            (max(s.max_abs_v) > 50.0, f"|v| {max(s.max_abs_v):.1f} > 50 m/s"),
            (max(omega) > args.omega_limit, f"|ω| {max(omega):.3f} > {args.omega_limit} rad/s"),
        ) if bad]
        if reasons:
            failures.append(f"{s.name}: " + "; ".join(reasons))
    for line in failures:
        print(f"out of spec: {line}")
    return 1 if args.strict and failures else 0


def _check_trajectories(system, paths: list[Path], output: str | None) -> int:
    """The report of a system's non-descent trajectories: length, state and input ranges, share inside the region."""
    from lpvkit.simulation.excitation import trajectory_row

    rows = [trajectory_row(system, p) for p in paths]
    for row in rows:
        print(f"{row['name']}: {row['samples']:,} samples, {row['duration']:.1f} s, {100 * row['inside_region']:.1f} % inside the "
              "operating region; " + ", ".join(f"{n} [{row[f'min_{n}']:.2f}, {row[f'max_{n}']:.2f}]" for n in system.state_names))
    if output:
        _write_rows(Path(output), rows)
    return 0


def _write_rows(path: Path, rows: list[dict]) -> None:
    """The report's rows as CSV, written atomically (a header "name" alone when there are none)."""
    with atomic_write(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]) if rows else ["name"])
        writer.writeheader()
        writer.writerows(rows)


def register(subparsers) -> None:
    """Add ``simulate`` and ``check-descents`` to the lpvkit command line."""
    parser = subparsers.add_parser("simulate", help="simulate one guided descent (RK4, 400 Hz) and write its Parquet shard")
    parser.add_argument("--system", choices=sorted(REGISTRY), help="system name (default: the config's, else gprv)")
    add_config_option(parser, "the simulation section, seed and system")
    parser.add_argument("--settings", help="the simulation section (overrides the config's): a JSON file, or inline JSON")
    parser.add_argument("--seed", type=int, help="master seed (default: the config's)")
    parser.add_argument("--split", required=True, choices=SPLITS)
    parser.add_argument("--descent", required=True, type=int, help="descent id within the split")
    parser.add_argument("--output", required=True, help="shard path (.parquet)")
    parser.set_defaults(handler=simulate)

    parser = subparsers.add_parser("check-descents", help="per-descent duration, touchdown, peaks and envelope report")
    parser.add_argument("shards", nargs="*", help="shard files (default: every shard the config lists)")
    add_config_option(parser, "the shards to check (its results folder) and the system")
    parser.add_argument("--system", choices=sorted(REGISTRY), help="system name (default: the config's, else gprv)")
    parser.add_argument("--split", nargs="+", default=list(SPLITS), choices=SPLITS, help="splits to check with --config")
    parser.add_argument("--output", help="also write the table as CSV")
    parser.add_argument("--max-sink", type=float, default=3.5, help="touchdown sink limit [m/s] (default 3.5)")
    parser.add_argument("--duration", type=float, nargs=2, default=(15.0, 25.0), metavar=("MIN", "MAX"),
                        help="allowed descent duration [min] (default 15 25)")
    parser.add_argument("--omega-limit", type=float, default=0.1, help="body-rate limit [rad/s] (default 0.1, the paper's box)")
    parser.add_argument("--exclude-flare", action="store_true", help="apply the body-rate limit only before the flare")
    parser.add_argument("--strict", action="store_true", help="exit with status 1 if any descent is out of spec")
    parser.set_defaults(handler=check_descents)

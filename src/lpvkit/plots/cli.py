"""``lpvkit plot <figure>``: the paper's Figs. 2-5 from the sweep's files, as PNG and PDF.

Also runnable as ``python -m lpvkit.plots.cli plot FIGURE ...`` (what the Snakemake rules call).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from lpvkit.plots import ALL_FORMATS, FORMATS


def _save(fig, args: argparse.Namespace, what: str, start: float) -> int:
    """Save a figure to --output (a path stem) in every --formats and print what was written."""
    from lpvkit.plots.style import save_figure

    paths = save_figure(fig, args.output, args.formats)
    print(f"{what}: " + ", ".join(map(str, paths)) + f" ({time.perf_counter() - start:.2f} s)")
    return 0


def plot_singular_values(args: argparse.Namespace) -> int:
    """Fig. 2 from the PCA cells' cell.json."""
    from lpvkit.plots.singular_values import load_spectra, singular_values_figure

    start = time.perf_counter()
    spectra = load_spectra(args.cells)
    return _save(singular_values_figure(spectra), args, f"singular values of {len(spectra)} normalization(s)", start)


def plot_errors(args: argparse.Namespace) -> int:
    """Fig. 3a (e_Π) or 3b (e_ẋ) from metrics.json files."""
    from lpvkit.plots.errors import error_figure, load_metrics

    start = time.perf_counter()
    records = load_metrics(args.metrics)
    return _save(error_figure(records, args.measure), args, f"e_{args.measure} of {len(records)} cells", start)


def plot_flights(args: argparse.Namespace) -> int:
    """Fig. 4 from the reference flight and the cells' flight.npz."""
    from lpvkit.cells import CellKey
    from lpvkit.plots.flights import flights_figure, load_flight_track, load_reference_track, states_figure
    from lpvkit.systems import get_system

    start = time.perf_counter()
    reference, radius = load_reference_track(args.reference)
    paths = [Path(p) for p in args.flights if Path(p).is_file()]
    keys = [CellKey.from_folder(p.parent) for p in paths]
    tracks = [load_flight_track(p, rf"$n_{{\hat\theta}}$ = {k.n}") for p, k in sorted(zip(paths, keys), key=lambda pk: pk[1].n)]
    title = args.title or ", ".join(sorted({f"{k.method}, {k.normalization}" for k in keys}))
    system = get_system(args.system)
    fig = flights_figure(reference, tracks, radius, title) if system.flight.touchdown else states_figure(reference, tracks, system, title)
    return _save(fig, args, f"flights of {len(tracks)} reduced models", start)


def plot_fitness(args: argparse.Namespace) -> int:
    """Shortest flight, worst touchdown and spurious eigenvalue against n_θ̂ from the cells' metrics.json and flight.json."""
    from lpvkit.plots.fitness import fitness_figure, load_cells

    start = time.perf_counter()
    cells = load_cells(args.cells)
    return _save(fitness_figure(cells), args, f"fit-to-fly figure of {len(cells)} cells", start)


def plot_landings(args: argparse.Namespace) -> int:
    """Landing miss against n_θ̂ per method and box, calm and in wind, from the controlled cells' landings.json."""
    from lpvkit.plots.landings import landing_miss_figure, load_landings

    start = time.perf_counter()
    records = load_landings(args.landings)
    return _save(landing_miss_figure(records), args, f"landing misses of {len(records)} controlled cells", start)


def plot_regions(args: argparse.Namespace) -> int:
    """Fig. 5 from n = 3 cells: θ̂ of the Π tables, the minimum enclosing ball and the minimum-volume box."""
    import json

    import numpy as np

    from lpvkit.data.pi import read_pi
    from lpvkit.cells import CellKey
    from lpvkit.reduction import load_model
    from lpvkit.evaluation.metrics import table_signals
    from lpvkit.plots.regions import panel_from_cell, regions_figure
    from lpvkit.systems import get_system

    start = time.perf_counter()
    panels = []
    for cell in (Path(c) for c in args.cells):
        if not (cell / "model.npz").is_file():
            continue
        key = CellKey.from_folder(cell)
        model = load_model(cell)
        if model.n_theta_hat != 3:
            raise ValueError(f"{cell}: Fig. 5 draws n_theta_hat = 3 models, this one has {model.n_theta_hat}")
        system = get_system(model.system_name or args.system)
        tables = [read_pi(p, system) for p in args.pi]  # θ̂ = ψ̂(x, u): the signals are what is read
        theta = np.vstack([model.schedule(*table_signals(t, system)) for t in tables])
        title = f"{key.method.upper()}, {key.normalization}"
        regions = cell / "regions.json"
        if regions.is_file():
            ratio = json.loads(regions.read_text())["regions"].get(args.box, {}).get("conservatism")
            title += f"\nconservatism {ratio:.2f}" if ratio is not None else ""
        panels.append(panel_from_cell(title, theta, regions, args.box))
    return _save(regions_figure(panels), args, f"scheduling regions of {len(panels)} models", start)


def register(subparsers) -> None:
    """Add ``plot`` (with one sub-command per figure) to the lpvkit command line."""
    parser = subparsers.add_parser("plot", help="draw one of the paper's figures (PNG and PDF)")
    figures = parser.add_subparsers(dest="figure", required=True, metavar="FIGURE")

    def figure(name: str, help_text: str, handler) -> argparse.ArgumentParser:
        sub = figures.add_parser(name, help=help_text)
        sub.add_argument("--output", required=True, help="output path without suffix, e.g. results/figures/fig2_singular_values")
        sub.add_argument("--formats", nargs="+", default=list(FORMATS), choices=ALL_FORMATS, help="file formats")
        sub.add_argument("--system", default="gprv", help="system, where a file does not name it")
        sub.set_defaults(handler=handler)
        return sub

    sub = figure("singular-values", "Fig. 2: singular values of the normalized Pi_N per normalization", plot_singular_values)
    sub.add_argument("--cells", nargs="+", required=True, help="cell.json of PCA cells (one per normalization suffices)")
    sub = figure("errors", "Fig. 3: max and RMS of e_Pi or e_xdot against n_theta_hat", plot_errors)
    sub.add_argument("--measure", required=True, choices=("pi", "xdot"), help="pi: Fig. 3a, xdot: Fig. 3b")
    sub.add_argument("--metrics", nargs="+", required=True, help="metrics.json of the cells (missing ones are skipped)")
    sub = figure("flights", "Fig. 4: open-loop flights of reduced models beside the nonlinear model", plot_flights)
    sub.add_argument("--reference", required=True, help="reference flight (.npz from fly-reference)")
    sub.add_argument("--flights", nargs="*", default=[], help="flight.npz of the cells (missing ones are skipped)")
    sub.add_argument("--title", default="", help="figure caption line (default: the cells' method and normalization)")
    sub = figure("fitness", "can the models fly: shortest flight, worst touchdown, spurious eigenvalue against n_theta_hat",
                 plot_fitness)
    sub.add_argument("--cells", nargs="+", required=True, help="cell folders (those without metrics.json are skipped)")
    sub = figure("landings", "closed loop: largest landing miss against n_theta_hat per method and box, calm and in wind",
                 plot_landings)
    sub.add_argument("--landings", nargs="+", required=True, help="landings.json of the controlled cells (missing ones are skipped)")
    sub = figure("regions", "Fig. 5: theta_hat points, minimum enclosing ball and box at n_theta_hat = 3", plot_regions)
    sub.add_argument("--cells", nargs="+", required=True, help="n = 3 cell folders (missing ones are skipped)")
    sub.add_argument("--pi", nargs="+", required=True,
                     help="Π tables whose θ̂ are drawn (the regions were built on train + validation)")
    sub.add_argument("--box", default="min-volume", choices=("hypercube", "min-volume", "mvee-axes"), help="box construction drawn")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m lpvkit.plots.cli``."""
    from lpvkit.evaluation.cli import standalone

    return standalone(register, argv, "python -m lpvkit.plots.cli")


if __name__ == "__main__":
    sys.exit(main())

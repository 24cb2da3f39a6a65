"""``lpvkit boxes`` and ``lpvkit regions``: the regions stage, after a cell's reduction.

``boxes`` builds the boxes around θ̂ = ψ̂(x, u) of every row of the training and validation Π tables
for one scheduling map (`results/regions/{map}/{norm}/n{n}/boxes.json`); cells whose methods fit the
same map (pca and pca-ls) share them. ``regions`` rewrites one cell's model in each box's coordinates
(regions.{json,npz,mat}) and writes the cell's cell.json: its reduction.json with the regions added.
So a change of the box constructions reruns this stage and what follows it, not the reductions.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lpvkit.cells import REDUCTION_JSON, CellKey, map_name, write_cell_json
from lpvkit.cli_options import add_embedding_options, add_log_option, add_pi_options
from lpvkit.regions.constructions import BOX_NAMES

if TYPE_CHECKING:
    from lpvkit.data.pi import PiTable
    from lpvkit.reduction.lpv_model import AffineLPV
    from lpvkit.systems.base import System

REGION_DATA = "θ̂ of the training and validation Π tables"


def scheduling_data(model: AffineLPV, tables: list[PiTable], system: System) -> np.ndarray:
    """θ̂ (N, n) of every row of the Π tables, in table order.

    A PCA map reads each table's Γ columns (exactly what its reduction transformed; evaluated from x, u
    when the map's embedding is on another route than the table, `PiTable.in_route`); any other map
    evaluates ψ̂(x, u) on the stacked rows of every table.
    """
    from lpvkit.reduction.scheduling_map import PCASchedulingMap

    smap = model.scheduling_map
    if smap is None:
        raise ValueError("the model has no scheduling map ψ̂: its θ̂ cannot be computed from the Π tables")
    if isinstance(smap, PCASchedulingMap):
        return np.vstack([smap.of_gamma(table.in_route(smap.embedding, system).gamma()) for table in tables])
    x, u = (np.vstack(parts) for parts in zip(*(table.signals(system) for table in tables)))
    return smap(x, u)


def _map_label(model: str) -> str:
    """The scheduling map a cell folder's model has, as the boxes rule names it (e.g. "pca/minmax/n3"), else the folder."""
    try:
        key = CellKey.from_folder(model)
    except ValueError:
        return str(model)
    return f"{map_name(key.method)}/{key.normalization}/n{key.n}"


def boxes(args: argparse.Namespace) -> int:
    """Build and write the boxes of one scheduling map from a model that has it."""
    from lpvkit.data.pi import read_pi
    from lpvkit.progress import Progress
    from lpvkit.reduction import load_model
    from lpvkit.regions.build import check_methods
    from lpvkit.regions.scheduling import build_boxes, write_boxes
    from lpvkit.systems import get_system

    methods = check_methods(args.regions)  # before the data is read
    system = get_system(args.system)
    embedding = system.embedding(args.route)
    model = load_model(args.model, embedding)
    tables = [read_pi(path, system, embedding.names) for path in (args.pi_train, args.pi_validation)]
    theta = scheduling_data(model, tables, system)
    limit = {} if args.conservatism_max_n is None else {"conservatism_max_n": args.conservatism_max_n}
    progress = Progress(f"boxes {_map_label(args.model)}", 0, "steps", args.terminal)

    def on_step(done: int, total: int, step: str) -> None:
        progress.total = total
        progress.update(done, f"{step} done")

    built = build_boxes(theta, methods, seed=args.seed, on_step=on_step, **limit)
    source = {"model": str(args.model), "map_kind": model.scheduling_map.kind, "data": REGION_DATA,
              "rows": [t.n_rows for t in tables], "seed": args.seed}
    write_boxes(args.output, built, source)
    print(f"boxes of {args.model} on {theta.shape[0]} θ̂ rows in {built.build_seconds:.2f} s: "
          + ", ".join(f"{m} conservatism {c}" for m, c in built.conservatism.items()) + f" -> {args.output}")
    return 0


def regions(args: argparse.Namespace) -> int:
    """Rewrite a cell's model in the coordinates of its map's boxes; write its regions and its cell.json."""
    from lpvkit.reduction import load_model
    from lpvkit.regions.scheduling import in_box_coordinates, read_boxes, write_regions

    folder = Path(args.cell)
    reduction_file = folder / REDUCTION_JSON
    if not reduction_file.is_file():
        key = CellKey.from_folder(folder)
        raise FileNotFoundError(f"no {REDUCTION_JSON} in {folder}: the cell {key.name} has not been reduced; "
                                f"rerun it with snakemake --cores 2 -R {folder / 'model.npz'}")
    reduction = json.loads(reduction_file.read_text())
    model = load_model(folder)
    shared = read_boxes(args.boxes)
    start = time.perf_counter()
    report = in_box_coordinates(shared, model.M0, model.M)
    transform_seconds = time.perf_counter() - start
    write_regions(folder, report, model.n_x, vertices=args.vertices)
    summary = {
        **reduction,
        "region_seconds": shared.build_seconds + transform_seconds,  # the shared boxes' build, then this model's
        "regions": {m: {"volume": float(r.box.volume), "conservatism": r.conservatism} for m, r in report.regions.items()},
        "conservatism_note": report.conservatism_note,
        "region_data": REGION_DATA,
        "boxes": str(args.boxes),
    }
    write_cell_json(folder, summary)
    print(f"{reduction.get('name', folder)}: regions " + ", ".join(report.regions) + f" from {args.boxes}")
    return 0


def register(subparsers) -> None:
    """Add ``boxes`` and ``regions`` to the lpvkit command line."""
    parser = subparsers.add_parser("boxes", help="build the scheduling boxes of one map (shared by the cells that fit it)")
    add_embedding_options(parser)
    add_pi_options(parser)
    parser.add_argument("--model", required=True, help="a cell folder whose model has the map, e.g. results/sweep/pca/minmax/n3")
    parser.add_argument("--regions", nargs="+", required=True, metavar="BOX",
                        help=f"box constructions (lpvkit.regions.build.METHODS: {', '.join(BOX_NAMES)})")
    parser.add_argument("--seed", type=int, default=0, help="seed of the hull subsample and the shape sample")
    parser.add_argument("--conservatism-max-n", type=int, default=None,
                        help="largest n_theta_hat whose conservatism (convex-hull volume) is computed (default: the largest "
                             "tractable, lpvkit.regions.scheduling.CONSERVATISM_MAX_DIM)")
    parser.add_argument("--output", required=True, help="boxes file, e.g. results/regions/pca/minmax/n3/boxes.json")
    add_log_option(parser)
    parser.set_defaults(handler=boxes)

    parser = subparsers.add_parser("regions", help="write a cell's regions (its model in each box) and its cell.json")
    parser.add_argument("--cell", required=True, help="cell folder, e.g. results/sweep/pca-ls/minmax/n3")
    parser.add_argument("--boxes", required=True, help="the boxes of the cell's scheduling map (lpvkit boxes)")
    parser.add_argument("--vertices", action="store_true", help="also export the 2^n vertex systems of every box")
    parser.set_defaults(handler=regions)

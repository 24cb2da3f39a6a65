"""``lpvkit reduce-pca``: one PCA (or PCA-LS) sweep cell from the Π tables to its model and regions."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lpvkit.cells import CellKey, write_cell_json
from lpvkit.embedding import ROUTES
from lpvkit.reduction import NORMALIZATION_KINDS, PCA_METHODS
from lpvkit.systems import REGISTRY, get_system

if TYPE_CHECKING:
    from lpvkit.data.pi import PiTable
    from lpvkit.systems.base import System

REGION_METHODS = ("hypercube", "min-volume", "mvee-axes")  # checked against lpvkit.regions.METHODS in the tests


def states_and_inputs(table: PiTable, system: System) -> tuple[np.ndarray, np.ndarray]:
    """The sampled x (N, n_x) and u (N, n_u) columns of a Π table."""
    x = np.column_stack([table.columns[name] for name in system.state_names])
    u = np.column_stack([table.columns[name] for name in system.input_names])
    return x, u


def reduce_pca(args: argparse.Namespace) -> int:
    """Fit PCA on Π_train, build the affine LPV model (and its LS refit), its regions, and write the cell."""
    from lpvkit.data.pi import read_pi  # heavy imports here: every lpvkit command imports this module
    from lpvkit.reduction import PCAReducer, from_pca, refit_least_squares, save_model
    from lpvkit.regions.scheduling_regions import scheduling_regions, write_regions

    system = get_system(args.system)
    embedding = system.embedding(args.route)
    train = read_pi(args.pi_train, system, embedding.names)
    validation = read_pi(args.pi_validation, system, embedding.names)
    gamma_train, gamma_validation = train.gamma(), validation.gamma()
    if not 1 <= args.n <= embedding.n_theta:
        raise ValueError(f"--n must be in 1..{embedding.n_theta} (n_theta), got {args.n}")
    start = time.perf_counter()
    reducer = PCAReducer(n_components=args.n, normalization=args.normalization).fit(gamma_train, names=embedding.names)
    model = from_pca(embedding, reducer)
    theta_train = reducer.transform(gamma_train)
    if args.method == "pca-ls":
        x, u = states_and_inputs(train, system)
        model = refit_least_squares(model, gamma_train, theta_train, target="derivative", x=x, u=u)
    fit_seconds = time.perf_counter() - start
    theta_validation = reducer.transform(gamma_validation)

    start = time.perf_counter()
    report = scheduling_regions(np.vstack([theta_train, theta_validation]), model.M0, model.M, args.regions, seed=args.seed)
    region_seconds = time.perf_counter() - start
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    write_regions(out, report, system.n_x, vertices=args.vertices)
    key = CellKey(args.method, args.normalization, args.n)
    cell = {"method": key.method, "normalization": key.normalization, "n": key.n, "name": key.name}
    save_model(model, out, extra={"cell": cell})
    summary = {
        **cell,
        "system": system.name,
        "parameter_hash": system.parameter_hash,
        "route": embedding.route,
        "n_theta": embedding.n_theta,
        "n_train": int(gamma_train.shape[0]),
        "n_validation": int(gamma_validation.shape[0]),
        "numerical_rank": int(reducer.numerical_rank_),
        "singular_values": reducer.singular_values_.tolist(),
        "fit_seconds": fit_seconds,
        "region_seconds": region_seconds,
        "regions": {m: {"volume": float(r.box.volume), "conservatism": r.conservatism} for m, r in report.regions.items()},
        "conservatism_note": report.conservatism_note,
        "region_data": "θ̂ of the training and validation Π tables",
    }
    write_cell_json(out, summary)
    print(f"{cell['name']}: numerical rank {reducer.numerical_rank_} of {embedding.n_theta}, fit {fit_seconds:.2f} s, "
          f"regions {region_seconds:.2f} s; conservatism " + ", ".join(f"{m} {r.conservatism}" for m, r in report.regions.items()))
    return 0


def register(subparsers) -> None:
    """Add ``reduce-pca`` to the lpvkit command line."""
    parser = subparsers.add_parser("reduce-pca", help="fit one PCA / PCA-LS sweep cell and write its model and regions")
    parser.add_argument("--system", default="gprv", choices=sorted(REGISTRY))
    parser.add_argument("--route", default="physical", choices=ROUTES)
    parser.add_argument("--pi-train", required=True, help="training Π table (Parquet)")
    parser.add_argument("--pi-validation", required=True, help="validation Π table (Parquet)")
    parser.add_argument("--method", default="pca", choices=PCA_METHODS)
    parser.add_argument("--normalization", default="minmax", choices=NORMALIZATION_KINDS)
    parser.add_argument("--n", type=int, required=True, help="reduced scheduling dimension n_theta_hat")
    parser.add_argument("--regions", nargs="+", default=list(REGION_METHODS), choices=REGION_METHODS, help="box constructions")
    parser.add_argument("--vertices", action="store_true", help="also export the 2^n vertex systems of every box")
    parser.add_argument("--seed", type=int, default=0, help="seed of the hull subsample")
    parser.add_argument("--output", required=True, help="cell folder, e.g. results/sweep/pca/minmax/n3")
    parser.set_defaults(handler=reduce_pca)

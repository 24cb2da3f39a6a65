"""``lpvkit reduce-pca``: one PCA (or PCA-LS) sweep cell from the Π tables to its model (the regions stage follows)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lpvkit.cells import CellKey, write_reduction_json
from lpvkit.cli_options import add_embedding_options, add_pi_options
from lpvkit.reduction import NORMALIZATION_KINDS, PCA_METHODS
from lpvkit.systems import get_system


def reduce_pca(args: argparse.Namespace) -> int:
    """Fit one cell of a method of `PCA_REGISTRY` on Π_train; write its model and reduction.json."""
    # heavy imports here: every lpvkit command imports this module
    from lpvkit.data.pi import read_pi
    from lpvkit.reduction import save_model
    from lpvkit.reduction.pca_methods import PCA_REGISTRY, fit_cell

    system = get_system(args.system)
    embedding = system.embedding(PCA_REGISTRY[args.method].route or args.route)
    table_embedding = embedding if embedding.route == args.route else system.embedding(args.route)
    train = read_pi(args.pi_train, system, table_embedding.names)
    validation = read_pi(args.pi_validation, system, table_embedding.names)
    if not 1 <= args.n <= embedding.n_theta:
        raise ValueError(f"--n must be in 1..{embedding.n_theta} (n_theta), got {args.n}")
    start = time.perf_counter()
    model, reducer = fit_cell(args.method, system, train, args.n, args.normalization, args.route, embedding)
    fit_seconds = time.perf_counter() - start
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    key = CellKey(args.method, args.normalization, args.n)
    cell = {"method": key.method, "normalization": key.normalization, "n": key.n, "name": key.name}
    save_model(model, out, extra={"cell": cell})
    summary = {
        **cell,
        "system": system.name,
        "parameter_hash": system.parameter_hash,
        "route": embedding.route,
        "n_theta": embedding.n_theta,
        "n_train": train.n_rows,
        "n_validation": validation.n_rows,
        "numerical_rank": int(reducer.numerical_rank_),
        "singular_values": reducer.singular_values_.tolist(),
        "fit_seconds": fit_seconds,
    }
    write_reduction_json(out, summary)
    print(f"{cell['name']}: numerical rank {reducer.numerical_rank_} of {embedding.n_theta}, fit {fit_seconds:.2f} s -> {out}")
    return 0


def register(subparsers) -> None:
    """Add ``reduce-pca`` to the lpvkit command line."""
    parser = subparsers.add_parser("reduce-pca", help="fit one PCA / PCA-LS sweep cell and write its model")
    add_embedding_options(parser)
    add_pi_options(parser)
    parser.add_argument("--method", default="pca", choices=PCA_METHODS)
    parser.add_argument("--normalization", default="minmax", choices=NORMALIZATION_KINDS)
    parser.add_argument("--n", type=int, required=True, help="reduced scheduling dimension n_theta_hat")
    parser.add_argument("--output", required=True, help="cell folder, e.g. results/sweep/pca/minmax/n3")
    parser.set_defaults(handler=reduce_pca)

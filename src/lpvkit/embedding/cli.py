"""``lpvkit info`` and ``lpvkit embedding``: describe a system's LPV embedding and write its Θ table."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from lpvkit.cli_options import add_embedding_options
from lpvkit.io import atomic_write
from lpvkit.systems import get_system


def _common(parser: argparse.ArgumentParser) -> None:
    add_embedding_options(parser)
    parser.add_argument("--wind", action="store_true", help="include the B_w entries in the scheduling vector")


def model_info(folder: str) -> int:
    """Print what a reduced model is: its cell, method, system, factorization route, sizes and scheduling map."""
    from lpvkit.reduction import load_model

    model = load_model(folder)
    route = model.embedding_route or "physical"
    print(f"{folder}: method {model.method}, system {model.system_name}, n_theta_hat = {model.n_theta_hat} of n_theta = "
          f"{len(model.names)}, n_x = {model.n_x}, n_u = {model.n_u}")
    print(f"factorization: route {route}"
          + (" (gravity through the attitude, not r: docs/embedding.md)" if route == "gravity-attitude" else ""))
    kind = model.scheduling_map.kind if model.scheduling_map is not None else "none"
    print(f"scheduling map: {kind}; model.npz holds M0 {model.M0.shape} and M {model.M.shape}")
    return 0


def info(args: argparse.Namespace) -> int:
    """Print states, inputs, n_θ, the scheduling entries and the reference (trim) point; or, with --model, a model's summary."""
    if args.model:
        return model_info(args.model)
    system = get_system(args.system)
    emb = system.embedding(args.route, wind=args.wind)
    print(f"{system.name}: {system.description}")
    for title, signals in (("states", system.states), ("inputs", system.inputs), ("disturbances", system.disturbances)):
        print(f"\n{title} ({len(signals)}):")
        for k, s in enumerate(signals):
            print(f"  {k:2d}  {s.name:<8} [{s.unit}]  {s.description}")
    print(f"\nscheduling variables (route {emb.route} of {', '.join(system.routes)}; wind {'in' if emb.wind else 'excluded'}): "
          f"n_theta = {emb.n_theta}")
    names = emb.names
    for start in range(0, len(names), 8):
        print("  " + "  ".join(f"{n:<9}" for n in names[start : start + 8]))
    prefix = {"A": "A", "B_u": "B"}
    for entry in emb.entries:
        for matrix, row, col, coef in entry.copies:
            print(f"  shared: {prefix[matrix]}[{row},{col}] = {coef:.12g} × {entry.name} (not a column of Γ of its own)")
    if system.reference_point is not None:
        print(f"\n{system.reference_point(system)}")
    return 0


def embedding(args: argparse.Namespace) -> int:
    """Write the embedding summary (JSON) and the Θ hypercube over the operating region (CSV)."""
    system = get_system(args.system)
    emb = system.embedding(args.route, wind=args.wind)
    bounds = emb.operating_hypercube(samples=args.samples, seed=args.seed)
    summary = {
        "system": system.name,
        "parameter_hash": system.parameter_hash,
        "route": emb.route,
        "wind": emb.wind,
        "n_theta": emb.n_theta,
        "entries": list(emb.names),
        "unbounded_over_region": list(bounds.unbounded_names),
        "region": bounds.source,
    }
    with atomic_write(Path(args.summary), "w") as handle:
        json.dump(summary, handle, indent=2)
    with atomic_write(Path(args.bounds), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(bounds.rows()[0]))
        writer.writeheader()
        writer.writerows(bounds.rows())
    print(f"{system.name}: n_theta = {emb.n_theta}, {len(bounds.unbounded_names)} entries unbounded over the region: "
          f"{', '.join(bounds.unbounded_names)}")
    return 0


def register(subparsers) -> None:
    """Add ``info`` and ``embedding`` to the lpvkit command line."""
    parser = subparsers.add_parser("info", help="print a system's states, inputs, scheduling entries and trim point")
    _common(parser)
    parser.add_argument("--model", help="a cell folder: print its model's method, factorization route and sizes instead")
    parser.set_defaults(handler=info)
    parser = subparsers.add_parser("embedding", help="write the embedding summary and Θ over the operating region")
    _common(parser)
    parser.add_argument("--summary", required=True, help="output JSON path")
    parser.add_argument("--bounds", required=True, help="output CSV path (Θ per entry)")
    parser.add_argument("--samples", type=int, default=200_000, help="uniform samples for the inner bounds")
    parser.add_argument("--seed", type=int, default=0, help="seed of the samples")
    parser.set_defaults(handler=embedding)

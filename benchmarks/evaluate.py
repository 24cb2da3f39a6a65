"""Benchmark: open-loop LPV flights, compiled (numba) beside a naive Python-loop RK4, and the evaluation stage's wall time.

    python benchmarks/evaluate.py                      # smoke workflow in a temporary folder: stage wall time, then flights
    python benchmarks/evaluate.py --results results    # flights on a finished results folder's validation descent 0

Flights replay validation descent 0 (held inputs, its dt): the nonlinear model, a PCA cell (n = 3 when
present), the PCA model at the numerical rank (reduced here unless --rank-cell), and a DNN map of the paper's size (4 × 128
tanh, random weights; a trained dnn/minmax/n3 cell is used instead when present). The naive baseline
steps RK4 in Python, calling the model's NumPy derivative (ψ̂ through the embedding) once per stage, for
--naive-steps steps; its trajectory is checked against the compiled one over the same steps.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from lpvkit.reduction import load_model
from lpvkit.evaluation.compiled import compile_model, compile_nonlinear
from lpvkit.evaluation.flight import FlightInputs, flight_stops, fly, inputs_from_shard
from lpvkit.evaluation.flight_metrics import compare_flights
from lpvkit.reduction.lpv_model import AffineLPV
from lpvkit.reduction.dnn.forward import features
from lpvkit.reduction.dnn.scheduling_map import DNNSchedulingMap
from lpvkit.systems import gprv

ROOT = Path(__file__).resolve().parents[1]
EVALUATION_RULES = ("evaluate_cell", "fly_reference", "fly_cell", "summarize", "figure_singular_values", "figure_errors",
                    "figure_flights", "figure_regions")


def naive_flight(derivative, inputs: FlightInputs, steps: int) -> tuple[np.ndarray, float]:
    """RK4 in a Python loop over steps with a NumPy derivative(x, u) per stage; returns (states, wall seconds)."""
    X = np.empty((steps + 1, inputs.x0.size))
    X[0] = inputs.x0
    dt = inputs.dt
    start = time.perf_counter()
    for n in range(steps):
        x, u = X[n], inputs.u[n]
        k1 = derivative(x, u)
        k2 = derivative(x + 0.5 * dt * k1, u)
        k3 = derivative(x + 0.5 * dt * k2, u)
        k4 = derivative(x + dt * k3, u)
        X[n + 1] = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return X, time.perf_counter() - start


def paper_size_dnn(base: AffineLPV, x: np.ndarray, u: np.ndarray, n: int = 3, seed: int = 0) -> AffineLPV:
    """A model scheduled by a random DNN map of the paper's size (17 → 4 × 128 tanh → n, plus bypass)."""
    rng = np.random.default_rng(seed)
    F = features(np.hstack([x, u]))
    weights, biases, width = [], [], F.shape[1]
    for _ in range(4):
        weights.append(rng.normal(size=(width, 128)) / np.sqrt(width))
        biases.append(np.zeros(128))
        width = 128
    smap = DNNSchedulingMap((3, 4, 5), F.mean(axis=0), 1.0 / (F.std(axis=0) + 1e-9), weights, biases, 1e-3 * rng.normal(size=(128, n)),
                            np.zeros(n), 1e-3 * rng.normal(size=(F.shape[1], n)), x.shape[1] + u.shape[1])
    M = np.repeat(base.M[:1], n, axis=0)
    return AffineLPV(base.M0, M, base.names, base.entries, smap, "dnn", base.system_name, base.embedding_route)


def flight_benchmark(results: Path, rank_cell: Path | None, naive_steps: int) -> None:
    """Print compiled and naive steps/s for each model on validation descent 0 of ``results``."""
    system = gprv.system()
    stops = flight_stops(system)
    inputs = inputs_from_shard(results / "data" / "shards" / "validation" / "traj-0000.parquet", system, overrun=60.0)
    print(f"validation/0000: {inputs.replayed_steps:,} steps of {inputs.dt} s ({inputs.replayed_steps * inputs.dt:.0f} s of flight)")
    nonlinear = compile_nonlinear(system)
    reference = fly(nonlinear, inputs, stops, "nonlinear")
    print(f"  {'nonlinear f':<34} compiled {reference.steps_per_s:>12,.0f} steps/s "
          f"({reference.t[-1]:.0f} s flown, {reference.status})")
    sweep = results / "sweep"
    pca_cell = next((c for c in (sweep / "pca" / "minmax" / "n3", *sorted(sweep.glob("pca/*/n*"))) if (c / "model.npz").is_file()))
    models = {f"PCA {pca_cell.relative_to(sweep)}": load_model(pca_cell)}
    if rank_cell is not None:
        models[f"PCA full rank (n = {load_model(rank_cell).n_theta_hat})"] = load_model(rank_cell)
    dnn_cell = sweep / "dnn" / "minmax" / "n3"
    if (dnn_cell / "model.npz").is_file():
        models["DNN dnn/minmax/n3"] = load_model(dnn_cell)
    else:
        x = reference.x[::50]
        models["DNN 4x128 (random weights)"] = paper_size_dnn(models[next(iter(models))], x, inputs.u[::50][: x.shape[0]])
    for label, model in models.items():
        compiled = compile_model(model)
        flight = fly(compiled, inputs, stops, label)
        steps = min(naive_steps, max(flight.steps, 1))
        X, wall = naive_flight(lambda x, u: model.derivative(x, u), inputs, steps)
        naive_rate = steps / wall
        span = np.abs(flight.x[: steps + 1]).max(axis=0) + 1e-300
        agree = float(np.max(np.abs(X[: steps + 1] - flight.x[: steps + 1]) / span))
        error = compare_flights(reference, flight, system, stops.radius)["position_error_max_m"]
        print(f"  {label:<34} compiled {flight.steps_per_s:>12,.0f} steps/s ({flight.t[-1]:.0f} s flown, {flight.status}, max position "
              f"error {error:.3g} m); naive Python {naive_rate:>8,.0f} steps/s -> {flight.steps_per_s / naive_rate:,.0f}x; "
              f"max relative state difference over {steps} steps {agree:.1e}")


def run_workflow(config_path: Path, folder: Path, cores: int) -> Path:
    """Run the whole workflow on ``config_path`` into ``folder``/results; returns the results folder."""
    config = yaml.safe_load(config_path.read_text())
    config["results"] = str(folder / "results")
    (folder / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    subprocess.run([_snakemake(), "--cores", str(cores), "--nolock", "--quiet", "all", "--configfile", str(folder / "config.yaml")],
                   check=True, cwd=ROOT)
    return folder / "results"


def _snakemake() -> str:
    """The snakemake executable beside this Python."""
    return shutil.which("snakemake") or str(Path(sys.executable).parent / "snakemake")


def evaluation_stage_benchmark(folder: Path, cores: int) -> None:
    """Time a forced rerun of every evaluation rule (metrics, flights, summary, figures) of a finished workflow."""
    load = os.getloadavg()[0]
    start = time.perf_counter()
    subprocess.run([_snakemake(), "--cores", str(cores), "--nolock", "--quiet", "all", "--forcerun", *EVALUATION_RULES,
                    "--configfile", str(folder / "config.yaml")], check=True, cwd=ROOT)
    wall = time.perf_counter() - start
    sweep = folder / "results" / "sweep"
    cells, flights = len(list(sweep.glob("*/*/n*/metrics.json"))), len(list(sweep.glob("*/*/n*/flight.json")))
    figures = len(list((folder / "results" / "figures").glob("*.png")))
    print(f"evaluation stage: {cells} cells evaluated, {flights} flights, {figures} figures and the summary in {wall:.1f} s wall "
          f"on --cores {cores} (1-min load average before: {load:.2f})")


def full_rank_cell(results: Path, folder: Path) -> Path:
    """A PCA cell at the numerical rank of the results' Π_train (reduced into ``folder``)."""
    import json

    from lpvkit.cli import main as lpvkit_main

    rank = json.loads(next((results / "sweep").glob("pca*/*/n*/cell.json")).read_text())["numerical_rank"]
    cell = folder / "rank" / "pca" / "minmax" / f"n{rank}"
    args = ["reduce-pca", "--pi-train", str(results / "data" / "pi_train.parquet"), "--pi-validation",
            str(results / "data" / "pi_validation.parquet"), "--n", str(rank), "--output", str(cell)]
    if lpvkit_main(args) != 0:
        raise RuntimeError("reduce-pca at the numerical rank failed")
    return cell


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, help="a finished results folder (default: run --workflow into a temporary one)")
    parser.add_argument("--workflow", type=Path, default=ROOT / "config" / "smoke.yaml", help="config run when --results is not given")
    parser.add_argument("--rank-cell", type=Path, help="a PCA cell at the numerical rank (default: reduced here)")
    parser.add_argument("--naive-steps", type=int, default=2000, help="steps of the naive Python baseline")
    parser.add_argument("--cores", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="lpvkit-bench-") as tmp:
        folder = Path(tmp)
        results = args.results
        if results is None:
            results = run_workflow(args.workflow, folder, args.cores)
            evaluation_stage_benchmark(folder, args.cores)
        rank_cell = args.rank_cell or full_rank_cell(results, folder)
        flight_benchmark(results, rank_cell, args.naive_steps)


if __name__ == "__main__":
    main()

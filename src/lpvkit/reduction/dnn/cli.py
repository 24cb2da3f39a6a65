"""``lpvkit train-dnn``: train DNN reduction cells from the Π tables and write each cell's folder.

One invocation trains any set of cells; cells that share a protocol train together as one stacked
network (one process, `--threads` cores), and each cell's result does not depend on its companions:
its seed comes from (--seed, normalization, n) and the held-out descents from --seed, so
``--cells dnn/minmax/n3`` alone rebuilds that cell (equal to float32 round-off; bitwise on the same
machine and thread split, see `engine`).

Cell names are ``{method}/{norm}/n{n}``: method ``dnn`` trains with --protocol (default: the paper's),
``dnn-{preset}`` with that preset of `protocol.PROTOCOLS` (``dnn-fast``, ``dnn-paper-pca``,
``dnn-paper-es``, ``dnn-fast-pca``, ``dnn-fast-es``, ``dnn-xdot``, ``dnn-fast-xdot``), so protocol variants
live beside the paper cells; ``--set`` overrides apply to every cell's protocol. Cells of a protocol with
loss "xdot" are trained on the ẋ loss (the embedding's layout, `training_data.XdotLayout`).
Each cell folder ``{out}/{method}/{norm}/n{n}/`` receives, in this order, ``request.json`` (what shaped
the cell), ``training.json`` (per-epoch
curves, timings, seeds, protocol, data sizes, final losses), ``model.mat`` / ``model.npz``
(save_model) and last ``reduction.json`` (the summary the regions stage completes into the cell's
cell.json; its presence marks a trained cell).

Snakemake (workflow/rules/reduce.smk) uses both ways: stacked jobs (one per core, each protocol's cells
dealt round-robin) train the sweep's DNN cells into a stack folder (``--out results/dnn-stack --manifest
results/dnn-stack/manifest-1.json``), then one job per cell moves its
result into the sweep (``--cells dnn/minmax/n3 --from-stack results/dnn-stack``), which trains the cell
alone when the stack holds no matching result for it, as when the cell is rerun on its own. Each
stacked result carries ``request.json`` (protocol, seeds, data files, code version) and is taken only
if it matches (`stack`); the numbers agree either way, only the wall time differs.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lpvkit.cells import REDUCTION_JSON, CellKey, is_dnn, sweep_keys, write_reduction_json
from lpvkit.io import atomic_write, jsonable, write_json
from lpvkit.reduction import PAPER_NORMALIZATIONS

from .protocol import PROTOCOLS, DNNProtocol, cell_seed, method_protocol
from .stack import REQUEST_JSON, cell_request, take_from_stack, write_manifest

if TYPE_CHECKING:
    from .estimator import DNNReducer


DESCENT_COLUMNS = ("descent_id", "descent")
PROGRESS_SECONDS = 30.0  # between progress lines of a long training
LOSS_TEXT = {
    "gamma": "eq. 11 on normalized Γ (raw Γ, centred, for none cells): mean over rows of the squared 2-norm over the entries",
    "xdot": "ẋ loss: mean over rows of sum over states i of ((ẋ̂_i - ẋ_i) / s_i)², ẋ = A(θ)x + B_u(θ)u, "
    "s_i = std of ẋ_i (std cells) or max |ẋ_i| (minmax cells) on the fit rows, 1 where that is 0, 1 for none cells; "
    "with protocol xdot_scale touchdown, s_i = the touchdown row sizes of pca-tdk-ls for every cell (training.state_scale)",
}
DEFAULT_CELLS = tuple(key.name for key in sweep_keys(["dnn"], PAPER_NORMALIZATIONS, range(1, 11)))


def parse_cell(cell: str) -> tuple[str, str, int]:
    """Return (method, normalization, n) of a DNN cell name such as "dnn/minmax/n3", or raise ValueError.

    Parameters
    ----------
    cell : str
        The cell name ``{method}/{norm}/n{n}``, method dnn or dnn-{preset}.

    Returns
    -------
    tuple of (str, str, int)
        The method, the normalization kind and n.
    """
    key = CellKey.parse(cell)
    if not is_dnn(key.method):
        raise ValueError(f"cell {cell!r} is not a DNN cell: its method must be dnn or dnn-{{preset}}")
    return key.method, key.normalization, key.n


def parse_settings(items: Sequence[str]) -> dict[str, str]:
    """Return the --set KEY=VALUE protocol overrides as a dict.

    Parameters
    ----------
    items : sequence of str
        The KEY=VALUE strings.

    Returns
    -------
    dict of str to str
        Setting to (unconverted) value.
    """
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def read_pi_table(path: str | Path, columns: Sequence[str], optional: Sequence[Sequence[str]] = ()) -> dict[str, np.ndarray]:
    """Read the named columns of a Π Parquet table, naming any that are missing.

    Parameters
    ----------
    path : str or Path
        The Parquet file.
    columns : sequence of str
        Columns that must be present.
    optional : sequence of sequence of str, default ()
        Each entry lists alternative names of one more column; the first present is read.

    Returns
    -------
    dict of str to ndarray
        Column name to values.
    """
    import pyarrow.parquet as pq

    from lpvkit.data.shards import column_array

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no Π table at {path}: run the data stage first")
    available = set(pq.read_schema(path).names)
    missing = [c for c in columns if c not in available]
    chosen = []
    for alternatives in optional:
        found = [c for c in alternatives if c in available]
        if found:
            chosen.append(found[0])
        else:
            missing.append(" or ".join(alternatives))
    if missing:
        shown = ", ".join(missing[:10]) + (f", ... ({len(missing) - 10} more)" if len(missing) > 10 else "")
        raise ValueError(f"{path} lacks columns {shown}: it was not written for this system's embedding")
    table = pq.ParquetFile(path).read(columns=[*columns, *chosen])  # not pq.read_table (lpvkit.data.pi.read_pi)
    return {c: column_array(table, c) for c in [*columns, *chosen]}


def load_split(path: str | Path, system: Any, names: Sequence[str], need_descent: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Return the [x u] rows, Γ rows and descent ids of one Π table (descent column `descent_id` or `descent`).

    Parameters
    ----------
    path : str or Path
        The Π table.
    system : System
        The system (its state and input names).
    names : sequence of str
        The Γ entries to read.
    need_descent : bool
        Whether to read the descent ids.

    Returns
    -------
    X : ndarray, shape (N, n_x + n_u)
        Rows [x u] in the system's units.
    Gamma : ndarray, shape (N, n_Π)
        Γ.
    descent : ndarray or None
        Descent id of every row, if asked for.
    """
    signals = [*system.state_names, *system.input_names]
    data = read_pi_table(path, signals + list(names), [DESCENT_COLUMNS] if need_descent else [])
    X = np.column_stack([np.asarray(data[c], dtype=np.float64) for c in signals])
    Gamma = np.column_stack([np.asarray(data[c], dtype=np.float64) for c in names])
    descent = next((np.asarray(data[c]) for c in DESCENT_COLUMNS if c in data), None) if need_descent else None
    return X, Gamma, descent


def angle_columns(system: Any) -> tuple[int, ...]:
    """Return the state columns given to the network as sin/cos: the states measured in rad (not rad/s).

    Parameters
    ----------
    system : System
        The system (its states and their units).

    Returns
    -------
    tuple of int
        The columns.
    """
    return tuple(i for i, s in enumerate(system.states) if s.unit == "rad")


def subsample(n_rows: int, cap: int | None, seed: int) -> np.ndarray:
    """Return all row indices, or a sorted seeded subsample of `cap` of them.

    Parameters
    ----------
    n_rows : int
        Number of rows.
    cap : int or None
        Largest subsample (None: all rows).
    seed : int
        The run's seed.

    Returns
    -------
    ndarray of int
        Row indices, sorted.
    """
    from .training_data import seeded_subsample  # not at import: every lpvkit command imports this module

    return seeded_subsample(n_rows, cap, [int(seed), 3])


def epoch_reporter(epochs: int, rows: int, cells: int, verbose: bool = False) -> Callable[[int, dict[str, np.ndarray]], None]:
    """A `fit_many` progress callback: a line (epoch, rate, ETA, median losses) every PROGRESS_SECONDS and at the end.

    Parameters
    ----------
    epochs : int
        The protocol's epochs.
    rows : int
        Training rows per epoch.
    cells : int
        Networks trained together.
    verbose : bool
        A line after every epoch.

    Returns
    -------
    callable
        ``report(epoch, curves)``; it prints to standard output (a job's log, or the terminal).
    """
    started, last_line = time.perf_counter(), [-float("inf")]

    def report(epoch: int, curves: dict[str, np.ndarray]) -> None:
        now = time.perf_counter()
        if not (verbose or epoch + 1 == epochs or now - last_line[0] >= PROGRESS_SECONDS):
            return
        last_line[0] = now
        elapsed = now - started
        rate = (epoch + 1) * rows * cells / elapsed
        eta = elapsed / (epoch + 1) * (epochs - epoch - 1)
        losses = "  ".join(f"{k} {np.median(v):.4g}" for k, v in curves.items() if k.endswith("_loss"))
        print(f"  epoch {epoch + 1}/{epochs}: {elapsed:.0f} s, {rate:,.0f} cell-samples/s, ETA {eta:.0f} s; median {losses}", flush=True)

    return report


def training_record(
    cell: str, reducer: DNNReducer, data: dict[str, Any], final: dict[str, float], arguments: dict[str, Any]
) -> dict[str, Any]:
    """Return the content of a cell's training.json.

    Parameters
    ----------
    cell : str
        The cell name.
    reducer : DNNReducer
        The fitted reducer.
    data : dict
        Data files, row counts and read time (s).
    final : dict of str to float
        Final train and validation losses.
    arguments : dict
        The command's arguments.

    Returns
    -------
    dict
        JSON-ready record.
    """
    import torch

    from lpvkit import __version__

    info = dict(reducer.training_info_)
    timings = {k: info.pop(k) for k in list(info) if k.endswith(("_s", "_per_s")) or k in ("cell_flop", "steps", "samples")}
    return jsonable(
        {
            "cell": cell,
            "method": cell.split("/")[0],
            "normalization": reducer.normalization,
            "n_theta_hat": reducer.n_components_,
            "protocol": reducer.protocol_.to_dict(),
            "loss": LOSS_TEXT[reducer.protocol_.loss] + "; "
            "batch_loss = running mean over the epoch's batches, the others at the epoch's end on their monitor rows",
            "l2_penalty": "lambda * sum of squared weights of every weight matrix, added to the loss (Adam weight_decay = 2 lambda)",
            "seed": reducer.random_state,
            "split_seed": reducer.split_seed,
            "history": reducer.history_,
            "timings": timings,
            "training": info,
            "data": data,
            "final": final,
            "versions": {"lpvkit": __version__, "torch": torch.__version__, "numpy": np.__version__, "python": platform.python_version()},
            "arguments": arguments,
        }
    )


def cell_summary(
    cell: str, system: Any, embedding: Any, reducer: DNNReducer, n_train: int, n_validation: int, final: dict[str, float],
) -> dict[str, Any]:
    """The content of a DNN cell's reduction.json, with the same fields reduce-pca writes.

    Parameters
    ----------
    cell : str
        The cell name.
    system : System
        The system.
    embedding : Embedding
        Its embedding.
    reducer : DNNReducer
        The fitted reducer.
    n_train : int
        Training rows.
    n_validation : int
        Validation rows.
    final : dict of str to float
        Final losses.

    Returns
    -------
    dict
        JSON-ready summary.
    """
    method, norm, n = parse_cell(cell)
    info = reducer.training_info_
    return jsonable(
        {
            "method": method,
            "normalization": norm,
            "n": n,
            "name": cell,
            "system": system.name,
            "parameter_hash": system.parameter_hash,
            "route": embedding.route,
            "n_theta": len(embedding.names),
            "n_train": n_train,
            "n_validation": n_validation,
            "protocol": reducer.protocol_.name,
            "seed": int(reducer.random_state),
            "fit_seconds": float(info["group_train_time_s"]) / max(int(info["group_size"]), 1),
            "group_fit_seconds": float(info["group_train_time_s"]),
            "group_size": int(info["group_size"]),
            "final_loss": final,
        }
    )


def train_dnn(args: argparse.Namespace) -> int:
    """Train the requested cells (stacked per protocol) and write their folders.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``train-dnn`` arguments (see `register`).

    Returns
    -------
    int
        Exit status 0.
    """
    from lpvkit.systems import get_system

    cells = list(dict.fromkeys(args.cells or DEFAULT_CELLS))
    parsed = {c: parse_cell(c) for c in cells}
    overrides = parse_settings(args.set or [])
    protocols: dict[str, DNNProtocol] = {cell: method_protocol(method, args.protocol, **overrides)
                                         for cell, (method, _, _) in parsed.items()}
    system = get_system(args.system)
    embedding = system.embedding(args.route)
    names = tuple(embedding.names)
    for cell, (_, _, n) in parsed.items():
        if n > len(names):
            raise ValueError(f"cell {cell}: n = {n} exceeds the {len(names)} scheduling entries")
    out_root = Path(args.out)
    requests = {cell: cell_request(cell, protocols[cell], args, system) for cell in cells}
    if args.from_stack:
        for cell in [c for c in cells if take_from_stack(Path(args.from_stack) / c, out_root / c, requests[c])]:
            print(f"train-dnn: {cell} taken from the stacked training in {args.from_stack} -> {out_root / cell}", flush=True)
            cells.remove(cell)
    if cells:
        train_cells(args, cells, parsed, protocols, requests, system, embedding)
    if args.manifest:
        write_manifest(Path(args.manifest), out_root, requests)
    return 0


def train_cells(
    args: argparse.Namespace, cells: list[str], parsed: dict[str, tuple[str, str, int]], protocols: dict[str, DNNProtocol],
    requests: dict[str, dict[str, Any]], system: Any, embedding: Any,
) -> None:
    """Train `cells` (stacked per protocol) and write each cell's folder under args.out.

    Parameters
    ----------
    args : argparse.Namespace
        The train-dnn arguments (data files, seeds, threads, device, max_rows, out).
    cells : list of str
        The cells to train, e.g. ``dnn/minmax/n3``.
    parsed : dict of str to tuple
        (method, normalization, n) of each cell.
    protocols : dict of str to DNNProtocol
        The protocol of each cell; cells with the same protocol train as one stack.
    requests : dict of str to dict
        What shaped each cell (`stack.cell_request`), written as its request.json.
    system : System
        The system whose Π tables these are.
    embedding : Embedding
        Its embedding (the Γ entry names and the route).

    Returns
    -------
    None
        Each cell folder receives request.json, training.json, model.npz/.mat and, last, reduction.json.
    """
    from ..model_io import save_model
    from .estimator import DNNReducer, fit_many, from_dnn
    from .training_data import loss_layout

    names = tuple(embedding.names)
    need_descent = any(protocols[c].early_stopping for c in cells)
    t_read = time.perf_counter()
    X, Gamma, descent = load_split(args.train, system, names, need_descent)
    rows = subsample(X.shape[0], args.max_rows, args.seed)
    X, Gamma = X[rows], Gamma[rows]
    descent = descent[rows] if descent is not None else None
    X_val = Gamma_val = None
    if args.validation:
        X_val, Gamma_val, _ = load_split(args.validation, system, names, False)
    read_s = time.perf_counter() - t_read
    angles = angle_columns(system)
    arguments = {k: v for k, v in vars(args).items() if k != "handler"}
    out_root = Path(args.out)
    groups: dict[DNNProtocol, list[str]] = {}
    for cell in cells:
        groups.setdefault(protocols[cell], []).append(cell)
    for protocol, group in groups.items():
        reducers = [
            DNNReducer(
                parsed[c][2], parsed[c][1], protocol, cell_seed(args.seed, parsed[c][1], parsed[c][2]), args.seed, angles,
                args.threads, args.device,
            )
            for c in group
        ]
        print(f"train-dnn: {len(group)} cell(s) with protocol {protocol.name!r} on {X.shape[0]} rows: {' '.join(group)}", flush=True)
        report = epoch_reporter(protocol.epochs, X.shape[0], len(group), args.verbose)
        layout = loss_layout(embedding, system, protocol)
        fit_many(
            reducers, X, Gamma, groups=descent, names=names, X_val=X_val, Gamma_val=Gamma_val, progress=report, workers=args.workers,
            layout=layout,
        )
        n_validation = int(X_val.shape[0]) if X_val is not None else 0
        data = {
            "train": str(args.train),
            "validation": str(args.validation) if args.validation else None,
            "rows_train": int(X.shape[0]),
            "rows_validation": n_validation,
            "max_rows": args.max_rows,
            "read_s": read_s,
            "system": system.name,
            "route": embedding.route,
            "angle_columns": list(angles),
        }
        for cell, reducer in zip(group, reducers):
            final = {"train_loss": reducer.loss(X, Gamma)}
            if X_val is not None:
                final["validation_loss"] = reducer.loss(X_val, Gamma_val)
            folder = out_root / cell
            folder.mkdir(parents=True, exist_ok=True)
            (folder / REDUCTION_JSON).unlink(missing_ok=True)  # the folder is incomplete until reduction.json is rewritten
            write_json(folder / REQUEST_JSON, requests[cell])
            with atomic_write(folder / "training.json", "w") as handle:  # not write_json: a diverged run's NaN losses stay
                json.dump(training_record(cell, reducer, data, final, arguments), handle, indent=1)
            model = from_dnn(embedding, reducer, method=cell.split("/")[0])
            save_model(model, folder, extra={"cell": cell, "seed": reducer.random_state})
            write_reduction_json(folder, cell_summary(cell, system, embedding, reducer, int(X.shape[0]), n_validation, final))
            print(
                f"  {cell}: train loss {final['train_loss']:.4g}"
                + (f", validation loss {final['validation_loss']:.4g}" if "validation_loss" in final else "")
                + f"  -> {out_root / cell}",
                flush=True,
            )
        info = reducers[0].training_info_
        print(
            f"  group: {info['group_train_time_s']:.1f} s training, {info['group_gflop_per_s']:.1f} GFLOP/s, "
            f"{info['threads']} thread(s), {info['workers']} worker(s), device {info['device']}",
            flush=True,
        )


def add_training_options(parser: argparse.ArgumentParser) -> None:
    """Add the options of how DNN cells train (protocol, overrides, seed, threads, device, rows, sub-stacks) of every training command.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser; the options land as ``protocol``, ``set``, ``seed``, ``threads``, ``device``, ``max_rows``, ``workers``.
    """
    parser.add_argument("--protocol", default="paper", choices=sorted(PROTOCOLS), help="protocol of the plain 'dnn' cells")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help="protocol override, e.g. --set epochs=20 (repeatable)")
    parser.add_argument("--seed", type=int, default=20261213, help="base seed: per-cell weights/shuffles and the held-out descents")
    parser.add_argument("--threads", type=int, default=None, help="CPU threads (default: $OMP_NUM_THREADS, else torch's default)")
    parser.add_argument("--device", default="auto", help="torch device: auto (CUDA when present), cpu, cuda, cuda:1, ...")
    parser.add_argument("--max-rows", type=int, default=None, help="train on a seeded subsample of this many rows")
    parser.add_argument("--workers", type=int, default=None,
                        help="sub-stacks on CPU, the cells dealt round-robin (default: one per thread; more share the threads)")


def register(subparsers) -> None:
    """Add ``train-dnn`` to the lpvkit command line.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``lpvkit`` subcommand registry.
    """
    parser = subparsers.add_parser("train-dnn", help="train DNN scheduling-reduction cells and write their model folders")
    parser.add_argument("--train", "--pi-train", dest="train", default="results/data/pi_train.parquet", help="training Π table (Parquet)")
    parser.add_argument(
        "--validation", "--pi-validation", dest="validation", default=None, help="validation Π table (Parquet): curves and final loss"
    )
    parser.add_argument("--out", default="results/sweep", help="sweep folder; cells go to OUT/{method}/{norm}/n{n}")
    parser.add_argument("--cells", nargs="+", default=None, help="cells to train, e.g. dnn/std/n1 dnn-fast/minmax/n3 (default: the 20 dnn cells)")
    add_training_options(parser)
    parser.add_argument("--system", default="gprv", help="system whose embedding the Π tables were written for")
    parser.add_argument("--route", default="physical", help="factorization route of that embedding")
    parser.add_argument("--from-stack", default=None, metavar="DIR",
                        help="take each cell from DIR/{cell} if a stacked run trained it with the same settings (moved, used once)")
    parser.add_argument("--manifest", default=None, help="write this JSON (cells, settings) once every cell is done")
    parser.add_argument("--verbose", action="store_true", help="print the progress line after every epoch (default: every 30 s)")
    parser.set_defaults(handler=train_dnn)

"""``lpvkit control-cell``: the inner-loop controller of one cell, synthesized over each of its boxes and flown.

For a cell folder with its regions (regions.npz): the braked trim (GPRV: `lpvkit.systems.gprv.trim` at the
given altitude and symmetric brake), the LQR of the exact model at that trim (the baseline, and the cost
the box bounds are compared with), and per box the best decay rate and the guaranteed-cost gain over the
box's vertex systems (`lpvkit.control.design`), each checked in NumPy. Every gain found, and the trim LQR,
flies a heading step on the nonlinear model (`lpvkit.control.closed_loop`). Writes controller.json (the
figures), controller.npz and controller.mat (per box K, X, the box; the trim; the loop's state order) into
the cell folder.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from lpvkit.cli_options import add_log_option

CONTROLLER_JSON, CONTROLLER_NPZ, CONTROLLER_MAT = "controller.json", "controller.npz", "controller.mat"
SETTLING_BAND = 0.05  # rad: the heading error band of the settling time


def inner_loop_of(system: Any):
    """The system's inner loop and its braked-trim function; a clear error for a system without one."""
    if system.name != "gprv":
        raise ValueError(f"control-cell builds the GPRV's inner loop (a braked trim, heading hold); the system "
                         f"{system.name!r} has none yet: leave control.cells empty in its config")
    from lpvkit.control.design import GPRV_INNER_LOOP
    from lpvkit.systems.gprv import trim

    return GPRV_INNER_LOOP, trim


def control_cell(args: argparse.Namespace) -> int:
    """Synthesize, check and fly the inner-loop controller of one cell over each requested box."""
    import scipy.io

    from lpvkit.cells import CellKey
    from lpvkit.control.closed_loop import step_response
    from lpvkit.control.design import design_box, trim_lqr_at
    from lpvkit.control.polytope import box_vertex_systems
    from lpvkit.io import atomic_write, write_json
    from lpvkit.progress import Progress
    from lpvkit.reduction import load_model
    from lpvkit.regions.scheduling import REGIONS_NPZ, box_key
    from lpvkit.systems import get_system

    folder = Path(args.cell)
    key = CellKey.from_folder(folder)
    regions_file = folder / REGIONS_NPZ
    if not regions_file.is_file():
        raise FileNotFoundError(f"no {REGIONS_NPZ} in {folder}: the cell {key.name} has no regions yet; "
                                f"run snakemake --cores 2 {folder / 'cell.json'}")
    model = load_model(folder)
    system = get_system(model.system_name)
    loop, trim = inner_loop_of(system)
    point = trim(system, args.trim_altitude, delta=(args.trim_brake, args.trim_brake))
    K_trim, lqr_cost = trim_lqr_at(system, point, loop)
    reference = [args.step]
    flight_options = {"reference": reference, "seconds": args.step_seconds}
    baseline = step_response(system, loop, K_trim, point.x, point.u, **flight_options)
    regions = np.load(regions_file)
    arrays: dict[str, np.ndarray] = {"x_trim": point.x, "u_trim": point.u, "lqr_K": K_trim,
                                     "names": np.array(loop.names), "state_scale": loop.state_scale()}
    boxes: dict[str, Any] = {}
    progress = Progress(f"control_cell {key.name}", len(args.boxes), "boxes", args.terminal)
    for box in args.boxes:
        prefix = box_key(box)
        if f"{prefix}.M0_box" not in regions.files:
            raise ValueError(f"{regions_file} has no box {box!r} (it has "
                             f"{sorted({k.split('.')[0].replace('_', '-') for k in regions.files if '.' in k})}): "
                             f"add it to sweep.regions or drop it from control.boxes")
        start = time.perf_counter()
        A_v, B_v, _ = box_vertex_systems(regions[f"{prefix}.M0_box"], regions[f"{prefix}.M_box"], model.n_x)
        design = design_box(A_v, B_v, system.state_names, loop, box=box, decay_rate=args.decay_rate)
        record = design.to_record(lqr_cost)
        cost = design.guaranteed_cost
        if cost.feasible:
            flight = step_response(system, loop, cost.K[0], point.x, point.u, **flight_options)
            record["step"] = flight.to_record(SETTLING_BAND)
            arrays.update({f"{prefix}.K": cost.K[0], f"{prefix}.X": cost.X})
        for name in ("center", "rotation", "lower", "upper"):
            arrays[f"{prefix}.{name}"] = regions[f"{prefix}.{name}"]
        record["seconds"] = time.perf_counter() - start
        boxes[box] = record
        status = (f"decay ≤ {record['max_decay_rate']:.3g} 1/s, cost bound {record['cost_bound']:.4g} "
                  f"({record['cost_bound_over_lqr']:.2f} × trim LQR), heading step settles in "
                  f"{record['step']['settling_time_s']:.1f} s" if cost.feasible
                  else cost.status if cost.status.startswith("infeasible") else f"infeasible: {cost.status}")
        print(f"{key.name} {box}: {status}", flush=True)
        progress.update(len(boxes), f"{box}: {'feasible' if cost.feasible else 'infeasible'}")
    summary = {
        "cell": key.name,
        "trim": {"altitude_m": args.trim_altitude, "brake": args.trim_brake, "summary": point.summary()},
        "loop": {"states": list(loop.states), "integral": list(loop.integral), "scales": dict(loop.scales),
                 "input_scales": list(loop.input_scales)},
        "decay_rate": args.decay_rate,
        "step": {"reference_rad": args.step, "seconds": args.step_seconds, "settling_band_rad": SETTLING_BAND},
        "lqr": {"cost": lqr_cost, "step": baseline.to_record(SETTLING_BAND)},
        "boxes": boxes,
    }
    with atomic_write(folder / CONTROLLER_NPZ, "wb") as handle:
        np.savez(handle, **arrays)
    mat = {"x_trim": point.x, "u_trim": point.u, "lqr_K": K_trim, "names": np.array(loop.names, dtype=object)}
    for box in boxes:
        prefix = box_key(box)
        mat[prefix] = {k.split(".", 1)[1]: v for k, v in arrays.items() if k.startswith(prefix + ".")}
    with atomic_write(folder / CONTROLLER_MAT, "wb") as handle:
        scipy.io.savemat(handle, mat, long_field_names=True, do_compression=True)
    write_json(Path(args.output), summary)  # last: its presence marks the other two complete
    return 0


def register(subparsers) -> None:
    """Add ``control-cell`` to the lpvkit command line."""
    parser = subparsers.add_parser("control-cell", help="synthesize, check and fly a cell's inner-loop LPV controller")
    parser.add_argument("--cell", required=True, help="cell folder with its regions, e.g. results/sweep/pca-ga/minmax/n3")
    parser.add_argument("--boxes", nargs="+", default=["hypercube"], metavar="BOX",
                        help="the boxes to synthesize over (of the cell's regions: hypercube, min-volume, mvee-axes)")
    parser.add_argument("--trim-altitude", type=float, default=1000.0, help="altitude of the braked trim [m]")
    parser.add_argument("--trim-brake", type=float, default=0.25, help="symmetric brake of the trim [1]")
    parser.add_argument("--decay-rate", type=float, default=0.02, help="decay rate the gain guarantees [1/s]")
    parser.add_argument("--step", type=float, default=0.6, help="heading step of the nonlinear check [rad]")
    parser.add_argument("--step-seconds", type=float, default=90.0, help="duration of the heading step [s]")
    parser.add_argument("--output", required=True, help="the cell's controller.json (controller.npz, .mat beside it)")
    add_log_option(parser)
    parser.set_defaults(handler=control_cell)

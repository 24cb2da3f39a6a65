"""The summary table of every sweep cell: error measures, conservatism per box, rank, fit time, flight errors.

One row per cell folder, from the files it holds: cell.json (rank, singular values, fit time,
regions), metrics.json (eqs. 13-14), flight.json (open-loop flight, where flown), regions.json and
training.json (DNN cells) as fallbacks. Missing values stay empty, so a partial sweep still tabulates.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from lpvkit.cells import CELL_JSON, CellKey
from lpvkit.evaluation.errors import PI_METRICS
from lpvkit.io import atomic_write, read_optional_json
from lpvkit.regions.constructions import BOX_NAMES

MEASURES = ("max_e_pi", "rms_e_pi", "max_e_xdot", "rms_e_xdot")
PI_METRIC_MEASURES = tuple(f"{stat}_e_pi_{label}" for label in PI_METRICS.values() for stat in ("max", "rms"))
"""e_Π in the metric of each normalization (raw, std, minmax: `lpvkit.evaluation.errors.PI_METRICS`), one metric for every cell."""
FLIGHT_FIELDS = ("status", "position_error_max_m", "position_error_final_m", "compared_until_s", "touchdown_distance_m",
                 "touchdown_time_error_s", "descents_flown", "descents_landed", "descents_diverged", "survival_min_s",
                 "position_error_max_all_m", "touchdown_distance_max_m")
"""flight.json's fields in the summary (the GPRV's, position in m); a system whose flight position has another unit
adds its own position_error_* columns after the fixed ones (`table_columns`)."""
FLIGHT_POSITION = ("position_error_max_", "position_error_final_", "position_error_max_all_")
DESCENT_DYNAMICS = ("max_real_eig", "exact_max_real_eig", "eig_excess_max", "eig_excess_fraction")
COLUMNS = (
    "method", "normalization", "n", "n_samples", *MEASURES, *(f"{m}_per_sample" for m in MEASURES),
    *PI_METRIC_MEASURES, *(f"{m}_per_sample" for m in PI_METRIC_MEASURES), "numerical_rank", "n_theta",
    "fit_s", *(f"conservatism_{b}" for b in BOX_NAMES), *(f"volume_{b}" for b in BOX_NAMES),
    *(f"flight_{f}" for f in FLIGHT_FIELDS), *DESCENT_DYNAMICS,
)
"""The fixed columns; each trim point of the system adds its own after them (`table_columns`)."""
TRIM_PREFIX = "trim_"  # the trim points' names (System.trim_points) start with it, and so do their columns
CONTROL_PREFIX = "control_"
"""Columns of a cell with an inner-loop controller (controller.json), per box: control_<figure>_<box>."""
CONTROL_FIGURES = ("max_decay_rate", "cost_bound_over_lqr", "settling_s", "saturation_fraction")
"""The best guaranteed decay rate [1/s], the cost bound over the trim LQR's cost, and the heading step on the
nonlinear model: settling time in the band [s] and the fraction of steps with a saturated brake."""
TRIM_KEYS = ("_s2", "max_real_eig")  # per trim: the rate residuals (v̇, ω̇) and the eigenvalues, reduced and exact


def fit_seconds(cell: dict[str, Any], training: dict[str, Any]) -> float | None:
    """The cell's fit time [s]: PCA's fit_seconds, else the DNN's training time."""
    if cell.get("fit_seconds") is not None:
        return float(cell["fit_seconds"])
    timings = training.get("timings", {})
    return float(timings["train_time_s"]) if timings.get("train_time_s") is not None else None


def cell_row(directory: Path | str) -> dict[str, Any]:
    """One summary row from the files of a cell folder."""
    directory = Path(directory)
    key = CellKey.from_folder(directory)
    cell, metrics, flight = (read_optional_json(directory / name) for name in (CELL_JSON, "metrics.json", "flight.json"))
    regions = cell.get("regions") or read_optional_json(directory / "regions.json").get("regions", {})
    row: dict[str, Any] = {"method": key.method, "normalization": key.normalization, "n": key.n}
    row["n_samples"] = metrics.get("n_samples")
    for name in (*MEASURES, *PI_METRIC_MEASURES):
        row[name], row[f"{name}_per_sample"] = metrics.get(name), metrics.get(f"{name}_per_sample")
    row["numerical_rank"], row["n_theta"] = cell.get("numerical_rank"), cell.get("n_theta")
    row["fit_s"] = fit_seconds(cell, read_optional_json(directory / "training.json"))
    for box in BOX_NAMES:
        row[f"conservatism_{box}"] = regions.get(box, {}).get("conservatism")
        row[f"volume_{box}"] = regions.get(box, {}).get("volume")
    for name in FLIGHT_FIELDS:
        row[f"flight_{name}"] = flight.get(name)
    for name in flight:
        if name.startswith(FLIGHT_POSITION) and name not in FLIGHT_FIELDS:
            row[f"flight_{name}"] = flight[name]
    dynamics = metrics.get("dynamics", {})
    for name in DESCENT_DYNAMICS:
        row[name] = dynamics.get("descents", {}).get(name)
    for trim, values in dynamics.get("trims", {}).items():
        if trim.startswith(TRIM_PREFIX):
            row.update({f"{trim}_{key}": value for key, value in values.items() if key.endswith(TRIM_KEYS)})
    row.update(control_columns(read_optional_json(directory / "controller.json"),
                               read_optional_json(directory / "landings.json")))
    return row


def control_columns(controller: dict[str, Any], landings: dict[str, Any] | None = None) -> dict[str, Any]:
    """The summary columns of a cell's controller.json (`CONTROL_FIGURES` per box) and landings.json (the largest
    landing miss per condition and controller, the largest nonlinear-vs-LPV closed-loop deviation per box); none
    without them."""
    columns = {}
    for box, figures in controller.get("boxes", {}).items():
        step = figures.get("step") or {}
        values = (figures.get("max_decay_rate"), figures.get("cost_bound_over_lqr"), step.get("settling_time_s"),
                  step.get("saturation_fraction"))
        columns.update({f"{CONTROL_PREFIX}{name}_{box}": value for name, value in zip(CONTROL_FIGURES, values)})
    for name, conditions in (landings or {}).get("controllers", {}).items():
        columns.update({f"{CONTROL_PREFIX}miss_max_{condition}_{name}": figures["miss_max_m"]
                        for condition, figures in conditions.items()})
    for box, figures in (landings or {}).get("lpv_model", {}).items():
        columns[f"{CONTROL_PREFIX}lpv_deviation_max_{box}"] = figures["deviation_max_m"]
    return columns


def table_columns(rows: Sequence[dict[str, Any]]) -> tuple[str, ...]:
    """`COLUMNS`, then the trim-point and controller columns the rows hold (e.g. trim_5500m_residual_m_s2,
    control_max_decay_rate_hypercube), sorted by name."""
    return (*COLUMNS, *sorted({c for r in rows for c in r if c not in COLUMNS}))


def summary_rows(directories: Iterable[Path | str]) -> list[dict[str, Any]]:
    """Rows of every cell folder that exists, sorted by method, normalization and n."""
    rows = [cell_row(d) for d in directories if Path(d).is_dir()]
    return sorted(rows, key=lambda r: (r["method"], r["normalization"], r["n"]))


def _text(value: Any) -> str:
    """A cell value for CSV: empty for missing, repr-exact floats."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def _short(value: Any) -> str:
    """A cell value for the markdown table: 4 significant digits."""
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else ""
    return "" if value is None else str(value)


def to_csv(rows: Sequence[dict[str, Any]], columns: Sequence[str] | None = None) -> str:
    """The rows as CSV text with a header (columns: `table_columns` of the rows by default)."""
    columns = table_columns(rows) if columns is None else columns
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows([[_text(r.get(c)) for c in columns] for r in rows])
    return buffer.getvalue()


def markdown_table(header: Sequence[str], lines: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured markdown table of text cells."""
    rows = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return "\n".join(rows + ["| " + " | ".join(line) + " |" for line in lines]) + "\n"


def to_markdown(rows: Sequence[dict[str, Any]], columns: Sequence[str] | None = None) -> str:
    """The rows as a GitHub-flavoured markdown table (columns that are empty in every row are left out)."""
    columns = table_columns(rows) if columns is None else columns
    shown = [c for c in columns if any(r.get(c) is not None for r in rows)] or list(columns[:3])
    return markdown_table(shown, [[_short(r.get(c)) for c in shown] for r in rows])


def write_summary(rows: Sequence[dict[str, Any]], csv_path: Path | str, markdown_path: Path | str | None = None) -> None:
    """Write summary.csv (and summary.md) atomically."""
    with atomic_write(csv_path, "w", newline="") as handle:
        handle.write(to_csv(rows))
    if markdown_path is not None:
        with atomic_write(markdown_path, "w") as handle:
            handle.write("# Sweep summary\n\n" + f"{len(rows)} cells. Error measures: paper eqs. 13-14 on the validation Π "
                         "(RMS = sqrt of the sum of squares; *_per_sample = / sqrt(N)); conservatism = (Vol(box) - Vol(hull)) "
                         "/ Vol(hull); flight = open-loop replay of a validation descent's inputs against the nonlinear model "
                         "(errors in m, times in s).\n\n" + to_markdown(rows))

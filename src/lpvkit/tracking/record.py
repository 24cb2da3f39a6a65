"""A sweep cell folder read into what its MLflow run holds: tags, params, metrics, curves, tables, artifacts.

Plain Python (no MLflow), so what gets logged can be checked on its own. The metric names are laid out
for the MLflow UI, which groups a run's charts into sections by the part of the name before the last
'/', sorts the sections by name and puts the names without a '/' last (docs/tracking.md):

- `key/...` (the first section): the few numbers a reviewer compares first, `KEY_METRICS`;
- `loss/...`: the DNN's per-epoch curves (`loss/train`, `loss/validation`, `loss/batch`; step = epoch,
  from 1) and its initial and final losses;
- `open_loop/...`, `spectrum/singular_value` (step k = k-th singular value), `stability/...` (metrics.json's
  dynamics: trims and descents), `timing/...`, `training/...` (lr, epoch_time curves, training facts),
  `other/...`: the rest, each in a section of its own;
- without a '/': exactly the summary table's columns (`lpvkit.evaluation.summary`), which `lpvkit
  compare` reads back (max_e_pi, fit_s, conservatism_hypercube, trim_5500m_residual_m_s2, ...);
- the per-entry errors e_Π (69 on the GPRV) and the per-state errors e_ẋ are tables, not metrics
  (`tables`, logged with mlflow.log_table as tables/e_pi_entries.json and tables/e_xdot_states.json): as
  metrics they made 81 single-bar charts;
- tags: the cell's name parts, text values (flight_status, argmax entries, route, ...); params: the cell's
  name parts, N (n_train, n_validation), seeds, code_version, the DNN protocol (dnn.protocol.*) and every
  config value that shaped the cell (config.*, `lpvkit.tracking.settings`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lpvkit import __version__
from lpvkit.cells import CellKey, read_cell_json
from lpvkit.evaluation.errors import PI_METRICS
from lpvkit.evaluation.summary import CONTROL_PREFIX, TRIM_PREFIX, cell_row
from lpvkit.io import read_optional_json

from .dataset import dataset_entries
from .settings import flatten, param_value, settings_params
from .store import COLUMNS_TAG

# Files of a cell folder logged as the run's artifacts, where present.
ARTIFACTS = ("cell.json", "metrics.json", "model.npz", "model.mat", "regions.json", "regions.npz", "regions.mat",
             "training.json", "flight.json", "flight.npz", "controller.json", "controller.npz", "controller.mat",
             "landings.json", "landings.npz", "landings.png")
MAX_TAG = 5000
_NAME = re.compile(r"[^\w./\- :]+")
_METRICS_SKIP = ("cell", "method", "normalization", "n", "pi_validation", "definitions", "seconds")
_CELL_SKIP = ("method", "normalization", "n", "name", "seed", "regions", "singular_values", "final_loss", "region_data",
              "conservatism_note")
_CELL_PARAMS = ("n_train", "n_validation")
_FLIGHT_SKIP = ("cell", "method", "normalization", "n", "reference", "state_units", "flight", "nonlinear")
_TRAINING_SKIP = ("seed", "split_seed", "torch_version")


@dataclass
class CellRecord:
    """What one cell's MLflow run holds."""

    key: CellKey
    directory: Path
    tags: dict[str, str] = field(default_factory=dict)
    params: dict[str, str] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    curves: dict[str, list[float | None]] = field(default_factory=dict)
    artifacts: list[Path] = field(default_factory=list)
    datasets: list[dict[str, str]] = field(default_factory=list)
    tables: dict[str, dict[str, list[Any]]] = field(default_factory=dict)

    def add(self, name: str, value: Any) -> None:
        """File a scalar by type: a finite number is a metric, text or a bool a tag; None and NaN/inf are left out."""
        name = metric_name(name)
        if isinstance(value, bool):
            self.tags[name] = str(value).lower()
        elif isinstance(value, (int, float)):
            if math.isfinite(value):
                self.metrics[name] = float(value)
        elif isinstance(value, str):
            self.tags[name] = value[:MAX_TAG]

    def add_all(self, values: Mapping[str, Any], prefix: str = "", skip: Sequence[str] = ()) -> None:
        """File every scalar leaf of nested mappings as `add` does (nested keys joined by '/'); lists are left out
    (the per-entry errors and the curves are filed on their own)."""
        for name, value in flatten({k: v for k, v in values.items() if k not in skip}, prefix, "/"):
            if not isinstance(value, (list, dict)):
                self.add(name, value)

    def add_table(self, name: str, columns: Mapping[str, Sequence[Any]]) -> None:
        """A table (equal-length columns), logged as tables/<name>.json; a column of another length raises."""
        lengths = {column: len(values) for column, values in columns.items()}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"{self.key.name}: table {name} has columns of different lengths {lengths}")
        self.tables[name] = {column: list(values) for column, values in columns.items()}


KEY_METRICS = {
    "key/max_e_xdot": "max_e_xdot", "key/rms_e_xdot": "rms_e_xdot", "key/max_e_pi": "max_e_pi", "key/rms_e_pi": "rms_e_pi",
    "key/conservatism": "conservatism_min-volume", "key/flight_survival_s": "flight_survival_min_s",
    "key/eig_excess_max": "eig_excess_max",
}
"""key/ metric -> the summary column it repeats; key/trim_residual_m_s2 (the largest over the trims) is added to them."""
TRIM_RESIDUAL = "key/trim_residual_m_s2"
CURVES = {"train_loss": "loss/train", "val_loss": "loss/validation", "batch_loss": "loss/batch", "singular_values": "spectrum/singular_value"}
"""Step curves under their logged names; the other training history goes to training/<name>."""
_PLACES = (("dynamics/", "stability/"), ("flight_model/", "open_loop/model/"), ("flight_nonlinear/", "open_loop/nonlinear/"),
           ("flight_state_rms/", "open_loop/state_rms/"), ("flight_", "open_loop/"), ("final/", "loss/final_"),
           ("training/initial/", "loss/initial_"), ("training/", "training/"))
_TIMINGS = {"evaluate_s": "timing/evaluate_s", "fit_seconds": "timing/fit_s", "region_seconds": "timing/region_s",
            "group_fit_seconds": "timing/group_fit_s"}


def place(name: str, columns: Sequence[str] = ()) -> str:
    """The logged name of a metric: a summary column (in `columns`) keeps its name, the rest goes to a section."""
    if name in columns or "/" in name and name.split("/", 1)[0] in ("key", "loss", "open_loop", "spectrum", "stability",
                                                                      "timing", "other"):
        return name
    if name in _TIMINGS:
        return _TIMINGS[name]
    for prefix, section in _PLACES:
        if name.startswith(prefix):
            placed = section + name[len(prefix):]
            if section.startswith("loss/"):  # loss/final_train, loss/initial_validation
                placed = placed.removesuffix("_loss")
                placed = placed.removesuffix("_val") + "_validation" if placed.endswith("_val") else placed
            return placed
    return f"other/{name}"


def metric_name(name: str) -> str:
    """A key MLflow accepts (letters, digits, _ - . / : and space): A[6,0] becomes A_6_0."""
    return _NAME.sub("_", name).strip("_")


def _summary(record: CellRecord) -> None:
    """The cell's summary row under the summary table's column names, and the key/ metrics from it."""
    row = cell_row(record.directory)
    for column, value in row.items():
        record.add(column, value)
    dynamic = [column for column in row if column.startswith((TRIM_PREFIX, CONTROL_PREFIX))]
    if dynamic:
        record.tags[COLUMNS_TAG] = ",".join(dynamic)
    for key, column in KEY_METRICS.items():
        record.add(key, row.get(column))
    residuals = [v for c, v in row.items() if c.startswith(TRIM_PREFIX) and c.endswith("_residual_m_s2")
                 and "_exact_" not in c and isinstance(v, (int, float))]
    if residuals:
        record.add(TRIM_RESIDUAL, max(residuals))


def _place_metrics(record: CellRecord, columns: Sequence[str]) -> None:
    """Move every metric that is not a summary column into its section (`place`)."""
    placed: dict[str, float] = {}
    for name, value in record.metrics.items():
        placed.setdefault(place(name, columns), value)
    record.metrics = placed


def _metrics_file(record: CellRecord, metrics: dict[str, Any]) -> None:
    """metrics.json: scalars, per-entry and per-state errors, the evaluation time."""
    record.add_all(metrics, skip=_METRICS_SKIP)
    if "seconds" in metrics:
        record.add("evaluate_s", metrics["seconds"])
    if "e_pi" in metrics:  # the paper's e_Π per entry, and e_Π in the metric of each normalization where recorded
        in_metrics = {k: metrics[k] for k in (f"e_pi_{label}" for label in PI_METRICS.values()) if k in metrics}
        record.add_table("e_pi_entries", {"entry": metrics["entries"], "e_pi": metrics["e_pi"], **in_metrics})
    if "e_xdot" in metrics:
        record.add_table("e_xdot_states", {"state": metrics["states"], "e_xdot": metrics["e_xdot"]})


def _cell_file(record: CellRecord, cell: dict[str, Any]) -> None:
    """cell.json: sizes, timings, provenance tags, N as params, the singular values as a curve."""
    record.add_all(cell, skip=(*_CELL_SKIP, *_CELL_PARAMS))
    for key in _CELL_PARAMS:
        if cell.get(key) is not None:
            record.params[key] = param_value(cell[key])
    if cell.get("singular_values"):
        record.curves[CURVES["singular_values"]] = [float(v) for v in cell["singular_values"]]


def _flight_file(record: CellRecord, flight: dict[str, Any]) -> None:
    """flight.json: the comparison against the nonlinear flight, and each flight's own summary."""
    record.add_all(flight, "flight_", skip=_FLIGHT_SKIP)
    record.add_all(flight.get("flight", {}), "flight_model/")
    record.add_all(flight.get("nonlinear", {}), "flight_nonlinear/")


def _training_file(record: CellRecord, training: dict[str, Any]) -> None:
    """training.json: per-epoch curves, timings, final losses, the protocol and seeds as params."""
    if not training:
        return
    for name, values in training.get("history", {}).items():
        if values:
            record.curves[CURVES.get(name, f"training/{metric_name(name)}")] = [None if v is None else float(v) for v in values]
    record.add_all(training.get("timings", {}), "training/")
    record.add_all(training.get("training", {}), "training/", skip=_TRAINING_SKIP)
    record.add_all(training.get("final", {}), "final/")
    record.params.update(settings_params(training.get("protocol", {}), "dnn.protocol."))
    data = training.get("data", {})
    for name, value in (("seed", training.get("seed")), ("split_seed", training.get("split_seed")),
                        ("rows_train", data.get("rows_train")), ("max_rows", data.get("max_rows"))):
        record.params[f"dnn.{name}"] = param_value(value)
    if "versions" in training:
        record.tags["training/torch"] = str(training["versions"].get("torch"))


def _dataset(record: CellRecord, dataset: Mapping[str, Any]) -> None:
    """The data-set digest: tag dataset_hash, params of each Π table, and the tables as dataset inputs."""
    record.tags["dataset_hash"] = dataset["hash"]
    for name, table in dataset["tables"].items():
        record.params[f"data.{name}.sha256"] = table["sha256"]
        record.params[f"data.{name}.samples"] = param_value(table["metadata"].get("samples"))
    record.datasets = dataset_entries(dataset)


def read_cell(directory: Path | str, settings: Mapping[str, Any] | None = None,
              dataset: Mapping[str, Any] | None = None) -> CellRecord:
    """Read a cell folder (cell.json required; metrics.json, flight.json, training.json where present).

    `settings`: the config values that shaped the cell (`settings.cell_settings`), logged as config.*
    params; `dataset`: the dataset.json record of the Π tables.
    """
    directory = Path(directory)
    key = CellKey.from_folder(directory)
    cell = read_cell_json(directory)  # required: the cell folder is complete
    record = CellRecord(key, directory)
    record.tags.update({"cell": key.name, "method": key.method, "norm": key.normalization, "n": str(key.n),
                        "lpvkit.version": __version__})
    record.params.update({"method": key.method, "normalization": key.normalization, "n": str(key.n), "code_version": __version__})
    _summary(record)
    _metrics_file(record, read_optional_json(directory / "metrics.json"))
    _cell_file(record, cell)
    _flight_file(record, read_optional_json(directory / "flight.json"))
    _training_file(record, read_optional_json(directory / "training.json"))
    if settings:
        record.params.update(settings_params(settings))
    if dataset:
        _dataset(record, dataset)
    _place_metrics(record, list(cell_row(directory)))
    record.artifacts = [directory / name for name in ARTIFACTS if (directory / name).is_file()]
    return record

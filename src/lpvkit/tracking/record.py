"""A sweep cell folder read into what its MLflow run holds: tags, params, metrics, step curves, artifacts.

Plain Python (no MLflow), so what gets logged can be checked on its own. Names:

- the summary table's columns (`lpvkit.evaluation.summary.COLUMNS`) keep their names: numbers are
  metrics (max_e_pi, fit_s, conservatism_hypercube, flight_position_error_max_m, ...), text is a tag
  (method, normalization, flight_status); `lpvkit compare` rebuilds summary.csv from exactly these;
- metrics.json: every other number (log10_n_samples, evaluate_s), the per-entry errors as e_pi/A_6_0
  and the per-state errors as e_xdot/r_x, the arg-max entries as tags;
- cell.json: sizes and timings (n_theta, region_seconds, ...), the singular values as the step curve
  `singular_value` (step k = k-th value), system, route and parameter hash as tags;
- flight.json: flight_* numbers, per-state RMS as flight_state_rms/r_x, the reduced and the nonlinear
  flight's own summaries as flight_model/... and flight_nonlinear/...;
- training.json (DNN cells): per-epoch history as step curves (train_loss, val_loss, batch_loss, lr,
  epoch_time, ...; step = epoch, from 1), timings and run facts as training/..., final losses as final/...,
  the protocol as dnn.protocol.* params and the seeds as dnn.seed, dnn.split_seed params;
- params: the cell's name parts, N (n_train, n_validation), seeds, code_version and every config
  value that shaped the cell (config.*, `lpvkit.tracking.settings`).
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
from lpvkit.evaluation.summary import cell_row
from lpvkit.io import read_optional_json

from .dataset import dataset_entries
from .settings import flatten, param_value, settings_params

# Files of a cell folder logged as the run's artifacts, where present.
ARTIFACTS = ("cell.json", "metrics.json", "model.npz", "model.mat", "regions.json", "regions.npz", "regions.mat",
             "training.json", "flight.json", "flight.npz")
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

    def add_vector(self, prefix: str, names: Sequence[str], values: Sequence[float]) -> None:
        """Per-item metrics prefix/<item> (e.g. e_pi/A_6_0) from parallel name and value lists."""
        if len(names) != len(values):
            raise ValueError(f"{self.key.name}: {len(values)} values of {prefix} for {len(names)} names")
        for name, value in zip(names, values):
            self.add(f"{prefix}/{name}", value)


def metric_name(name: str) -> str:
    """A key MLflow accepts (letters, digits, _ - . / : and space): A[6,0] becomes A_6_0."""
    return _NAME.sub("_", name).strip("_")


def _summary(record: CellRecord) -> None:
    """The cell's summary row under the summary table's column names."""
    for column, value in cell_row(record.directory).items():
        record.add(column, value)


def _metrics_file(record: CellRecord, metrics: dict[str, Any]) -> None:
    """metrics.json: scalars, per-entry and per-state errors, the evaluation time."""
    record.add_all(metrics, skip=_METRICS_SKIP)
    if "seconds" in metrics:
        record.add("evaluate_s", metrics["seconds"])
    if "e_pi" in metrics:
        record.add_vector("e_pi", metrics["entries"], metrics["e_pi"])
    if "e_xdot" in metrics:
        record.add_vector("e_xdot", metrics["states"], metrics["e_xdot"])


def _cell_file(record: CellRecord, cell: dict[str, Any]) -> None:
    """cell.json: sizes, timings, provenance tags, N as params, the singular values as a curve."""
    record.add_all(cell, skip=(*_CELL_SKIP, *_CELL_PARAMS))
    for key in _CELL_PARAMS:
        if cell.get(key) is not None:
            record.params[key] = param_value(cell[key])
    if cell.get("singular_values"):
        record.curves["singular_value"] = [float(v) for v in cell["singular_values"]]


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
            record.curves[metric_name(name)] = [None if v is None else float(v) for v in values]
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
    record.artifacts = [directory / name for name in ARTIFACTS if (directory / name).is_file()]
    return record

"""The workflow config values that shape one sweep cell: logged as the cell run's `config.*` params.

`cell_settings` is called by workflow/rules/track.smk when Snakemake parses the workflow (so it imports
nothing heavy): the workflow writes them as a settings file the cell's logging job reads (rewritten only
when they change), so a change of a value that shapes the cell reruns the cell's logging job, while other
changes (figure formats, other methods' settings) do not.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from typing import Any

from lpvkit.cells import is_dnn

# Top-level config sections every cell depends on (the data it was fitted on and how).
DATA_SECTIONS = ("system", "seed", "embedding", "simulation", "dataset")
# Per-cell keys of the sweep section (methods, normalizations and n are the cell's own name).
SWEEP_KEYS = ("regions", "vertices")
# Evaluation keys that shape a flown cell's flight (the others shape figures only).
FLIGHT_KEYS = ("flight_descent", "flight_duration", "flight_overrun", "record_hz")


def cell_settings(config: Mapping[str, Any], method: str, flown: bool) -> dict[str, Any]:
    """The config values that shaped a cell of `method` (flown: whether the cell has an open-loop flight)."""
    missing = [k for k in (*DATA_SECTIONS, "sweep", "evaluation") if k not in config]
    if missing:
        raise ValueError(f"the workflow config lacks {', '.join(missing)}")
    settings = {key: config[key] for key in DATA_SECTIONS}
    settings["sweep"] = {key: config["sweep"][key] for key in SWEEP_KEYS if key in config["sweep"]}
    if is_dnn(method) and "dnn" in config:
        settings["dnn"] = config["dnn"]
    if flown:
        settings["evaluation"] = {key: config["evaluation"][key] for key in FLIGHT_KEYS if key in config["evaluation"]}
    return settings


def flatten(values: Mapping[str, Any], prefix: str = "", sep: str = ".") -> Iterator[tuple[str, Any]]:
    """(dotted key, leaf) pairs of nested mappings; lists and scalars are leaves."""
    for key, value in values.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            yield from flatten(value, f"{name}{sep}", sep)
        else:
            yield name, value


def param_value(value: Any) -> str:
    """A param's text: strings as they are, everything else as JSON (lists, numbers, null, {})."""
    return value if isinstance(value, str) else json.dumps(value)


def settings_params(settings: Mapping[str, Any], prefix: str = "config.") -> dict[str, str]:
    """The settings as flat MLflow params, e.g. config.simulation.dt = 0.0025."""
    return {key: param_value(value) for key, value in flatten(settings, prefix)}

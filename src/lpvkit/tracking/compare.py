"""The sweep's comparison table read back from MLflow (`lpvkit compare`): the columns of results/summary.csv.

One row per cell: its newest FINISHED active run under the sweep run (the logging keeps one; a run left
RUNNING by a killed job is not counted). Each summary column is the run's metric of that name (the
integer columns back as integers) or else its tag of that name (method, normalization, flight_status),
so `--format csv` gives the same text as summary.csv for the same cell files.

Each config has its own results folder and store (`lpvkit.configuration.results_folder`); `lpvkit compare`
reads the default config's unless given ``--config``, and when the store it reads has no finished cell run
it names the other stores it sees and the command reading each (`other_stores`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .retry import retrying
from .store import (
    COLUMNS_TAG,
    DEFAULT_DB,
    KIND_TAG,
    PARENT_TAG,
    StoreInfo,
    absolute_uri,
    fluent_uri,
    local_stores,
    store_file,
    store_name,
)

if TYPE_CHECKING:
    import pandas as pd

# Summary columns that hold integers (MLflow keeps every metric as a float).
INTEGER_COLUMNS = ("n", "n_samples", "numerical_rank", "n_theta", "flight_descents_flown", "flight_descents_landed",
                   "flight_descents_diverged")
FORMATS = ("table", "csv", "markdown")
KEY_COLUMNS = ("method", "normalization", "n")


class NoCellRuns(ValueError):
    """The store read has no finished cell run under the sweep run (e.g. another config's run wrote elsewhere)."""


def other_stores(read: str | None, root: Path | str, configs: dict[Path, str]) -> list[str]:
    """The local stores under `root` other than `read`, each with the command that compares its runs.

    Parameters
    ----------
    read : str or None
        Tracking URI of the store that was read (None: none was).
    root : Path or str
        The default config's results folder, under which the other configs' results folders lie.
    configs : dict of Path to str
        Config files by their resolved results folder (`lpvkit.configuration.configs_by_results`).

    Returns
    -------
    list of str
        E.g. ``results/quick/mlflow.db: lpvkit compare --config config/quick.yaml``; a store of no known
        config is compared through its results folder's experiment.json (``--store``).
    """
    skip = absolute_uri(read) if read else None
    found = []
    for path in local_stores(root):
        uri = absolute_uri(f"sqlite:///{path}")
        if uri == skip:
            continue
        config = configs.get(path.parent.resolve())
        if config is not None:
            command = f"lpvkit compare --config {config}"
        else:
            command = f"lpvkit compare --store {store_file(path.parent)}"
        found.append(f"{store_name(uri)}: {command}")
    return found


def no_runs_text(what: str, found: Sequence[str]) -> str:
    """'<what>; found <store>: <command>, ...' (or '; no other store under results/'): why nothing is compared, what to run.

    Parameters
    ----------
    what : str
        What is missing, e.g. ``no finished cell runs in results/mlflow.db``.
    found : sequence of str
        `other_stores`.

    Returns
    -------
    str
        One line.
    """
    return f"{what}; found " + "; ".join(found) if found else f"{what}; no other {DEFAULT_DB} found"


def finished_cell_runs(store: StoreInfo) -> pd.DataFrame:
    """The newest FINISHED active run of every cell under the sweep run, as mlflow.search_runs gives it."""
    import mlflow

    with fluent_uri(store.tracking_uri):
        frame = retrying(
            mlflow.search_runs,
            experiment_ids=[store.experiment_id],
            filter_string=f"tags.`{KIND_TAG}` = 'cell' and tags.`{PARENT_TAG}` = '{store.sweep_run_id}' "
            "and attributes.status = 'FINISHED'",
            order_by=["attributes.start_time DESC"],
            what="search the cell runs", store=store.tracking_uri,
        )
    return frame.drop_duplicates("tags.cell", keep="first") if len(frame) else frame


def _value(run: pd.Series, column: str) -> Any:
    """A summary column's value from a run: its metric, else its tag, else None."""
    metric = run.get(f"metrics.{column}")
    if metric is not None and not math.isnan(metric):
        return int(metric) if column in INTEGER_COLUMNS else float(metric)
    tag = run.get(f"tags.{column}")
    return tag if isinstance(tag, str) else None


def summary_rows_from_runs(frame: pd.DataFrame, columns: Sequence[str]) -> list[dict[str, Any]]:
    """Summary rows (the given columns, which include method, normalization and n) from cell runs, sorted as summary.csv."""
    rows = [{column: _value(run, column) for column in columns} for _, run in frame.iterrows()]
    return sorted(rows, key=lambda r: (r["method"], r["normalization"], r["n"]))


def _short(value: Any) -> str:
    """A value for the terminal: 4 significant digits, empty when missing."""
    if value is None:
        return ""
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def text_table(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> str:
    """Rows as an aligned plain-text table (columns that are empty in every row are left out)."""
    shown = [c for c in columns if any(r.get(c) is not None for r in rows)] or list(columns[:3])
    cells = [shown] + [[_short(r.get(c)) for c in shown] for r in rows]
    widths = [max(len(line[k]) for line in cells) for k in range(len(shown))]
    return "\n".join("  ".join(text.rjust(width) for text, width in zip(line, widths)).rstrip() for line in cells) + "\n"


def comparison(store: StoreInfo, output_format: str = "table", columns: Sequence[str] | None = None) -> str:
    """The comparison table of the sweep's cells as text: table (aligned), csv (as summary.csv) or markdown.

    `columns`: summary columns to show after the cell's method, normalization and n (default: all).
    """
    from lpvkit.evaluation.summary import (
        COLUMNS,
        CONTROL_PREFIX,
        TRIM_PREFIX,
        to_csv,
        to_markdown,
    )

    if output_format not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {output_format!r}")
    frame = finished_cell_runs(store)
    dynamic = (f"metrics.{TRIM_PREFIX}", f"metrics.{CONTROL_PREFIX}")  # the columns only some runs have
    logged = {c.removeprefix("metrics.") for c in frame.columns if c.startswith(dynamic)}
    listed = {c for tag in frame.get(f"tags.{COLUMNS_TAG}", ()) if isinstance(tag, str) for c in tag.split(",")}
    known = [*COLUMNS, *sorted(logged | listed)]  # listed: a column empty in every cell has no metric
    unknown = [c for c in columns or () if c not in known]
    if unknown:
        raise ValueError(f"unknown columns {', '.join(unknown)}; the summary columns are {', '.join(known)}")
    chosen = list(dict.fromkeys([*KEY_COLUMNS, *columns])) if columns else known
    rows = summary_rows_from_runs(frame, chosen)
    if not rows:
        raise NoCellRuns(f"no finished cell runs in {store_name(store.tracking_uri)} (experiment {store.experiment_name!r}, "
                         f"sweep run {store.sweep_run_id})")
    if output_format == "csv":
        return to_csv(rows, chosen)
    if output_format == "markdown":
        return to_markdown(rows, chosen)
    return text_table(rows, chosen)

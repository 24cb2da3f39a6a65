"""The parent "sweep" run's content: the summary table, the figures and the workflow config as artifacts.

Logged after every cell (Snakemake rule ``track_sweep``), which also checks that the run track-cells'
cells.json (or a cell's mlflow_run.json) names is still the cell's active run. Artifacts keep their names, so logging again
replaces them: summary/summary.csv, summary/summary.md, summary/summary_table.json (the summary as an
MLflow table, shown as a table in the artifact view), figures/<figure>, config.json. The errors against
n_θ̂ per method (Fig. 3, ``fig3_errors_*.png``) are also logged as images (`ERROR_IMAGES`), which the
run's Model metrics tab shows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from lpvkit import __version__
from lpvkit.io import read_json

from .review import NOTE_TAG, review_link, source_tags
from .store import StoreInfo, client

ERROR_IMAGES = {"fig3_errors_xdot": "errors_vs_n/e_xdot", "fig3_errors_pi": "errors_vs_n/e_pi"}
SUMMARY_TABLE = "summary/summary_table.json"
WIND_TABLE = "wind/study_table.json"
"""The wind study's rows (study.csv, `lpvkit.evaluation.wind_study`) as an MLflow table of the sweep run."""


def _cell_runs(run_files: Sequence[Path | str]) -> dict[str, str]:
    """cell name → run id from cells' mlflow_run.json files or track-cells' cells.json (its "cells")."""
    runs = {}
    for path in run_files:
        record = read_json(path)
        runs.update(record["cells"] if "cells" in record else {record["cell"]: record["run_id"]})
    return runs


def _check_runs(mlflow_client: Any, store: StoreInfo, runs: Mapping[str, str]) -> None:
    """Raise ValueError if a cell's recorded run is not an active FINISHED run under this sweep run."""
    from mlflow.entities import LifecycleStage

    for cell, run_id in runs.items():
        run = mlflow_client.get_run(run_id)
        if run.info.lifecycle_stage != LifecycleStage.ACTIVE or run.info.status != "FINISHED" \
                or run.data.tags.get("mlflow.parentRunId") != store.sweep_run_id:
            raise ValueError(f"the run {run_id} of cell {cell} is no longer its active finished run in this sweep: "
                             f"log it again (snakemake -R <results>/mlflow/cells.json, with the run's --configfile if any)")


def note(runs: Mapping[str, str], summary: Sequence[Path], experiment_id: str = "") -> str:
    """The parent run's description (markdown shown on its page in the UI)."""
    link = f" [Review table]({review_link(experiment_id)}), [comparison charts]({review_link(experiment_id, True)})." \
        if experiment_id else ""
    return (f"lpvkit sweep of {len(runs)} cells, one child run each (tag `cell`).{link} Artifacts: "
            + ", ".join(f"`summary/{Path(p).name}`" for p in summary)
            + f", `{SUMMARY_TABLE}` (the summary as a table), `figures/` (the paper's figures; errors against n per method: "
            "Model metrics, `errors_vs_n`), `config.json` (the workflow config).")


def _log_csv_table(mlflow_client: Any, run_id: str, files: Sequence[Path], name: str) -> bool:
    """The first CSV of ``files`` as the MLflow table ``name`` (replaced on every logging); False when there is none."""
    import pandas as pd

    from .review import log_table

    csv = [p for p in files if p.suffix == ".csv"]
    if not csv:
        return False
    log_table(mlflow_client, run_id, pd.read_csv(csv[0]), name)
    return True


def _log_error_images(mlflow_client: Any, run_id: str, figures: Sequence[Path]) -> list[str]:
    """The error-against-n figures (PNG) as images of the run; the keys logged."""
    from PIL import Image

    keys = []
    for path in figures:
        key = ERROR_IMAGES.get(path.stem)
        if key and path.suffix == ".png":
            with Image.open(path) as image:
                mlflow_client.log_image(run_id, image.convert("RGB"), key=key, step=0)
            keys.append(key)
    return keys


def log_sweep(store: StoreInfo, summary: Sequence[Path | str], figures: Sequence[Path | str],
              config: Mapping[str, Any] | None, run_files: Sequence[Path | str], wind: Sequence[Path | str] = ()) -> dict[str, Any]:
    """Log the sweep's artifacts into the parent run and return the record of what was logged.

    ``wind``: the wind study's files (study.csv, study.json, wind.png), logged under wind/, study.csv also as a table.
    """
    summary, figures, wind = [Path(p) for p in summary], [Path(p) for p in figures], [Path(p) for p in wind]
    missing = [str(p) for p in (*summary, *figures, *wind) if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"missing sweep files: {', '.join(missing)}")
    mlflow_client = client(store.tracking_uri)
    runs = _cell_runs(run_files)
    _check_runs(mlflow_client, store, runs)
    run_id = store.sweep_run_id
    for path in summary:
        mlflow_client.log_artifact(run_id, str(path), "summary")
    for path in figures:
        mlflow_client.log_artifact(run_id, str(path), "figures")
    for path in wind:
        mlflow_client.log_artifact(run_id, str(path), "wind")
    wind_table = _log_csv_table(mlflow_client, run_id, wind, WIND_TABLE)
    table = _log_csv_table(mlflow_client, run_id, summary, SUMMARY_TABLE)
    images = _log_error_images(mlflow_client, run_id, figures)
    if config is not None:
        mlflow_client.log_dict(run_id, dict(config), "config.json")
    tags = {"lpvkit.version": __version__, "lpvkit.cells": str(len(runs)), **source_tags(),
            NOTE_TAG: note(runs, summary, store.experiment_id)}
    for key, value in tags.items():
        mlflow_client.set_tag(run_id, key, value)
    artifacts = ([f"summary/{p.name}" for p in summary] + ([SUMMARY_TABLE] if table else []) + [f"figures/{p.name}" for p in figures]
                 + [f"wind/{p.name}" for p in wind] + ([WIND_TABLE] if wind_table else []))
    return {"run_id": run_id, "experiment_id": store.experiment_id, "tracking_uri": store.tracking_uri,
            "artifacts": artifacts + (["config.json"] if config is not None else []), "cells": runs, "images": images}


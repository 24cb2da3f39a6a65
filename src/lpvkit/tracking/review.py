"""What makes the experiment readable in the MLflow UI (3.18): its kind, descriptions, the code's git commit, a review view.

Plain Python (no MLflow import; `log_table` takes a client): tags and texts, set by `store.init_store` (experiment), `cell.log_cell`
(cell runs) and `sweep.log_sweep` (parent run). docs/tracking.md shows what the UI makes of them.

- `mlflow.experimentKind = custom_model_development`: the experiment's kind, "Machine learning" (MLflow 3's
  UI before 3.18 opens such an experiment on its runs table; 3.18 decides by its own GenAI / Model
  training switch, which the links here set with `WORKFLOW`);
- `mlflow.note.content`: the experiment's, the parent run's and every cell run's description (markdown);
- `mlflow.source.{name,type,git.commit,git.branch}`: the UI's Source and Version columns (the runs are
  created with MlflowClient, which sets none of them);
- `mlflow.sharedViewState.<key>`: a saved view of the runs table and its charts (MLflow's own share
  format: search filter, sort, columns, charts), opened by the link
  `#/experiments/<id>/runs?viewStateShareKey=<key>` that the experiment's description holds.
"""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Mapping
from functools import cache
from pathlib import Path
from typing import Any

EXPERIMENT_KIND_TAG = "mlflow.experimentKind"
EXPERIMENT_KIND = "custom_model_development"
NOTE_TAG = "mlflow.note.content"
SHARED_VIEW_PREFIX = "mlflow.sharedViewState."
REVIEW_VIEW = "lpvkit-review"
SOURCE_NAME = "lpvkit (workflow/rules/track.smk)"
DIRTY_TAG = "lpvkit.git.dirty"
LOGGED_ARTIFACTS_TAG = "mlflow.loggedArtifacts"
KEY_COLUMNS = ("key/max_e_xdot", "key/rms_e_xdot", "key/max_e_pi", "key/rms_e_pi", "key/conservatism",
               "key/flight_survival_s", "key/trim_residual_m_s2", "key/eig_excess_max")
"""The metrics the review view shows as columns, in this order (`record.KEY_METRICS` says what each is)."""
CELL_FILTER = "tags.`lpvkit.kind` = 'cell'"


def method_description(method: str) -> str:
    """What a method is, for a cell run's description.

    A PCA-family method: the first sentence of its fit's docstring (one source:
    `lpvkit.reduction.pca_methods.PCA_REGISTRY`) and its route when it has one; a DNN: its loss and protocol
    preset (`lpvkit.reduction.dnn.protocol.method_protocol`).
    """
    from lpvkit.cells import DNN_METHOD, is_dnn
    from lpvkit.reduction.pca_methods import PCA_REGISTRY

    entry = PCA_REGISTRY.get(method)
    if entry is not None and entry.fit.__doc__:
        text = " ".join(entry.fit.__doc__.split("\n\n")[0].split()).rstrip(".")
        text = text[0].lower() + text[1:] if text[1:2].islower() else text  # "Touchdown-weighted" but "PCA's"
        return text + (f", on the `{entry.route}` factorization" if entry.route else "")
    if method == DNN_METHOD:
        return "the paper's DNN auto-encoder of Γ (protocol: config dnn.protocol)"
    if is_dnn(method):
        from lpvkit.reduction.dnn.protocol import method_protocol

        protocol = method_protocol(method)
        what = "the paper's DNN auto-encoder of Γ"
        if protocol.loss == "xdot":
            what = "the DNN trained on the ẋ loss" + (" in metres of touchdown (pca-tdk-ls's row sizes)"
                                                     if protocol.xdot_scale == "touchdown" else "")
        return f"{what}, protocol preset `{method.removeprefix(f'{DNN_METHOD}-')}`"
    return f"method `{method}` (docs/reduction.md)"


def model_name(cell: str) -> str:
    """The logged model's name of a cell: pca/minmax/n3 -> pca-minmax-n3."""
    return cell.replace("/", "-")


@cache
def repository_root() -> Path | None:
    """The git work tree lpvkit is imported from, or None (an installed copy)."""
    here = Path(__file__).resolve().parent
    try:
        top = subprocess.run(["git", "-C", str(here), "rev-parse", "--show-toplevel"], capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return Path(top) if top else None


@cache
def source_tags() -> dict[str, str]:
    """MLflow's source tags for the code that logs: the git commit and branch of lpvkit's work tree, and
    whether it had uncommitted changes (lpvkit.git.dirty); only the source name and type outside git."""
    tags = {"mlflow.source.name": SOURCE_NAME, "mlflow.source.type": "LOCAL"}
    root = repository_root()
    if root is None:
        return tags

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=30,
                              check=True).stdout.strip()

    try:
        tags["mlflow.source.git.commit"] = git("rev-parse", "HEAD")
        tags["mlflow.source.git.branch"] = git("rev-parse", "--abbrev-ref", "HEAD")
        tags[DIRTY_TAG] = str(bool(git("status", "--porcelain", "--untracked-files=no"))).lower()
    except (OSError, subprocess.SubprocessError):
        pass
    return tags


def _rows(frame: Any) -> list[list[Any]]:
    """A DataFrame's rows as JSON values, exactly (pandas' own JSON writer rounds to 15 decimals); NaN -> null."""
    def value(v: Any) -> Any:
        v = v.item() if hasattr(v, "item") else v
        return None if isinstance(v, float) and math.isnan(v) else v

    return [[value(v) for v in row] for row in frame.itertuples(index=False)]


def log_table(mlflow_client: Any, run_id: str, frame: Any, artifact_file: str) -> None:
    """A DataFrame as an MLflow table that a second logging replaces.

    mlflow.log_table appends the rows to a table already logged under the same name, so logging the
    sweep again would double the summary table; this writes the same file (pandas' "split" JSON, which
    the UI reads as a table; the numbers exact) with log_artifact, which replaces it, and sets the tag log_table sets.
    """
    import tempfile

    folder, _, name = artifact_file.rpartition("/")
    with tempfile.TemporaryDirectory(prefix="lpvkit-table-") as scratch:
        path = Path(scratch) / name
        path.write_text(json.dumps({"columns": [str(c) for c in frame.columns], "data": _rows(frame)}, allow_nan=False))
        mlflow_client.log_artifact(run_id, str(path), folder or None)
    run = mlflow_client.get_run(run_id)
    logged = json.loads(run.data.tags.get(LOGGED_ARTIFACTS_TAG, "[]"))
    if not any(entry.get("path") == artifact_file for entry in logged):
        logged.append({"path": artifact_file, "type": "table"})
        mlflow_client.set_tag(run_id, LOGGED_ARTIFACTS_TAG, json.dumps(logged))


def _number(value: Any) -> str:
    return "—" if value is None else f"{value:.4g}" if isinstance(value, float) else str(value)


def cell_note(cell: str, method: str, metrics: Mapping[str, float], tags: Mapping[str, str]) -> str:
    """A cell run's description: what the cell is, its key numbers, where its files and model are."""
    method_text = method_description(method)
    _, norm, n = cell.split("/")
    status = tags.get("flight_status")
    rows = [("max e_ẋ / RMS e_ẋ", f"{_number(metrics.get('key/max_e_xdot'))} / {_number(metrics.get('key/rms_e_xdot'))}"),
            ("max e_Π / RMS e_Π", f"{_number(metrics.get('key/max_e_pi'))} / {_number(metrics.get('key/rms_e_pi'))}"),
            ("conservatism (min-volume box)", _number(metrics.get("key/conservatism"))),
            ("largest trim residual [m/s²]", _number(metrics.get("key/trim_residual_m_s2"))),
            ("spurious eigenvalue excess [1/s]", _number(metrics.get("key/eig_excess_max")))]
    if status:
        rows.append(("open-loop flight", f"{status}, shortest survival {_number(metrics.get('key/flight_survival_s'))} s"))
    table = "\n".join(f"| {name} | {value} |" for name, value in rows)
    return (f"**{cell}**: {method_text}, {norm} normalization, n_θ̂ = {n[1:]}.\n\n| measure | value |\n| --- | --- |\n"
            f"{table}\n\nFiles: `results/sweep/{cell}/` (artifacts); per-entry and per-state errors: `tables/`; "
            f"the model: logged model `{model_name(cell)}` (θ̂ = ψ̂(x, u)). Metric names: docs/tracking.md.")


def review_view(sweep_run_id: str) -> dict[str, Any]:
    """The shared view state of the review view: the cell runs flat (the parent run filtered out), sorted by
    RMS e_ẋ, the key metrics as columns, and in the chart view the comparison charts."""
    def chart(uuid: str, kind: str, section: str, **fields: Any) -> dict[str, Any]:
        return {"uuid": uuid, "type": kind, "runsCountToCompare": 500, "metricSectionId": section, "deleted": False,
                "isGenerated": False, **fields}

    scatter = [chart(f"lpvkit-n-{m}", "SCATTER", "lpvkit-key", xaxis={"key": "n", "type": "PARAM"},
                     yaxis={"key": m, "type": "METRIC"}) for m in ("key/rms_e_xdot", "key/max_e_xdot", "key/rms_e_pi", "key/conservatism")]
    parallel = chart("lpvkit-parallel", "PARALLEL", "lpvkit-key", selectedParams=["method", "normalization", "n"],
                     selectedMetrics=["key/rms_e_xdot", "key/max_e_pi", "key/conservatism"], showAllRuns=True)
    losses = [chart(f"lpvkit-{m}", "LINE", "lpvkit-loss", metricKey=m, selectedMetricKeys=[m], xAxisKey="step",
                    scaleType="log", lineSmoothness=0, useGlobalXaxisKey=False, useGlobalLineSmoothing=False,
                    range={}, displayName=m) for m in ("loss/train", "loss/validation")]
    sections = [{"uuid": "lpvkit-key", "name": "Key metrics against n", "display": True, "isReordered": True,
                 "deleted": False, "isGenerated": False},
                {"uuid": "lpvkit-loss", "name": "DNN loss curves", "display": True, "isReordered": True,
                 "deleted": False, "isGenerated": False}]
    return {
        "searchFilter": CELL_FILTER + f" and tags.`mlflow.parentRunId` = '{sweep_run_id}'",
        "orderByKey": "metrics.`key/rms_e_xdot`",
        "orderByAsc": True,
        "lifecycleFilter": "Active",
        "selectedColumns": ["params.`method`", "params.`normalization`", "params.`n`",
                            *(f"metrics.`{key}`" for key in KEY_COLUMNS), "attributes.`Version`", "attributes.`Models`"],
        "runsHiddenMode": "SHOW_ALL",
        "compareRunCharts": [*scatter, parallel, *losses],
        "compareRunSections": sections,
        "isAccordionReordered": True,
        "hideEmptyCharts": True,
        "viewMaximized": False,
        "runListHidden": False,
    }


WORKFLOW = "workflowType=machine_learning"
"""MLflow 3.18's UI picks an experiment's pages by its own GenAI / Model training switch (stored in the
browser, GenAI by default; this URL parameter sets it), not by the experiment's kind tag."""


def experiment_link(experiment_id: str) -> str:
    """The UI route of the experiment's runs table, with the Model training switch on."""
    return f"#/experiments/{experiment_id}/runs?{WORKFLOW}"


def review_link(experiment_id: str, chart: bool = False) -> str:
    """The UI route of the review view (relative to the server's address)."""
    return (f"#/experiments/{experiment_id}/runs?{WORKFLOW}&viewStateShareKey={REVIEW_VIEW}"
            + ("&compareRunsMode=CHART" if chart else ""))


def experiment_note(experiment_name: str, experiment_id: str, sweep_name: str) -> str:
    """The experiment's description, shown above its runs table: what it holds and the review links."""
    return (f"lpvkit sweep **{experiment_name}**: one run per sweep cell (`method/norm/n`), children of the parent "
            f"run `{sweep_name}`.\n\n"
            f"- [Review table]({review_link(experiment_id)}): every cell, its key metrics as columns, sorted by RMS e_ẋ.\n"
            f"- [Comparison charts]({review_link(experiment_id, chart=True)}): key metrics against n per method, "
            "parallel coordinates, the DNN loss curves.\n\n"
            "Metric sections: `key/` first, `loss/` (DNN curves, step = epoch), then the details; the names without a "
            "section are the columns of `results/summary.csv`. The parent run holds the summary table and figures.")


def experiment_tags(experiment_name: str, experiment_id: str, sweep_name: str, sweep_run_id: str) -> dict[str, str]:
    """Every tag the experiment gets for the review (set again on every init: idempotent)."""
    return {EXPERIMENT_KIND_TAG: EXPERIMENT_KIND,
            NOTE_TAG: experiment_note(experiment_name, experiment_id, sweep_name),
            SHARED_VIEW_PREFIX + REVIEW_VIEW: json.dumps(review_view(sweep_run_id), separators=(",", ":"))}

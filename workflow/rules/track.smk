"""MLflow tracking of the sweep (docs/tracking.md): one experiment, a parent "sweep" run, one run per cell.

mlflow_init creates the store, the experiment and the parent run once, before any logging job (two
MLflow races make concurrent creation unsafe); mlflow_dataset digests the Π tables; track_cells logs, one
job per method and one process per job, the method's cells whose run is missing or out of date (replacing
the cell's previous run; the others keep theirs), and writes each logged cell's mlflow_run.json and
mlflow/cells/{method}.json (cell → run id of each of its cells; lpvkit.tracking.batch); track_sweep logs
the summary table, the figures and the config into the parent run. The tracking URI is resolved here, env
MLFLOW_TRACKING_URI first, and is a param of every rule: pointing at another store reruns the logging.
"""

from lpvkit.tracking.settings import cell_settings
from lpvkit.tracking.store import resolve_tracking_uri, store_file

MLFLOW = config["mlflow"]
TRACKING_URI = resolve_tracking_uri(MLFLOW["tracking_uri"], RESULTS)
MLFLOW_STORE = str(store_file(RESULTS))
MLFLOW_DATASET = results("mlflow", "dataset.json")
MLFLOW_CELLS = [results("mlflow", "cells", f"{method}.json") for method in SWEEP["methods"]]  # one logging job per method
MLFLOW_SWEEP = results("mlflow", "sweep.json")
CELL_FILES = ["cell.json", "model.npz", "model.mat", "regions.json", "regions.npz", "regions.mat", "metrics.json"]


def method_keys(method):
    """The sweep cells of one method."""
    return [key for key in SWEEP_KEYS if key.method == method]


def track_settings(method):
    """The settings file of a method's cells (cell name → the config values its run logs as config.* params).

    A change of a value that shapes some of them reruns that method's logging job, which logs those cells
    again, no others."""
    cells = {key.name: cell_settings(config, method, key.name in FLIGHT_CELLS) for key in method_keys(method)}
    return settings_file(f"track-cells-{method}", cells)


# Registered at parse time, so that every settings file can be a target by itself.
for _method in SWEEP["methods"]:
    track_settings(_method)


def logged_files(key):
    """The files of a cell that its run logs: flight files where the cell is flown, controller files where it has
    one, training.json for DNN cells."""
    names = CELL_FILES + (["flight.json", "flight.npz"] if key.name in FLIGHT_CELLS else [])
    names += CONTROL_FILES if key.name in CONTROL_CELLS else []
    names += ["training.json"] if is_dnn(key.method) else []
    return [results("sweep", key.name, name) for name in names]


rule mlflow_init:
    message:
        "mlflow_init: the MLflow store, experiment and sweep run (log {log})"
    output:
        MLFLOW_STORE,
    params:
        uri=TRACKING_URI,
        experiment=MLFLOW["experiment"],
        sweep=MLFLOW["sweep_run"],
        artifacts="" if MLFLOW["artifacts"] is None else f"--artifacts {MLFLOW['artifacts']}",
        code=code_digest("lpvkit.tracking.cli"),
    log:
        results("logs", "mlflow", "init.log"),
    benchmark:
        results("benchmarks", "mlflow", "init.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{LPVKIT} track-init --tracking-uri {params.uri:q} --results {RESULTS} --experiment {params.experiment:q} "
        "--sweep-run {params.sweep:q} {params.artifacts} --output {output} > {log} 2>&1"


rule mlflow_dataset:
    message:
        "mlflow_dataset: the Π tables' digests and their dataset rows in MLflow (log {log})"
    input:
        store=MLFLOW_STORE,
        train=results("data", "pi_train.parquet"),
        validation=results("data", "pi_validation.parquet"),
    output:
        MLFLOW_DATASET,
    params:
        uri=TRACKING_URI,
        code=code_digest("lpvkit.tracking.cli"),
    log:
        results("logs", "mlflow", "dataset.log"),
    benchmark:
        results("benchmarks", "mlflow", "dataset.tsv")
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    shell:
        "{LPVKIT} track-dataset --store {input.store} --pi-train {input.train} --pi-validation {input.validation} "
        "--output {output} > {log} 2>&1"


rule track_cells:
    message:
        "track_cells {wildcards.method}: log to MLflow, in one process, the method's cells whose run is missing or out "
        "of date (log {log})"
    input:
        cells=lambda wildcards: [path for key in method_keys(wildcards.method) for path in logged_files(key)],
        store=MLFLOW_STORE,
        dataset=MLFLOW_DATASET,
        validation=results("data", "pi_validation.parquet"),
        settings=lambda wildcards: track_settings(wildcards.method),
    output:
        results("mlflow", "cells", "{method}.json"),
    wildcard_constraints:
        method=CELL_WILDCARDS["method"],
    params:
        cells=lambda wildcards: [results("sweep", key.name) for key in method_keys(wildcards.method)],
        uri=TRACKING_URI,
        code=code_digest("lpvkit.tracking.cli"),
    log:
        results("logs", "mlflow", "cells", "{method}.log"),
    benchmark:
        results("benchmarks", "mlflow", "cells", "{method}.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    shell:
        "{LPVKIT} track-cells --store {input.store} --tracking-uri {params.uri:q} --cells {params.cells} "
        "--settings {input.settings} --dataset {input.dataset} --pi-validation {input.validation} --output {output} "
        # a long job on the default run: its progress lines (cells, rate, ETA every 30 s) go to the terminal too
        "--log {log}"


rule track_sweep:
    message:
        "track_sweep: the summary, the figures and the config into the sweep's MLflow run (log {log})"
    input:
        store=MLFLOW_STORE,
        csv=results("summary.csv"),
        md=results("summary.md"),
        figures=FIGURES,
        runs=MLFLOW_CELLS,
        config=settings_file("config", config),
    output:
        MLFLOW_SWEEP,
    params:
        uri=TRACKING_URI,
        code=code_digest("lpvkit.tracking.cli"),
    log:
        results("logs", "mlflow", "sweep.log"),
    benchmark:
        results("benchmarks", "mlflow", "sweep.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{LPVKIT} track-sweep --store {input.store} --summary {input.csv} {input.md} --figures {input.figures} "
        "--runs {input.runs} --config {input.config} --output {output} > {log} 2>&1"


ALL_TARGETS.extend([*MLFLOW_CELLS, MLFLOW_SWEEP])

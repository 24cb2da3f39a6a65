"""MLflow tracking of the sweep (docs/tracking.md): one experiment, a parent "sweep" run, one run per cell.

mlflow_init creates the store, the experiment and the parent run once, before any logging job (two
MLflow races make concurrent creation unsafe); mlflow_dataset digests the Π tables; track_cells logs, in
one process, every cell whose run is missing or out of date (replacing the cell's previous run; the
others keep theirs), writes each logged cell's mlflow_run.json and mlflow/cells.json (cell → run id of
every cell; lpvkit.tracking.batch); track_sweep logs the
summary table, the figures and the config into the parent run. The tracking URI is resolved here, env
MLFLOW_TRACKING_URI first, and is a param of every rule: pointing at another store reruns the logging.
"""

from lpvkit.tracking.settings import cell_settings
from lpvkit.tracking.store import resolve_tracking_uri, store_file

MLFLOW = config["mlflow"]
TRACKING_URI = resolve_tracking_uri(MLFLOW["tracking_uri"], RESULTS)
MLFLOW_STORE = str(store_file(RESULTS))
MLFLOW_DATASET = results("mlflow", "dataset.json")
MLFLOW_CELLS = results("mlflow", "cells.json")
MLFLOW_SWEEP = results("mlflow", "sweep.json")
CELL_FILES = ["cell.json", "model.npz", "model.mat", "regions.json", "regions.npz", "regions.mat", "metrics.json"]


# Every cell's settings in one file (cell name → settings): what track-cells logs as the cell's config.* params.
# A change of a value that shapes some cells reruns the job, and the job logs those cells again, no others.
TRACK_SETTINGS = settings_file(
    "track-cells", {key.name: cell_settings(config, key.method, key.name in FLIGHT_CELLS) for key in SWEEP_KEYS}
)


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
        "track_cells: log to MLflow, in one process, every cell whose run is missing or out of date (log {log})"
    input:
        cells=[path for key in SWEEP_KEYS for path in logged_files(key)],
        store=MLFLOW_STORE,
        dataset=MLFLOW_DATASET,
        validation=results("data", "pi_validation.parquet"),
        settings=TRACK_SETTINGS,
    output:
        MLFLOW_CELLS,
    params:
        cells=[results("sweep", cell) for cell in SWEEP_CELLS],
        uri=TRACKING_URI,
        code=code_digest("lpvkit.tracking.cli"),
    log:
        results("logs", "mlflow", "cells.log"),
    benchmark:
        results("benchmarks", "mlflow", "cells.tsv")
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
        wind=WIND_FILES,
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
        "--runs {input.runs} --config {input.config} --wind {input.wind} --output {output} > {log} 2>&1"


ALL_TARGETS.extend([MLFLOW_CELLS, MLFLOW_SWEEP])

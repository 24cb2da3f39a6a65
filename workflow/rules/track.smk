"""MLflow tracking of the sweep (docs/tracking.md): one experiment, a parent "sweep" run, one run per cell.

mlflow_init creates the store, the experiment and the parent run once, before any logging job (two
MLflow races make concurrent creation unsafe); mlflow_dataset digests the Π tables; track_cell logs one
cell (replacing the cell's previous run) and writes its mlflow_run.json; track_sweep logs the summary
table, the figures and the config into the parent run. The tracking URI is resolved here, env
MLFLOW_TRACKING_URI first, and is a param of every rule: pointing at another store reruns the logging.
"""

from lpvkit.tracking.settings import cell_settings
from lpvkit.tracking.store import resolve_tracking_uri, store_file

MLFLOW = config["mlflow"]
TRACKING_URI = resolve_tracking_uri(MLFLOW["tracking_uri"], RESULTS)
MLFLOW_STORE = str(store_file(RESULTS))
MLFLOW_DATASET = results("mlflow", "dataset.json")
MLFLOW_SWEEP = results("mlflow", "sweep.json")
CELL_FILES = ["cell.json", "model.npz", "model.mat", "regions.json", "regions.npz", "regions.mat", "metrics.json"]


def track_settings(key):
    """The settings file of a cell's run: the config values that shaped the cell (its method's, its flight's)."""
    flown = key.name in FLIGHT_CELLS
    return settings_file(f"track-cell-{key.method}" + ("-flown" if flown else ""), cell_settings(config, key.method, flown))


# Registered at parse time, so that every settings file can be a target by itself.
for _key in SWEEP_KEYS:
    track_settings(_key)


def track_inputs(wildcards):
    """The files of one cell that its run logs: flight files where the cell is flown, controller files where it has
    one, training.json for DNN cells."""
    cell = cell_key(wildcards).name
    names = CELL_FILES + (["flight.json", "flight.npz"] if cell in FLIGHT_CELLS else [])
    names += CONTROL_FILES if cell in CONTROL_CELLS else []
    names += ["training.json"] if is_dnn(wildcards.method) else []
    return {name.replace(".", "_"): results("sweep", cell, name) for name in names}


rule mlflow_init:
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


rule track_cell:
    input:
        unpack(track_inputs),
        store=MLFLOW_STORE,
        dataset=MLFLOW_DATASET,
        validation=results("data", "pi_validation.parquet"),
        settings=lambda wc: track_settings(cell_key(wc)),
    output:
        cell_file("mlflow_run.json"),
    wildcard_constraints:
        **CELL_WILDCARDS,
    params:
        outdir=cell_folder,
        uri=TRACKING_URI,
        code=code_digest("lpvkit.tracking.cli"),
    log:
        results("logs", "mlflow", "{method}", "{norm}", "n{n}.log"),
    benchmark:
        results("benchmarks", "mlflow", "{method}-{norm}-n{n}.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "{LPVKIT} track-cell --store {input.store} --tracking-uri {params.uri:q} --cell {params.outdir} "
        "--settings {input.settings} --dataset {input.dataset} --pi-validation {input.validation} --output {output} "
        "> {log} 2>&1"


rule track_sweep:
    input:
        store=MLFLOW_STORE,
        csv=results("summary.csv"),
        md=results("summary.md"),
        figures=FIGURES,
        runs=sweep_files("mlflow_run.json"),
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


ALL_TARGETS.extend(sweep_files("mlflow_run.json") + [MLFLOW_SWEEP])

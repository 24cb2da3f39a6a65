"""Scheduling-dimension reduction: one job per sweep cell results/sweep/{method}/{norm}/n{n}/, writing its
model and reduction.json (the regions stage, regions.smk, then writes its regions and cell.json).

PCA cells fit in their own job. DNN cells train together in one stacked job (train_dnn_stack, fast), then
one job per cell takes its result into the sweep; that job trains the cell alone when it is rerun by
itself (`snakemake -R results/sweep/dnn/minmax/n3/model.npz`), with the same numbers.
"""

PCA_CELLS = [key.name for key in SWEEP_KEYS if is_pca(key.method)]


rule reduce_pca:
    message:
        f"reduce_pca {CELL_NAME}: fit the reduced model (log {{log}})"
    input:
        train=results("data", "pi_train.parquet"),
        validation=results("data", "pi_validation.parquet"),
    output:
        model=cell_file("model.npz"),
        mat=cell_file("model.mat"),
        reduction=cell_file("reduction.json"),
    wildcard_constraints:
        **PCA_WILDCARDS,
    params:
        outdir=cell_folder,
        route=config["embedding"]["route"],
        code=code_digest("lpvkit.reduction.cli"),
    log:
        results("logs", "sweep", "{method}", "{norm}", "n{n}.log"),
    benchmark:
        results("benchmarks", "sweep", "{method}-{norm}-n{n}.tsv")
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    shell:
        "{LPVKIT} reduce-pca --system {SYSTEM} --route {params.route} --pi-train {input.train} "
        "--pi-validation {input.validation} --method {wildcards.method} --normalization {wildcards.norm} "
        "--n {wildcards.n} --output {params.outdir} > {log} 2>&1"


DNN = config["dnn"]
DNN_CELLS = [key.name for key in SWEEP_KEYS if is_dnn(key.method)]
DNN_STACK = results("dnn-stack")
DNN_MANIFEST = results("dnn-stack", "manifest.json")
# Every core of a local run (--cores); on a cluster the profile sets the threads per job (set-threads).
DNN_THREADS = workflow.cores or 8


def dnn_settings():
    """The config's protocol overrides as train-dnn --set KEY=VALUE options (lists comma-separated)."""
    def text(value):
        if isinstance(value, bool):
            return str(value).lower()
        return ",".join(map(str, value)) if isinstance(value, list) else str(value)

    return " ".join(f"--set {key}={text(value)}" for key, value in DNN["settings"].items())


# How DNN cells train (dnn: in the config), for every command that trains them (train-dnn, wind-cell) beside --seed.
DNN_TRAINING_ARGS = (
    f"--protocol {DNN['protocol']} {dnn_settings()} --device {DNN['device']} "
    + ("" if DNN["max_rows"] is None else f"--max-rows {DNN['max_rows']}")
)
DNN_ARGS = f"--system {SYSTEM} --route {config['embedding']['route']} --seed {config['seed']} " + DNN_TRAINING_ARGS


rule train_dnn_stack:
    message:
        "train_dnn_stack: every DNN cell trained together on {threads} threads; epoch, rate and ETA lines follow (log {log})"
    input:
        train=results("data", "pi_train.parquet"),
        validation=results("data", "pi_validation.parquet"),
    output:
        DNN_MANIFEST,
    params:
        args=DNN_ARGS,
        cells=" ".join(DNN_CELLS),
        code=code_digest("lpvkit.reduction.dnn.cli"),
    log:
        results("logs", "sweep", "dnn-stack.log"),
    benchmark:
        results("benchmarks", "dnn-stack", "dnn-stack.tsv")
    threads: DNN_THREADS
    resources:
        mem_mb=8000,
        runtime=360,
    shell:
        "{LPVKIT} train-dnn --train {input.train} --validation {input.validation} {params.args} --threads {threads} "
        # the stack is the run's longest job: its progress lines (epoch, rate, ETA every 30 s) go to the terminal too
        "--cells {params.cells} --out {DNN_STACK} --manifest {output} 2>&1 | tee {log}"


rule train_dnn:
    message:
        f"train_dnn {CELL_NAME}: the cell's DNN, from the stack (log {{log}})"
    input:
        train=results("data", "pi_train.parquet"),
        validation=results("data", "pi_validation.parquet"),
        stack=DNN_MANIFEST if DNN["train_together"] else [],
    output:
        model=cell_file("model.npz"),
        mat=cell_file("model.mat"),
        training=cell_file("training.json"),
        reduction=cell_file("reduction.json"),
    wildcard_constraints:
        **DNN_WILDCARDS,
    params:
        args=DNN_ARGS,
        stack=f"--from-stack {DNN_STACK}" if DNN["train_together"] else "",
        code=code_digest("lpvkit.reduction.dnn.cli"),
    log:
        results("logs", "sweep", "{method}", "{norm}", "n{n}.log"),
    benchmark:
        results("benchmarks", "sweep", "{method}-{norm}-n{n}.tsv")
    threads: DNN_THREADS
    resources:
        mem_mb=4000,
        runtime=120,
    shell:
        "{LPVKIT} train-dnn --train {input.train} --validation {input.validation} {params.args} --threads {threads} "
        "--cells {wildcards.method}/{wildcards.norm}/n{wildcards.n} {params.stack} --out {RESULTS}/sweep > {log} 2>&1"

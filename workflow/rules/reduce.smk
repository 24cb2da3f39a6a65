"""Scheduling-dimension reduction: one job per sweep cell results/sweep/{method}/{norm}/n{n}/, writing its
model and reduction.json (the regions stage, regions.smk, then writes its regions and cell.json).

PCA cells fit in their own job. DNN cells train together in stacked jobs (train_dnn_stack, fast): the
stack is dealt round-robin into dnn.stack_jobs parts, one job each (by default one per core, on one
thread: a one-core job starts as soon as Π is written, where a job asking for every core waits until no
one-core job is ready). Then one job per cell takes its result into the sweep; that job trains the cell
alone, on its part's threads, when it is rerun by itself
(`snakemake -R results/sweep/dnn/minmax/n3/model.npz`), with the same numbers to float32 round-off.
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
    priority: control_priority
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    shell:
        "{LPVKIT} reduce-pca --system {SYSTEM} --route {params.route} --pi-train {input.train} "
        "--pi-validation {input.validation} --method {wildcards.method} --normalization {wildcards.norm} "
        "--n {wildcards.n} --output {params.outdir} > {log} 2>&1"


DNN = config["dnn"]
DNN_KEYS = [key for key in SWEEP_KEYS if is_dnn(key.method)]
DNN_CELLS = [key.name for key in DNN_KEYS]
DNN_STACK = results("dnn-stack")
# Every core of a local run (--cores); on a cluster the profile sets the threads per job (set-threads).
DNN_THREADS = workflow.cores or 8
# How many jobs the stack is split into: dnn.stack_jobs, else one per core of a local run on the CPU, else one.
# A cell's numbers depend on its part's other cells to float32 round-off only (lpvkit.reduction.dnn.engine); the
# default split deals the cells as one job's worker threads would, so its numbers are that job's, byte for byte.
DNN_STACK_JOBS = max(1, min(
    DNN["stack_jobs"] or (DNN_THREADS if workflow.local_exec and not DNN["device"].startswith("cuda") else 1),
    len(DNN_CELLS),
))
DNN_STACK_THREADS = max(1, DNN_THREADS // DNN_STACK_JOBS)


def stack_parts(keys, jobs):
    """cell name → part (1..jobs): the cells of each protocol (those that train as one network) dealt round-robin."""
    dealt, parts = {}, {}
    for key in keys:
        protocol = DNN["protocol"] if key.method == "dnn" else key.method.removeprefix("dnn-")
        parts[key.name] = dealt.setdefault(protocol, 0) % jobs + 1
        dealt[protocol] += 1
    return parts


DNN_STACK_PART = stack_parts(DNN_KEYS, DNN_STACK_JOBS)


def stack_manifest(part):
    """The manifest the stack's part `part` (1, 2, ...) writes once its cells are trained."""
    return results("dnn-stack", f"manifest-{part}.json")


def stack_cells(wildcards):
    """The DNN cells of the stack's part {part}, space-separated."""
    return " ".join(cell for cell, part in DNN_STACK_PART.items() if part == int(wildcards.part))


def cell_stack_manifest(wildcards):
    """The manifest of the stack part that trains the cell (none when the cells train alone)."""
    return stack_manifest(DNN_STACK_PART[CELL_NAME.format(wildcards=wildcards)]) if DNN["train_together"] else []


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
        f"train_dnn_stack {{wildcards.part}}/{DNN_STACK_JOBS}: its DNN cells trained together on {{threads}} thread(s); "
        "epoch, rate and ETA lines follow (log {log})"
    input:
        train=results("data", "pi_train.parquet"),
        validation=results("data", "pi_validation.parquet"),
    output:
        stack_manifest("{part}"),
    wildcard_constraints:
        part=r"\d+",
    params:
        args=DNN_ARGS,
        cells=stack_cells,
        code=code_digest("lpvkit.reduction.dnn.cli"),
    log:
        results("logs", "sweep", "dnn-stack-{part}.log"),
    benchmark:
        results("benchmarks", "dnn-stack", "dnn-stack-{part}.tsv")
    threads: DNN_STACK_THREADS
    # the run's longest jobs, and what the DNN cells wait for: started first once Π is written
    priority: DATA_PATH_PRIORITY
    resources:
        mem_mb=8000,
        runtime=360,
    shell:
        "{LPVKIT} train-dnn --train {input.train} --validation {input.validation} {params.args} --threads {threads} "
        # progress lines (epoch, rate, ETA every 30 s) go to the terminal too, each part's marked
        "--cells {params.cells} --out {DNN_STACK} --manifest {output} 2>&1 | tee {log} | sed -u 's/^/[stack {wildcards.part}] /'"


rule train_dnn:
    message:
        f"train_dnn {CELL_NAME}: the cell's DNN, from the stack (log {{log}})"
    input:
        train=results("data", "pi_train.parquet"),
        validation=results("data", "pi_validation.parquet"),
        stack=cell_stack_manifest,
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
    # a stack part's threads (one, locally): taking a cell from the stack is a one-core job, which the preloaded
    # server runs and which leaves the other core to the run; a cell retrained alone trains on them
    threads: DNN_STACK_THREADS if DNN["train_together"] else DNN_THREADS
    resources:
        mem_mb=4000,
        runtime=120,
    shell:
        "{LPVKIT} train-dnn --train {input.train} --validation {input.validation} {params.args} --threads {threads} "
        "--cells {wildcards.method}/{wildcards.norm}/n{wildcards.n} {params.stack} --out {RESULTS}/sweep > {log} 2>&1"

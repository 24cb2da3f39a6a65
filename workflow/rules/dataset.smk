"""The Π_N data sets (sampled states, inputs and Γ per split) and the per-descent check report."""

DATASET = config["dataset"]


rule pi_table:
    message:
        "pi_table {wildcards.split}: the Π table {output} (log {log})"
    input:
        lambda wildcards: shard_files(wildcards.split),
    output:
        results("data", "pi_{split}.parquet"),
    wildcard_constraints:
        split="train|validation",
    params:
        samples=lambda wildcards: DATASET[f"pi_{wildcards.split}_samples"],
        # Π_train must have exactly N rows (the paper's N); the validation table takes all rows if fewer.
        exact=lambda wildcards: "--exact" if wildcards.split == "train" else "",
        route=config["embedding"]["route"],
        seed=config["seed"],
        code=code_digest("lpvkit.data.cli"),
    log:
        results("logs", "dataset", "pi_{split}.log"),
    benchmark:
        results("benchmarks", "dataset", "pi_{split}.tsv")
    priority: DATA_PATH_PRIORITY
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    shell:
        "{LPVKIT} pi --system {SYSTEM} --route {params.route} --split {wildcards.split} --samples {params.samples} "
        "--seed {params.seed} {params.exact} --shards {input} --output {output} > {log} 2>&1"


rule descent_report:
    message:
        "descent_report: the descents' table {output} (log {log})"
    input:
        shard_files("train") + shard_files("validation"),
    output:
        results("data", "descents.csv"),
    params:
        code=code_digest("lpvkit.simulation.cli"),
    log:
        results("logs", "dataset", "descents.log"),
    benchmark:
        results("benchmarks", "dataset", "descents.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "{LPVKIT} check-descents --system {SYSTEM} --output {output} {input} > {log} 2>&1"


ALL_TARGETS.extend([results("data", "pi_train.parquet"), results("data", "pi_validation.parquet"), results("data", "descents.csv")])

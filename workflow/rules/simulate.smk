"""Typical guided descents: one job per descent, RK4 at 400 Hz until touchdown, one Parquet shard each."""

SIMULATION = config["simulation"]
# The settings that shape a descent (not how many descents there are), as a file: a change reruns every descent.
DESCENT_SETTINGS = settings_file("simulation", {k: v for k, v in SIMULATION.items() if not k.endswith("_descents")})


def shard_files(split):
    """Every shard of a split, as the config's descent count gives them."""
    return [results("data", "shards", split, f"traj-{k:04d}.parquet") for k in range(SIMULATION[f"{split}_descents"])]


rule simulate_descent:
    message:
        "simulate_descent {wildcards.split} {wildcards.descent}: the descent {output} (log {log})"
    input:
        settings=DESCENT_SETTINGS,
    output:
        results("data", "shards", "{split}", "traj-{descent}.parquet"),
    wildcard_constraints:
        split="train|validation",
        descent=r"\d{4}",
    params:
        seed=config["seed"],
        code=code_digest("lpvkit.simulation.cli"),
    log:
        results("logs", "simulate", "{split}", "traj-{descent}.log"),
    benchmark:
        results("benchmarks", "simulate", "{split}", "traj-{descent}.tsv")
    priority: DATA_PATH_PRIORITY
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    shell:
        "{LPVKIT} simulate --system {SYSTEM} --seed {params.seed} --settings {input.settings} "
        "--split {wildcards.split} --descent {wildcards.descent} --output {output} > {log} 2>&1"


ALL_TARGETS.extend(shard_files("train") + shard_files("validation"))

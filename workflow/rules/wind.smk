"""The wind study (wind_study.enabled): windy descents beside the calm ones, their Π tables, the study itself.

The windy descents are the calm ones' scenarios (same seed, split and id: the same start, brake programme
and decisions) flown in the §6 wind (simulation.wind with enabled true). One wind_cell job per formulation ×
method × normalization (lpvkit.evaluation.wind_study; a DNN method trains its n together, one sub-stack per core, with
the dnn: settings) fits it at every wind_study.n, measures it on the calm
and windy validation Π and flies the wind_study.flight_n ones through every windy validation descent
against the nonlinear flights of wind_reference; wind_exact does the same for the unreduced embedding
scheduled at w = 0; wind_study gathers them (results/wind/study.json, study.csv, wind.png). With
wind_study.closed_loop, the flown n (and the nonlinear GPRV) also land under the control section's trim LQR
and landing guidance from every windy validation start, in its wind (lpvkit.evaluation.wind_closed_loop).
"""

from lpvkit.evaluation.wind_formulations import FORMULATIONS as WIND_FORMULATIONS
from lpvkit.reduction import NORMALIZATION_KINDS

WIND_STUDY = config["wind_study"]
WIND_DESCENT_SETTINGS = settings_file(
    "simulation-wind",
    {**{k: v for k, v in SIMULATION.items() if not k.endswith("_descents")}, "wind": {**SIMULATION["wind"], "enabled": True}},
)


def windy_shard_files(split):
    """Every windy shard of a split, one per calm descent."""
    return [results("wind", "data", "shards", split, f"traj-{k:04d}.parquet") for k in range(SIMULATION[f"{split}_descents"])]


rule simulate_windy_descent:
    message:
        "simulate_windy_descent {wildcards.split} {wildcards.descent}: the descent in wind {output} (log {log})"
    input:
        settings=WIND_DESCENT_SETTINGS,
    output:
        results("wind", "data", "shards", "{split}", "traj-{descent}.parquet"),
    wildcard_constraints:
        split="train|validation",
        descent=r"\d{4}",
    params:
        seed=config["seed"],
        code=code_digest("lpvkit.simulation.cli"),
    log:
        results("logs", "wind", "simulate", "{split}", "traj-{descent}.log"),
    benchmark:
        results("benchmarks", "wind", "simulate", "{split}", "traj-{descent}.tsv")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    shell:
        "{LPVKIT} simulate --system {SYSTEM} --seed {params.seed} --settings {input.settings} "
        "--split {wildcards.split} --descent {wildcards.descent} --output {output} > {log} 2>&1"


rule windy_pi_table:
    message:
        "windy_pi_table {wildcards.split}: the Π table of the windy descents {output} (log {log})"
    input:
        lambda wildcards: windy_shard_files(wildcards.split),
    output:
        results("wind", "data", "pi_{split}.parquet"),
    wildcard_constraints:
        split="train|validation",
    params:
        samples=lambda wildcards: DATASET[f"pi_{wildcards.split}_samples"],
        exact=lambda wildcards: "--exact" if wildcards.split == "train" else "",
        route=config["embedding"]["route"],
        seed=config["seed"],
        code=code_digest("lpvkit.data.cli"),
    log:
        results("logs", "wind", "pi_{split}.log"),
    benchmark:
        results("benchmarks", "wind", "pi_{split}.tsv")
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    shell:
        "{LPVKIT} pi --system {SYSTEM} --route {params.route} --split {wildcards.split} --samples {params.samples} "
        "--seed {params.seed} {params.exact} --shards {input} --output {output} > {log} 2>&1"


WIND_PI = {f"pi_{name}": results(*folder, f"pi_{split}.parquet") for name, folder, split in (
    ("train", ("data",), "train"), ("validation", ("data",), "validation"),
    ("wind_train", ("wind", "data"), "train"), ("wind_validation", ("wind", "data"), "validation"))}
WIND_REFERENCES = [results("wind", "flights", f"validation-{d:04d}", "reference.npz") for d in range(SIMULATION["validation_descents"])]
WIND_CELLS = [results("wind", "cells", "exact-w0.json")] + [
    results("wind", "cells", formulation, f"{method}-{norm}.json")
    for formulation in WIND_FORMULATIONS for method in WIND_STUDY["methods"] for norm in WIND_STUDY["normalizations"]
]
# The closed-loop landings in wind (wind_study.closed_loop): the control section's trim LQR and landing guidance.
WIND_CLOSED_LOOP_INPUTS = {"closed_loop_settings": WIND_DESCENT_SETTINGS, "guidance": LANDING_GUIDANCE} if WIND_STUDY["closed_loop"] else {}
WIND_CELL_OPTIONS = (
    "--pi-train {input.pi_train} --pi-validation {input.pi_validation} --pi-wind-train {input.pi_wind_train} "
    "--pi-wind-validation {input.pi_wind_validation} --references {input.references} --seed {params.seed} "
    + ("--closed-loop-settings {input.closed_loop_settings} --guidance {input.guidance} "
       f"--trim-altitude {CONTROL['trim_altitude']} --trim-brake {CONTROL['trim_brake']}" if WIND_STUDY["closed_loop"] else "")
)


rule wind_reference:
    message:
        "wind_reference {wildcards.descent}: the nonlinear flight through the windy descent (log {log})"
    input:
        results("wind", "data", "shards", "validation", "traj-{descent}.parquet"),
    output:
        results("wind", "flights", "validation-{descent}", "reference.npz"),
    wildcard_constraints:
        descent=r"\d{4}",
    params:
        overrun=EVALUATION["flight_overrun"],
        code=code_digest("lpvkit.evaluation.wind_cli"),
    log:
        results("logs", "wind", "flights", "validation-{descent}.log"),
    benchmark:
        results("benchmarks", "wind", "flights", "validation-{descent}.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "{LPVKIT} wind-reference --system {SYSTEM} --shard {input} --overrun {params.overrun} --output {output} > {log} 2>&1"


rule wind_cell:
    message:
        "wind_cell {wildcards.formulation} {wildcards.method}/{wildcards.norm}: fitted, measured and flown in wind (log {log})"
    input:
        **WIND_PI,
        **WIND_CLOSED_LOOP_INPUTS,
        references=WIND_REFERENCES,
    output:
        results("wind", "cells", "{formulation}", "{method}-{norm}.json"),
    wildcard_constraints:
        formulation="|".join(WIND_FORMULATIONS),
        method="|".join(methods()),
        norm="|".join(NORMALIZATION_KINDS),
    params:
        route=config["embedding"]["route"],
        n=" ".join(map(str, WIND_STUDY["n"])),
        flight_n=" ".join(map(str, WIND_STUDY["flight_n"])),
        # a DNN method trains its n together, as train-dnn trains the sweep's cells (dnn: in the config), in one
        # sub-stack per core of the run: on the job's one thread, the same sub-stacks and numbers as on every core
        training=lambda wildcards: f"{DNN_TRAINING_ARGS} --workers {DNN_THREADS}" if is_dnn(wildcards.method) else "",
        seed=config["seed"],
        code=code_digest("lpvkit.evaluation.wind_cli"),
    log:
        results("logs", "wind", "cells", "{formulation}", "{method}-{norm}.log"),
    benchmark:
        results("benchmarks", "wind", "cells", "{formulation}", "{method}-{norm}.tsv")
    # one core, a DNN method's sub-stacks sharing it (the same numbers; most of the job measures and flies on one
    # thread anyway), as a one-core job starts beside the others where one asking for every core waits for none ready
    threads: 1
    resources:
        mem_mb=lambda wildcards: 8000 if is_dnn(wildcards.method) else 6000,
        runtime=lambda wildcards: 180 if is_dnn(wildcards.method) else 60,
    shell:
        "{LPVKIT} wind-cell --system {SYSTEM} --route {params.route} --formulation {wildcards.formulation} "
        "--method {wildcards.method} --normalization {wildcards.norm} --n {params.n} --flight-n {params.flight_n} "
        "{params.training} --threads {threads} " + WIND_CELL_OPTIONS + " --output {output} > {log} 2>&1"


rule wind_exact:
    message:
        "wind_exact: the unreduced embedding scheduled at w = 0, measured and flown in wind (log {log})"
    input:
        **WIND_PI,
        **WIND_CLOSED_LOOP_INPUTS,
        references=WIND_REFERENCES,
    output:
        results("wind", "cells", "exact-w0.json"),
    params:
        route=config["embedding"]["route"],
        seed=config["seed"],
        code=code_digest("lpvkit.evaluation.wind_cli"),
    log:
        results("logs", "wind", "cells", "exact-w0.log"),
    benchmark:
        results("benchmarks", "wind", "cells", "exact-w0.tsv")
    threads: 1
    resources:
        mem_mb=6000,
        runtime=30,
    shell:
        "{LPVKIT} wind-cell --system {SYSTEM} --route {params.route} --formulation exact-w0 " + WIND_CELL_OPTIONS
        + " --output {output} > {log} 2>&1"


rule wind_study:
    message:
        "wind_study: the study's table and figure {output.csv} (log {log})"
    input:
        WIND_CELLS,
    output:
        json=results("wind", "study.json"),
        csv=results("wind", "study.csv"),
        png=results("wind", "wind.png"),
    params:
        outdir=results("wind"),
        code=code_digest("lpvkit.evaluation.wind_cli"),
    log:
        results("logs", "wind", "study.log"),
    benchmark:
        results("benchmarks", "wind", "study.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "{LPVKIT} wind-study --cells {input} --output {params.outdir} > {log} 2>&1"


# The study's files, logged into the sweep's MLflow run (rule track_sweep) when the study is on.
WIND_FILES = [results("wind", name) for name in ("study.csv", "study.json", "wind.png")] if WIND_STUDY["enabled"] else []
if WIND_STUDY["enabled"]:
    ALL_TARGETS.extend([*WIND_FILES, results("wind", "data", "descents.csv")])


rule windy_descent_report:
    message:
        "windy_descent_report: the windy descents' table {output} (log {log})"
    input:
        windy_shard_files("train") + windy_shard_files("validation"),
    output:
        results("wind", "data", "descents.csv"),
    params:
        code=code_digest("lpvkit.simulation.cli"),
    log:
        results("logs", "wind", "descents.log"),
    benchmark:
        results("benchmarks", "wind", "descents.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "{LPVKIT} check-descents --system {SYSTEM} --output {output} {input} > {log} 2>&1"

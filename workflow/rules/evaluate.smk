"""Evaluation of every sweep cell: error measures (paper eqs. 13-14), open-loop flights, and the summary table."""

EVALUATION = config["evaluation"]
EVALUATE = LPVKIT
FLIGHT_N = [n for n in EVALUATION["flight_n"] if n in SWEEP["n"]]
FLIGHT_CELLS = [key.name for key in sweep_keys(SWEEP["methods"], SWEEP["normalizations"], FLIGHT_N)]
FLIGHT_SOURCE = f"validation-{EVALUATION['flight_descent']:04d}"
REFERENCE = results("flights", FLIGHT_SOURCE, "reference.npz")
# Every cell flies every validation descent; the flight_descent's comes first (the one Fig. 4 shows).
FLIGHT_DESCENTS = [EVALUATION["flight_descent"]] + [
    d for d in range(config["simulation"]["validation_descents"]) if d != EVALUATION["flight_descent"]
]
REFERENCES = [results("flights", f"validation-{d:04d}", "reference.npz") for d in FLIGHT_DESCENTS]


rule evaluate_cell:
    message:
        f"evaluate_cell {CELL_NAME}: error measures, trims and stability (log {{log}})"
    input:
        model=cell_file("model.npz"),
        cell=cell_file("cell.json"),
        validation=results("data", "pi_validation.parquet"),
    output:
        cell_file("metrics.json"),
    wildcard_constraints:
        **CELL_WILDCARDS,
    params:
        outdir=cell_folder,
        code=code_digest("lpvkit.evaluation.cli"),
    log:
        results("logs", "evaluate", "{method}", "{norm}", "n{n}.log"),
    benchmark:
        results("benchmarks", "evaluate", "{method}-{norm}-n{n}.tsv")
    threads: 1
    resources:
        mem_mb=6000,
        runtime=20,
    shell:
        "{EVALUATE} evaluate-cell --cell {params.outdir} --pi-validation {input.validation} --output {output} > {log} 2>&1"


rule fly_reference:
    message:
        "fly_reference {wildcards.descent}: the nonlinear reference flight (log {log})"
    input:
        results("data", "shards", "validation", "traj-{descent}.parquet"),
    output:
        npz=results("flights", "validation-{descent}", "reference.npz"),
        json=results("flights", "validation-{descent}", "reference.json"),
    wildcard_constraints:
        descent=r"\d{4}",
    params:
        duration="" if EVALUATION["flight_duration"] is None else f"--duration {EVALUATION['flight_duration']}",
        overrun=EVALUATION["flight_overrun"],
        code=code_digest("lpvkit.evaluation.cli"),
    log:
        results("logs", "flights", "validation-{descent}", "reference.log"),
    benchmark:
        results("benchmarks", "flights", "reference", "validation-{descent}.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "{EVALUATE} fly-reference --system {SYSTEM} --shard {input} {params.duration} --overrun {params.overrun} "
        "--output {output.npz} --summary {output.json} > {log} 2>&1"


rule fly_cell:
    message:
        f"fly_cell {CELL_NAME}: open-loop flights on the validation descents (log {{log}})"
    input:
        model=cell_file("model.npz"),
        references=REFERENCES,
    output:
        json=cell_file("flight.json"),
        npz=cell_file("flight.npz"),
    wildcard_constraints:
        **CELL_WILDCARDS,
    params:
        outdir=cell_folder,
        record_hz=EVALUATION["record_hz"],
        code=code_digest("lpvkit.evaluation.cli"),
    log:
        results("logs", "flights", "{method}", "{norm}", "n{n}.log"),
    benchmark:
        results("benchmarks", "flights", "validation", "{method}-{norm}-n{n}.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    shell:
        "{EVALUATE} fly --system {SYSTEM} --cell {params.outdir} --reference {input.references} --record-hz {params.record_hz} "
        "--output-json {output.json} --output-npz {output.npz} --log {log}"


rule summarize:
    message:
        "summarize: {output.csv} and {output.md} (log {log})"
    input:
        cells=sweep_files("cell.json"),
        metrics=sweep_files("metrics.json"),
        flights=sweep_files("flight.json", FLIGHT_CELLS),
        controllers=sweep_files("controller.json", CONTROL_CELLS),
        landings=sweep_files("landings.json", CONTROL_CELLS),
    output:
        csv=results("summary.csv"),
        md=results("summary.md"),
    params:
        cells=[results("sweep", cell) for cell in SWEEP_CELLS],
        code=code_digest("lpvkit.evaluation.cli"),
    log:
        results("logs", "evaluate", "summary.log"),
    benchmark:
        results("benchmarks", "evaluate", "summary.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{EVALUATE} summarize --cells {params.cells} --csv {output.csv} --markdown {output.md} > {log} 2>&1"


ALL_TARGETS.extend(sweep_files("metrics.json") + sweep_files("flight.json", FLIGHT_CELLS))
ALL_TARGETS.extend([results("summary.csv"), results("summary.md")])

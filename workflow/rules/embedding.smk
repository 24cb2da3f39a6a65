"""The exact LPV embedding of the system: its scheduling entries and the hypercube Θ over the operating region."""


rule embedding:
    message:
        "embedding: the exact LPV embedding and its hypercube Θ (log {log})"
    output:
        summary=results("embedding", SYSTEM, "embedding.json"),
        bounds=results("embedding", SYSTEM, "theta_bounds.csv"),
    params:
        route=config["embedding"]["route"],
        samples=config["embedding"]["region_samples"],
        seed=config["seed"],
        code=code_digest("lpvkit.embedding.cli"),
    log:
        results("logs", "embedding", f"{SYSTEM}.log"),
    benchmark:
        results("benchmarks", "embedding", f"{SYSTEM}.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "{LPVKIT} embedding --system {SYSTEM} --route {params.route} --samples {params.samples} "
        "--seed {params.seed} --summary {output.summary} --bounds {output.bounds} > {log} 2>&1"


ALL_TARGETS.extend(rules.embedding.output)

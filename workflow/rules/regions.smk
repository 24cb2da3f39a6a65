"""The regions stage: the boxes of each scheduling map, then each cell's model in those boxes.

Cells whose methods fit the same scheduling map (pca and pca-ls: lpvkit.cells.map_name) share one boxes
job, results/regions/{map}/{norm}/n{n}/boxes.json; each cell then gets its own regions.{json,npz,mat}
(its matrices in the boxes' coordinates) and, last, its cell.json. A change of the box constructions
reruns this stage and what follows, not the reductions.
"""


rule boxes:
    message:
        "boxes {wildcards.map}/{wildcards.norm}/n{wildcards.n}: the scheduling map's Θ̂ boxes (log {log})"
    input:
        model=map_model,
        train=results("data", "pi_train.parquet"),
        validation=results("data", "pi_validation.parquet"),
    output:
        results("regions", "{map}", "{norm}", "n{n}", "boxes.json"),
    wildcard_constraints:
        **MAP_WILDCARDS,
    params:
        model=lambda wildcards, input: str(Path(input.model).parent),
        regions=" ".join(SWEEP["regions"]),
        route=config["embedding"]["route"],
        seed=config["seed"],
        conservatism_max_n=SWEEP["conservatism_max_n"],
        code=code_digest("lpvkit.regions.cli"),
    log:
        results("logs", "boxes", "{map}", "{norm}", "n{n}.log"),
    benchmark:
        results("benchmarks", "boxes", "{map}-{norm}-n{n}.tsv")
    priority: control_priority
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    shell:
        "{LPVKIT} boxes --system {SYSTEM} --route {params.route} --model {params.model} --pi-train {input.train} "
        "--pi-validation {input.validation} --regions {params.regions} --seed {params.seed} "
        "--conservatism-max-n {params.conservatism_max_n} --output {output} --log {log}"


rule regions:
    message:
        f"regions {CELL_NAME}: the model in its boxes, then cell.json (log {{log}})"
    input:
        model=cell_file("model.npz"),
        reduction=cell_file("reduction.json"),
        boxes=lambda wildcards: boxes_file(cell_key(wildcards)),
    output:
        regions=multiext(cell_file("regions"), ".json", ".npz", ".mat"),
        cell=cell_file("cell.json"),
    wildcard_constraints:
        **CELL_WILDCARDS,
    params:
        outdir=cell_folder,
        vertices="--vertices" if SWEEP["vertices"] else "",
        code=code_digest("lpvkit.regions.cli"),
    log:
        results("logs", "regions", "{method}", "{norm}", "n{n}.log"),
    benchmark:
        results("benchmarks", "regions", "{method}-{norm}-n{n}.tsv")
    priority: control_priority
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "{LPVKIT} regions --cell {params.outdir} --boxes {input.boxes} {params.vertices} > {log} 2>&1"


ALL_TARGETS.extend(sweep_files("cell.json"))

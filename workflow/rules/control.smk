"""Inner-loop LPV controllers of the cells named in control.cells (docs/control.md).

control_cell synthesizes the cell's state feedback over each box of control.boxes by LMIs, checks every
vertex inequality in NumPy, and flies the gain (and the exact trim's LQR) on the nonlinear model.
"""

CONTROL = config["control"]


rule control_cell:
    input:
        cell=cell_file("cell.json"),
        model=cell_file("model.npz"),
    output:
        json=cell_file("controller.json"),
        npz=cell_file("controller.npz"),
        mat=cell_file("controller.mat"),
    wildcard_constraints:
        **CELL_WILDCARDS,
    params:
        outdir=cell_folder,
        boxes=" ".join(CONTROL["boxes"]),
        trim=f"--trim-altitude {CONTROL['trim_altitude']} --trim-brake {CONTROL['trim_brake']}",
        check=f"--decay-rate {CONTROL['decay_rate']} --step {CONTROL['step']} --step-seconds {CONTROL['step_seconds']}",
        code=code_digest("lpvkit.control.cli"),
    log:
        results("logs", "control", "{method}", "{norm}", "n{n}.log"),
    benchmark:
        results("benchmarks", "control", "{method}-{norm}-n{n}.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    shell:
        "{LPVKIT} control-cell --cell {params.outdir} --boxes {params.boxes} {params.trim} {params.check} "
        "--output {output.json} > {log} 2>&1"


ALL_TARGETS.extend(results("sweep", cell, "controller.json") for cell in CONTROL_CELLS)

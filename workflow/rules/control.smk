"""Inner-loop LPV controllers of the cells named in control.cells (docs/control.md).

control_cell synthesizes the cell's state feedback over each box of control.boxes by LMIs, checks every
vertex inequality in NumPy, and flies the gain (and the exact trim's LQR) on the nonlinear model.
control_landings flies every controller (and the exact-model gain-scheduled LQR) under the landing
guidance from each validation descent's start, calm and in the §6 wind, and each box's gain on the
cell's own reduced model.
"""

CONTROL = config["control"]
LANDING = CONTROL["landing"]
LANDING_GUIDANCE = settings_file("guidance", LANDING["guidance"])


rule control_cell:
    message:
        f"control_cell {CELL_NAME}: LPV state feedback over each box (log {{log}})"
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
        "--output {output.json} --log {log}"


rule control_landings:
    message:
        f"control_landings {CELL_NAME}: guided landings, calm and in wind (log {{log}})"
    input:
        controller=cell_file("controller.json"),
        settings=DESCENT_SETTINGS,
        guidance=LANDING_GUIDANCE,
    output:
        json=cell_file("landings.json"),
        npz=cell_file("landings.npz"),
        png=cell_file("landings.png"),
    wildcard_constraints:
        **CELL_WILDCARDS,
    params:
        outdir=cell_folder,
        seed=config["seed"],
        descents=LANDING["descents"] if LANDING["descents"] is not None else SIMULATION["validation_descents"],
        wind="" if LANDING["wind"] else "--calm-only",
        code=code_digest("lpvkit.control.landings"),
    log:
        results("logs", "control", "{method}", "{norm}", "n{n}-landings.log"),
    benchmark:
        results("benchmarks", "control", "{method}-{norm}-n{n}-landings.tsv")
    threads: 1
    resources:
        mem_mb=3000,
        runtime=60,
    shell:
        "{LPVKIT} control-landings --cell {params.outdir} --settings {input.settings} --seed {params.seed} "
        "--descents {params.descents} --guidance {input.guidance} {params.wind} --output {output.json} --log {log}"


ALL_TARGETS.extend(results("sweep", cell, name) for cell in CONTROL_CELLS for name in ("controller.json", "landings.json"))

"""Inner-loop LPV controllers of the cells named in control.cells (docs/control.md).

control_cell synthesizes the cell's state feedback over each box of control.boxes by LMIs, checks every
vertex inequality in NumPy, and flies the gain (and the exact trim's LQR) on the nonlinear model.
control_baselines lands the nonlinear GPRV with the two exact-model baselines (the trim LQR, the
gain-scheduled LQR) from each validation descent's start, calm and in the §6 wind, once for every cell;
control_landings flies each box's gain the same way, and on the cell's own reduced model, beside them.
"""

CONTROL = config["control"]
LANDING = CONTROL["landing"]
LANDING_GUIDANCE = settings_file("guidance", LANDING["guidance"])
TRIM_ARGS = f"--trim-altitude {CONTROL['trim_altitude']} --trim-brake {CONTROL['trim_brake']}"
LANDING_DESCENTS = LANDING["descents"] if LANDING["descents"] is not None else SIMULATION["validation_descents"]
# the starts, winds and guidance of every landing (control_baselines and control_landings)
LANDING_ARGS = (f"--seed {config['seed']} --descents {LANDING_DESCENTS} --guidance {LANDING_GUIDANCE}"
                + ("" if LANDING["wind"] else " --calm-only"))
BASELINES = results("control", "baselines.json")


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
        trim=TRIM_ARGS,
        check=f"--decay-rate {CONTROL['decay_rate']} --step {CONTROL['step']} --step-seconds {CONTROL['step_seconds']}",
        code=code_digest("lpvkit.control.cli"),
    log:
        results("logs", "control", "{method}", "{norm}", "n{n}.log"),
    benchmark:
        results("benchmarks", "control", "{method}-{norm}-n{n}.tsv")
    priority: CONTROL_PRIORITY
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    shell:
        "{LPVKIT} control-cell --cell {params.outdir} --boxes {params.boxes} {params.trim} {params.check} "
        "--output {output.json} --log {log}"


rule control_baselines:
    message:
        "control_baselines: the exact-model baselines land from every validation start, calm and in wind (log {log})"
    input:
        settings=DESCENT_SETTINGS,
        guidance=LANDING_GUIDANCE,
    output:
        json=BASELINES,
        npz=results("control", "baselines.npz"),
    params:
        args=f"{TRIM_ARGS} {LANDING_ARGS}",
        code=code_digest("lpvkit.control.landings"),
    log:
        results("logs", "control", "baselines.log"),
    benchmark:
        results("benchmarks", "control", "baselines.tsv")
    threads: 1
    resources:
        mem_mb=3000,
        runtime=60,
    shell:
        "{LPVKIT} control-baselines --system {SYSTEM} --settings {input.settings} {params.args} "
        "--output {output.json} --log {log}"


rule control_landings:
    message:
        f"control_landings {CELL_NAME}: guided landings, calm and in wind (log {{log}})"
    input:
        controller=cell_file("controller.json"),
        baselines=BASELINES,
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
        args=LANDING_ARGS,
        code=code_digest("lpvkit.control.landings"),
    log:
        results("logs", "control", "{method}", "{norm}", "n{n}-landings.log"),
    benchmark:
        results("benchmarks", "control", "{method}-{norm}-n{n}-landings.tsv")
    priority: CONTROL_PRIORITY
    threads: 1
    resources:
        mem_mb=3000,
        runtime=60,
    shell:
        "{LPVKIT} control-landings --cell {params.outdir} --baselines {input.baselines} --settings {input.settings} "
        "{params.args} --output {output.json} --log {log}"


ALL_TARGETS.extend(results("sweep", cell, name) for cell in CONTROL_CELLS for name in ("controller.json", "landings.json"))

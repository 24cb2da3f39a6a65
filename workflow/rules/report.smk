"""The paper's figures (Figs. 2-5) under results/figures/, one rule each, as PNG and PDF (config: figure_formats).

Fig. 2 fig2_singular_values, Fig. 3a/3b fig3_errors_pi / fig3_errors_xdot, Fig. 4 fig4_flights_{method}_{norm},
Fig. 5 fig5_regions_{norm}_n3 (one panel per evaluation.regions_methods entry in the sweep), and ours:
fig_fitness (shortest flight, worst touchdown, spurious eigenvalue against n_θ̂, docs/results.md) and, where
control.cells names cells, fig_landings (largest closed-loop landing miss against n_θ̂, docs/control.md).

Each figure draws the cells the config's sweep lists; the plotting commands skip cells whose files are
absent, so a partial sweep still draws what is there.
"""

PLOT = f"{LPVKIT} plot"
FIGURE_SUFFIXES = [f".{fmt}" for fmt in EVALUATION["figure_formats"]]
SPECTRUM_METHOD = next((m for m in SWEEP["methods"] if is_pca(m)), None)
REGIONS_NORM = EVALUATION["regions_normalization"]
REGIONS_METHODS = [m for m in EVALUATION["regions_methods"] if m in SWEEP["methods"]]


def figure(stem):
    """The output files of one figure (every configured format)."""
    return [results("figures", f"{stem}{suffix}") for suffix in FIGURE_SUFFIXES]


def figure_stem(output):
    """The path stem of a figure's outputs (what `--output` takes)."""
    return str(output[0]).rsplit(".", 1)[0]


rule figure_singular_values:
    message:
        "figure_singular_values: Fig. 2 (log {log})"
    input:
        [results("sweep", SPECTRUM_METHOD, norm, f"n{min(SWEEP['n'])}", "cell.json") for norm in SWEEP["normalizations"]]
        if SPECTRUM_METHOD else [],
    output:
        [report(f, caption="../report/fig2_singular_values.rst", category="Figures", labels={"figure": "Fig. 2", "file": Path(f).name})
         for f in figure("fig2_singular_values")],
    params:
        stem=lambda wc, output: figure_stem(output),
        formats=" ".join(EVALUATION["figure_formats"]),
        code=code_digest("lpvkit.plots.cli"),
    log:
        results("logs", "figures", "fig2_singular_values.log"),
    benchmark:
        results("benchmarks", "figures", "fig2_singular_values.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{PLOT} singular-values --cells {input} --output {params.stem} --formats {params.formats} > {log} 2>&1"


rule figure_errors:
    message:
        "figure_errors {wildcards.measure}: Fig. 3 (log {log})"
    input:
        sweep_files("metrics.json"),
    output:
        [report(f, caption="../report/fig3_errors.rst", category="Figures", labels={"figure": "Fig. 3", "file": Path(f).name})
         for f in figure("fig3_errors_{measure}")],
    wildcard_constraints:
        measure="pi|xdot",
    params:
        stem=lambda wc, output: figure_stem(output),
        formats=" ".join(EVALUATION["figure_formats"]),
        code=code_digest("lpvkit.plots.cli"),
    log:
        results("logs", "figures", "fig3_errors_{measure}.log"),
    benchmark:
        results("benchmarks", "figures", "fig3_errors_{measure}.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{PLOT} errors --measure {wildcards.measure} --metrics {input} --output {params.stem} --formats {params.formats} > {log} 2>&1"


rule figure_flights:
    message:
        "figure_flights {wildcards.method}/{wildcards.norm}: Fig. 4 (log {log})"
    input:
        reference=REFERENCE,
        flights=lambda wc: [results("sweep", wc.method, wc.norm, f"n{n}", "flight.npz") for n in FLIGHT_N],
    output:
        [report(f, caption="../report/fig4_flights.rst", category="Figures", labels={"figure": "Fig. 4", "file": Path(f).name})
         for f in figure("fig4_flights_{method}_{norm}")],
    wildcard_constraints:
        method=CELL_WILDCARDS["method"],
        norm=CELL_WILDCARDS["norm"],
    params:
        stem=lambda wc, output: figure_stem(output),
        formats=" ".join(EVALUATION["figure_formats"]),
        code=code_digest("lpvkit.plots.cli"),
    log:
        results("logs", "figures", "fig4_flights_{method}_{norm}.log"),
    benchmark:
        results("benchmarks", "figures", "fig4_flights_{method}_{norm}.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=5,
    shell:
        "{PLOT} flights --system {SYSTEM} --reference {input.reference} --flights {input.flights} --output {params.stem} "
        "--formats {params.formats} > {log} 2>&1"


rule figure_fitness:
    message:
        "figure_fitness: fitness to fly against n (log {log})"
    input:
        metrics=sweep_files("metrics.json"),
        flights=sweep_files("flight.json", FLIGHT_CELLS),
    output:
        [report(f, caption="../report/fig_fitness.rst", category="Figures", labels={"figure": "Fit to fly", "file": Path(f).name})
         for f in figure("fig_fitness")],
    params:
        cells=[results("sweep", cell) for cell in SWEEP_CELLS],
        stem=lambda wc, output: figure_stem(output),
        formats=" ".join(EVALUATION["figure_formats"]),
        code=code_digest("lpvkit.plots.cli"),
    log:
        results("logs", "figures", "fig_fitness.log"),
    benchmark:
        results("benchmarks", "figures", "fig_fitness.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{PLOT} fitness --cells {params.cells} --output {params.stem} --formats {params.formats} > {log} 2>&1"


rule figure_landings:
    message:
        "figure_landings: landing misses against n (log {log})"
    input:
        sweep_files("landings.json", CONTROL_CELLS),
    output:
        [report(f, caption="../report/fig_landings.rst", category="Figures", labels={"figure": "Landings", "file": Path(f).name})
         for f in figure("fig_landings")],
    params:
        stem=lambda wc, output: figure_stem(output),
        formats=" ".join(EVALUATION["figure_formats"]),
        code=code_digest("lpvkit.plots.cli"),
    log:
        results("logs", "figures", "fig_landings.log"),
    benchmark:
        results("benchmarks", "figures", "fig_landings.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "{PLOT} landings --landings {input} --output {params.stem} --formats {params.formats} > {log} 2>&1"


# Fig. 5 draws the paper's minimum-volume box, or the first box of a sweep that builds none (the arm's hypercube).
REGIONS_BOX = "min-volume" if "min-volume" in SWEEP["regions"] else SWEEP["regions"][0]


rule figure_regions:
    message:
        "figure_regions {wildcards.norm}/n{wildcards.n}: Fig. 5 (log {log})"
    input:
        models=lambda wc: [results("sweep", m, wc.norm, f"n{wc.n}", "model.npz") for m in REGIONS_METHODS],
        regions=lambda wc: [results("sweep", m, wc.norm, f"n{wc.n}", "regions.json") for m in REGIONS_METHODS],
        pi=[results("data", "pi_train.parquet"), results("data", "pi_validation.parquet")],
    output:
        [report(f, caption="../report/fig5_regions.rst", category="Figures", labels={"figure": "Fig. 5", "file": Path(f).name})
         for f in figure("fig5_regions_{norm}_n{n}")],
    wildcard_constraints:
        norm=CELL_WILDCARDS["norm"],
        n="3",
    params:
        cells=lambda wc: [results("sweep", m, wc.norm, f"n{wc.n}") for m in REGIONS_METHODS],
        stem=lambda wc, output: figure_stem(output),
        formats=" ".join(EVALUATION["figure_formats"]),
        box=REGIONS_BOX,
        code=code_digest("lpvkit.plots.cli"),
    log:
        results("logs", "figures", "fig5_regions_{norm}_n{n}.log"),
    benchmark:
        results("benchmarks", "figures", "fig5_regions_{norm}_n{n}.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        "{PLOT} regions --system {SYSTEM} --cells {params.cells} --pi {input.pi} --box {params.box} "
        "--output {params.stem} --formats {params.formats} > {log} 2>&1"


FIGURES = []
if SPECTRUM_METHOD:
    FIGURES += figure("fig2_singular_values")
FIGURES += figure("fig3_errors_pi") + figure("fig3_errors_xdot") + figure("fig_fitness")
if FLIGHT_N:
    FIGURES += [f for m in SWEEP["methods"] for norm in SWEEP["normalizations"] for f in figure(f"fig4_flights_{m}_{norm}")]
if REGIONS_METHODS and 3 in SWEEP["n"] and REGIONS_NORM in SWEEP["normalizations"]:
    FIGURES += figure(f"fig5_regions_{REGIONS_NORM}_n3")
if CONTROL_CELLS:
    FIGURES += figure("fig_landings")
ALL_TARGETS.extend(FIGURES)

"""The paper's figures (Figs. 2-5) from the sweep's files: Agg backend, paper column width, PNG and PDF.

Light on purpose: the command line names the formats without importing matplotlib (`plots.style` does).
"""

FORMATS: tuple[str, ...] = ("png", "pdf")  # the default file formats of every figure
ALL_FORMATS: tuple[str, ...] = ("png", "pdf", "svg")  # the formats a figure can be written in

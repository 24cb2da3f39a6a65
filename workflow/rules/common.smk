"""Helpers shared by every rule file: paths under the results folder, the sweep's cells, the final targets.

A cell's name, folder, file stems and wildcard constraints come from lpvkit.cells (the cell contract).
"""

from pathlib import Path

from lpvkit.cells import CellKey, is_dnn, is_pca, methods, sweep_keys, wildcard_constraints
from lpvkit.provenance import code_digest
from lpvkit.reduction import PCA_METHODS

RESULTS = Path(config["results"])
SYSTEM = config["system"]
LPVKIT = "lpvkit"
# Every rule has the param code=code_digest("lpvkit.<stage>.cli"): the digest of the lpvkit source that
# command runs, so a change in that code reruns the rule (Snakemake does not see Python code changes).

# Each rule file appends the outputs `snakemake` (rule all) should build.
ALL_TARGETS = []


def results(*parts):
    """A path under the configured results folder, as a string for Snakemake."""
    return str(RESULTS.joinpath(*parts))


SWEEP = config["sweep"]
SWEEP_KEYS = sweep_keys(SWEEP["methods"], SWEEP["normalizations"], SWEEP["n"])
SWEEP_CELLS = [key.name for key in SWEEP_KEYS]
CELL_WILDCARDS = wildcard_constraints()
PCA_WILDCARDS = wildcard_constraints(PCA_METHODS)
DNN_WILDCARDS = wildcard_constraints(m for m in methods() if is_dnn(m))


def cell_file(name):
    """A file of a sweep cell, with the {method}, {norm}, {n} wildcards."""
    return results("sweep", "{method}", "{norm}", "n{n}", name)


def cell_key(wildcards):
    """The key of the cell a job's {method}, {norm}, {n} wildcards name."""
    return CellKey(wildcards.method, wildcards.norm, int(wildcards.n))


def cell_folder(wildcards):
    """The folder of the cell a job's wildcards name."""
    return str(cell_key(wildcards).folder(results("sweep")))


def sweep_files(name, cells=SWEEP_CELLS):
    """A file of every listed sweep cell."""
    return [results("sweep", cell, name) for cell in cells]

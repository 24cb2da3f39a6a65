"""Helpers shared by every rule file: paths under the results folder, the sweep's cells, the final targets.

A cell's name, folder, file stems and wildcard constraints come from lpvkit.cells (the cell contract).
"""

import hashlib
import json
from pathlib import Path

from lpvkit.configuration import results_folder
from lpvkit.cells import BOXES_JSON, CellKey, is_dnn, is_pca, map_name, map_names, methods, sweep_keys, wildcard_constraints
from lpvkit.io import write_json
from lpvkit.preload_server import DEFERRED_GROUPS
from lpvkit.provenance import code_digest
from lpvkit.reduction import PCA_METHODS

RESULTS = results_folder(config)  # one per config: results, results/quick, results/smoke, ...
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
CONTROL_CELLS = config["control"]["cells"]  # cells with an inner-loop controller (control.smk)
CONTROL_FILES = ["controller.json", "controller.npz", "controller.mat", "landings.json", "landings.npz", "landings.png"]
CELL_WILDCARDS = wildcard_constraints()
PCA_WILDCARDS = wildcard_constraints(PCA_METHODS)
DNN_WILDCARDS = wildcard_constraints(m for m in methods() if is_dnn(m))
MAP_WILDCARDS = {**wildcard_constraints(), "map": "|".join(map_names())}


# The preload server's deferred groups (lpvkit.preload_server.DEFERRED_GROUPS) by the rules whose jobs use them; a
# rule left out here only costs its jobs their own imports.
TRACKING_RULES = {"mlflow_init", "mlflow_dataset", "track_cells", "track_sweep"}
DNN_RULES = {"train_dnn_stack", "train_dnn"}
WIND_RULES = {"wind_reference", "wind_cell", "wind_exact"}  # the jobs that fly or fit a wind view of the system


def preload_groups(jobs):
    """The deferred groups that the planned `jobs` use (for the Snakefile's onstart), in DEFERRED_GROUPS' order."""
    groups = set()
    for job in jobs:
        name = job.rule.name
        if name in TRACKING_RULES:
            groups.add("tracking")
        if name in DNN_RULES or (name == "wind_cell" and is_dnn(job.wildcards.method)):
            groups.add("dnn")
        if name in WIND_RULES:
            groups.add("wind")
        if name == "track_cells" and any(is_dnn(key.method) for key in SWEEP_KEYS):
            groups |= {"dnn", "dnn-tracking"}  # the DNN cells' encoders are logged as torch models
    return [group for group in DEFERRED_GROUPS if group in groups]


# A job's cell in its rule's message (the text Snakemake prints for the job), named as lpvkit.cells names it.
CELL_NAME = "{wildcards.method}/{wildcards.norm}/n{wildcards.n}"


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


def boxes_file(key):
    """The boxes of a cell's scheduling map, shared by the cells that fit the same map (pca, pca-ls)."""
    return results("regions", *key.map_key.name.split("/"), BOXES_JSON)


# The priority of the jobs that every later stage waits on (descents, Π tables, the DNN stack): Snakemake starts
# them before any ready job of priority 0 (control baselines, the MLflow store, the wind study's descents), so the
# sweep starts as soon as the data allow and the DNN stack, the longest job of a run, as soon as it can.
DATA_PATH_PRIORITY = 10

# The jobs a controller waits for (its cell's fit, its map's boxes, its regions) and the controller itself go first
# among the ready jobs: a controller is one of the run's longest jobs, and its landings and the logging wait for it.
CONTROL_PRIORITY = 5
CONTROL_KEYS = {CellKey.parse(cell) for cell in CONTROL_CELLS}
CONTROL_MAPS = {key.map_key for key in CONTROL_KEYS}


def control_priority(wildcards):
    """The priority of a job on a cell ({method}) or a scheduling map ({map}): CONTROL_PRIORITY on a control cell's, else 0."""
    if "map" in wildcards.keys():
        return CONTROL_PRIORITY if CellKey(wildcards.map, wildcards.norm, int(wildcards.n)) in CONTROL_MAPS else 0
    return CONTROL_PRIORITY if cell_key(wildcards) in CONTROL_KEYS else 0


def map_model(wildcards):
    """The model whose scheduling map the boxes of {map}/{norm}/n{n} are built on: the first sweep cell fitting it."""
    method = next(m for m in SWEEP["methods"] if map_name(m) == wildcards.map)
    return results("sweep", method, wildcards.norm, f"n{wildcards.n}", "model.npz")


# Settings a command needs as a JSON object travel as a small file under results/settings/, not on the
# command line (a 2 KB JSON per job on the terminal and in the logs). `settings_file` registers the JSON,
# the rule settings_file writes it; each reading rule takes the file as an input. The JSON's digest is that
# rule's param: the file is rewritten only when the settings change (and then what reads it reruns), so an
# unchanged config reruns nothing, and a changed one shows two digests, not two JSON walls. The same
# settings always give the same bytes (sorted keys).
SETTINGS = {}


def settings_file(name, value):
    """The settings file `name` (results/settings/{name}.json) holding `value` (JSON-ready) as JSON."""
    text = json.dumps(value, sort_keys=True)
    if SETTINGS.setdefault(name, text) != text:
        raise ValueError(f"settings file {name!r} registered twice with different settings")
    return results("settings", f"{name}.json")


def registered_settings(wildcards):
    """The JSON of the settings file {name}, as registered by `settings_file`."""
    if wildcards.name not in SETTINGS:
        raise ValueError(f"no settings file {wildcards.name!r}; the workflow writes {', '.join(sorted(SETTINGS))}")
    return SETTINGS[wildcards.name]


def settings_digest(wildcards):
    """The SHA-256 (16 hex digits) of the settings file's JSON: the param that reruns its writer on a change."""
    return hashlib.sha256(registered_settings(wildcards).encode()).hexdigest()[:16]


# Written in the Snakemake process (a small file), never submitted as a cluster job.
localrules:
    settings_file,


rule settings_file:
    message:
        "settings_file {wildcards.name}: {output}"
    output:
        results("settings", "{name}.json"),
    wildcard_constraints:
        name=r"[^/]+",
    params:
        settings=settings_digest,
        code=code_digest("lpvkit.io"),
    benchmark:
        results("benchmarks", "settings", "{name}.tsv")
    threads: 1
    resources:
        mem_mb=100,
        runtime=1,
    run:
        write_json(output[0], json.loads(registered_settings(wildcards)))

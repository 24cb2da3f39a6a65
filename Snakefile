"""lpvkit workflow: nonlinear GPRV model -> exact LPV embedding -> descents -> Pi_N -> reduced LPV models."""

import time

from snakemake.exceptions import WorkflowError
from snakemake.utils import min_version

from lpvkit.config_checks import workflow_config_problems
from lpvkit.configuration import workflow_sources
from lpvkit.preload import start_server, stop_server
from lpvkit.run_summary import on_error, on_success

RUN_STARTED = time.time()

min_version("9.0")


# The paper protocol; `--configfile overlay.yaml` merges an overlay over it (config/quick.yaml, config/smoke.yaml),
# and the schema fills every key still missing with its default (lpvkit.configuration reads configs the same way).
configfile: "config/config.yaml"


# The schema (workflow/schemas/config.schema.yaml) fills in the defaults and types every key, then lpvkit checks
# what depends on several keys; a bad config stops here with one line per problem: the file that set the key,
# the key path, what is wrong, what is allowed (and "did you mean" for a misspelt key).
CONFIG_SOURCES = workflow_sources("config/config.yaml", workflow.config_settings.configfiles, workflow.config_settings.config)
CONFIG_PROBLEMS = workflow_config_problems(config, CONFIG_SOURCES)
if CONFIG_PROBLEMS:
    raise WorkflowError("\n".join(CONFIG_PROBLEMS))


report: "workflow/report/workflow.rst"


# A failed (or interrupted) job never deletes a good earlier output. Snakemake removes a job's outputs before it
# runs and again when it fails; flagged `update`, every output of every rule below is kept instead: Snakemake
# backs an existing output up under .snakemake/backups before its job runs and puts it back if the job fails.
# Every lpvkit command writes atomically (lpvkit.io: a temporary file renamed into place once complete), so the
# file at an output path is always a complete result: the earlier one until the job succeeds.
outputflags:
    update


include: "workflow/rules/common.smk"
include: "workflow/rules/embedding.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/dataset.smk"
include: "workflow/rules/reduce.smk"
include: "workflow/rules/regions.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/control.smk"
include: "workflow/rules/wind.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/track.smk"



rule all:
    default_target: True
    message:
        "all: every output of the run is in place"
    input:
        ALL_TARGETS,


# A local run's short jobs fork from one process that has imported lpvkit's stack once (lpvkit.preload): it is
# started here, told which of MLflow and torch the planned jobs use, and ends with this run; a job that finds it
# refused or gone runs in its own process.
onstart:
    if config["preload"] and workflow.local_exec:
        start_server(config["system"], config["embedding"]["route"], preload_groups(workflow.dag.needrun_jobs()))


# The end of a run (lpvkit.run_summary): on success the wall time, the best cell per method and where the
# summary, figures, report and MLflow UI are; on error the failed jobs, their logs' last lines, the rerun command.
onsuccess:
    stop_server()
    on_success(workflow, config, RUN_STARTED, FIGURES)


onerror:
    stop_server()
    on_error(workflow, log)

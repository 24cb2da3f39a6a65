"""lpvkit workflow: nonlinear GPRV model -> exact LPV embedding -> descents -> Pi_N -> reduced LPV models."""

from snakemake.exceptions import WorkflowError
from snakemake.utils import min_version

from lpvkit.config_checks import ConfigError, check_config
from lpvkit.configuration import ConfigFileError, fill_defaults, located, workflow_sources

min_version("9.0")


# The paper protocol; `--configfile overlay.yaml` merges an overlay over it (config/quick.yaml, config/smoke.yaml),
# and the schema fills every key still missing with its default (lpvkit.configuration reads configs the same way).
configfile: "config/config.yaml"


# The schema (workflow/schemas/config.schema.yaml) fills in the defaults and types every key, then lpvkit checks
# what depends on several keys; a bad config stops here with one line per problem: the file that set the key,
# the key path, what is wrong, what is allowed (and "did you mean" for a misspelt key).
CONFIG_SOURCES = workflow_sources("config/config.yaml", workflow.config_settings.configfiles, workflow.config_settings.config)
try:
    fill_defaults(config, CONFIG_SOURCES)
    check_config(config)
except ConfigFileError as error:
    raise WorkflowError("\n".join(error.problems)) from None
except ConfigError as error:
    raise WorkflowError("\n".join(located(error.problems, CONFIG_SOURCES))) from None


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/embedding.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/dataset.smk"
include: "workflow/rules/reduce.smk"
include: "workflow/rules/regions.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/track.smk"


rule all:
    default_target: True
    input:
        ALL_TARGETS,

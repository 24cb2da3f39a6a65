"""lpvkit workflow: nonlinear GPRV model -> exact LPV embedding -> descents -> Pi_N -> reduced LPV models."""

from snakemake.utils import min_version, validate

from lpvkit.config_checks import check_config

min_version("9.0")


# The paper protocol; `--configfile overlay.yaml` merges an overlay over it (config/quick.yaml, config/smoke.yaml),
# and the schema fills every key still missing with its default (lpvkit.configuration reads configs the same way).
configfile: "config/config.yaml"


validate(config, schema="workflow/schemas/config.schema.yaml", set_default=True)
check_config(config)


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

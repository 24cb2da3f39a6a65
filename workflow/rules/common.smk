"""Helpers shared by every rule file: paths under the results folder and the list of final targets."""

from pathlib import Path

from lpvkit.provenance import code_digest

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

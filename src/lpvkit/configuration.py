"""The workflow configuration as the workflow reads it: config/config.yaml, overlays, the schema's defaults.

Snakemake builds the ``config`` of a run from the Snakefile's ``configfile:`` (config/config.yaml), then
every ``--configfile`` merged over it in order (mappings merged key by key, everything else replaced),
then ``validate(config, schema, set_default=True)`` fills every key still missing with the schema's
default and checks types. `load_config` does exactly that in Python, so that the command line
(``lpvkit simulate --config config/quick.yaml``) and the tests see the same config as a run of the
workflow on the same files. Every key of workflow/schemas/config.schema.yaml has a default, and the
defaults are config/config.yaml (the paper protocol; a test keeps the two equal), so an overlay such as
config/quick.yaml or config/smoke.yaml holds only what differs.

The schema and config/config.yaml belong to the workflow, so these functions need the lpvkit checkout
(an editable install, as the README sets up).
"""

from __future__ import annotations

import copy
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = ROOT / "workflow" / "schemas" / "config.schema.yaml"
WORKFLOW_CONFIG = ROOT / "config" / "config.yaml"  # the Snakefile's configfile


class ConfigFileError(ValueError):
    """A config file that cannot be read, or a config the schema rejects."""


def read_yaml(path: Path | str) -> dict[str, Any]:
    """A YAML mapping from a file, with the file named in any error."""
    path = Path(path)
    if not path.is_file():
        raise ConfigFileError(f"no config file {path}")
    try:
        content = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ConfigFileError(f"{path} is not valid YAML: {' '.join(str(error).split())}") from None
    if content is None:
        return {}
    if not isinstance(content, dict):
        raise ConfigFileError(f"{path} must hold a mapping of config keys, not a {type(content).__name__}")
    return content


def merge(base: Mapping[str, Any], overlay: Mapping[str, Any]) -> dict[str, Any]:
    """`overlay` merged over a copy of `base`: mappings key by key, other values (lists too) replaced."""
    merged = copy.deepcopy(dict(base))
    for key, value in overlay.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), dict):
            merged[key] = merge(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _default_setting_validator(schema: dict[str, Any]):
    """A Draft 2020-12 validator that first sets every missing property that has a default (as Snakemake's)."""
    from jsonschema import Draft202012Validator, validators

    check_properties = Draft202012Validator.VALIDATORS["properties"]

    def properties(validator, properties, instance, subschema) -> Iterator:
        if isinstance(instance, dict):
            for name, property_schema in properties.items():
                if "default" in property_schema:
                    instance.setdefault(name, copy.deepcopy(property_schema["default"]))
        yield from check_properties(validator, properties, instance, subschema)

    return validators.extend(Draft202012Validator, {"properties": properties})(schema)


def with_defaults(config: Mapping[str, Any], source: str = "the config") -> dict[str, Any]:
    """A copy of `config` with the schema's defaults filled in, checked against the schema.

    Raises ConfigFileError naming `source`, the key path and what the schema expected.
    """
    schema = read_yaml(SCHEMA)
    completed = copy.deepcopy(dict(config))
    errors = sorted(_default_setting_validator(schema).iter_errors(completed), key=lambda e: list(e.absolute_path))
    if errors:
        error = errors[0]
        key = ".".join(map(str, error.absolute_path)) or "(top level)"
        raise ConfigFileError(f"{source}: {key}: {error.message}")
    return completed


def defaults() -> dict[str, Any]:
    """The config made of the schema's defaults alone."""
    return with_defaults({}, str(SCHEMA))


def load_config(*paths: Path | str, base: Path | str | None = WORKFLOW_CONFIG) -> dict[str, Any]:
    """The config a workflow run on `paths` sees: `base` (the Snakefile's configfile), each path merged over
    it in order (like ``--configfile a b``), then the schema's defaults; checked against the schema."""
    files = ([Path(base)] if base is not None else []) + [Path(p) for p in paths]
    config: dict[str, Any] = {}
    for path in files:
        config = merge(config, read_yaml(path))
    return with_defaults(config, ", ".join(map(str, files)) or str(SCHEMA))

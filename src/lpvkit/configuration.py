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
import difflib
import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = ROOT / "workflow" / "schemas" / "config.schema.yaml"
WORKFLOW_CONFIG = ROOT / "config" / "config.yaml"  # the Snakefile's configfile
CONFIG_FOLDER = WORKFLOW_CONFIG.parent  # config.yaml and the overlays (quick, smoke, robot_arm)


class ConfigFileError(ValueError):
    """A config file that cannot be read, or a config the schema rejects: one line per problem (``problems``)."""

    def __init__(self, message: str, problems: Sequence[str] | None = None):
        super().__init__(message)
        self.problems = list(problems) if problems is not None else [message]


SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""libyaml's safe loader where PyYAML has it: the same documents, 8× faster (the schema: 0.1 s in pure Python,
read by every Snakemake process); its errors name the line and column without the line's text."""


def read_yaml(path: Path | str) -> dict[str, Any]:
    """A YAML mapping from a file, with the file named in any error."""
    path = Path(path)
    if not path.is_file():
        raise ConfigFileError(f"no config file {path}")
    try:
        content = yaml.load(path.read_text(), Loader=SAFE_LOADER)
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


Source = tuple[str, Mapping[str, Any]]
"""A config's origin as shown in errors (a file name, or ``--config``) and the mapping it gave."""


def with_defaults(config: Mapping[str, Any], source: str = "the config",
                  sources: Sequence[Source] | None = None) -> dict[str, Any]:
    """A copy of `config` with the schema's defaults filled in, checked against the schema.

    Raises ConfigFileError with one line per problem: the file that set the offending key (of `sources`,
    the files merged into `config` in order; else `source`), the key path, what is wrong and what is allowed.
    """
    completed = copy.deepcopy(dict(config))
    fill_defaults(completed, sources if sources is not None else [(source, config)])
    return completed


def fill_defaults(config: dict[str, Any], sources: Sequence[Source]) -> None:
    """Fill `config`'s missing keys with the schema's defaults in place and check it (what the Snakefile calls).

    Raises ConfigFileError as `with_defaults`; the problems are also in its ``problems`` attribute.
    """
    schema = read_yaml(SCHEMA)
    errors = sorted(_default_setting_validator(schema).iter_errors(config), key=lambda e: [str(p) for p in e.absolute_path])
    problems = [line for error in errors for line in config_problems(error, schema, sources)]
    if problems:
        raise ConfigFileError("\n".join(problems), problems)


def config_problems(error, schema: Mapping[str, Any], sources: Sequence[Source]) -> list[str]:
    """One line per problem of a jsonschema ValidationError: origin, key path, what is wrong, what is allowed."""
    path = list(error.absolute_path)
    if error.validator == "additionalProperties" and error.validator_value is False and isinstance(error.instance, dict):
        known = list(error.schema.get("properties", {}))
        return [f"config error in {_origin([*path, key], sources)}: {_unknown_key(path, key, known, schema)}"
                for key in error.instance if key not in known]
    return [f"config error in {_origin(path, sources)}: {key_name(path)} = {_show(error.instance)}: "
            f"{_what_is_wrong(error)}{_allowed(error)}"]


def key_name(path: Sequence[str | int]) -> str:
    """The dotted key path of a config value, list items by index: ``sweep.methods[1]``; ``(top level)`` for the root."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else f".{part}" if text else str(part)
    return text or "(top level)"


def schema_keys(schema: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Every dotted key path the schema defines (sections and their keys)."""
    keys = []
    for name, sub in schema.get("properties", {}).items():
        keys.append(f"{prefix}{name}")
        keys += schema_keys(sub, f"{prefix}{name}.")
    return keys


def _unknown_key(path: list, key: str, known: list[str], schema: Mapping[str, Any]) -> str:
    """'unknown key sweep.methds; did you mean sweep.methods?' with the section's keys."""
    section = key_name(path)
    full = key_name([*path, key])
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    if close:
        hint = f"; did you mean {key_name([*path, close[0]])}?"
    else:  # a key of another section (sweep.dt for simulation.dt), or a misspelt one there
        everywhere = schema_keys(schema)
        elsewhere = [k for k in everywhere if k.rpartition(".")[2] == key] or difflib.get_close_matches(full, everywhere, n=1, cutoff=0.8)
        hint = f"; did you mean {elsewhere[0]}?" if elsewhere else ""
    where = "top-level keys" if not path else f"keys of {section}"
    return f"unknown key {full}{hint} ({where}: {', '.join(known)})"


def _origin(path: Sequence[str | int], sources: Sequence[Source]) -> str:
    """The last source that sets the key path (later sources win), else every source: the key's default failed."""
    for name, mapping in reversed(sources):
        value: Any = mapping
        for part in path:
            if isinstance(value, Mapping) and part in value:
                value = value[part]
            elif isinstance(value, list) and isinstance(part, int) and part < len(value):
                value = value[part]
            else:
                break
        else:
            return name
    return ", ".join(name for name, _ in sources) or "the config"


def _show(value: Any, width: int = 60) -> str:
    """A value as YAML's flow style writes it (true, null, [1, 2], 'text'), shortened to `width` characters."""
    if isinstance(value, str):
        text = repr(value)
    else:
        text = yaml.safe_dump(value, default_flow_style=True, width=10**6).strip().removesuffix("...").strip()
    return text if len(text) <= width else text[: width - 3] + "..."


_TYPE_NAMES = {"array": "a list", "object": "a mapping", "integer": "an integer", "number": "a number",
               "string": "a string", "boolean": "true or false", "null": "null"}


def _what_is_wrong(error) -> str:
    """The schema rule the value breaks, in words."""
    rule, limit = error.validator, error.validator_value
    if rule == "type":
        types = [limit] if isinstance(limit, str) else limit
        return f"not {' or '.join(_TYPE_NAMES.get(t, t) for t in types)}"
    if rule == "enum":
        close = difflib.get_close_matches(str(error.instance), [str(v) for v in limit], n=1)
        return "not an allowed value" + (f" (did you mean {close[0]!r}?)" if close else "")
    words = {"minimum": f"below the minimum {limit}", "exclusiveMinimum": f"not above {limit}",
             "maximum": f"above the maximum {limit}", "exclusiveMaximum": f"not below {limit}",
             "minItems": "empty" if limit == 1 else f"fewer than {limit} items", "maxItems": f"more than {limit} items",
             "uniqueItems": "repeated items", "minLength": "empty" if limit == 1 else f"shorter than {limit} characters",
             "pattern": f"does not match {limit}"}
    return words.get(rule, error.message)


def _allowed(error) -> str:
    """'; allowed: ...' from the schema of the offending value: its enum, type and bounds."""
    schema = error.schema if isinstance(error.schema, Mapping) else {}
    if "enum" in schema:
        return "; allowed: " + ", ".join(_show(v) for v in schema["enum"])
    types = schema.get("type")
    types = [types] if isinstance(types, str) else list(types or [])
    bounds = [f"{word} {schema[rule]}" for rule, word in
              (("minimum", ">="), ("exclusiveMinimum", ">"), ("maximum", "<="), ("exclusiveMaximum", "<")) if rule in schema]
    items = []
    if "minItems" in schema or "maxItems" in schema:
        low, high = schema.get("minItems", 0), schema.get("maxItems")
        counted = (f"{low} items" if low == high else f"at least {low} item{'s' * (low != 1)}" if high is None
                   else f"{low} to {high} items")
        items.append(counted)
    if schema.get("uniqueItems"):
        items.append("no repeats")
    if "pattern" in schema and error.validator != "pattern":
        items.append(f"matching {schema['pattern']}")
    if error.validator == "type" and not bounds and not items:
        return ""  # "not a mapping" says it all
    described = " or ".join(_TYPE_NAMES.get(t, t) for t in types)
    text = " ".join(part for part in (described, " and ".join(bounds), f"({', '.join(items)})" if items else "") if part)
    return f"; allowed: {text}" if text else ""


def workflow_sources(base: Path | str, configfiles: Sequence[Path | str] = (),
                     overrides: Mapping[str, Any] | None = None) -> list[Source]:
    """The sources of a Snakemake run's config, in merge order: the Snakefile's configfile, each ``--configfile``,
    then ``--config`` values; files named relative to the working directory where they lie under it."""
    sources = [(_display(path), read_yaml(path)) for path in [base, *configfiles] if Path(path).is_file()]
    if overrides:
        sources.append(("--config", dict(overrides)))
    return sources


def _display(path: Path | str) -> str:
    """A path relative to the working directory when it lies under it."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve())) if path.is_absolute() else str(path)
    except ValueError:
        return str(path)


def located(problems: Sequence[str], sources: Sequence[Source]) -> list[str]:
    """Problems that start with a key path (`lpvkit.config_checks`: ``sweep.n = [...]: ...``), each prefixed with the
    source that set the key ("config error in <file>: ...")."""
    lines = []
    for problem in problems:
        match = re.match(r"([A-Za-z_][\w-]*(?:\.[A-Za-z_][\w-]*)*)[ :=]", problem)
        path = match.group(1).split(".") if match else []
        where = _origin(path, sources) if path else ", ".join(name for name, _ in sources) or "the config"
        lines.append(f"config error in {where}: {problem}")
    return lines


def defaults() -> dict[str, Any]:
    """The config made of the schema's defaults alone."""
    return with_defaults({}, str(SCHEMA))


def load_config(*paths: Path | str, base: Path | str | None = WORKFLOW_CONFIG) -> dict[str, Any]:
    """The config a workflow run on `paths` sees: `base` (the Snakefile's configfile), each path merged over
    it in order (like ``--configfile a b``), then the schema's defaults; checked against the schema."""
    files = ([Path(base)] if base is not None else []) + [Path(p) for p in paths]
    sources = [(str(path), read_yaml(path)) for path in files]
    config: dict[str, Any] = {}
    for _, content in sources:
        config = merge(config, content)
    return with_defaults(config, str(SCHEMA), sources)


def results_folder(config: Mapping[str, Any]) -> Path:
    """The folder a config's run writes everything to (its outputs, its local MLflow store).

    Parameters
    ----------
    config : Mapping
        A config with its defaults filled in (`load_config`, or a running workflow's ``config``).

    Returns
    -------
    Path
        The config's ``results`` key, as given (relative to the working directory of the run).
    """
    return Path(config["results"])


def config_results(*paths: Path | str) -> Path:
    """The results folder of the config a run on `paths` sees (none: the default config's).

    Parameters
    ----------
    *paths : Path or str
        Overlays merged over config/config.yaml in order, as ``snakemake --configfile a b``.

    Returns
    -------
    Path
        `results_folder` of `load_config` on `paths`.
    """
    return results_folder(load_config(*paths))


def configs_by_results(folder: Path | str | None = None) -> dict[Path, str]:
    """The config files of a config folder by the results folder each writes to: which config made a results folder.

    Parameters
    ----------
    folder : Path or str, optional
        Folder of the ``*.yaml`` configs; default ``config/`` of the working directory where it has one
        (a checkout), else the checkout's `CONFIG_FOLDER`.

    Returns
    -------
    dict of Path to str
        Each results folder (resolved) to the first config file writing there, config.yaml first, named as
        ``--configfile`` takes it (relative to the working directory where it lies under it). Files that do
        not load as a valid config are left out.
    """
    if folder is None:
        folder = Path("config") if (Path("config") / WORKFLOW_CONFIG.name).is_file() else CONFIG_FOLDER
    files = sorted(Path(folder).glob("*.yaml"), key=lambda path: (path.name != WORKFLOW_CONFIG.name, path.name))
    found: dict[Path, str] = {}
    for path in files:
        try:
            results = results_folder(load_config(path)).resolve()
        except ConfigFileError:
            continue
        found.setdefault(results, _display(path))
    return found

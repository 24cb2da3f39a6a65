"""Semantic checks of the workflow config: what the JSON schema cannot express, checked before any job runs.

The schema (workflow/schemas/config.schema.yaml) types every key and bounds each value on its own. What
depends on several keys or on the model is checked here, so a bad config fails at parse time with one
message per problem that names the key and its allowed values, instead of failing hours into a run:

- the names of methods, normalizations, boxes and DNN presets, against the libraries that define them
  (`lpvkit.cells`, `lpvkit.regions.BOX_NAMES`), with the closest name for a typo: the schema lists none of
  them, so a new method or box is added in its library only;
- sweep.n at most n_Π, the number of scheduling entries of the configured embedding (asked of lpvkit);
- sweep.vertices only up to n_θ̂ = 10 (2^n vertex systems per box);
- evaluation.record_hz, flight_duration and flight_overrun a whole number of RK4 steps of simulation.dt;
- simulation ranges [low, high] with low <= high (the simulation's own parser);
- evaluation.flight_descent one of the validation descents;
- the DNN protocol presets and dnn.settings names and values; dnn.max_rows at most dataset.pi_train_samples;
- wind_study: on the GPRV, methods of the sweep, wind_study.flight_n within wind_study.n;
- dataset.pi_train_samples at most the training samples available, once the training shards of this
  config exist (before that the count is unknown).

`check_config` expects a config that already passed the schema (the Snakefile validates first).
"""

from __future__ import annotations

import contextlib
import difflib
import json
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lpvkit.cells import is_dnn, methods, sweep_keys
from lpvkit.configuration import ConfigFileError, Source, fill_defaults, located
from lpvkit.data.shards import ShardError, read_shard_metadata, shard_path
from lpvkit.io import write_json
from lpvkit.reduction import NORMALIZATION_KINDS
from lpvkit.reduction.dnn.protocol import PROTOCOLS, resolve_protocol
from lpvkit.regions.constructions import BOX_NAMES
from lpvkit.simulation.config import SimulationConfig
from lpvkit.systems import REGISTRY, get_system

if TYPE_CHECKING:
    from lpvkit.systems.base import System

# Relative tolerance of "a whole number of steps": config values are decimal, dt multiples are not exact in binary.
STEP_TOLERANCE = 1e-6
MAX_VERTEX_N = 10
SCHEDULING_ENTRIES_FOLDER = "scheduling-entries"  # under lpvkit.user_cache.cache_dir(): n_Π per system, route and code

Config = Mapping[str, Any]


class ConfigError(ValueError):
    """A workflow config that passes the schema but cannot run: the message lists every problem found."""

    def __init__(self, message: str, problems: list[str] | None = None):
        super().__init__(message)
        self.problems = problems if problems is not None else [message]


def workflow_config_problems(config: dict[str, Any], sources: Sequence[Source]) -> list[str]:
    """What the Snakefile checks at parse time: fill the schema's defaults into `config` (in place), then check it.

    Parameters
    ----------
    config : dict
        The merged config of a run (Snakemake's ``config``).
    sources : sequence of (name, mapping)
        Where its keys came from, in merge order (`lpvkit.configuration.workflow_sources`).

    Returns
    -------
    list of str
        One line per problem, naming the file that set the key, the key path, what is wrong and what is
        allowed; empty when the config can run.
    """
    try:
        fill_defaults(config, sources)
        check_config(config)
    except ConfigFileError as error:
        return list(error.problems)
    except ConfigError as error:
        return located(error.problems, sources)
    return []


def check_config(config: Config) -> None:
    """Raise ConfigError naming each offending key and its allowed values; return None when the config can run."""
    problems = [problem for check in CHECKS for problem in check(config)]
    if problems:
        raise ConfigError("invalid workflow config:\n" + "\n".join(f"  - {p}" for p in problems), problems)


def scheduling_entries(config: Config) -> int:
    """n_Π: the number of scheduling entries of the config's system under its embedding route.

    Counting them takes the symbolic build of the embedding (~0.6 s, a third of the Snakefile's parse), so the
    count is kept in the user's cache (`lpvkit.user_cache`) under the code digest of the system's module and
    what it imports (`lpvkit.provenance.code_digest`) and SymPy's version: an edit of the model or of the
    embedding, or another SymPy, counts again.
    """
    from importlib.metadata import version

    from lpvkit.provenance import code_digest
    from lpvkit.user_cache import cache_dir

    system, route = config["system"], config["embedding"]["route"]
    if system not in REGISTRY:  # get_system names the systems there are
        return get_system(system).embedding(route).n_theta
    key = f"{system}-{route}-{code_digest(f'lpvkit.systems.{system}')}-sympy{version('sympy')}"
    path = cache_dir() / SCHEDULING_ENTRIES_FOLDER / f"{key}.json"
    try:
        return int(json.loads(path.read_text())["n_theta"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    n_theta = get_system(system).embedding(route).n_theta
    with contextlib.suppress(OSError):  # a cache that cannot be written only costs the next parse the count
        write_json(path, {"system": system, "route": route, "n_theta": n_theta})
    return n_theta


def steps_per(seconds: float, dt: float) -> int | None:
    """``seconds / dt`` when it is a whole number >= 1 (within STEP_TOLERANCE), else None."""
    ratio = seconds / dt
    whole = round(ratio)
    return whole if whole >= 1 and abs(ratio - whole) <= STEP_TOLERANCE * max(1.0, ratio) else None


def available_samples(config: Config, split: str, system: System | None = None) -> int | None:
    """Rows of the split's shards when every one exists and was simulated with this config, else None (unknown).

    A shard of another seed, other simulation settings or another model is rerun by the workflow, so its row
    count says nothing about this config; an unreadable shard is reported by the job that reads it.
    """
    paths = [shard_path(config["results"], split, descent) for descent in range(config["simulation"][f"{split}_descents"])]
    if not all(path.is_file() for path in paths):
        return None  # before the model's build (~0.3 s of the Snakefile's parse): a first run has no shards
    system = system or get_system(config["system"])
    if system.trajectories == "excitation":
        from lpvkit.simulation.excitation import ExcitationSettings

        simulation = {"excitation": ExcitationSettings.from_mapping(config["simulation"].get("excitation", {})).to_dict()}
    else:
        simulation = json.loads(json.dumps(SimulationConfig.from_mapping(_descent_settings(config)).to_dict()))
    total = 0
    for path in paths:
        try:
            meta, rows = read_shard_metadata(path, system)
        except ShardError:
            return None
        if meta["seed"] != config["seed"] or meta.get("simulation") != simulation:
            return None
        total += rows
    return total


def _descent_settings(config: Config) -> dict[str, Any]:
    """The simulation section without the descent counts (what SimulationConfig describes)."""
    return {k: v for k, v in config["simulation"].items() if not k.endswith("_descents")}


def _unknown(key: str, given: str | list[str], allowed: Iterable[str]) -> Iterator[str]:
    """A problem for each name of `given` (one name or a list) that is not allowed, with the closest allowed name."""
    allowed = tuple(allowed)
    for name in [given] if isinstance(given, str) else given:
        if name not in allowed:
            yield f"{key}: unknown name {name!r}{_did_you_mean(name, allowed)}; allowed: {', '.join(allowed)}"


def _did_you_mean(name: str, allowed: Sequence[str]) -> str:
    """" (did you mean 'x'?)" with the closest allowed name, or nothing when none is close."""
    close = difflib.get_close_matches(name, allowed, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _names(config: Config) -> Iterator[str]:
    """Methods, normalizations, boxes and presets are names the libraries define."""
    sweep, evaluation = config["sweep"], config["evaluation"]
    yield from _unknown("sweep.methods", sweep["methods"], methods())
    yield from _unknown("sweep.normalizations", sweep["normalizations"], NORMALIZATION_KINDS)
    yield from _unknown("sweep.regions", sweep["regions"], BOX_NAMES)
    yield from _unknown("evaluation.regions_methods", evaluation["regions_methods"], methods())
    yield from _unknown("evaluation.regions_normalization", evaluation["regions_normalization"], NORMALIZATION_KINDS)
    yield from _unknown("dnn.protocol", config["dnn"]["protocol"], PROTOCOLS)


def _simulation(config: Config) -> Iterator[str]:
    """The simulation section parses (ranges are [low, high] with low <= high)."""
    try:
        SimulationConfig.from_mapping(_descent_settings(config))
    except ValueError as error:
        yield f"{error} (allowed: low <= high)" if "range" in str(error) else str(error)


def _whole_steps(config: Config) -> Iterator[str]:
    """Every sampled or replayed time span is a whole number of RK4 steps of simulation.dt."""
    dt = config["simulation"]["dt"]
    evaluation = config["evaluation"]
    hz = evaluation["record_hz"]
    if steps_per(1.0 / hz, dt) is None:
        below = max(1, math.floor(1.0 / (hz * dt)))
        nearest = sorted({below, below + 1})
        options = " or ".join(f"{1.0 / (k * dt):.6g} Hz (k = {k})" for k in nearest)
        yield (f"evaluation.record_hz = {hz}: 1/(record_hz·dt) must be a whole number of RK4 steps per record "
               f"(simulation.dt = {dt} s); allowed: 1/(k·dt) for k = 1, 2, ... (at most {1.0 / dt:.6g} Hz), nearest {options}")
    for key in ("flight_duration", "flight_overrun"):
        seconds = evaluation[key]
        if seconds is None or seconds == 0:
            continue
        if steps_per(seconds, dt) is None:
            yield (f"evaluation.{key} = {seconds} s is not a whole number of RK4 steps of simulation.dt = {dt} s; "
                   f"allowed: multiples of dt, nearest {_nearest_multiples(seconds, dt)}")


def _nearest_multiples(seconds: float, dt: float) -> str:
    """The two multiples of dt around ``seconds``, as text."""
    below = max(1, math.floor(seconds / dt))
    return " or ".join(f"{k * dt:.6g} s" for k in sorted({below, below + 1}))


def _scheduling_dimension(config: Config) -> Iterator[str]:
    """1 <= n_θ̂ <= n_Π for every sweep cell, and vertex export only up to n_θ̂ = 10."""
    n_pi = scheduling_entries(config)
    ns = config["sweep"]["n"]
    bad = [n for n in ns if not 1 <= n <= n_pi]
    if bad:
        yield (f"sweep.n = {ns}: {bad} outside 1..{n_pi}; allowed: integers 1..{n_pi} (n_Π = {n_pi} scheduling entries of "
               f"the {config['system']} embedding, route {config['embedding']['route']})")
    large = [n for n in ns if n > MAX_VERTEX_N]
    if config["sweep"]["vertices"] and large:
        yield (f"sweep.vertices = true with sweep.n {large} > {MAX_VERTEX_N}: 2^n vertex systems per box; allowed: "
               f"vertices false, or every sweep.n <= {MAX_VERTEX_N}")


def _flight_descent(config: Config) -> Iterator[str]:
    """The flown validation descent exists."""
    descent = config["evaluation"]["flight_descent"]
    count = config["simulation"]["validation_descents"]
    if descent >= count:
        yield (f"evaluation.flight_descent = {descent} is not a validation descent; allowed: 0..{count - 1} "
               f"(simulation.validation_descents = {count})")


def _dnn(config: Config) -> Iterator[str]:
    """Every DNN protocol the sweep trains resolves with dnn.settings; dnn.max_rows fits in Π_train."""
    dnn = config["dnn"]
    presets = dict.fromkeys([dnn["protocol"], *(m[len("dnn-"):] for m in config["sweep"]["methods"] if is_dnn(m) and m != "dnn")])
    for preset in (p for p in presets if p in PROTOCOLS):  # unknown presets: _names
        try:
            resolve_protocol(preset, **dnn["settings"])
        except (ValueError, TypeError) as error:
            yield f"dnn.settings = {dnn['settings']} with protocol {preset!r}: {error}"
    rows, samples = dnn["max_rows"], config["dataset"]["pi_train_samples"]
    if rows is not None and rows > samples:
        yield (f"dnn.max_rows = {rows} is more than the {samples} rows of Π_train (dataset.pi_train_samples); "
               f"allowed: null (all rows) or 1..{samples}")


def _train_samples(config: Config) -> Iterator[str]:
    """N = dataset.pi_train_samples is at most the training samples, checked once the training shards exist."""
    samples = config["dataset"]["pi_train_samples"]
    try:
        available = available_samples(config, "train")
    except ValueError:
        return  # an unparsable simulation section is reported by _simulation
    if available is not None and samples > available:
        yield (f"dataset.pi_train_samples = {samples} is more than the {available} samples of the "
               f"{config['simulation']['train_descents']} training descents under {Path(config['results']) / 'data' / 'shards'}; "
               f"allowed: 1..{available}, or more simulation.train_descents")


def _control(config: Config) -> Iterator[str]:
    """The controlled cells are cells of the sweep, their boxes boxes of its regions, on a system with an inner loop."""
    control, sweep = config["control"], config["sweep"]
    if not control["cells"]:
        return
    if config["system"] != "gprv":
        yield f"control.cells: the controllers are built for the GPRV's inner loop, not {config['system']!r}; leave it empty"
    cells = [key.name for key in sweep_keys(sweep["methods"], sweep["normalizations"], sweep["n"])]
    for name in control["cells"]:
        if name not in cells:
            yield (f"control.cells: {name!r} is not a cell of the sweep (sweep.methods × sweep.normalizations × "
                   f"sweep.n){_did_you_mean(name, cells)}")
    yield from _unknown("control.boxes", control["boxes"], sweep["regions"])
    starts, validation = control["landing"]["descents"], config["simulation"]["validation_descents"]
    if starts is not None and starts > validation:
        yield (f"control.landing.descents: {starts} landings start from the validation descents, of which there are "
               f"{validation} (simulation.validation_descents); lower it or set it to null (all)")


def _wind_study(config: Config) -> Iterator[str]:
    """The wind study flies the GPRV's descents in wind, with methods of the sweep, its flown n among its measured n."""
    study = config["wind_study"]
    if not study["enabled"]:
        return
    if config["system"] != "gprv":
        yield f"wind_study.enabled: the wind study flies the GPRV's descents in wind, not {config['system']!r}; set it to false"
    yield from _unknown("wind_study.methods", study["methods"], methods())
    extra = [n for n in study["flight_n"] if n not in study["n"]]
    if extra:
        yield f"wind_study.flight_n: {extra} not in wind_study.n {study['n']}: a flown n is measured too; add it there or drop it"


CHECKS: tuple[Callable[[Config], Iterator[str]], ...] = (
    _names, _simulation, _whole_steps, _scheduling_dimension, _flight_descent, _dnn, _train_samples, _control, _wind_study,
)

__all__ = ["CHECKS", "ConfigError", "available_samples", "check_config", "scheduling_entries", "steps_per"]

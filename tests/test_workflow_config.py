"""The workflow's configuration: schema defaults, overlays, and bad values rejected with the key named.

Every key of the schema has a default and the defaults are config/config.yaml, so config/quick.yaml and
config/smoke.yaml are overlays holding only what differs; `lpvkit.configuration.load_config` reads them
as Snakemake does (configfile, --configfile merged over it, then the defaults) and a real Snakemake run
on an overlay sees the same config.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
import yaml

from lpvkit.configuration import SCHEMA, ConfigFileError, defaults, load_config, merge, read_yaml, with_defaults
from lpvkit.tracking.settings import flatten

ROOT = Path(__file__).resolve().parents[1]
OVERLAYS = ("quick", "smoke")


def leaves(config: dict) -> dict[str, object]:
    """Dotted key → value of every non-mapping value (an empty mapping is a value)."""
    return dict(flatten(config))


def test_every_schema_key_has_a_default_and_the_defaults_are_config_yaml():
    config = read_yaml(ROOT / "config" / "config.yaml")
    jsonschema.validate(config, read_yaml(SCHEMA))  # the full file is valid on its own
    assert defaults() == config
    assert load_config(base=None) == config  # nothing given: the defaults alone


@pytest.mark.parametrize("name", OVERLAYS)
def test_overlays_hold_only_what_differs_and_load_to_a_valid_config(name):
    overlay = read_yaml(ROOT / "config" / f"{name}.yaml")
    default, changed = leaves(defaults()), leaves(overlay)
    # a free-form mapping that defaults to {} (dnn.settings) takes keys of its own
    free = {key for key, value in default.items() if value == {}}
    assert changed and all(default.get(key, object()) != value for key, value in changed.items())
    assert all(key in default or key.rpartition(".")[0] in free for key in changed)
    config = load_config(ROOT / "config" / f"{name}.yaml")
    jsonschema.validate(config, read_yaml(SCHEMA))
    filled = {key: value for key, value in default.items() if not any(k.startswith(f"{key}.") for k in changed)}
    assert leaves(config) == {**filled, **changed}


def test_overlays_merge_mappings_and_replace_lists(tmp_path):
    overlay = tmp_path / "overlay.yaml"
    overlay.write_text(yaml.safe_dump({"simulation": {"programme": {"hold": [1.0, 2.0]}}, "sweep": {"n": [4]}}))
    config = load_config(ROOT / "config" / "smoke.yaml", overlay)  # later files win, like --configfile a b
    smoke = load_config(ROOT / "config" / "smoke.yaml")
    assert config["simulation"]["programme"]["hold"] == [1.0, 2.0] and config["sweep"]["n"] == [4]
    assert config["simulation"]["programme"]["dither"] == smoke["simulation"]["programme"]["dither"]
    assert config["simulation"]["train_descents"] == smoke["simulation"]["train_descents"] == 2
    assert merge({"a": {"b": 1, "c": [1, 2]}}, {"a": {"c": [3]}}) == {"a": {"b": 1, "c": [3]}}


@pytest.mark.workflow
def test_snakemake_sees_the_same_config_as_load_config(tmp_path):
    """A real workflow parse on the smoke overlay: the config its rules see equals load_config's."""
    dump = tmp_path / "config.json"
    snakefile = tmp_path / "Snakefile"
    snakefile.write_text(f'include: "{ROOT / "Snakefile"}"\n\nimport json\nopen({str(dump)!r}, "w").write(json.dumps(config))\n')
    result = subprocess.run([sys.executable, "-m", "snakemake", "-s", str(snakefile), "-n", "--quiet", "all",
                             "--configfile", str(ROOT / "config" / "smoke.yaml")],
                            cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert json.loads(dump.read_text()) == load_config(ROOT / "config" / "smoke.yaml")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"system": "x38"}, "system = 'x38': not an allowed value; allowed: 'gprv', 'robot_arm'"),
        ({"system": "robotarm"}, "system = 'robotarm': not an allowed value (did you mean 'robot_arm'?)"),
        ({"seed": -1}, "seed = -1: below the minimum 0; allowed: an integer >= 0"),
        ({"seed": "abc"}, "seed = 'abc': not an integer; allowed: an integer >= 0"),
        ({"simulation": {"dt": 0.1}}, "simulation.dt = 0.1: above the maximum 0.05; allowed: a number > 0 and <= 0.05"),
        ({"embedding": {"route": "lft"}}, "embedding.route = 'lft': not an allowed value (did you mean 'ftc'?); allowed: 'physical', 'ftc', 'gravity-attitude'"),
        ({"evaluation": {"figure_formats": ["png", "jpg"]}}, "evaluation.figure_formats[1] = 'jpg': not an allowed value"),
        ({"sweep": {"n": "3"}}, "sweep.n = '3': not a list; allowed: a list (at least 1 item, no repeats)"),
        ({"sweep": {"methds": ["pca"]}}, "unknown key sweep.methds; did you mean sweep.methods? (keys of sweep: methods,"),
        ({"simulation": {"trian_descents": 3}}, "unknown key simulation.trian_descents; did you mean simulation.train_descents?"),
        ({"simulation": {"programme": {"dithr": 0.1}}}, "unknown key simulation.programme.dithr; did you mean simulation.programme.dither?"),
        ({"sweeep": {"n": [1]}}, "unknown key sweeep; did you mean sweep? (top-level keys: system, results,"),
        ({"methods": ["pca"]}, "unknown key methods; did you mean sweep.methods?"),  # a key of a section, given at the top
        ({"unknown_key": 1}, "unknown key unknown_key (top-level keys: system,"),
    ],
)
def test_bad_values_are_rejected_in_one_line_with_the_file_and_key_named(tmp_path, change, message):
    overlay = tmp_path / "bad.yaml"
    overlay.write_text(yaml.safe_dump(change))
    with pytest.raises(ConfigFileError) as raised:
        load_config(ROOT / "config" / "smoke.yaml", overlay)
    assert str(raised.value) == f"config error in {overlay}: " + str(raised.value).split(": ", 1)[1]  # the file that set it
    assert message in str(raised.value) and "\n" not in str(raised.value)


def test_the_error_names_the_file_that_set_the_key(tmp_path):
    first, second = tmp_path / "first.yaml", tmp_path / "second.yaml"
    first.write_text(yaml.safe_dump({"seed": -1}))
    second.write_text(yaml.safe_dump({"sweep": {"n": [2]}}))
    with pytest.raises(ConfigFileError) as raised:
        load_config(first, second)
    assert str(raised.value).startswith(f"config error in {first}: seed = -1")
    second.write_text(yaml.safe_dump({"seed": -1, "sweep": {"vertice": True}}))
    with pytest.raises(ConfigFileError) as raised:  # every problem, one line each
        load_config(first, second)
    assert raised.value.problems == [f"config error in {second}: seed = -1: below the minimum 0; allowed: an integer >= 0",
                                     f"config error in {second}: unknown key sweep.vertice; did you mean sweep.vertices? "
                                     "(keys of sweep: methods, normalizations, n, regions, conservatism_max_n, vertices)"]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"sweep": {"methds": ["pca"]}}, "config error in bad.yaml: unknown key sweep.methds; did you mean sweep.methods?"),
        ({"system": "x38"}, "config error in bad.yaml: system = 'x38': not an allowed value; allowed: 'gprv', 'robot_arm'"),
        ({"sweep": {"methods": ["pca-lss"]}}, "config error in bad.yaml: sweep.methods: unknown name 'pca-lss' (did you mean 'pca-ls'?)"),
    ],
)
@pytest.mark.workflow
def test_snakemake_reports_a_bad_config_in_a_few_lines(tmp_path, change, message):
    """`snakemake -n --configfile bad.yaml`: the one-line problem, no schema dump, nothing planned."""
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(change))
    result = subprocess.run([sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(tmp_path), "-n",
                             "--configfile", "bad.yaml"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert message in output, output
    problem = [line for line in output.splitlines() if line.startswith("config error in")]
    assert len(problem) == 1 and "Failed validating" not in output and "Building DAG" not in output
    assert len(output.splitlines()) <= 6, output


def test_unreadable_config_files_are_named(tmp_path):
    (tmp_path / "broken.yaml").write_text("sweep: [1, 2\n")
    (tmp_path / "list.yaml").write_text("- 1\n")
    with pytest.raises(ConfigFileError, match="broken.yaml is not valid YAML"):
        load_config(tmp_path / "broken.yaml")
    with pytest.raises(ConfigFileError, match="list.yaml must hold a mapping"):
        load_config(tmp_path / "list.yaml")
    with pytest.raises(ConfigFileError, match="no config file .*missing.yaml"):
        load_config(tmp_path / "missing.yaml")
    assert with_defaults({"seed": 1})["seed"] == 1  # a given value is kept, the rest filled in


def _snakemake(directory: Path, *args: str, overlays: tuple[Path, ...] = (), targets: tuple[str, ...] = ()) -> str:
    """A Snakemake run of the workflow on the smoke config (and `overlays`) in `directory`, profile applied; its output."""
    result = subprocess.run([sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(directory), "--cores", "1",
                             "--configfile", str(ROOT / "config" / "smoke.yaml"), *map(str, overlays), *args, "--", *targets],
                            check=False, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout + result.stderr


@pytest.mark.workflow
def test_a_settings_file_is_written_by_the_snakemake_process_itself(tmp_path):
    """settings_file (a `run:` rule) writes its JSON in a thread of the Snakemake process (force-use-threads in
    profiles/default). Without the profile Snakemake spawns a second Snakemake for it, which parses the whole
    workflow again (~6 s of a core per settings file): its debug line shows there, so the probe can tell."""
    target = ("results/smoke/settings/guidance.json",)
    assert "spawned job" not in _snakemake(tmp_path / "profile", "--verbose", targets=target)
    assert "spawned job" in _snakemake(tmp_path / "none", "--verbose", "--workflow-profile", "none", targets=target)
    guidance = load_config(ROOT / "config" / "smoke.yaml")["control"]["landing"]["guidance"]
    for folder in ("profile", "none"):
        assert json.loads((tmp_path / folder / target[0]).read_text()) == guidance


@pytest.mark.workflow
def test_no_job_has_a_json_wall_on_its_command_line_and_the_profile_echoes_none(tmp_path):
    commands = [line for line in _snakemake(tmp_path, "-n", "-p").splitlines() if line.startswith("Shell command: lpvkit")]
    assert len(commands) > 100 and not [c for c in commands if '{"' in c]  # settings travel as files
    simulate = [c for c in commands if c.startswith("Shell command: lpvkit simulate ")]
    calm = [c for c in simulate if "--settings results/smoke/settings/simulation.json " in c]
    windy = [c for c in simulate if "--settings results/smoke/settings/simulation-wind.json " in c]  # the wind study's
    assert len(calm) == len(windy) == 3 and len(simulate) == 6 and all(len(c) < 300 for c in simulate)
    track = [c for c in commands if c.startswith("Shell command: lpvkit track-cells ")]
    assert len(track) == 1 and "--settings results/smoke/settings/track-cells.json " in track[0]
    assert "Shell command" not in _snakemake(tmp_path, "-n")  # printshellcmds: false in profiles/default


STACK_CELLS = {m: [f"{m}/minmax/n{n}" for n in (1, 2, 3)] for m in ("dnn", "dnn-fast-xdot")}


@pytest.mark.workflow
@pytest.mark.parametrize(("cores", "stack_jobs", "parts"), [
    # one one-thread job per core; each protocol's cells dealt round-robin, as one job's worker threads take them
    (2, None, {1: STACK_CELLS["dnn"][0::2] + STACK_CELLS["dnn-fast-xdot"][0::2],
               2: STACK_CELLS["dnn"][1::2] + STACK_CELLS["dnn-fast-xdot"][1::2]}),
    (2, 1, {1: STACK_CELLS["dnn"] + STACK_CELLS["dnn-fast-xdot"]}),  # one job on both threads
    (1, None, {1: STACK_CELLS["dnn"] + STACK_CELLS["dnn-fast-xdot"]}),
])
def test_the_dnn_stack_is_one_job_per_core_and_its_cells_are_dealt_round_robin_per_protocol(tmp_path, cores, stack_jobs, parts):
    overlay = tmp_path / "stack.yaml"
    overlay.write_text(yaml.safe_dump({"sweep": {"methods": ["dnn", "dnn-fast-xdot"], "normalizations": ["minmax"], "n": [1, 2, 3]},
                                       "dnn": {"stack_jobs": stack_jobs}, "control": {"cells": []}, "wind_study": {"enabled": False}}))
    commands = [line for line in _snakemake(tmp_path, "-n", "-p", "--cores", str(cores), overlays=(overlay,)).splitlines()
                if line.startswith("Shell command: lpvkit train-dnn ") and "--manifest" in line]
    found = {int(re.search(r"manifest-(\d+)\.json", c).group(1)): re.search(r"--cells (.*?) --out", c).group(1).split() for c in commands}
    assert found == parts
    assert {int(re.search(r"--threads (\d+)", c).group(1)) for c in commands} == {cores // len(parts)}


@pytest.mark.workflow
def test_a_settings_file_is_rewritten_only_when_its_settings_change(tmp_path):
    target = ("results/smoke/settings/simulation.json",)
    _snakemake(tmp_path, targets=target)
    written = json.loads((tmp_path / target[0]).read_text())
    simulation = load_config(ROOT / "config" / "smoke.yaml")["simulation"]
    assert written == {k: v for k, v in simulation.items() if not k.endswith("_descents")}
    (tmp_path / "count.yaml").write_text(yaml.safe_dump({"simulation": {"train_descents": 3}}))
    (tmp_path / "dt.yaml").write_text(yaml.safe_dump({"simulation": {"dt": 0.002}}))
    assert "Nothing to be done" in _snakemake(tmp_path, "-n", targets=target)
    assert "Nothing to be done" in _snakemake(tmp_path, "-n", overlays=(tmp_path / "count.yaml",), targets=target)  # not a setting
    changed = _snakemake(tmp_path, "-n", overlays=(tmp_path / "dt.yaml",), targets=target)
    assert "settings_file simulation: " in changed and '"dt"' not in changed  # the job's message, no JSON
    assert "params have changed since last execution:\n        settings_file" in changed  # the dry run's reasons, by rule

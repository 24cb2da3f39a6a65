"""The workflow's configuration: schema defaults, overlays, and bad values rejected with the key named.

Every key of the schema has a default and the defaults are config/config.yaml, so config/quick.yaml and
config/smoke.yaml are overlays holding only what differs; `lpvkit.configuration.load_config` reads them
as Snakemake does (configfile, --configfile merged over it, then the defaults) and a real Snakemake run
on an overlay sees the same config.
"""

from __future__ import annotations

import json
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
        ({"system": "x38"}, "system: 'x38' is not one of"),
        ({"seed": -1}, "seed: -1 is less than the minimum"),
        ({"embedding": {"route": "lft"}}, "embedding.route: 'lft' is not one of"),
        ({"simulation": {"trian_descents": 3}}, "simulation: Additional properties are not allowed ('trian_descents'"),
        ({"unknown_key": 1}, "(top level): Additional properties are not allowed"),
    ],
)
def test_bad_values_are_rejected_with_the_file_and_key_named(tmp_path, change, message):
    overlay = tmp_path / "bad.yaml"
    overlay.write_text(yaml.safe_dump(change))
    with pytest.raises(ConfigFileError) as raised:
        load_config(ROOT / "config" / "smoke.yaml", overlay)
    assert message in str(raised.value) and str(overlay) in str(raised.value) and "\n" not in str(raised.value)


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

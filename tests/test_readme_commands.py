"""The README's shell commands work as written: every ``lpvkit`` command parses, every repository path exists,
and after a quick-style run the README's rerun, report, compare and ``mlflow ui`` commands for that config,
run verbatim in a copy of the repository layout (snakemake as a dry run), plan and find what they say.

The quick-style run is the shared smoke run (`smoke_run`), copied to ``results/quick`` of a temporary
checkout layout whose config/quick.yaml is the smoke run's config with ``results: results/quick``: the
README's quick commands then name exactly the files of that copy.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import ROOT, job_counts

from lpvkit.cli import build_parser

README = ROOT / "README.md"
BIN = Path(sys.executable).parent
PLACEHOLDER = "..."
# What the workflow links in a copy of the checkout layout (the lpvkit package is the installed one).
LAYOUT = ("Snakefile", "workflow", "profiles")
# Rules that compute the data a single-cell rerun must leave alone.
DATA_RULES = ("embedding", "simulate_descent", "fly_reference", "pi_table", "train_dnn_stack", "train_dnn", "mlflow_init")


def readme_commands(text: str | None = None) -> list[str]:
    """The shell commands of the README's ```bash blocks, one per line, without their trailing comments."""
    text = README.read_text() if text is None else text
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.DOTALL):
        for line in block.splitlines():
            command = re.sub(r"(^|\s+)#.*$", "", line).strip()
            if command:
                commands.append(command)
    return commands


def subcommand_parsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """A parser's subcommands by name (empty when it has none)."""
    return next((dict(a.choices) for a in parser._actions if isinstance(a, argparse._SubParsersAction)), {})


def test_readme_has_the_commands_of_each_config():
    commands = readme_commands()
    assert any(c.startswith("lpvkit compare --config config/quick.yaml") for c in commands)
    assert any(c.startswith("snakemake --cores 2 --configfile config/quick.yaml -R results/quick/") for c in commands)
    assert all("results/quick" not in c or "config/quick.yaml" in c or c.startswith("mlflow ui") for c in commands)


@pytest.mark.parametrize("command", [c for c in readme_commands() if c.startswith("lpvkit ")])
def test_every_lpvkit_command_of_the_readme_parses(command):
    words = shlex.split(command)[1:]
    parser = build_parser()
    sub = subcommand_parsers(parser)[words[0]]
    if PLACEHOLDER in words:  # `lpvkit plot errors --measure xdot ...`: the named subcommands and options exist
        rest = [w for w in words[1:] if w != PLACEHOLDER]
        while rest and subcommand_parsers(sub) and not rest[0].startswith("-"):
            sub = subcommand_parsers(sub)[rest.pop(0)]
        unknown = [w for w in rest if w.startswith("--") and w.split("=")[0] not in sub._option_string_actions]
        assert not unknown, f"{command}: no option {unknown}"
    else:
        parser.parse_args(words)  # SystemExit (an argparse error) fails the test


def repository_paths(command: str) -> list[str]:
    """The words of a command that name a file or folder of the checkout (config/..., benchmarks/..., ...)."""
    top = {p.name for p in ROOT.iterdir() if not p.name.startswith(".") and p.name != "results"}
    paths = []
    for word in shlex.split(command):
        if word.startswith("-") or "://" in word:
            continue
        first = word.split("/")[0]
        if first in top and ("/" in word or Path(word).suffix):
            paths.append(word)
    return paths


def test_every_repository_path_of_the_readme_exists():
    named = [path for command in readme_commands() for path in repository_paths(command)]
    assert "config/quick.yaml" in named and "benchmarks/embedding.py" in named
    assert [p for p in named if not (ROOT / p).exists()] == []


@pytest.fixture(scope="module")
def quick_layout(smoke_run, tmp_path_factory):
    """A checkout layout holding a quick-style run at the README's path: results/quick, config/quick.yaml."""
    results, configfile = smoke_run
    root = tmp_path_factory.mktemp("readme") / "lpvkit"
    root.mkdir()
    for name in LAYOUT:
        (root / name).symlink_to(ROOT / name)
    shutil.copytree(ROOT / "config", root / "config")
    config = yaml.safe_load(configfile.read_text())
    config["results"] = "results/quick"
    (root / "config" / "quick.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    shutil.copytree(results, root / "results" / "quick", symlinks=True)  # copy2: modification times kept
    return root


def run_verbatim(command: str, cwd: Path, dry: bool = False) -> subprocess.CompletedProcess:
    """A README command run as written in `cwd` (snakemake with -n added when `dry`), with this environment's tools."""
    words = shlex.split(command)
    if dry:
        words.insert(1, "-n")
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ['PATH']}", "MLFLOW_DISABLE_TELEMETRY": "true"}
    env.pop("MLFLOW_TRACKING_URI", None)
    return subprocess.run(words, cwd=cwd, env=env, check=False, capture_output=True, text=True, timeout=600)


def quick_command(start: str) -> str:
    """The README command for the quick config that starts with `start`."""
    found = [c for c in readme_commands() if c.startswith(start) and "quick" in c]
    assert len(found) == 1, (start, found)
    return found[0]


def test_the_readme_rerun_of_one_cell_plans_that_cell_and_what_follows_only(quick_layout):
    command = quick_command("snakemake --cores 2 --configfile config/quick.yaml -R ")
    run = run_verbatim(command, quick_layout, dry=True)
    assert run.returncode == 0, run.stderr[-3000:]
    jobs = job_counts(run.stdout + run.stderr)
    assert jobs.get("reduce_pca") == 1 and jobs.get("summarize") == 1, jobs
    assert not set(jobs) & set(DATA_RULES), jobs  # no new descents, Π tables or training
    assert "reduce_pca pca/minmax/n3: fit the reduced model (log results/quick/logs/sweep/pca/minmax/n3.log)" in run.stdout + run.stderr


def test_the_readme_report_goes_to_the_config_results_and_names_its_experiment(quick_layout):
    command = quick_command("snakemake --cores 2 --configfile config/quick.yaml --report ")
    words = shlex.split(command)
    report = quick_layout / words[words.index("--report") + 1]
    assert report.parent == quick_layout / "results" / "quick"
    run = run_verbatim(command, quick_layout)  # a few seconds: the report of the existing outputs, nothing rebuilt
    assert run.returncode == 0, run.stderr[-3000:]
    experiment = yaml.safe_load((quick_layout / "config" / "quick.yaml").read_text())["mlflow"]["experiment"]
    assert f"experiment {experiment}" in re.sub(r"<[^>]+>|``", "", report.read_text()) or experiment in report.read_text()


def test_the_readme_compare_lists_the_runs_and_bare_compare_names_the_store(quick_layout, smoke_run):
    config = yaml.safe_load((quick_layout / "config" / "quick.yaml").read_text())
    run = run_verbatim(quick_command("lpvkit compare --config config/quick.yaml"), quick_layout)
    assert run.returncode == 0, run.stderr[-3000:]
    lines = run.stdout.splitlines()
    assert lines[0].split()[:4] == ["method", "normalization", "n", "max_e_xdot"]
    cells = len(config["sweep"]["methods"]) * len(config["sweep"]["normalizations"]) * len(config["sweep"]["n"])
    assert len(lines) == 1 + cells
    bare = next(c for c in readme_commands() if c.startswith("lpvkit compare") and "--config" not in c)
    run = run_verbatim(bare, quick_layout)  # the default config's store does not exist: it names the quick one
    assert run.returncode == 2
    assert "found results/quick/mlflow.db: lpvkit compare --config config/quick.yaml" in run.stderr, run.stderr


def test_the_readme_mlflow_ui_names_the_config_store(quick_layout):
    command = quick_command("mlflow ui ")
    uri = shlex.split(command)[shlex.split(command).index("--backend-store-uri") + 1]
    assert uri == "sqlite:///results/quick/mlflow.db" and (quick_layout / uri.removeprefix("sqlite:///")).is_file()


def test_compare_without_runs_names_the_other_stores_and_their_commands(tmp_path, monkeypatch, capsys):
    from lpvkit.cli import main

    for folder in ("results/quick", "results/mine"):
        (tmp_path / folder).mkdir(parents=True)
        (tmp_path / folder / "mlflow.db").write_bytes(b"")
    (tmp_path / "config").mkdir()
    (tmp_path / "config" / "config.yaml").write_text("results: results\n")
    (tmp_path / "config" / "quick.yaml").write_text("results: results/quick\n")
    monkeypatch.chdir(tmp_path)
    assert main(["compare"]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"lpvkit compare: error: no {Path('results/mlflow/experiment.json')}: ")
    assert "found results/mine/mlflow.db: lpvkit compare --store results/mine/mlflow/experiment.json; " \
           "results/quick/mlflow.db: lpvkit compare --config config/quick.yaml" in error

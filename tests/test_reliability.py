"""Bad input fails before any work with a message naming the key and what is allowed; bad files say what to rerun.

Every case runs the real workflow's check (or the real command line) against the results of the shared small run
(`conftest.small_run`, which the determinism and interruption tests read too); a few bad configs run the workflow
itself, and check that the failure leaves every earlier result in place: same files, same sizes, same mtimes. Every
case that runs the workflow, or changes a file, does it on a copy of those results. About 1 min on two cores.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from conftest import ROOT, run_snakemake
from lpvkit.cli import main
from lpvkit.config_checks import workflow_config_problems
from lpvkit.configuration import merge, read_yaml, workflow_sources
from lpvkit.data.shards import decode_metadata, encode_metadata
from lpvkit.systems import gprv
from workflow_runs import CELLS, RUN_RECORDS, load_config, npz_arrays, snapshot, targets, write_config

pytestmark = [pytest.mark.slow, pytest.mark.workflow]

N_PI = gprv.system().embedding().n_theta  # the scheduling entries of the smoke config's embedding


def train_rows(results: Path) -> int:
    """The samples of the training shards, read from their Parquet footers."""
    return sum(pq.read_metadata(p).num_rows for p in (results / "data" / "shards" / "train").glob("traj-*.parquet"))


def apply(config: dict, changes: dict[tuple[str, ...], object]) -> dict:
    """Set each nested key (a path of keys) of ``config`` to its value."""
    for keys, value in changes.items():
        section = config
        for key in keys[:-1]:
            section = section[key]
        section[keys[-1]] = value
    return config


# case: (changes, fragments the error must contain). A callable value gets the run's training samples (rows);
# fragments are formatted with rows and more = rows + 1.
BAD_CONFIGS = {
    "n as text": ({("sweep", "n"): "3"}, ["sweep.n = '3': not a list", "bad.yaml"]),
    "dt as text": ({("simulation", "dt"): "fast"}, ["simulation.dt = 'fast': not a number; allowed: a number > 0 and <= 0.05"]),
    "unknown method": ({("sweep", "methods"): ["pca", "svd"]}, ["sweep.methods: unknown name 'svd'", "allowed: pca, pca-ls, pca-xdot"]),
    "misspelt method": ({("sweep", "methods"): ["pca-lss"]}, ["sweep.methods: unknown name 'pca-lss' (did you mean 'pca-ls'?)"]),
    "unknown normalization": ({("sweep", "normalizations"): ["std", "zscore"]},
                              ["sweep.normalizations: unknown name 'zscore'", "allowed: std, minmax"]),
    "unknown box": ({("sweep", "regions"): ["min-volum"]}, ["sweep.regions: unknown name 'min-volum' (did you mean 'min-volume'?)"]),
    "unknown preset": ({("dnn", "protocol"): "quick"}, ["dnn.protocol: unknown name 'quick'", "allowed: paper, "]),
    "n below 1": ({("sweep", "n"): [0, 2]}, ["sweep.n[0] = 0: below the minimum 1"]),
    "n above n_Pi": ({("sweep", "n"): [2, N_PI + 1]}, [f"sweep.n = [2, {N_PI + 1}]", f"allowed: integers 1..{N_PI}", f"n_Π = {N_PI}"]),
    "N above the samples": ({("dataset", "pi_train_samples"): lambda rows: rows + 1},
                            ["dataset.pi_train_samples = {more} is more than the {rows} samples", "allowed: 1..{rows}"]),
    "negative max_duration": ({("simulation", "max_duration"): -10.0},
                              ["simulation.max_duration = -10.0: not above 0"]),
    "negative overrun": ({("evaluation", "flight_overrun"): -1.0}, ["evaluation.flight_overrun = -1.0: below the minimum 0"]),
    "negative hold": ({("simulation", "programme", "hold"): [-5.0, 10.0]},
                      ["simulation.programme.hold[0] = -5.0: not above 0"]),
    "reversed range": ({("simulation", "programme", "hold"): [15.0, 5.0]}, ["simulation.programme.hold", "[15.0, 5.0]", "low <= high"]),
    "record_hz off the RK4 grid": ({("evaluation", "record_hz"): 7.0}, ["evaluation.record_hz = 7.0", "1/(k·dt)", "7.01754 Hz (k = 57)"]),
    "flight_duration off the RK4 grid": ({("evaluation", "flight_duration"): 10.001},
                                         ["evaluation.flight_duration = 10.001", "multiples of dt", "10 s or 10.0025 s"]),
    "vertices above n = 10": ({("sweep", "n"): [2, 11], ("sweep", "vertices"): True}, ["sweep.vertices = true", "every sweep.n <= 10"]),
    "flight descent": ({("evaluation", "flight_descent"): 3}, ["evaluation.flight_descent = 3", "allowed: 0..0"]),
    "unknown DNN setting": ({("dnn", "settings"): {"epocs": 3}}, ["dnn.settings", "'epocs'", "known settings are"]),
    "DNN rows above N": ({("dnn", "max_rows"): 10**6}, ["dnn.max_rows = 1000000", "allowed: null (all rows) or 1..5000"]),
}
# Through the workflow itself (a Snakemake start each, ~5 s): a schema error, a check of one key and a check
# against the shared small run's shards. Every case goes through the same function of the Snakefile in the test above.
WORKFLOW_CASES = ("n as text", "n above n_Pi", "N above the samples")


def bad_config(run: tuple[Path, Path], tmp_path: Path, case: str) -> tuple[Path, list[str]]:
    """The config of ``run`` = (results, configfile) with the case's changes, writing into those results, saved as
    tmp_path/bad.yaml, and the fragments its error must contain."""
    results, configfile = run
    changes, fragments = BAD_CONFIGS[case]
    rows = train_rows(results)
    changes = {keys: value(rows) if callable(value) else value for keys, value in changes.items()}
    config = {**apply(load_config(configfile), changes), "results": str(results)}
    return write_config(tmp_path / "bad.yaml", config), [f.format(rows=rows, more=rows + 1) for f in fragments]


@pytest.mark.parametrize("case", BAD_CONFIGS)
def test_bad_config_is_refused_naming_its_file_the_key_and_what_is_allowed(small_run, tmp_path, monkeypatch, case):
    """Each case through the Snakefile's own check (`workflow_config_problems`, on the config and sources Snakemake
    gives it: config/config.yaml with the bad file over it); the test below runs the workflow on a few of them."""
    path, fragments = bad_config(small_run, tmp_path, case)
    monkeypatch.chdir(ROOT)  # where Snakemake runs: the files are named relative to it
    sources = workflow_sources("config/config.yaml", [path])
    config = merge(read_yaml("config/config.yaml"), read_yaml(path))
    text = "\n".join(workflow_config_problems(config, sources))
    missing = [f for f in fragments if f not in text]
    assert text and not missing, f"{case}: error lacks {missing}:\n{text}"


@pytest.mark.parametrize("case", WORKFLOW_CASES)
def test_bad_config_fails_the_workflow_before_any_work(small_run, tmp_path, case):
    """The workflow stops at parse time with the lines above; the earlier results (a copy of the shared run's, which
    the other tests read) are untouched."""
    results = copy_results(small_run[0], tmp_path)
    path, fragments = bad_config((results, small_run[1]), tmp_path, case)
    before = snapshot(results)
    run = run_snakemake(path, *targets(results))
    assert run.returncode != 0, f"{case}: the workflow accepted the config"
    missing = [f for f in fragments if f not in run.stderr]
    assert not missing, f"{case}: error lacks {missing}:\n{run.stderr[-3000:]}"
    assert "Building DAG of jobs" not in run.stderr, f"{case}: the workflow got past the config checks"
    assert snapshot(results) == before, f"{case}: earlier results changed"


def copy_results(results: Path, destination: Path) -> Path:
    """A copy of a results folder with the files' mtimes kept (so the workflow finds them up to date)."""
    return Path(shutil.copytree(results, destination / "results", copy_function=shutil.copy2))


def copy_config(configfile: Path, results: Path, destination: Path) -> Path:
    """The config of ``configfile`` writing into ``results``."""
    config = load_config(configfile)
    config["results"] = str(results)
    return write_config(destination / "config.yaml", config)


def rewrite_metadata(path: Path, **changes) -> None:
    """Change lpvkit metadata entries of a Parquet file in place, keeping its mtime (a file from another lpvkit)."""
    stat = path.stat()
    table = pq.read_table(path)
    meta = {**decode_metadata(table.schema.metadata), **changes}
    pq.write_table(table.replace_schema_metadata(encode_metadata(meta)), path)
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))


def test_corrupt_shard_names_the_file_and_its_rerun(small_run, tmp_path):
    """A shard that no longer reads fails the Π job with its path and `-R <path>`; nothing else is lost."""
    results = copy_results(small_run[0], tmp_path)
    configfile = copy_config(small_run[1], results, tmp_path)
    shard = results / "data" / "shards" / "train" / "traj-0001.parquet"
    shard.write_bytes(shard.read_bytes()[: shard.stat().st_size // 2])  # newer than pi_train: the Π job reruns
    table = results / "data" / "pi_train.parquet"
    good = table.read_bytes()
    before = snapshot(results, RUN_RECORDS)
    run = run_snakemake(configfile, *targets(results))
    assert run.returncode != 0
    assert f"corrupt trajectory shard {shard}" in run.stderr, run.stderr[-3000:]
    assert f"rerun: snakemake --cores 2 -R {shard}" in run.stderr, run.stderr[-3000:]
    assert table.read_bytes() == good  # the failed job's output is kept as it was (Snakemake restores it: a new mtime)
    after = snapshot(results, RUN_RECORDS)
    rerun = {"data/pi_train.parquet"}
    assert {k: v for k, v in after.items() if k not in rerun} == {k: v for k, v in before.items() if k not in rerun}
    plan = run_snakemake(configfile, *targets(results), extra=("--dry-run", "-R", str(shard)))
    assert plan.returncode == 0, plan.stderr[-3000:]
    assert f"simulate_descent train 0001: the descent {shard} " in plan.stdout, "the suggested rerun does not simulate the corrupt descent"


def test_missing_shard_says_what_to_rerun(small_run, tmp_path, capsys):
    """`lpvkit pi` on a shard that is not there names it and the command that builds it."""
    missing = small_run[0] / "data" / "shards" / "train" / "traj-0099.parquet"
    code = main(["pi", "--split", "train", "--samples", "10", "--seed", "1", "--shards", str(missing),
                 "--output", str(tmp_path / "pi.parquet")])
    assert code == 2
    error = capsys.readouterr().err
    assert f"missing trajectory shard {missing}: rerun: snakemake --cores 2 -R {missing}" in error, error
    assert not (tmp_path / "pi.parquet").exists()


def test_pi_table_of_another_model_version_says_what_to_rerun(small_run, tmp_path):
    """A Π table with another parameter hash fails the next cell with what to rerun; earlier results stay."""
    results = copy_results(small_run[0], tmp_path)
    configfile = copy_config(small_run[1], results, tmp_path)
    rewrite_metadata(results / "data" / "pi_train.parquet", parameter_hash="0123456789abcdef")
    before = snapshot(results, RUN_RECORDS)
    new_cell = results / "sweep" / "pca" / "std" / "n3"
    run = run_snakemake(configfile, str(new_cell / "model.npz"))
    assert run.returncode != 0
    assert "parameter hash 0123456789abcdef" in run.stderr, run.stderr[-3000:]
    assert "rerun the simulation: snakemake --cores 2 -R simulate_descent" in run.stderr, run.stderr[-3000:]
    assert snapshot(results, RUN_RECORDS) == before, "a failed cell changed earlier results"
    assert not new_cell.exists() or not any(new_cell.iterdir()), "the failed cell left files behind"


def test_model_folder_of_an_older_format_says_what_to_rerun(small_run, tmp_path):
    """A model.npz of another format version fails its evaluation with `-R <model.npz>`; earlier results stay."""
    results = copy_results(small_run[0], tmp_path)
    configfile = copy_config(small_run[1], results, tmp_path)
    cell = results / "sweep" / CELLS[0]
    model = cell / "model.npz"
    stat = model.stat()
    arrays = npz_arrays(model)
    arrays["format_version"] = np.int64(0)
    with open(model, "wb") as handle:
        np.savez(handle, **arrays)
    os.utime(model, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    before = snapshot(results, RUN_RECORDS)
    run = run_snakemake(configfile, str(cell / "metrics.json"))
    assert run.returncode != 0
    assert "model format version 0" in run.stderr, run.stderr[-3000:]
    assert f"snakemake --cores 2 -R {model}" in run.stderr, run.stderr[-3000:]
    assert snapshot(results, RUN_RECORDS) == before, "a failed evaluation changed earlier results"
    assert not (cell / "metrics.json").exists()

"""Helpers of the reliability, determinism and interruption tests: a small smoke sweep and file snapshots.

The small sweep is config/smoke.yaml (3 descents, both Π tables) with PCA cells pca/{std,minmax}/n2
only, and only the files those need are requested, so one run takes about half a minute on two cores.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from conftest import smoke_config

CELLS = ("pca/std/n2", "pca/minmax/n2")
SMALL_SWEEP = {"methods": ["pca"], "normalizations": ["std", "minmax"], "n": [2], "regions": ["hypercube"], "vertices": False}
# Snakemake writes these for every job it runs (and for a failed one); they are not results.
RUN_RECORDS = ("logs", "benchmarks")
RESIGNAL_S = 1.0  # between the two SIGTERMs of a graceful interrupt


def small_config(directory: Path, **overrides) -> Path:
    """config/smoke.yaml writing into ``directory``/results with the small sweep (and top-level overrides)."""
    return smoke_config(directory, sweep=dict(SMALL_SWEEP), **overrides)


def targets(results: Path) -> list[str]:
    """What a small run builds: both Π tables (and so every shard) and the cells' models."""
    return [str(results / "data" / f"pi_{split}.parquet") for split in ("train", "validation")] + [
        str(results / "sweep" / cell / "model.npz") for cell in CELLS
    ]


def load_config(configfile: Path) -> dict:
    """A config file as a dict."""
    return yaml.safe_load(Path(configfile).read_text())


def write_config(path: Path, config: dict) -> Path:
    """Write ``config`` as YAML to ``path``."""
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def snapshot(folder: Path, skip: tuple[str, ...] = ()) -> dict[str, tuple[int, int]]:
    """(size, mtime in ns) of every file under ``folder`` by relative path, leaving out the top-level folders ``skip``."""
    return {
        str(path.relative_to(folder)): (path.stat().st_size, path.stat().st_mtime_ns)
        for path in sorted(folder.rglob("*"))
        if path.is_file() and path.relative_to(folder).parts[0] not in skip
    }


def result_files(folder: Path) -> list[str]:
    """Relative paths of the results under ``folder``: no run records, no hidden temporaries of killed writers."""
    return sorted(path for path in snapshot(folder, RUN_RECORDS) if not Path(path).name.startswith("."))


def npz_arrays(path: Path) -> dict[str, np.ndarray]:
    """Every array of an .npz file."""
    with np.load(path, allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


def assert_same_results(reference: Path, other: Path) -> None:
    """The same result files; shards and Π tables byte for byte, the arrays of every .npz equal.

    .npz files are zip archives whose entries carry the time they were written, so their arrays are
    compared, not their bytes. Parquet files carry no time stamp and must be identical.
    """
    files = result_files(reference)
    assert result_files(other) == files, f"file sets differ: {sorted(set(files) ^ set(result_files(other)))}"
    assert any(f.endswith(".parquet") for f in files) and any(f.endswith(".npz") for f in files), files
    for name in files:
        if name.endswith(".parquet"):
            assert (reference / name).read_bytes() == (other / name).read_bytes(), f"{name} differs byte-wise"
        elif name.endswith(".npz"):
            a, b = npz_arrays(reference / name), npz_arrays(other / name)
            assert a.keys() == b.keys(), f"{name}: keys {sorted(a.keys() ^ b.keys())} differ"
            unequal = [key for key in a if not np.array_equal(a[key], b[key])]
            assert not unequal, f"{name}: arrays {unequal} differ"


def wait_for(condition: Callable[[], bool], process: subprocess.Popen, timeout: float, what: str) -> None:
    """Poll ``condition`` until it holds; fail if the process ends first or the timeout passes."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert process.poll() is None, f"the workflow ended (exit {process.returncode}) before {what}"
        assert time.monotonic() < deadline, f"no {what} within {timeout} s"
        time.sleep(0.05)


def interrupt(process: subprocess.Popen, grace: float) -> None:
    """SIGTERM to the process group, then SIGKILL to it after ``grace`` seconds (at once with grace 0).

    With a grace period, SIGTERM goes out twice, ``RESIGNAL_S`` apart: Snakemake may still start a job it
    had selected before the first signal, and that job, spawned after it, would otherwise run to completion.
    """
    os.killpg(process.pid, signal.SIGTERM)
    if grace > 0:
        try:
            process.wait(timeout=min(RESIGNAL_S, grace))
        except subprocess.TimeoutExpired:
            try:
                os.killpg(process.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                process.wait(timeout=max(grace - RESIGNAL_S, 0.0))
            except subprocess.TimeoutExpired:
                pass
    kill(process)


def kill(process: subprocess.Popen) -> None:
    """SIGKILL to the process group (no job can clean up), then wait for the workflow process; a gone group is fine."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    process.wait(timeout=30)

"""Shared fixtures: systems are built once per test session (symbolic build and kernel compilation)."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from filelock import FileLock

from lpvkit.cells import sweep_keys
from lpvkit.configuration import load_config
from lpvkit.preload import THREAD_ENV
from lpvkit.systems import gprv, robot_arm


def pytest_configure(config):
    """Each xdist worker computes on its share of the cores: the thread pools of BLAS, OpenMP and torch (loaded now or
    later) and the processes the tests start get cores / workers threads, unless the environment sets OMP_NUM_THREADS.

    Two workers of two-thread pools on the 2-core machine ran four threads on two cores: `make test-fast` took
    70-82 s, with one thread per worker 57-79 s (four alternated pairs, 2026-12-25: docs/results.md). Snakemake sets
    these counts in its jobs' environments itself, so the workflow tests' runs are as before.
    """
    workers = getattr(config, "workerinput", {}).get("workercount", 1)
    if workers > 1 and "OMP_NUM_THREADS" not in os.environ:
        from threadpoolctl import threadpool_limits

        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1  # Linux / macOS
        threads = max(1, cores // workers)
        for name in THREAD_ENV:  # read when a library loads (torch's OpenMP) and by the processes the tests start
            os.environ.setdefault(name, str(threads))
        threadpool_limits(threads)  # the pools loaded already (NumPy's BLAS)


def _reads_smoke(item) -> bool:
    return "smoke_run" in getattr(item, "fixturenames", ())


def pytest_collection_modifyitems(items):
    """Every test that reads the shared smoke run is a workflow test (`make test-fast` leaves them out), and the
    modules that hold one come last (in their order), so that the run started at collection is done by then."""
    smoke_modules = set()
    for item in items:
        if _reads_smoke(item):
            item.add_marker(pytest.mark.workflow)
            smoke_modules.add(item.path)
    items.sort(key=lambda item: item.path in smoke_modules)  # stable: whole modules, same order on every worker


def pytest_collection_finish(session):
    """Start the shared smoke run in the background once the selected tests are known and one of them reads it."""
    if not session.config.option.collectonly and any(_reads_smoke(item) for item in session.items):
        start_smoke_run(_shared_temp(session.config))


def pytest_sessionfinish(session):
    """In the process that outlives the workers (xdist's controller, or pytest alone): stop a smoke run still going."""
    for process in _SMOKE_PROCESSES:
        process.poll()  # reaped if it has ended
    if not hasattr(session.config, "workerinput"):
        stop_smoke_run(_shared_temp(session.config))


@pytest.fixture(scope="session")
def gprv_system():
    return gprv.system()


@pytest.fixture(scope="session")
def gprv_embedding(gprv_system):
    return gprv_system.embedding()


@pytest.fixture(scope="session")
def arm_system():
    return robot_arm.system()


def pi_table(system, embedding, x: np.ndarray, u: np.ndarray):
    """A one-descent Π table (t, descent_id, the states, inputs and the embedding's Γ) of the rows x, u."""
    from lpvkit.data.pi import PiTable

    gamma = embedding.gamma(x, u)
    columns = {"t": np.arange(x.shape[0], dtype=float), "descent_id": np.zeros(x.shape[0], dtype=np.int32)}
    columns.update({s: x[:, k] for k, s in enumerate(system.state_names)})
    columns.update({s: u[:, k] for k, s in enumerate(system.input_names)})
    columns.update({s: gamma[:, k] for k, s in enumerate(embedding.names)})
    return PiTable(columns, {"gamma_names": list(embedding.names), "wind": False})


@pytest.fixture(scope="session")
def gprv_table():
    """The GPRV, its embedding and a 400-row Π table near its trims (positions from 5.5 km down to 500 m)."""
    from lpvkit.systems import get_system

    system = get_system("gprv")
    embedding = system.embedding("physical")
    trims = list(system.trim_points(system).values())
    rng = np.random.default_rng(11)
    n = 400
    mix = rng.uniform(0, 1, (n, 1))
    x = (1 - mix) * trims[0][0] + mix * trims[1][0]
    x = x + rng.normal(size=(n, 12)) * np.array([100, 100, 0, 0.05, 0.05, 1.0, 0.5, 0.5, 0.3, 0.02, 0.02, 0.02])
    u = rng.uniform(0.0, 0.4, size=(n, 2))
    return system, embedding, pi_table(system, embedding, x, u)


def sample_paper_box(n: int, seed: int = 0, max_euler: float = np.radians(80.0), max_wind: float = 18.0):
    """Uniform points of the paper's operating box (|η| < max_euler) with wind of magnitude up to max_wind."""
    rng = np.random.default_rng(seed)
    x = np.empty((n, 12))
    x[:, 0:2] = rng.uniform(-3e3, 3e3, (n, 2))
    x[:, 2] = rng.uniform(6.3e6, 6.4e6, n)
    x[:, 3:6] = rng.uniform(-max_euler, max_euler, (n, 3))
    x[:, 6:9] = rng.uniform(-50.0, 50.0, (n, 3))
    x[:, 9:12] = rng.uniform(-0.1, 0.1, (n, 3))
    u = rng.uniform(0.0, 1.0, (n, 2))
    direction = rng.normal(size=(n, 3))
    w = direction / np.linalg.norm(direction, axis=1, keepdims=True) * rng.uniform(0.0, max_wind, (n, 1))
    return x, u, w


ROOT = Path(__file__).resolve().parents[1]


SNAKEMAKE_SECONDS = 1800
"""The longest a test waits for one workflow run."""


def snakemake_command(configfile: Path, *targets: str, extra: tuple[str, ...] = ()) -> list[str]:
    """The command line of a run of the repository's workflow (targets first: --configfile takes several values)."""
    return [sys.executable, "-m", "snakemake", *targets, "--cores", "2", "--nolock", *extra, "--configfile", str(configfile)]


def snakemake_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """This process's environment, ``env`` on top, and this interpreter's scripts (lpvkit) first on PATH."""
    return {**os.environ, **(env or {}), "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}


def lpvkit_wrapper(folder: Path, intercept: str) -> Path:
    """``folder`` (new) holding an `lpvkit` to put first on PATH (`start_snakemake`'s ``path_first``): a shell script
    that runs the shell line ``intercept`` (which may ``exec`` something else for some arguments, "$@"), then this
    interpreter's lpvkit with the same arguments."""
    folder.mkdir()
    wrapper = folder / "lpvkit"
    wrapper.write_text(f"#!/bin/sh\n{intercept}\nexec {Path(sys.executable).parent / 'lpvkit'} \"$@\"\n")
    wrapper.chmod(0o755)
    return folder


def start_snakemake(configfile: Path, *targets: str, log: Path, path_first: Path | None = None,
                    status: Path | None = None) -> subprocess.Popen:
    """Start the workflow like `run_snakemake`, in a session of its own (so it can be killed whole), output to ``log``.

    ``path_first``: a folder put before everything on PATH (e.g. an ``lpvkit`` wrapper the jobs then run).
    ``status``: a file its shell writes the exit status to when it ends (through a rename: a reader never sees half of
    it), for the processes that wait on it without being its parent.
    """
    env = snakemake_env()
    if path_first is not None:
        env["PATH"] = f"{path_first}{os.pathsep}{env['PATH']}"
    command = snakemake_command(configfile, *targets)
    if status is not None:
        command = ["sh", "-c", '"$@"; echo $? > "$0.tmp" && mv "$0.tmp" "$0"', str(status), *command]
    with open(log, "w") as handle:
        return subprocess.Popen(command, cwd=ROOT, env=env, stdout=handle, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)


def run_snakemake(configfile: Path, *targets: str, extra: tuple[str, ...] = (),
                  env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run the repository's workflow on ``configfile``.

    ``env``: variables set for the run on top of this process's environment (e.g. MLFLOW_TRACKING_URI).
    """
    return subprocess.run(snakemake_command(configfile, *targets, extra=extra), cwd=ROOT, env=snakemake_env(env),
                          capture_output=True, text=True, timeout=SNAKEMAKE_SECONDS)


def job_counts(output: str) -> dict[str, int]:
    """Snakemake's "Job stats" table of a (dry) run: jobs per rule."""
    table = output[output.index("Job stats:"):].split("\n\n")[0]
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)$", table, re.MULTILINE) if m.group(1) != "total"}


def smoke_config(directory: Path, **overrides) -> Path:
    """The whole smoke config (config/smoke.yaml over the defaults) writing into ``directory``/results, with
    top-level overrides (each replaces its section; control keeps only the cells and boxes of the sweep)."""
    config = load_config(ROOT / "config" / "smoke.yaml")
    config["results"] = str(directory / "results")
    config.update(overrides)
    if "control" not in overrides:  # a smaller sweep keeps the controllers of its own cells and boxes only
        sweep = config["sweep"]
        cells = {key.name for key in sweep_keys(sweep["methods"], sweep["normalizations"], sweep["n"])}
        boxes = [box for box in config["control"]["boxes"] if box in sweep["regions"]]
        kept = [cell for cell in config["control"]["cells"] if cell in cells] if boxes else []
        config["control"] = {**config["control"], "cells": kept, "boxes": boxes or sweep["regions"][:1]}
    path = directory / "config.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


SMOKE_FOLDER = "smoke-shared"
"""The shared smoke run's folder in `_shared_temp`: config.yaml, results/, its log, its pid, then its exit status."""

_SMOKE_PROCESSES: list[subprocess.Popen] = []
"""The smoke run this process started (at most one), reaped at the end of its session (`pytest_sessionfinish`)."""


def _shared_temp(config: pytest.Config) -> Path:
    """The temporary folder that every process of this test run shares (the xdist controller's base folder)."""
    root = config._tmp_path_factory.getbasetemp()  # what the tmp_path_factory fixture gives
    return root.parent if hasattr(config, "workerinput") else root  # a worker's is a folder inside it


def start_smoke_run(root: Path) -> None:
    """Start the whole smoke workflow (`rule all`) in the background into ``root``/SMOKE_FOLDER, once per test run.

    It runs beside the first tests, so no test waits for it idle, and writes its exit status to ``returncode``.
    """
    directory = root / SMOKE_FOLDER
    with FileLock(str(root / f"{SMOKE_FOLDER}.lock")):
        if (directory / "pid").exists():
            return
        directory.mkdir(exist_ok=True)
        process = start_snakemake(smoke_config(directory), log=directory / "snakemake.log", status=directory / "returncode")
        _SMOKE_PROCESSES.append(process)
        (directory / "pid").write_text(str(process.pid))


def _shared_run(directory: Path, name: str, log: str) -> tuple[Path, Path]:
    """A shared run's (results folder, configfile) once it has ended well; else fail with the tail of its ``log``."""
    status = (directory / "returncode").read_text().strip()
    assert status == "0", f"the shared {name} run exited with {status}:\n" + (directory / log).read_text()[-4000:]
    return directory / "results", directory / "config.yaml"


def stop_smoke_run(root: Path) -> None:
    """Stop the shared smoke run's whole session if it was started and has not ended (an interrupted test run)."""
    directory = root / SMOKE_FOLDER
    if (directory / "pid").exists() and not (directory / "returncode").exists():
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(int((directory / "pid").read_text()), signal.SIGTERM)


@pytest.fixture(scope="session")
def smoke_run(request):
    """The whole smoke workflow (`rule all`), run once per test run and shared by the xdist workers.

    Started at collection (`pytest_collection_finish`); the first test that reads it waits for its end.
    Returns (results folder, configfile). Tests treat it as read-only: they write elsewhere.
    """
    root = _shared_temp(request.config)
    start_smoke_run(root)  # started already unless the test was selected in another way
    directory = root / SMOKE_FOLDER
    deadline = time.monotonic() + SNAKEMAKE_SECONDS
    while not (directory / "returncode").exists():
        assert time.monotonic() < deadline, f"the shared smoke run did not end in {SNAKEMAKE_SECONDS} s: {directory}"
        time.sleep(0.2)
    return _shared_run(directory, "smoke", "snakemake.log")


SMALL_FOLDER = "small-shared"
"""The shared small run's folder in `_shared_temp`: config.yaml, results/, then its exit status and output."""


@pytest.fixture(scope="session")
def small_run(request):
    """The small sweep of `workflow_runs` (3 descents, both Π tables, pca/{std,minmax}/n2), run once per test run.

    The first test that reads it runs it (the reliability checks, the determinism and interruption tests' clean run);
    a test in the other xdist worker that reads it meanwhile waits on the lock. Returns (results folder, configfile).
    Tests treat it as read-only: they write elsewhere (a copy, or a run of their own).
    """
    from workflow_runs import small_config, targets  # it imports this module

    root = _shared_temp(request.config)
    directory = root / SMALL_FOLDER
    with FileLock(str(root / f"{SMALL_FOLDER}.lock")):
        if not (directory / "returncode").exists():
            directory.mkdir(exist_ok=True)
            run = run_snakemake(small_config(directory), *targets(directory / "results"))
            (directory / "output.log").write_text(run.stdout + run.stderr)
            (directory / "returncode").write_text(str(run.returncode))
    return _shared_run(directory, "small", "output.log")


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler (KeyboardInterrupt) for the test: a process started in the background
    (a CI script's ``&``) inherits SIGINT ignored, and Python then installs no handler."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)

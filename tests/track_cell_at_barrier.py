"""Rounds of several `lpvkit track-cell` processes at once, each round's first dataset-input writes held at a barrier.

    python tests/track_cell_at_barrier.py ROUNDS_JSON SYSTEM ROUTE

ROUNDS_JSON is a list of rounds {"barrier": <empty folder>, "jobs": [{"arguments": [<track-cell arguments>], "log":
<file>}, ...]}. This process imports what track-cell imports (MLflow, torch for the DNN models, lpvkit) and builds
the cells' system and embedding as the workflow's preload server does (`lpvkit.preload_server.preload`, then its
`DEFERRED_MODULES`); then, one round after another, it forks one process per job of the round: each writes its
output to its log and runs the real command unchanged, except that its first call of `MlflowClient.log_inputs`
first waits until every job of its round has reached the same call (each leaves a file in the round's barrier
folder), so that they all send the dataset inputs within about a millisecond of each other: the moment at which
MLflow's check-then-insert of the dataset rows races. Later calls (retries) pass straight through. The jobs are
processes of their own, each opening its own connection to the store after the fork (nothing here opens one
before), as Snakemake's jobs are; forking them from one process that has loaded everything spares each job the
imports and first-use costs (~3 s of a core each: eight of them on two cores were most of a round), and one such
process for every round spares each round its ~8 s of loading. A round starts once the one before has ended.
This process prints each round's exit statuses (a JSON list of lists) and exits 0. A job that waits over TIMEOUT
seconds fails, so a test never hangs on a barrier that cannot fill.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from pathlib import Path

TIMEOUT = 240.0
POLL = 0.0005


def wait_at(barrier: Path, parties: int) -> None:
    """Leave this process's mark in `barrier` and return once `parties` marks are there."""
    (barrier / f"{os.getpid()}.arrived").touch()
    deadline = time.monotonic() + TIMEOUT
    while sum(1 for _ in barrier.glob("*.arrived")) < parties:
        if time.monotonic() > deadline:
            raise SystemExit(f"barrier {barrier}: fewer than {parties} processes arrived within {TIMEOUT:.0f} s")
        time.sleep(POLL)


def hold_first_log_inputs(barrier: Path, parties: int) -> None:
    """Make the first `MlflowClient.log_inputs` call of this process wait at the barrier."""
    from mlflow import MlflowClient

    original = MlflowClient.log_inputs
    waited = []

    def log_inputs(self, *args, **kwargs):
        if not waited:
            waited.append(True)
            wait_at(barrier, parties)
        return original(self, *args, **kwargs)

    MlflowClient.log_inputs = log_inputs


def run_job(barrier: Path, parties: int, arguments: list[str], log: str) -> int:
    """In a forked child: the job's output to `log`, the barrier armed, then `lpvkit track-cell` itself."""
    descriptor = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(descriptor, 1)
    os.dup2(descriptor, 2)
    sys.stdout = os.fdopen(1, "w", buffering=1)
    sys.stderr = os.fdopen(2, "w", buffering=1)
    hold_first_log_inputs(barrier, parties)
    from lpvkit.cli import main as lpvkit_main

    try:
        return lpvkit_main(["track-cell", *arguments])
    except SystemExit as stop:
        return stop.code if isinstance(stop.code, int) else 1
    except BaseException:  # the child must not return into the launcher's code
        import traceback

        traceback.print_exc()
        return 1


def run_round(barrier: Path, jobs: list[dict]) -> list[int]:
    """Fork one process per job, all held at `barrier`; return their exit statuses once every one has ended."""
    children = []
    for job in jobs:
        pid = os.fork()
        if pid == 0:
            status = 1
            try:
                status = run_job(barrier, len(jobs), job["arguments"], job["log"])
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(status)
        children.append(pid)
    return [os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) for pid in children]


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        raise SystemExit(__doc__)
    rounds, system, route = json.loads(Path(argv[0]).read_text()), argv[1], argv[2]
    from lpvkit.preload_server import DEFERRED_MODULES, load_deferred, preload
    from lpvkit.tracking import cell, models  # noqa: F401  what track-cell imports, once, before the fork

    preload(system, route)
    for entry in DEFERRED_MODULES:  # MLflow and torch, as the workflow's server loads them once it listens
        load_deferred(entry, system)
    if threading.active_count() != 1:  # fork copies only the calling thread
        raise SystemExit(f"the imports started threads ({threading.enumerate()}): cannot fork safely")
    print(json.dumps([run_round(Path(each["barrier"]), each["jobs"]) for each in rounds]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

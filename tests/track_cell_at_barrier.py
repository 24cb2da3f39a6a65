"""`lpvkit track-cell`, with its first dataset-input write held at a barrier shared by several processes.

    python tests/track_cell_at_barrier.py BARRIER_DIR PARTIES -- <track-cell arguments>

The real command runs unchanged, except that the first call of `MlflowClient.log_inputs` in this process
first waits until PARTIES processes have reached the same call (each leaves a file in BARRIER_DIR), so
that they all send the dataset inputs within about a millisecond of each other: the moment at which
MLflow's check-then-insert of the dataset rows races. Later calls (retries) pass straight through. A
process that waits over TIMEOUT seconds fails, so a test never hangs on a barrier that cannot fill.
"""

from __future__ import annotations

import os
import sys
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


def main(argv: list[str]) -> int:
    barrier, parties, separator, *arguments = argv
    if separator != "--":
        raise SystemExit(__doc__)
    hold_first_log_inputs(Path(barrier), int(parties))
    from lpvkit.cli import main as lpvkit_main

    return lpvkit_main(["track-cell", *arguments])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

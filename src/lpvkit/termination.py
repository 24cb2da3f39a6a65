"""SIGTERM as an exception: what Snakemake sends a job on Ctrl-C or a cancelled run, turned into `Terminated`.

A command that must clean up when it is stopped (``lpvkit track-cell`` deletes its unfinished MLflow run)
runs inside `terminate_as_exit`; ``lpvkit`` (`lpvkit.cli.main`) then ends it with one line and exit
status 143 (128 + SIGTERM), as a Ctrl-C ends a command with status 130.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


class Terminated(SystemExit):
    """Raised by `terminate_as_exit` on SIGTERM; its code is the exit status, 128 + the signal's number.

    A `SystemExit`, so that outside `lpvkit.cli.main` (where it becomes one line) the interpreter still
    exits with that status and no traceback.
    """


@contextlib.contextmanager
def terminate_as_exit() -> Iterator[list[int]]:
    """Turn SIGTERM into `Terminated` for the block, so that cleanup (``finally``, ``except BaseException``) runs.

    Only the first SIGTERM raises: a repeated one (Snakemake and process-group kills send it again) is
    recorded and not raised, so it cannot cut the cleanup the first one started. Python ignores an
    exception raised while it runs a destructor or a weakref callback, so a signal that lands there does
    not stop the block: the caller must check the list after the work and stop then. Outside the main
    thread, where no signal handler can be set, the block runs with SIGTERM's handling unchanged.

    Yields
    ------
    list of int
        The signals received during the block, in order (empty while none came).
    """
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def handler(signum: int, frame: object) -> None:
        received.append(signum)
        if len(received) == 1:
            raise Terminated(128 + signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield received
    finally:
        signal.signal(signal.SIGTERM, previous)

"""SIGTERM as an exception: what Snakemake sends a job on Ctrl-C or a cancelled run, turned into `Terminated`.

A command that must clean up when it is stopped (``lpvkit track-cell`` deletes its unfinished MLflow run)
runs inside `terminate_as_exit`; ``lpvkit`` (`lpvkit.cli.main`) then ends it with one line and exit
status 143 (128 + SIGTERM), as a Ctrl-C ends a command with status 130.

A call that must not be cut in two runs inside `termination_held`: a SIGTERM that arrives during it is
raised only when the next held call begins. Every write to the tracking store is one
(`lpvkit.tracking.retry.retrying`): an exception raised inside SQLAlchemy can leave its SQLite connection
in a write transaction, and the cleanup's own writes (mark the run FAILED, delete it) then wait on that
lock, each for the store's 20 s busy timeout.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

_state = threading.local()  # the main thread's: the SIGTERM handler runs there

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
    not stop the block: the caller must check the list after the work and stop then. A signal that lands
    inside `termination_held` is raised when the next held call begins (or, if none does, is only in the
    list). Outside the main thread, where no signal handler can be set, the block runs with SIGTERM's
    handling unchanged.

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
            if getattr(_state, "depth", 0):
                _state.pending = Terminated(128 + signum)
            else:
                raise Terminated(128 + signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield received
    finally:
        signal.signal(signal.SIGTERM, previous)
        _state.pending = None


@contextlib.contextmanager
def termination_held() -> Iterator[None]:
    """Run the block whole: `terminate_as_exit`'s `Terminated` is not raised inside it.

    A SIGTERM that arrives during the block is kept and raised as the next held block begins, before
    that block's work: so a run of held calls (the writes of one MLflow run) stops between two of them,
    and the work the block did is complete and its result returned. Held blocks nest; outside
    `terminate_as_exit` (or off the main thread) this does nothing.

    Raises
    ------
    Terminated
        On entry to an outermost held block, if a SIGTERM arrived during an earlier one and has not been
        raised yet.
    """
    depth = getattr(_state, "depth", 0)
    pending = getattr(_state, "pending", None)
    if pending is not None and not depth:
        _state.pending = None
        raise pending
    _state.depth = depth + 1
    try:
        yield
    finally:
        _state.depth -= 1

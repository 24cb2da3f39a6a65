"""SIGTERM as an exception: what Snakemake sends a job on Ctrl-C or a cancelled run, turned into `Terminated`.

A command that must clean up when it is stopped (``lpvkit track-cell`` deletes its unfinished MLflow run)
runs inside `terminate_as_exit`; ``lpvkit`` (`lpvkit.cli.main`) then ends it with one line and exit
status 143 (128 + SIGTERM), as a Ctrl-C ends a command with status 130.

A call that must not be cut in two runs inside `termination_held`: a SIGTERM or Ctrl-C (SIGINT) that
arrives during it is raised only when the next held call begins. Every call to the tracking store is one
(`lpvkit.tracking.retry.retrying`): an exception raised inside SQLAlchemy can skip a write's commit and
leave its SQLite connection in the write transaction, and the cleanup's own writes (mark the run FAILED,
delete it) then wait on that lock, each for the store's 20 s busy timeout.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

_state = threading.local()  # read by the signal handlers, which run in the main thread: the main thread's


class Terminated(SystemExit):
    """Raised by `terminate_as_exit` on SIGTERM; its code is the exit status, 128 + the signal's number.

    A `SystemExit`, so that outside `lpvkit.cli.main` (where it becomes one line) the interpreter still
    exits with that status and no traceback.
    """


def _raise_or_hold(error: BaseException) -> None:
    """Raise `error` now, or inside a held call keep it (the first one kept) for the next held call to raise."""
    if not getattr(_state, "depth", 0):
        raise error
    if getattr(_state, "pending", None) is None:
        _state.pending = error


@contextlib.contextmanager
def terminate_as_exit() -> Iterator[list[int]]:
    """Turn SIGTERM into `Terminated` for the block, so that cleanup (``finally``, ``except BaseException``) runs.

    Only the first SIGTERM raises: a repeated one (Snakemake and process-group kills send it again) is
    recorded and not raised, so it cannot cut the cleanup the first one started. Python ignores an
    exception raised while it runs a destructor or a weakref callback, so a signal that lands there does
    not stop the block: the caller must check the list after the work and stop then. A signal that lands
    inside `termination_held` is raised when the next held call begins (or, if none does, is only in the
    list). A Ctrl-C raises `KeyboardInterrupt` as Python's own handler does, held in the same way (and
    is not in the list); where SIGINT was ignored or handled otherwise, that stays. Outside the main
    thread, where no signal handler can be set, the block runs with the signals' handling unchanged.

    Yields
    ------
    list of int
        The SIGTERMs received during the block, in order (empty while none came).
    """
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def terminate(signum: int, frame: object) -> None:
        received.append(signum)
        if len(received) == 1:
            _raise_or_hold(Terminated(128 + signum))

    def interrupt(signum: int, frame: object) -> None:
        _raise_or_hold(KeyboardInterrupt())

    previous = signal.signal(signal.SIGTERM, terminate)
    previous_interrupt = signal.getsignal(signal.SIGINT)
    if previous_interrupt is signal.default_int_handler:
        signal.signal(signal.SIGINT, interrupt)
    try:
        yield received
    finally:
        signal.signal(signal.SIGTERM, previous)
        if previous_interrupt is signal.default_int_handler:
            signal.signal(signal.SIGINT, previous_interrupt)
        _state.pending = None


@contextlib.contextmanager
def termination_held() -> Iterator[None]:
    """Run the block whole: `terminate_as_exit`'s `Terminated` (or a Ctrl-C's `KeyboardInterrupt`) is not raised inside it.

    A signal that arrives during the block is kept and raised as the next held block begins, before
    that block's work: so a run of held calls (the writes of one MLflow run) stops between two of them,
    and the work the block did is complete and its result returned. Held blocks nest; outside
    `terminate_as_exit` (or off the main thread) this does nothing.

    Raises
    ------
    Terminated or KeyboardInterrupt
        On entry to an outermost held block, if a signal arrived during an earlier one and has not been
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

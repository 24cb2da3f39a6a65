"""Bounded retries of the MLflow writes that another process can make fail for a moment.

Several processes can write to one store at once (the workflow's logging jobs, ``track-cell`` by hand,
a second workflow on the same store, a team sharing one ``mlflow server``). Two kinds of failure then mean "try again", not "give up":

- a unique-constraint error: MLflow's SQL store checks for a row and inserts it in separate steps
  (dataset rows, tags, a logged model's rows), so two writers can both find nothing and the second insert
  fails (SQLite ``UNIQUE constraint failed``, PostgreSQL ``duplicate key value``, MySQL ``Duplicate entry``);
  the failed transaction is rolled back, and on the next try the row is there;
- the database being busy: SQLite's ``database is locked`` when a writer waited its busy timeout out, or
  a deadlock or serialization failure of a server database.

Both come back as an `MlflowException` (over REST a `RestException` carrying the server's message), whose
text is the only place the cause shows; `is_transient` reads it, down the exception's cause chain.
`retrying` calls a write again after a growing pause (FIRST_DELAY, doubling, at most MAX_DELAY, with a
jitter so that writers that collided do not collide again), at most ATTEMPTS times, then raises
`TrackingWriteError`: one line naming the write, the store, the attempts and the last error. Anything else
is raised at once. `RetryingClient` is an `MlflowClient` whose every call goes through `retrying`.

Each attempt runs inside `lpvkit.termination.termination_held`: under ``terminate_as_exit`` a SIGTERM or
a Ctrl-C never interrupts a call halfway (which could leave this process's SQLite connection holding the
write lock its own cleanup then waits on), and stops the work as the next call begins.

Retrying is safe because each retried call either failed as a whole (the store rolled its transaction
back) or is idempotent (set a tag, delete a run or model, end a run). Which MLflow writes of lpvkit are
single-writer by construction and which are retried: docs/tracking.md.
"""

from __future__ import annotations

import os
import random
import sys
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

from lpvkit.termination import termination_held

if TYPE_CHECKING:
    from mlflow import MlflowClient

T = TypeVar("T")
ATTEMPTS = 8
FIRST_DELAY = 0.05  # s
MAX_DELAY = 4.0  # s; with ATTEMPTS = 8 a write gives up after about 8 s of pauses
TRANSIENT_MESSAGES = (
    "unique constraint failed",  # SQLite
    "duplicate key value violates unique constraint",  # PostgreSQL
    "duplicate entry",  # MySQL
    "database is locked",  # SQLite, busy timeout exceeded
    "database table is locked",
    "deadlock",  # PostgreSQL "deadlock detected", MySQL "Deadlock found"
    "could not serialize access",  # PostgreSQL serialization failure
)
# The jitter only spreads retries in time; it never reaches a result, so it is not taken from the config seed.
_jitter = random.Random(os.getpid())


class TrackingWriteError(RuntimeError):
    """An MLflow write that still failed after every retry."""


def is_transient(error: BaseException) -> bool:
    """Whether an error (or one it was raised from) is a lost race or a busy database, worth another try."""
    seen: set[int] = set()
    current: BaseException | None = error
    while current is not None and id(current) not in seen:
        if isinstance(current, TrackingWriteError):
            return False  # already retried to the end: retrying it again would multiply the attempts
        seen.add(id(current))
        text = str(current).lower()
        if any(message in text for message in TRANSIENT_MESSAGES):
            return True
        current = current.__cause__ or current.__context__
    return False


def delays(attempts: int = ATTEMPTS) -> list[float]:
    """The pauses before the 2nd, 3rd, ... attempt (s): doubling from FIRST_DELAY, capped at MAX_DELAY, ±50 % jitter."""
    return [min(MAX_DELAY, FIRST_DELAY * 2 ** k) * _jitter.uniform(0.5, 1.5) for k in range(attempts - 1)]


def retrying(call: Callable[..., T], *args: Any, what: str, store: str, attempts: int = ATTEMPTS,
             on_retry: Callable[[], None] | None = None, **kwargs: Any) -> T:
    """``call(*args, **kwargs)``, called again on a transient error (`is_transient`), at most `attempts` times.

    `what` and `store` name the write and the tracking URI in the messages. `on_retry`, if given, runs
    before each new attempt (e.g. to remove what a failed attempt left behind). Raises
    `TrackingWriteError` when every attempt failed; any other error at once.
    """
    pauses = delays(attempts)
    started = time.monotonic()
    for attempt in range(1, attempts + 1):
        try:
            with termination_held():  # a SIGTERM or Ctrl-C lands between two store calls, never inside one
                return call(*args, **kwargs)
        except Exception as error:
            if not is_transient(error):
                raise
            last = " ".join(str(error).split())[:300]
            if attempt == attempts:
                raise TrackingWriteError(
                    f"{what}: the tracking store {store} refused the write {attempts} times in "
                    f"{time.monotonic() - started:.1f} s (last: {last}); another process may hold the database "
                    f"for longer: rerun the job once the store is free") from error
            pause = pauses[attempt - 1]
            print(f"{what}: transient tracking-store error, attempt {attempt} of {attempts}, retrying in {pause:.2f} s: "
                  f"{last}", file=sys.stderr)
            time.sleep(pause)
            if on_retry is not None:
                on_retry()
    raise AssertionError("unreachable")  # the loop returns or raises


class RetryingClient:
    """An `MlflowClient` on one tracking URI whose every method call is retried on a transient error.

    Reads are retried too: a read can meet a busy SQLite database like a write. Attributes that are not
    methods pass through unchanged.
    """

    def __init__(self, tracking_uri: str) -> None:
        from mlflow import MlflowClient

        self.tracking_uri = tracking_uri
        self.client: MlflowClient = MlflowClient(tracking_uri=tracking_uri)

    def __getattr__(self, name: str) -> Any:
        if name in ("client", "tracking_uri"):  # not set yet (e.g. during copying): no recursion
            raise AttributeError(name)
        attribute = getattr(self.client, name)
        if not callable(attribute):
            return attribute

        def call(*args: Any, **kwargs: Any) -> Any:
            return retrying(attribute, *args, what=f"MlflowClient.{name}", store=self.tracking_uri, **kwargs)

        call.__name__ = call.__qualname__ = name
        call.__doc__ = attribute.__doc__
        return call

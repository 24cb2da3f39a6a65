"""Progress of a long job on the terminal, its details in its log.

A Snakemake job whose command writes ``> {log} 2>&1`` is silent on the terminal of ``snakemake --cores 2``
until it ends. A long job instead takes its log as an option (``--log``, `lpvkit.cli_options.add_log_option`)
and runs inside `job_log`: everything the process writes (Python, MLflow's logging, warnings, C libraries:
file descriptors 1 and 2) goes to the log, and `Progress` writes a line at most every `PROGRESS_SECONDS`
(and the last one) to the log and, once the job has run that long, to the terminal the job was started
from: what is done, the rate and the ETA.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

PROGRESS_SECONDS = 30.0


@contextlib.contextmanager
def job_log(path: Path | str | None) -> Iterator[IO[str] | None]:
    """Send fds 1 and 2 to the file `path` (created, truncated) for the block; yield the terminal (the old fd 2).

    With `path` None nothing is redirected and None is yielded (the terminal is stdout then). The
    descriptors are put back afterwards, so what is written after the block (an error's one line) goes
    where it went before.
    """
    if path is None:
        yield None
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved_stdout = os.dup(1)
    terminal = os.fdopen(os.dup(2), "w", buffering=1)  # the old fd 2: the terminal, and what fd 2 gets back
    with open(path, "w", buffering=1) as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield terminal
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved_stdout, 1)
            os.close(saved_stdout)
            terminal.flush()
            os.dup2(terminal.fileno(), 2)
            terminal.close()


class Progress:
    """Lines 'what: done/total units, rate, ETA' at most every `every` seconds, and always for the last unit.

    Every line goes to stdout (the job's log under `job_log`). The terminal gets the lines of a job that runs
    for `every` seconds or more: its last line only after an earlier one or once that long, so a short job
    adds nothing there beside Snakemake's own line.

    Parameters
    ----------
    what : str
        The job, as the line starts (e.g. "track_cells").
    total : int
        How many units the job has.
    unit : str
        The unit's name, plural (e.g. "cells").
    terminal : file or None
        Where the lines go besides stdout (the job's log under `job_log`); None: stdout alone.
    every : float
        The least time between two lines [s].
    """

    def __init__(self, what: str, total: int, unit: str, terminal: IO[str] | None = None, every: float = PROGRESS_SECONDS):
        self.what, self.total, self.unit, self.terminal, self.every = what, total, unit, terminal, every
        self.started = self.last = time.perf_counter()
        self.shown = False  # whether a line has reached the terminal
        self.done = 0  # the units reported so far

    def update(self, done: int, note: str = "") -> str | None:
        """Report `done` of the units (with an optional note) if `every` s have passed or all are done; return the line."""
        self.done = done
        now = time.perf_counter()
        if now - self.last < self.every and done < self.total:
            return None
        self.last = now
        elapsed = now - self.started
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else float("nan")
        line = (f"{self.what}: {done}/{self.total} {self.unit} in {elapsed:.0f} s, {rate:.2f} {self.unit}/s, "
                f"ETA {eta:.0f} s" + (f"; {note}" if note else ""))
        print(line, flush=True)
        if self.terminal is not None and (self.shown or elapsed >= self.every):
            print(line, file=self.terminal, flush=True)
            self.shown = True
        return line

    def advance(self, units: int = 1, note: str = "") -> str | None:
        """`update` with `units` more done than so far."""
        return self.update(self.done + units, note)

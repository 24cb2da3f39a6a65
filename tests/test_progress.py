"""lpvkit.progress: a job's output goes to its log, its progress lines to the terminal as well."""

from __future__ import annotations

import subprocess
import sys

from lpvkit.progress import Progress

JOB = """
import os, subprocess, sys, warnings
from lpvkit.progress import Progress, job_log

with job_log(sys.argv[1]) as terminal:
    print("python stdout")
    print("python stderr", file=sys.stderr)
    os.write(1, b"fd 1\\n")
    warnings.warn("a warning")
    subprocess.run([sys.executable, "-c", "import sys; print('child'); print('child err', file=sys.stderr)"], check=True)
    progress = Progress("job", 2, "cells", terminal, every=3600.0)
    progress.update(1)  # within `every` of the start: no line
    progress.update(2, "2 logged")  # the last one: always a line in the log, none on the terminal of so short a job
    progress = Progress("long", 1, "boxes", terminal, every=0.0)  # a job past `every`: its lines reach the terminal
    progress.update(1)
print("after the block")
"""


def test_a_job_log_takes_every_write_and_the_terminal_gets_the_progress_lines(tmp_path):
    log = tmp_path / "job.log"
    result = subprocess.run([sys.executable, "-c", JOB, str(log)], capture_output=True, text=True, check=True, timeout=60)
    text = log.read_text()
    for line in ("python stdout", "python stderr", "fd 1", "a warning", "child", "child err"):
        assert line in text
    progress = [line for line in text.splitlines() if line.startswith("job: ")]
    assert len(progress) == 1 and progress[0].startswith("job: 2/2 cells in ") and progress[0].endswith("ETA 0 s; 2 logged")
    long = [line for line in text.splitlines() if line.startswith("long: ")]
    assert len(long) == 1 and long[0].startswith("long: 1/1 boxes in ")
    assert result.stderr == long[0] + "\n"  # the terminal: the long job's progress line alone
    assert result.stdout == "after the block\n"  # the descriptors are back after the block


def test_progress_lines_are_throttled_and_carry_rate_and_eta(monkeypatch):
    clock = iter([0.0, 10.0, 20.0, 50.0, 60.0])
    monkeypatch.setattr("lpvkit.progress.time.perf_counter", lambda: next(clock))
    progress = Progress("track_cells", 4, "cells", every=30.0)  # started at 0 s
    assert progress.update(1) is None  # 10 s: too soon
    assert progress.update(2) is None  # 20 s
    assert progress.update(3) == "track_cells: 3/4 cells in 50 s, 0.06 cells/s, ETA 17 s"  # 50 s: 3 cells at 0.06 cells/s
    assert progress.update(4) == "track_cells: 4/4 cells in 60 s, 0.07 cells/s, ETA 0 s"  # the last cell, 10 s later


def test_the_terminal_gets_a_jobs_last_line_only_once_the_job_has_run_long(monkeypatch):
    """Lines to the log always (throttled); to the terminal only from a job that has run `every` seconds."""
    import io

    clock = iter([0.0, 5.0, 0.0, 40.0, 50.0])
    monkeypatch.setattr("lpvkit.progress.time.perf_counter", lambda: next(clock))
    short = Progress("short", 1, "steps", io.StringIO(), every=30.0)
    assert short.update(1) is not None and short.terminal.getvalue() == ""  # done in 5 s: the log's line only
    terminal = io.StringIO()
    long = Progress("long", 2, "steps", terminal, every=30.0)
    long.update(1)  # 40 s: a line, on the terminal too
    long.update(2)  # 50 s: the last, after one shown
    assert terminal.getvalue().splitlines() == ["long: 1/2 steps in 40 s, 0.03 steps/s, ETA 40 s",
                                                "long: 2/2 steps in 50 s, 0.04 steps/s, ETA 0 s"]

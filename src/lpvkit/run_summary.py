"""What the workflow prints at the end of a run: the Snakefile's ``onsuccess:`` and ``onerror:`` hooks.

On success: the wall time, the best cell per method from the summary table (<results>/summary.csv), and
where the summary, the figures, the HTML report and the MLflow UI are, with the commands that rerun a cell,
build the report and compare the runs, each naming the run's config files (every config has its own
results folder and store, so a command without them would read the default config's). On error: each failed job, the
last lines of its log, and the command that reruns the workflow; the failed jobs' outputs are marked
incomplete, so that the next run rebuilds them (the earlier outputs Snakemake restored stay in place until
then, see the Snakefile's ``outputflags: update``).

The texts are built from plain values (`success_text`, `error_text`), so they are tested without Snakemake;
the hooks (`on_success`, `on_error`) only gather those values from the running workflow.
"""

from __future__ import annotations

import csv
import math
import shlex
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BEST_BY = "rms_e_xdot"
"""The column the best cell of a method minimizes (RMS e_ẋ on Π_validation, paper eq. 14)."""
BEST_COLUMNS = (("method", "method"), ("norm", "normalization"), ("n", "n"), ("RMS e_ẋ", "rms_e_xdot"),
                ("RMS e_Π", "rms_e_pi"))
"""(header, summary column) of the end-of-run table, before the conservatism column (`conservatism_box`)."""
CONSERVATISM_BOX = "min-volume"
"""The box whose conservatism the end-of-run table shows when the sweep builds it (the paper's)."""


def conservatism_box(rows: Sequence[Mapping[str, str]]) -> str | None:
    """The box of the table's conservatism column: the min-volume box, else the first box with values (or None)."""
    columns = [c for c in (rows[0] if rows else {}) if c.startswith("conservatism_")]
    filled = [c.removeprefix("conservatism_") for c in columns if any(r.get(c) not in (None, "") for r in rows)]
    return CONSERVATISM_BOX if CONSERVATISM_BOX in filled else (filled[0] if filled else None)
LOG_LINES = 5


@dataclass(frozen=True)
class FailedJob:
    """What the end of a failed run says about one failed job."""

    rule: str
    wildcards: Mapping[str, str] = field(default_factory=dict)
    logs: Sequence[str] = ()
    outputs: Sequence[str] = ()


def duration(seconds: float) -> str:
    """'2 h 05 min', '3 min 07 s', '12.3 s'."""
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, secs = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


def _number(text: str | None) -> float | None:
    """A summary value as a finite float, None when empty or not finite."""
    try:
        value = float(text) if text not in (None, "") else None
    except ValueError:
        return None
    return value if value is not None and math.isfinite(value) else None


def read_summary(path: Path | str) -> list[dict[str, str]]:
    """The rows of summary.csv as text (empty list when the file is absent)."""
    path = Path(path)
    if not path.is_file():
        return []
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def best_cells(rows: Iterable[Mapping[str, str]], by: str = BEST_BY) -> list[Mapping[str, str]]:
    """Per method (in the table's order), the row with the smallest `by`; ties go to the smaller n.

    Methods none of whose rows has a value of `by` are left out.
    """
    best: dict[str, tuple[tuple[float, int], Mapping[str, str]]] = {}
    for row in rows:
        value = _number(row.get(by))
        if value is None:
            continue
        rank = (value, int(_number(row.get("n")) or 0))
        method = row.get("method", "")
        if method not in best or rank < best[method][0]:
            best[method] = (rank, row)
    return [row for _, row in best.values()]


def _cell(value: str | None) -> str:
    """A table entry: numbers to three significant digits, text as it is."""
    number = _number(value)
    if number is None:
        return value or ""
    return str(int(number)) if number.is_integer() and abs(number) < 1e5 else f"{number:.3g}"


def text_table(header: Sequence[str], lines: Sequence[Sequence[str]], indent: str = "  ") -> list[str]:
    """A fixed-width text table, one string per line."""
    widths = [max(len(str(x)) for x in column) for column in zip(header, *lines)]
    return [indent + "  ".join(str(x).ljust(w) for x, w in zip(line, widths)).rstrip() for line in [header, *lines]]


def mlflow_ui_command(tracking_uri: str) -> str:
    """The command that opens the MLflow UI on a tracking store (a server's URI is opened in a browser instead)."""
    if tracking_uri.startswith(("http://", "https://")):
        return f"open {tracking_uri} in a browser (a tracking server)"
    return f"mlflow ui --backend-store-uri {shlex.quote(tracking_uri)} --host 127.0.0.1 --port 5000 --workers 1"


def snakemake_command(configfiles: Sequence[str], *extra: str, cores: int = 2) -> str:
    """`snakemake --cores 2 [extra] [--configfile a b]` for this run's config files (the base config is implied)."""
    words = ["snakemake", "--cores", str(cores), *extra]
    if configfiles:
        words += ["--configfile", *configfiles]
    return " ".join(shlex.quote(w) for w in words)


def compare_command(configfiles: Sequence[str]) -> str:
    """`lpvkit compare [--config a b]`: the comparison table of this run's config, from its store."""
    words = ["lpvkit", "compare", *(["--config", *configfiles] if configfiles else [])]
    return " ".join(shlex.quote(w) for w in words)


def success_text(*, seconds: float, summary: Path | str, figures: Sequence[Path | str], report: str,
                 tracking_uri: str | None, rows: Sequence[Mapping[str, str]] | None = None,
                 rerun: str | None = None, compare: str | None = None) -> str:
    """The end of a successful run: wall time, best cell per method, where the results are.

    `report`, `rerun` (one cell and what depends on it) and `compare` are the commands for this run's config.
    """
    summary = Path(summary)
    rows = read_summary(summary) if rows is None else rows
    lines = [f"lpvkit: workflow finished in {duration(seconds)}"]
    best = best_cells(rows)
    if best:
        box = conservatism_box(rows)
        columns = BEST_COLUMNS + ((("conservatism", f"conservatism_{box}"),) if box else ())
        what = f"conservatism of the {box} box" if box else "no conservatism computed"
        lines.append(f"best cell per method (lowest RMS e_ẋ of {len(rows)} cells; {what}):")
        lines += text_table([h for h, _ in columns], [[_cell(r.get(c)) for _, c in columns] for r in best])
    present = [Path(f) for f in figures if Path(f).is_file()]
    folders = sorted({str(f.parent) for f in present})
    lines.append(f"summary: {summary} and {summary.with_suffix('.md')}" if summary.is_file() else "summary: not built by this run")
    if present:
        lines.append(f"figures: {len(present)} files in {', '.join(folders)}")
    lines.append(f"report:  {report}")
    if tracking_uri:
        lines.append(f"MLflow:  {mlflow_ui_command(tracking_uri)}")
    if compare:
        lines.append(f"compare: {compare}")
    if rerun:
        lines.append(f"rerun one cell: {rerun}")
    return "\n".join(lines)


def log_tail(path: Path | str, count: int = LOG_LINES) -> list[str]:
    """The last `count` non-empty lines of a log file (none when it is absent)."""
    path = Path(path)
    if not path.is_file():
        return []
    lines = [line.rstrip() for line in path.read_text(errors="replace").splitlines() if line.strip()]
    return lines[-count:]


CONFIGFILE_HINT = " (with the run's --configfile, if any)"
"""What lpvkit's rerun hints end with (the command does not know the run's config files; the workflow does)."""


def error_text(jobs: Sequence[FailedJob], rerun: str, snakemake_log: str | Sequence[str] | None = None,
               configfiles: Sequence[str] = (), stopped: Sequence[FailedJob] = ()) -> str:
    """The end of a failed run: each failed job with its log's last lines, the rerun command.

    A rerun hint in a log (``rerun: snakemake ... -R <file>``, lpvkit's bad-input errors) is repeated with the
    run's config files. `stopped`: the jobs still running when the run was interrupted (Ctrl-C), when none failed.
    """
    lines = []
    if jobs:
        lines.append(f"lpvkit: {len(jobs)} job{'s' * (len(jobs) != 1)} failed:")
    elif stopped:
        lines.append(f"lpvkit: interrupted; {len(stopped)} running job{'s' * (len(stopped) != 1)} stopped (their earlier outputs, "
                     "if any, are kept and rebuilt by the next run): "
                     + "; ".join(job.rule + (f" ({', '.join(f'{k}={v}' for k, v in job.wildcards.items())})" if job.wildcards else "")
                                 for job in stopped))
    else:
        lines.append("lpvkit: the workflow stopped before it completed, with no failed job (interrupted?)")
    suggested = []
    for job in jobs:
        wildcards = ", ".join(f"{k}={v}" for k, v in job.wildcards.items())
        lines.append(f"  {job.rule}" + (f" ({wildcards})" if wildcards else "") + (f": log {', '.join(job.logs)}" if job.logs else ""))
        for log in job.logs:
            for line in log_tail(log):
                lines.append(f"    | {line}")
                if "rerun: snakemake" in line:
                    command = line[line.index("rerun: snakemake") + len("rerun: "):]
                    if command.endswith(CONFIGFILE_HINT):
                        command = command.removesuffix(CONFIGFILE_HINT)
                        if configfiles:
                            command += " --configfile " + " ".join(map(shlex.quote, configfiles))
                    suggested.append(command)
    for command in dict.fromkeys(suggested):
        lines.append(f"fix the input first: {command}")
    lines.append(f"rerun: {rerun}   (finished jobs are kept)")
    if snakemake_log:
        logs = [snakemake_log] if isinstance(snakemake_log, str) else list(snakemake_log)
        lines.append(f"Snakemake's log: {', '.join(map(str, logs))}")
    return "\n".join(lines)


# --- the Snakefile's hooks: gather the values from the running workflow ------------------------------------


def run_configfiles(workflow: Any) -> list[str]:
    """The ``--configfile`` files of this run, relative to the working directory where they lie under it."""
    from lpvkit.configuration import _display

    return [_display(p) for p in getattr(workflow.config_settings, "configfiles", ())]


def on_success(workflow: Any, config: Mapping[str, Any], started: float, figures: Sequence[str]) -> None:
    """``onsuccess:``: print the end-of-run text to stderr (where Snakemake's own messages go)."""
    from lpvkit.cells import sweep_keys
    from lpvkit.configuration import results_folder
    from lpvkit.tracking.store import resolve_tracking_uri

    results = results_folder(config)
    configfiles = run_configfiles(workflow)
    report = snakemake_command(configfiles, "--report", str(results / "report.html"))
    uri = resolve_tracking_uri(config.get("mlflow", {}).get("tracking_uri"), results)
    sweep = config["sweep"]
    cell = sweep_keys(sweep["methods"], sweep["normalizations"], sweep["n"])[0].folder(results / "sweep")
    rerun = snakemake_command(configfiles, "-R", str(cell / "model.npz"))
    text = success_text(seconds=time.time() - started, summary=results / "summary.csv", figures=figures,
                        report=report, tracking_uri=uri, rerun=rerun, compare=compare_command(configfiles))
    print(text, file=sys.stderr)


def failed_jobs(workflow: Any, which: str = "failed") -> list[Any]:
    """The jobs of this run that failed, or (which="running") were running when it stopped: Snakemake's scheduler
    keeps both sets; none when it cannot be asked."""
    scheduler = getattr(workflow, "scheduler", None)
    return sorted(getattr(scheduler, which, ()) or (), key=lambda job: str(job))


def describe(job: Any) -> FailedJob:
    """A Snakemake job as FailedJob."""
    return FailedJob(rule=job.rule.name, wildcards=dict(job.wildcards_dict), logs=[str(f) for f in job.log],
                     outputs=[str(f) for f in job.output])


def mark_incomplete(workflow: Any, jobs: Iterable[Any]) -> None:
    """Mark the failed jobs' outputs incomplete, so the next run rebuilds them.

    Snakemake records a failed job's metadata as if it had finished, and `update` outputs it restored from
    their backups would then look up to date; marked incomplete, the default profile's rerun-incomplete
    reruns their job.
    """
    persistence = getattr(workflow, "persistence", None)
    for job in jobs:
        try:
            persistence.started(job)
        except Exception as error:  # never let the report hide the failure itself
            print(f"lpvkit: could not mark the outputs of {job} incomplete: {error}", file=sys.stderr)


def on_error(workflow: Any, log: str | None = None) -> None:
    """``onerror:``: mark the failed jobs' outputs incomplete and print what failed and how to rerun."""
    jobs = failed_jobs(workflow)
    mark_incomplete(workflow, jobs)
    stopped = [] if jobs else failed_jobs(workflow, "running")  # Ctrl-C: these stay marked incomplete themselves
    rerun = " ".join(shlex.quote(a) for a in ["snakemake", *sys.argv[1:]]) if sys.argv[1:] else snakemake_command(run_configfiles(workflow))
    print(error_text([describe(j) for j in jobs], rerun, log, run_configfiles(workflow), [describe(j) for j in stopped]),
          file=sys.stderr)

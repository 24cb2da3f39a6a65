"""Time and peak memory per workflow stage, read from the Snakemake ``benchmark:`` files (results/benchmarks/).

Each heavy rule writes one TSV per job (columns s, max_rss [MB], cpu_time [s], ...). Jobs are grouped by
their folder, and sweep cells (``{method}-{norm}-n{n}.tsv``) also by method, so the DNN stack, the DNN
cells and the PCA cells are separate stages. Job-seconds add up the jobs' wall times: with two cores
busy the stage's share of the run's wall time is about half of it. A job the preload server ran
(`lpvkit.preload`, a config's ``preload: true``) did its work in the server's child, outside the process
tree Snakemake measures: its wall time is exact, its CPU time and memory are the client's only. Run with
``preload: false`` where those columns matter.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from lpvkit.cells import CellKey
from lpvkit.evaluation.summary import markdown_table


@dataclass(frozen=True)
class StageTime:
    """Totals of one stage's jobs: count, summed and longest wall time [s], CPU time [s], peak RSS [MB]."""

    stage: str
    jobs: int
    job_seconds: float
    longest_job_seconds: float
    cpu_seconds: float
    peak_rss_mb: float


def stage_of(path: Path, root: Path) -> str:
    """The stage a benchmark file belongs to: its folder, plus the method for a sweep-cell file."""
    folder = path.parent.relative_to(root).as_posix()
    key = CellKey.from_stem(path.stem)
    return f"{folder}/{key.method}" if key else folder


def _number(value: str) -> float:
    """A benchmark field as a float; Snakemake writes '-' or 'NA' where it measured nothing."""
    try:
        return float(value)
    except ValueError:
        return 0.0


def stage_times(benchmarks: Path | str) -> list[StageTime]:
    """Aggregate every ``*.tsv`` under ``benchmarks`` by stage, in the order the stages first appear sorted by path."""
    root = Path(benchmarks)
    files = sorted(root.rglob("*.tsv"))
    if not files:
        raise FileNotFoundError(f"no benchmark files under {root}: run the workflow first")
    rows: dict[str, list[dict[str, str]]] = {}
    for path in files:
        with open(path, newline="") as handle:
            rows.setdefault(stage_of(path, root), []).extend(csv.DictReader(handle, delimiter="\t"))
    return [
        StageTime(
            stage=stage,
            jobs=len(jobs),
            job_seconds=sum(_number(j["s"]) for j in jobs),
            longest_job_seconds=max(_number(j["s"]) for j in jobs),
            cpu_seconds=sum(_number(j.get("cpu_time", "0")) for j in jobs),
            peak_rss_mb=max(_number(j.get("max_rss", "0")) for j in jobs),
        )
        for stage, jobs in rows.items()
    ]


def stage_table_markdown(times: list[StageTime]) -> str:
    """A markdown table of the stages, with a total row (peak RSS is the largest of any one job)."""
    header = ["stage", "jobs", "job-seconds [s]", "longest job [s]", "CPU time [s]", "peak RSS [MB]"]
    lines = [[t.stage, str(t.jobs), f"{t.job_seconds:.1f}", f"{t.longest_job_seconds:.1f}", f"{t.cpu_seconds:.1f}", f"{t.peak_rss_mb:.0f}"]
             for t in times]
    lines.append(["total", str(sum(t.jobs for t in times)), f"{sum(t.job_seconds for t in times):.1f}",
                  f"{max(t.longest_job_seconds for t in times):.1f}", f"{sum(t.cpu_seconds for t in times):.1f}",
                  f"{max(t.peak_rss_mb for t in times):.0f}"])
    return markdown_table(header, lines)

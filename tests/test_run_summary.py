"""The end of a workflow run (lpvkit.run_summary): best cells per method, where the results are, what failed."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from lpvkit.run_summary import (
    FailedJob,
    best_cells,
    compare_command,
    conservatism_box,
    duration,
    error_text,
    mark_incomplete,
    mlflow_ui_command,
    read_summary,
    snakemake_command,
    success_text,
)

COLUMNS = ["method", "normalization", "n", "rms_e_pi", "rms_e_xdot", "conservatism_min-volume"]
ROWS = [  # method, norm, n, RMS e_Π, RMS e_ẋ, conservatism
    ["pca", "std", 1, 0.9, 5.0, 1.1],
    ["pca", "minmax", 2, 0.5, 2.5, 1.4],
    ["pca", "minmax", 3, 0.4, 2.5, 1.9],  # ties with n = 2: the smaller n wins
    ["dnn", "std", 1, 0.3, 0.75, 3.0],
    ["dnn", "std", 2, 0.2, "", 3.5],  # no e_ẋ (not evaluated yet): never the best
    ["pca-ls", "std", 1, "", "", ""],  # no value at all: left out
]


def write_summary(folder: Path) -> Path:
    path = folder / "summary.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(COLUMNS)
        writer.writerows(ROWS)
    (folder / "summary.md").write_text("| method |\n")
    return path


def test_best_cell_per_method_is_the_lowest_rms_xdot_with_ties_to_the_smaller_n(tmp_path):
    rows = read_summary(write_summary(tmp_path))
    best = best_cells(rows)
    assert [(r["method"], r["normalization"], r["n"]) for r in best] == [("pca", "minmax", "2"), ("dnn", "std", "1")]
    assert best_cells(rows, by="rms_e_pi")[0]["n"] == "3"
    assert read_summary(tmp_path / "absent.csv") == [] and best_cells([]) == []


def test_success_text_has_time_table_and_where_everything_is(tmp_path):
    summary = write_summary(tmp_path)
    figures = tmp_path / "figures"
    figures.mkdir()
    for name in ("fig3_errors_pi.png", "fig3_errors_pi.pdf"):
        (figures / name).write_bytes(b"x")
    text = success_text(seconds=3725.0, summary=summary, figures=[figures / "fig3_errors_pi.png", figures / "fig3_errors_pi.pdf",
                                                                   figures / "fig5_missing.png"],
                        report=snakemake_command(["config/smoke.yaml"], "--report", "results/report.html"),
                        tracking_uri="sqlite:///results/mlflow.db")
    lines = text.splitlines()
    assert lines[0] == "lpvkit: workflow finished in 1 h 02 min"
    header = next(i for i, line in enumerate(lines) if line.split()[:3] == ["method", "norm", "n"])
    assert lines[header + 1].split() == ["pca", "minmax", "2", "2.5", "0.5", "1.4"]
    assert lines[header + 2].split() == ["dnn", "std", "1", "0.75", "0.3", "3"]
    assert f"summary: {summary} and {summary.with_suffix('.md')}" in lines
    assert f"figures: 2 files in {figures}" in lines  # the absent figure is not counted
    assert "report:  snakemake --cores 2 --report results/report.html --configfile config/smoke.yaml" in lines
    assert ("MLflow:  mlflow ui --backend-store-uri sqlite:///results/mlflow.db --host 127.0.0.1 --port 5000 --workers 1"
            in lines)


def test_success_text_without_a_summary_says_so(tmp_path):
    text = success_text(seconds=12.34, summary=tmp_path / "summary.csv", figures=[], report="r", tracking_uri=None)
    assert text.splitlines() == ["lpvkit: workflow finished in 12.3 s", "summary: not built by this run", "report:  r"]


@pytest.mark.workflow
def test_error_text_names_the_job_its_log_tail_and_the_rerun(tmp_path):
    log = tmp_path / "pi_train.log"
    shard = "results/data/shards/train/traj-0001.parquet"
    log.write_text("".join(f"line {k}\n" for k in range(10)) + "\n"
                   f"lpvkit pi: error: corrupt trajectory shard {shard}: rerun: snakemake --cores 2 -R {shard}"
                   " (with the run's --configfile, if any)\n")
    job = FailedJob("pi_table", {"split": "train"}, [str(log)], ["results/data/pi_train.parquet"])
    text = error_text([job], "snakemake --cores 2 --configfile config/smoke.yaml", ["/w/.snakemake/log/x.log"], ["config/smoke.yaml"])
    lines = text.splitlines()
    assert lines[0] == "lpvkit: 1 job failed:"
    assert lines[1] == f"  pi_table (split=train): log {log}"
    assert lines[2:7] == ["    | line 6", "    | line 7", "    | line 8", "    | line 9",
                          f"    | lpvkit pi: error: corrupt trajectory shard {shard}: rerun: snakemake --cores 2 -R {shard}"
                          " (with the run's --configfile, if any)"]
    assert f"fix the input first: snakemake --cores 2 -R {shard} --configfile config/smoke.yaml" in lines
    assert lines[-2].startswith("rerun: snakemake --cores 2 --configfile config/smoke.yaml")
    assert lines[-1] == "Snakemake's log: /w/.snakemake/log/x.log"
    assert "no failed job" in error_text([], "snakemake").splitlines()[0]
    stopped = error_text([], "snakemake", stopped=[FailedJob("track_cell", {"method": "pca", "n": "3"}), FailedJob("boxes")])
    assert stopped.splitlines()[0].startswith("lpvkit: interrupted; 2 running jobs stopped")  # Ctrl-C: nothing failed
    assert stopped.splitlines()[0].endswith("track_cell (method=pca, n=3); boxes")


def test_failed_jobs_outputs_are_marked_incomplete():
    class Persistence:
        def __init__(self):
            self.started_jobs = []

        def started(self, job):
            self.started_jobs.append(job)

    class Workflow:
        persistence = Persistence()

    mark_incomplete(Workflow, ["job 1", "job 2"])
    assert Workflow.persistence.started_jobs == ["job 1", "job 2"]


def test_small_helpers():
    assert duration(59.96) == "60.0 s" and duration(187) == "3 min 07 s" and duration(7500) == "2 h 05 min"
    assert mlflow_ui_command("http://host:5000").startswith("open http://host:5000")
    assert snakemake_command([]) == "snakemake --cores 2"
    assert snakemake_command(["my config.yaml"]) == "snakemake --cores 2 --configfile 'my config.yaml'"


def test_success_text_names_the_config_in_its_compare_and_rerun_commands(tmp_path):
    configfiles = ["config/quick.yaml"]
    text = success_text(seconds=1.0, summary=tmp_path / "summary.csv", figures=[],
                        report=snakemake_command(configfiles, "--report", "results/quick/report.html"), tracking_uri=None,
                        rerun=snakemake_command(configfiles, "-R", "results/quick/sweep/pca/std/n1/model.npz"),
                        compare=compare_command(configfiles))
    lines = text.splitlines()
    assert "compare: lpvkit compare --config config/quick.yaml" in lines
    assert "rerun one cell: snakemake --cores 2 -R results/quick/sweep/pca/std/n1/model.npz --configfile config/quick.yaml" in lines
    assert compare_command([]) == "lpvkit compare"


def test_the_conservatism_column_is_the_min_volume_box_or_the_sweeps_first_box_with_values():
    rows = [{"method": "pca", "normalization": "none", "n": "1", "rms_e_pi": "24", "rms_e_xdot": "10.3",
             "conservatism_hypercube": "5.5", "conservatism_min-volume": ""}]  # the arm's sweep builds the hypercube only
    text = success_text(seconds=1.0, summary=Path("absent.csv"), figures=[], report="r", tracking_uri=None, rows=rows)
    assert "conservatism of the hypercube box" in text and text.splitlines()[2].split()[-1] == "conservatism"
    assert text.splitlines()[3].split() == ["pca", "none", "1", "10.3", "24", "5.5"]
    assert conservatism_box(rows + [{**rows[0], "conservatism_min-volume": "2.0"}]) == "min-volume"
    assert conservatism_box([{**rows[0], "conservatism_hypercube": ""}]) is None

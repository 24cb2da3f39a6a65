"""Per-stage time and memory from Snakemake benchmark files: grouping and totals checked by hand."""

from __future__ import annotations

import pytest

from lpvkit.cli import main
from lpvkit.evaluation.stage_times import stage_table_markdown, stage_times

HEADER = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"


def write(path, s, rss, cpu):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(HEADER + f"{s}\t0:00:00\t{rss}\t1\t1\t1\t0\t0\t50\t{cpu}\n")


def test_stages_group_by_folder_and_sweep_method(tmp_path, capsys):
    write(tmp_path / "dataset" / "pi_train.tsv", 5.0, 900.0, 4.0)
    write(tmp_path / "dataset" / "pi_validation.tsv", 3.0, 950.0, 2.5)
    write(tmp_path / "sweep" / "pca-minmax-n1.tsv", 2.0, 300.0, 1.0)
    write(tmp_path / "sweep" / "pca-std-n10.tsv", 4.0, 310.0, 3.0)
    write(tmp_path / "sweep" / "dnn-fast-std-n2.tsv", 1.5, 500.0, "-")  # Snakemake writes '-' when unmeasured
    times = {t.stage: t for t in stage_times(tmp_path)}
    assert sorted(times) == ["dataset", "sweep/dnn-fast", "sweep/pca"]
    assert (times["dataset"].jobs, times["dataset"].job_seconds, times["dataset"].longest_job_seconds) == (2, 8.0, 5.0)
    assert (times["dataset"].cpu_seconds, times["dataset"].peak_rss_mb) == (6.5, 950.0)
    assert (times["sweep/pca"].jobs, times["sweep/pca"].job_seconds, times["sweep/pca"].peak_rss_mb) == (2, 6.0, 310.0)
    assert times["sweep/dnn-fast"].cpu_seconds == 0.0
    table = stage_table_markdown(list(times.values()))
    assert table.splitlines()[-1] == "| total | 5 | 15.5 | 5.0 | 10.5 | 950 |"
    assert main(["stage-times", "--benchmarks", str(tmp_path), "--markdown", str(tmp_path / "stages.md")]) == 0
    assert capsys.readouterr().out == table == (tmp_path / "stages.md").read_text()


def test_no_benchmarks_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="run the workflow first"):
        stage_times(tmp_path)

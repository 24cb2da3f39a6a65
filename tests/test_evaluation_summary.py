"""The summary table over sweep cells, partial cells included, and the JSON records it reads."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from lpvkit.cells import CellKey
from lpvkit.evaluation.cli import main
from lpvkit.evaluation.summary import COLUMNS, summary_rows
from lpvkit.io import jsonable, write_json


def test_records_write_strict_json(tmp_path):
    path = write_json(tmp_path / "r.json", {"a": np.float64("nan"), "b": np.array([1.0, np.inf]), "c": np.int64(3)})
    assert json.loads(path.read_text()) == {"a": None, "b": [1.0, None], "c": 3}
    assert jsonable((1, math.inf)) == [1, None]
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_cell_key_from_the_folder_layout(tmp_path):
    key = CellKey.from_folder(tmp_path / "sweep" / "pca-ls" / "minmax" / "n7")
    assert (key.method, key.normalization, key.n, key.name) == ("pca-ls", "minmax", 7, "pca-ls/minmax/n7")
    with pytest.raises(ValueError, match="not a sweep cell folder"):
        CellKey.from_folder(tmp_path / "sweep" / "pca" / "minmax")


def test_summary_of_partial_cells(tmp_path):
    pca, dnn = tmp_path / "sweep" / "pca" / "std" / "n3", tmp_path / "sweep" / "dnn" / "std" / "n3"
    regions = {"hypercube": {"volume": 8.0, "conservatism": 1.5}, "min-volume": {"volume": 4.0, "conservatism": 0.25}}
    write_json(pca / "cell.json", {"numerical_rank": 42, "n_theta": 69, "fit_seconds": 0.5, "regions": regions})
    write_json(pca / "metrics.json", {"n_samples": 100, "max_e_pi": 0.5, "rms_e_pi": 0.7, "max_e_pi_per_sample": 0.05})
    write_json(pca / "flight.json", {"status": "landed", "position_error_max_m": 3.0, "touchdown_distance_m": 2.5})
    write_json(dnn / "regions.json", {"regions": {"min-volume": {"volume": 2.0, "conservatism": 0.5}}})
    write_json(dnn / "training.json", {"timings": {"train_time_s": 12.0}})
    write_json(dnn / "metrics.json", {"n_samples": 100, "max_e_pi": 0.4})
    rows = summary_rows([pca, dnn, tmp_path / "sweep" / "pca" / "std" / "n9"])
    assert [(r["method"], r["n"]) for r in rows] == [("dnn", 3), ("pca", 3)]
    dnn_row, pca_row = rows
    assert pca_row["conservatism_min-volume"] == 0.25 and pca_row["flight_touchdown_distance_m"] == 2.5 and pca_row["fit_s"] == 0.5
    assert dnn_row["conservatism_min-volume"] == 0.5 and dnn_row["fit_s"] == 12.0 and dnn_row["flight_status"] is None
    args = ["summarize", "--sweep", str(tmp_path / "sweep"), "--csv", str(tmp_path / "s.csv"), "--markdown", str(tmp_path / "s.md")]
    assert main(args) == 0
    with open(tmp_path / "s.csv") as handle:
        table = list(csv.DictReader(handle))
    assert list(table[0]) == list(COLUMNS) and table[0]["flight_status"] == "" and table[1]["max_e_pi"] == "0.5"
    markdown = (tmp_path / "s.md").read_text()
    assert "| pca | std | 3 |" in markdown and "flight_status" in markdown and "volume_mvee-axes" not in markdown


def test_summarize_without_cells_is_an_error(tmp_path):
    assert main(["summarize", "--sweep", str(tmp_path), "--csv", str(tmp_path / "s.csv")]) == 2


def test_results_tables_show_the_chosen_cells_rounded(tmp_path, capsys):
    sweep = tmp_path / "sweep"
    for n, e_pi in ((3, 1048.49), (5, 617.2)):
        folder = sweep / "pca" / "minmax" / f"n{n}"
        write_json(folder / "cell.json", {"numerical_rank": 42, "n_theta": 69, "fit_seconds": 2.44,
                                          "regions": {"min-volume": {"volume": 1.0, "conservatism": 0.35612}}})
        write_json(folder / "metrics.json", {"rms_e_pi": e_pi, "rms_e_xdot_per_sample": 3.6455})
    write_json(sweep / "pca" / "minmax" / "n3" / "flight.json",
               {"status": "landed", "position_error_max_m": 37.81, "compared_until_s": 1330.2})
    markdown = tmp_path / "tables.md"
    assert main(["results-tables", "--sweep", str(sweep), "--n", "3", "--regions-n", "3", "--markdown", str(markdown)]) == 0
    text = markdown.read_text()
    assert capsys.readouterr().out == text
    assert "| minmax | 69 | 42 |" in text
    assert "| pca | minmax |  | 0.356 |  |" in text  # hypercube, min-volume, mvee-axes
    assert "| pca | minmax | 3 |  | 1048 |  |  | 3.65 | 0.356 | 37.8 over 1330 (landed) | 2.44 |" in text
    assert "| 5 |" not in text
    assert main(["results-tables", "--sweep", str(tmp_path / "empty")]) == 2


def test_a_grid_puts_one_column_per_n_and_keeps_a_systems_own_flight_units(tmp_path, capsys):
    """--grid: a row per method × normalization, "–" where a cell lacks the value; the arm's position errors in rad are columns."""
    sweep = tmp_path / "sweep"
    for method, norm, n, raw in (("pca", "none", 1, 24.04), ("pca", "none", 2, 14.2), ("pca", "std", 2, 27.6)):
        write_json(sweep / method / norm / f"n{n}" / "metrics.json", {"rms_e_pi_raw": raw})
    write_json(sweep / "pca" / "none" / "n2" / "flight.json", {"status": "time-up", "position_error_max_all_rad": 0.0123})
    assert main(["results-tables", "--sweep", str(sweep), "--n", "1", "2", "--grid", "rms_e_pi_raw",
                 "flight_position_error_max_all_rad"]) == 0
    text = capsys.readouterr().out
    assert "### rms_e_pi_raw\n\n| method | norm | n=1 | n=2 |" in text
    assert "| pca | none | 24 | 14.2 |" in text and "| pca | std | – | 27.6 |" in text
    assert "### flight_position_error_max_all_rad" in text and "| pca | none | – | 0.0123 |" in text
    assert main(["results-tables", "--sweep", str(sweep), "--grid", "rms_e_pi_typo"]) == 2
    assert "no summary column 'rms_e_pi_typo'" in capsys.readouterr().err

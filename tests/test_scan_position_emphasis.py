"""scripts/scan_position_emphasis.py on the shared smoke run: its k = 1 row is pca-td-ls flown by hand; the pick
is the factor with the smallest worst touchdown; a wrong folder or descent exits with a line naming it."""

from __future__ import annotations

import json
import math
import sys

import pytest
from conftest import ROOT

pytestmark = pytest.mark.workflow
sys.path.insert(0, str(ROOT / "scripts"))
import scan_position_emphasis as scan  # noqa: E402


def test_the_scan_at_emphasis_one_is_pca_td_ls_and_picks_the_best_factor(smoke_run, tmp_path, capsys) -> None:
    from lpvkit.data.pi import read_pi
    from lpvkit.evaluation.compiled import compile_model, compile_nonlinear
    from lpvkit.evaluation.flight import flight_stops, fly, inputs_from_shard
    from lpvkit.evaluation.flight_metrics import compare_flights
    from lpvkit.reduction.pca_methods import fit_cell
    from lpvkit.systems import get_system

    results, _ = smoke_run
    out = tmp_path / "scan.json"
    assert scan.main(["--results", str(results), "--descents", "0", "1", "--emphasis", "1", "7", "--n", "2",
                      "--normalizations", "std", "--jobs", "1", "--output", str(out)]) == 0
    record = json.loads(out.read_text())
    rows = {row["emphasis"]: row for row in record["rows"]}
    assert set(rows) == {1.0, 7.0} and record["descents"] == [0, 1]
    assert record["pick"] == min(rows, key=lambda k: scan.worst(rows[k]))
    assert "pick: k =" in capsys.readouterr().out

    system = get_system("gprv")
    embedding = system.embedding("physical")
    model = fit_cell("pca-td-ls", system, read_pi(results / "data" / "pi_train.parquet", system, embedding.names), 2, "std").model
    stops, touchdowns, stopped = flight_stops(system), [], []
    for descent in (0, 1):
        inputs = inputs_from_shard(results / "data" / "shards" / "train" / f"traj-{descent:04d}.parquet", system, None, 60.0)
        reference = fly(compile_nonlinear(system), inputs, stops, "nonlinear", log=lambda s: None)
        flight = fly(compile_model(model), inputs, stops, "pca-td-ls", log=lambda s: None)
        landed = flight.status == "landed"
        touchdowns.append(compare_flights(reference, flight, system, stops.radius)["touchdown_distance_m"] if landed else None)
        stopped += [] if landed else [float(flight.t[-1])]
    assert rows[1.0]["touchdown_m"] == touchdowns and rows[1.0]["stopped_after_s"] == stopped
    assert scan.worst({"touchdown_m": [3.0, 5.0], "stopped_after_s": []}) == 5.0
    assert math.isinf(scan.worst({"touchdown_m": [3.0, None], "stopped_after_s": [12.0]}))


def test_a_wrong_folder_or_descent_names_it(smoke_run, tmp_path) -> None:
    results, _ = smoke_run
    with pytest.raises(SystemExit, match="no Π_train there"):
        scan.main(["--results", str(tmp_path)])
    with pytest.raises(SystemExit, match="traj-0099.parquet: no such training descent"):
        scan.main(["--results", str(results), "--descents", "99"])
    with pytest.raises(SystemExit):
        scan.main(["--results", str(results), "--emphasis", "0"])

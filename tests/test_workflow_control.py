"""The smoke run's inner-loop controller (rule control_cell): written, checked again from its files, flown, summarized."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml

from lpvkit.control.design import GPRV_INNER_LOOP, augment
from lpvkit.control.lmi import check_solution
from lpvkit.control.polytope import box_vertex_systems
from lpvkit.systems import get_system

pytestmark = pytest.mark.workflow


def test_the_smoke_runs_controller_is_checked_and_holds_the_heading(smoke_run) -> None:
    results, configfile = smoke_run
    control = yaml.safe_load(configfile.read_text())["control"]
    system = get_system("gprv")
    Q, R = GPRV_INNER_LOOP.weights()
    for cell in control["cells"]:
        folder = results / "sweep" / cell
        record = json.loads((folder / "controller.json").read_text())
        assert set(record["boxes"]) == set(control["boxes"])
        assert not record["lqr"]["step"]["diverged"]
        saved, regions = np.load(folder / "controller.npz"), np.load(folder / "regions.npz")
        for box, figures in record["boxes"].items():
            prefix = box.replace("-", "_")
            if not figures["feasible"]:
                assert f"{prefix}.K" not in saved.files and "step" not in figures
                continue
            assert figures["check"]["passed"] and figures["cost_bound_over_lqr"] >= 1.0
            assert not figures["step"]["diverged"]
            assert 0.0 <= figures["step"]["saturation_fraction"] <= 1.0  # reported; a conservative box saturates a lot
            # the saved gain and X satisfy the LMIs of the saved box's vertex systems, checked here from the files
            A_v, B_v, _ = box_vertex_systems(regions[f"{prefix}.M0_box"], regions[f"{prefix}.M_box"], system.n_x)
            A_z, B_z = augment(A_v, B_v, system.state_names, GPRV_INNER_LOOP)
            check = check_solution(A_z, B_z, saved[f"{prefix}.X"], saved[f"{prefix}.K"], decay_rate=record["decay_rate"],
                                   Q=Q, R=R, state_scale=GPRV_INNER_LOOP.state_scale(),
                                   input_scale=GPRV_INNER_LOOP.input_scales)
            assert check.passed, check.summary()
        assert record["boxes"]["hypercube"]["feasible"], record["boxes"]["hypercube"]["status"]
        # the summary (and so the cell's MLflow run, which logs its row) carries each box's figures
        method, norm, n = cell.split("/")
        with open(results / "summary.csv", newline="") as handle:
            row = next(r for r in csv.DictReader(handle) if (r["method"], r["normalization"], r["n"]) == (method, norm, n[1:]))
        for box, figures in record["boxes"].items():
            assert float(row[f"control_max_decay_rate_{box}"]) == figures["max_decay_rate"]
            if figures["feasible"]:
                assert float(row[f"control_saturation_fraction_{box}"]) == figures["step"]["saturation_fraction"]


def test_the_smoke_runs_controllers_land_the_gprv_and_fly_the_lpv_model(smoke_run) -> None:
    """control_landings: every controller lands the nonlinear GPRV from every validation start, calm and in wind,
    never diverging; each box's gain flies the cell's own LPV model too; the figures reach the summary."""
    results, configfile = smoke_run
    config = yaml.safe_load(configfile.read_text())
    control = config["control"]
    for cell in control["cells"]:
        folder = results / "sweep" / cell
        record = json.loads((folder / "landings.json").read_text())
        feasible = {box for box, figures in json.loads((folder / "controller.json").read_text())["boxes"].items()
                    if figures["feasible"]}
        assert set(record["controllers"]) == {"lqr-trim", "lqr-scheduled", *feasible}
        assert record["conditions"] == ["calm", "wind"]
        starts = config["simulation"]["validation_descents"]
        for name, conditions in record["flights"].items():
            for condition, flights in conditions.items():
                assert len(flights) == starts
                for flight in flights:
                    assert flight["landed"], (name, condition, flight["status"])  # never diverging, whatever the miss
                    assert flight["miss_m"] >= 0.0 and 0.0 <= flight["saturation_fraction"] <= 1.0
                    assert "final" in flight["phases_s"] and "flare" in flight["phases_s"]
        for box in feasible:
            lpv = record["lpv_flights"][box]
            assert len(lpv) == starts
            for flight in lpv:  # reported whatever it is: the reduced model may leave the vehicle in closed loop too
                assert flight["deviation"]["max_m"] >= 0.0
        tracks = np.load(folder / "landings.npz")
        assert {f"calm.0.{name}" for name in record["controllers"]} <= set(tracks.files)
        assert (folder / "landings.png").stat().st_size > 10_000
        method, norm, n = cell.split("/")
        with open(results / "summary.csv", newline="") as handle:
            row = next(r for r in csv.DictReader(handle) if (r["method"], r["normalization"], r["n"]) == (method, norm, n[1:]))
        for name, conditions in record["controllers"].items():
            for condition, figures in conditions.items():
                assert float(row[f"control_miss_max_{condition}_{name}"]) == figures["miss_max_m"]


def test_a_cell_without_a_gain_lands_the_baselines_from_their_file_and_compiles_no_model(smoke_run, tmp_path,
                                                                                           monkeypatch) -> None:
    """control-landings of a cell whose every box is infeasible (the paper's routes on the default data) with
    --baselines: its landings are the baselines' flights, taken from the file, and neither model is compiled."""
    import shutil

    import lpvkit.evaluation.compiled as compiled
    from lpvkit.cli import main

    results, configfile = smoke_run
    config = yaml.safe_load(configfile.read_text())
    cell = tmp_path / "sweep" / config["control"]["cells"][0]
    shutil.copytree(results / "sweep" / config["control"]["cells"][0], cell)
    with np.load(cell / "controller.npz") as arrays:  # every gain dropped: no box is feasible
        np.savez(cell / "controller.npz", **{k: arrays[k] for k in arrays.files if not k.endswith(".K")})

    def refuse(*args, **kwargs):
        raise AssertionError("a cell without a gain compiled a model")

    monkeypatch.setattr(compiled, "compile_nonlinear", refuse)
    monkeypatch.setattr(compiled, "compile_model", refuse)
    baselines = json.loads((results / "control" / "baselines.json").read_text())
    output = cell / "landings.json"
    assert main(["control-landings", "--cell", str(cell), "--baselines", str(results / "control" / "baselines.json"),
                 "--settings", str(results / "settings" / "simulation.json"), "--seed", str(baselines["seed"]),
                 "--descents", str(baselines["descents"]), "--guidance", str(results / "settings" / "guidance.json"),
                 *([] if "wind" in baselines["conditions"] else ["--calm-only"]), "--output", str(output)]) == 0
    record = json.loads(output.read_text())
    assert set(record["controllers"]) == {"lqr-trim", "lqr-scheduled"} and record["lpv_flights"] == {}
    assert record["flights"] == baselines["flights"]
    assert record["controllers"]["lqr-scheduled"]["calm"]["miss_over_scheduled_max"] == 1.0

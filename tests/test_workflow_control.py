"""The smoke run's inner-loop controller (rule control_cell): written, checked again from its files, flown, summarized."""

from __future__ import annotations

import csv
import json

import numpy as np
import yaml

from lpvkit.control.design import GPRV_INNER_LOOP, augment
from lpvkit.control.lmi import check_solution
from lpvkit.control.polytope import box_vertex_systems
from lpvkit.systems import get_system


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

"""Excitation trajectories (the arm's data): seeded, held random steps within the bounds, RK4 against solve_ivp."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lpvkit.data.shards import read_shard
from lpvkit.simulation.excitation import ExcitationSettings, excitation_inputs, run_excitation, trajectory_row

SHORT = ExcitationSettings(duration=4.0, dt=0.01, hold=(0.2, 0.8))


def _shard(arm_system, path, split="train", trajectory=0, seed=7):
    run_excitation(arm_system, SHORT, seed, split, trajectory, path, log=lambda line: None)
    shard = read_shard(path, arm_system)
    return shard, shard.matrix(arm_system.state_names), shard.matrix(arm_system.input_names)


def test_inputs_are_held_steps_within_the_bounds(arm_system):
    u = excitation_inputs(arm_system, SHORT, np.random.default_rng(0))
    assert u.shape == (SHORT.steps, 2)
    assert np.all(u >= -1.0) and np.all(u <= 1.0)
    switches = np.flatnonzero(np.any(np.diff(u, axis=0) != 0, axis=1)) + 1
    holds = np.diff(np.concatenate([[0], switches])) * SHORT.dt
    assert switches.size >= 4
    assert np.all(holds[1:] >= SHORT.hold[0] - SHORT.dt - 1e-12) and np.all(holds <= SHORT.hold[1] + SHORT.dt + 1e-12)


def test_a_trajectory_is_reproducible_and_its_own_stream(arm_system, tmp_path):
    _, x1, u1 = _shard(arm_system, tmp_path / "a.parquet")
    _, x2, u2 = _shard(arm_system, tmp_path / "b.parquet")
    np.testing.assert_array_equal(x1, x2)
    np.testing.assert_array_equal(u1, u2)
    _, x3, _ = _shard(arm_system, tmp_path / "c.parquet", split="validation")
    assert not np.allclose(x1[0], x3[0])  # another split, another draw


def test_the_trajectory_is_rk4_of_f_against_solve_ivp(arm_system, tmp_path):
    shard, x, u = _shard(arm_system, tmp_path / "t.parquet")
    t = shard.column("t")
    assert t.size == SHORT.steps + 1 and shard.metadata["trajectory"] == "excitation"
    # the independent reference: solve_ivp step by step with the same held input, tight tolerances
    state = x[0].copy()
    for k in range(0, SHORT.steps, 50):
        for j in range(k, min(k + 50, SHORT.steps)):
            sol = solve_ivp(lambda _, s: arm_system.f(s, u[j]), (t[j], t[j + 1]), state, rtol=1e-11, atol=1e-12)
            state = sol.y[:, -1]
        np.testing.assert_allclose(x[min(k + 50, SHORT.steps)], state, rtol=0, atol=1e-7)
        state = x[min(k + 50, SHORT.steps)].copy()  # restart from the RK4 state: a local check per 0.5 s


def test_the_trajectory_report_names_ranges_and_the_share_inside_the_region(arm_system, tmp_path):
    _, x, _ = _shard(arm_system, tmp_path / "t.parquet")
    row = trajectory_row(arm_system, tmp_path / "t.parquet")
    assert row["name"] == "train/0000" and row["samples"] == x.shape[0]
    assert row["min_q1"] == x[:, 0].min() and row["max_dq2"] == x[:, 3].max()
    assert 0.0 <= row["inside_region"] <= 1.0


def test_bad_settings_name_the_key():
    with pytest.raises(ValueError, match=r"simulation.excitation: unknown key\(s\) \['holds'\]"):
        ExcitationSettings.from_mapping({"holds": [0.1, 0.2]})
    with pytest.raises(ValueError, match="simulation.excitation: need"):
        ExcitationSettings(hold=(1.0, 0.5))


def test_lpvkit_simulate_dispatches_on_the_systems_trajectory_kind(tmp_path, capsys):
    from lpvkit.cli import main

    settings = '{"excitation": {"duration": 1.0, "dt": 0.01}}'
    out = tmp_path / "traj-0000.parquet"
    assert main(["simulate", "--system", "robot_arm", "--seed", "3", "--settings", settings, "--split", "train", "--descent", "0",
                 "--output", str(out)]) == 0
    assert "trajectory train/0000: 101 samples" in capsys.readouterr().out
    assert main(["check-descents", "--system", "robot_arm", str(out)]) == 0
    assert "inside the operating region" in capsys.readouterr().out

"""The touchdown weights of the ẋ rows (`lpvkit.reduction.touchdown_weighting`) and the touchdown-weighted PCA (pca-td)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lpvkit.cells import map_name
from lpvkit.evaluation.flight import flight_stops
from lpvkit.reduction.lpv_model import derivative_from_gamma
from lpvkit.reduction.pca_methods import POSITION_EMPHASIS, fit_cell, fit_pca_tdk_ls
from lpvkit.reduction.touchdown_weighting import touchdown_row_sizes, touchdown_sensitivity, trim_touchdown_sensitivity
from lpvkit.reduction.xdot_weighting import xdot_weights
from lpvkit.systems import get_system

POSITION = np.arange(3)
R0 = np.array([0.0, 0.0, 6.4e6])  # on the z axis: the local vertical is e_z
GLIDE = np.array([8.0, 6.0, -4.0])  # 10 m/s forward, 4 m/s down


def glider(a: float) -> np.ndarray:
    """J of ṙ = v, v̇ = −a v (6 states): a damped point mass."""
    J = np.zeros((6, 6))
    J[:3, 3:] = np.eye(3)
    J[3:, 3:] = -a * np.eye(3)
    return J


def test_pure_integrators_shift_the_touchdown_by_t_times_the_slid_error() -> None:
    """J = 0: a constant error c in ṙ_i moves r by c·T; the slide along the glide maps a vertical error to 2.5 m per m forward."""
    T = 300.0
    x, xdot = np.concatenate([R0, GLIDE]), np.concatenate([GLIDE, np.zeros(3)])
    s = touchdown_sensitivity(np.zeros((6, 6)), x, xdot, POSITION, T)
    np.testing.assert_allclose(s[:2], [T, T], rtol=1e-14)  # horizontal errors stay where they are
    np.testing.assert_allclose(s[2], T * np.linalg.norm(GLIDE[:2]) / 4.0, rtol=1e-14)  # 1 m up lands 10/4 m further on
    np.testing.assert_array_equal(s[3:], 0.0)  # v̇ errors reach r only through J, which is 0 here


def test_the_slide_is_where_the_perturbed_straight_glide_crosses_the_ground() -> None:
    """P δr is the touchdown point of the straight glide r(t) = r* + δr + ṙ* t against the unperturbed one (flat ground)."""
    rng = np.random.default_rng(0)
    T = 1.0  # J = 0: row i of ṙ over 1 s is a position error of e_i
    x, xdot = np.concatenate([R0, GLIDE]), np.concatenate([GLIDE, np.zeros(3)])
    s = touchdown_sensitivity(np.zeros((6, 6)), x, xdot, POSITION, T)
    ground = R0[2] - 900.0
    def landing(r0):  # noqa: E306
        return r0 + GLIDE * (ground - r0[2]) / GLIDE[2]
    for i, delta in zip(range(3), rng.normal(size=3)):
        moved = landing(R0 + delta * np.eye(3)[i]) - landing(R0)
        assert np.linalg.norm(moved) == pytest.approx(abs(delta) * s[i], rel=1e-9)


def test_a_damped_velocity_error_against_the_closed_form_and_an_ode_solver() -> None:
    """v̇_x error c under damping a: Δr_x(T) = c (T/a − (1 − e^{−aT})/a²), as solve_ivp finds it at rtol 1e-11."""
    a, T = 0.2, 1300.0
    x, xdot = np.concatenate([R0, GLIDE]), np.concatenate([GLIDE, -a * GLIDE])
    xdot[3:] = 0.0  # the trim's v̇ (only ṙ enters the slide)
    s = touchdown_sensitivity(glider(a), x, xdot, POSITION, T)
    closed = T / a - (1 - np.exp(-a * T)) / a**2
    assert s[3] == pytest.approx(closed, rel=1e-10)
    forcing = np.eye(6)[3]
    ivp = solve_ivp(lambda t, d: glider(a) @ d + forcing, (0.0, T), np.zeros(6), rtol=1e-11, atol=1e-12, method="DOP853")
    assert s[3] == pytest.approx(np.linalg.norm(ivp.y[:3, -1]), rel=1e-8)


def test_bad_inputs_name_the_problem() -> None:
    x, xdot = np.concatenate([R0, GLIDE]), np.concatenate([GLIDE, np.zeros(3)])
    with pytest.raises(ValueError, match="does not descend"):
        touchdown_sensitivity(np.zeros((6, 6)), x, -xdot, POSITION, 10.0)
    with pytest.raises(ValueError, match="horizon must be > 0"):
        touchdown_sensitivity(np.zeros((6, 6)), x, xdot, POSITION, 0.0)
    with pytest.raises(ValueError, match="must be"):
        touchdown_sensitivity(np.zeros((5, 5)), x, xdot, POSITION, 10.0)
    with pytest.raises(ValueError, match="not a descent with trim points"):
        trim_touchdown_sensitivity(get_system("robot_arm"))


def test_the_gprv_rows_against_its_linearization_flown_by_an_ode_solver() -> None:
    """At the 5.5 km trim, over its time to the ground: s_i of the heading and yaw-rate rows as solve_ivp gives them."""
    from lpvkit.evaluation.jacobian import jacobian

    system = get_system("gprv")
    s = trim_touchdown_sensitivity(system)
    x, u = next(iter(system.trim_points(system).values()))
    xdot = system.f(x[None], u[None])[0]
    up = x[:3] / np.linalg.norm(x[:3])
    horizon = (np.linalg.norm(x[:3]) - system.parameters["earth_radius"].value) / -(up @ xdot[:3])
    assert 1000.0 < horizon < 1600.0  # the descents last 1,300 s
    J = jacobian(lambda a, b: system.f(a, b), x[None], u[None]).J[0]
    slide = np.eye(3) - np.outer(xdot[:3], up) / (up @ xdot[:3])
    for name in ("psi", "r", "u"):
        i = system.state_names.index(name)
        ivp = solve_ivp(lambda t, d: J @ d + np.eye(12)[i], (0.0, horizon), np.zeros(12), rtol=1e-11, atol=1e-9, method="DOP853")
        assert s[i] == pytest.approx(np.linalg.norm(slide @ ivp.y[:3, -1]), rel=1e-7)
    assert s.argmax() == system.state_names.index("psi")  # a heading error is what carries a glide furthest off


def test_touchdown_weights_are_signal_size_times_row_sensitivity() -> None:
    """xdot_weights with row_size = 1/s: w_j = size(x_{c_j})·s_{i_j}; the size is the RMS or the largest |value|."""
    rng = np.random.default_rng(3)
    entries = [("A", 0, 1), ("A", 1, 0), ("A", 1, 2)]
    x, u = rng.normal(size=(300, 3)) * [1.0, 5.0, 0.1], np.zeros((300, 0))
    s = np.array([2.0, 7.0, 1.0])
    rms, peak = np.sqrt(np.mean(x**2, axis=0)), np.abs(x).max(axis=0)
    np.testing.assert_allclose(xdot_weights(entries, x, u, x, "std", row_size=1 / s), [rms[1] * 2, rms[0] * 7, rms[2] * 7], rtol=1e-14)
    np.testing.assert_allclose(xdot_weights(entries, x, u, x, "minmax", row_size=1 / s, signal_size="max"),
                               [peak[1] * 2, peak[0] * 7, peak[2] * 7], rtol=1e-14)
    with pytest.raises(ValueError, match="row_size must hold 3"):
        xdot_weights(entries, x, u, x, "std", row_size=[1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="unknown signal_size"):
        xdot_weights(entries, x, u, x, "std", signal_size="mean")


def test_pca_td_ls_keeps_the_pca_td_map_and_does_not_raise_its_training_xdot_error(gprv_table) -> None:
    """pca-td-ls shares pca-td's map (and boxes); its LS re-fit lowers every row's training ẋ error; the norms differ."""
    system, embedding, table = gprv_table
    x, u = table.signals(system)
    base, _ = fit_cell("pca-td", system, table, 3, "std")
    refit, _ = fit_cell("pca-td-ls", system, table, 3, "std")
    assert map_name("pca-td-ls") == "pca-td" and refit.method == "pca-td-ls"
    np.testing.assert_array_equal(refit.schedule(x, u), base.schedule(x, u))
    xdot = derivative_from_gamma(embedding.entries, table.gamma(), x, u, np.hstack(embedding.constant_part()[:2]))
    err = lambda model: np.sum((model.derivative(x, u) - xdot) ** 2, axis=0)  # noqa: E731
    assert np.all(err(refit) <= err(base) * (1 + 1e-9) + 1e-18)
    minmax, _ = fit_cell("pca-td", system, table, 3, "minmax")
    assert not np.allclose(minmax.schedule(x, u), base.schedule(x, u))  # the signals' sizes follow the norm


def test_the_position_emphasis_scales_only_the_position_rows() -> None:
    """touchdown_row_sizes: 1/s_i at emphasis 1; the position rows' sizes divided by k, every other row's the same."""
    system = get_system("gprv")
    s = trim_touchdown_sensitivity(system)
    base = touchdown_row_sizes(system)
    np.testing.assert_array_equal(base, 1.0 / np.maximum(s, s.max() * 1e-12))
    emphasised = touchdown_row_sizes(system, 7.0)
    position = np.isin(np.arange(system.n_x), flight_stops(system).position)
    assert position.sum() == 3
    np.testing.assert_allclose(emphasised[position], base[position] / 7.0, rtol=1e-15)
    np.testing.assert_array_equal(emphasised[~position], base[~position])
    for bad in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError, match="position_emphasis must be a finite number > 0"):
            touchdown_row_sizes(system, bad)


def test_pca_tdk_ls_is_pca_td_ls_with_the_position_entries_weighted_k_times(gprv_table) -> None:
    """At emphasis 1 pca-tdk-ls is pca-td-ls exactly; at POSITION_EMPHASIS the ṙ entries' weights are k times
    pca-td's, the others equal, and the map is its own (and so are its boxes: map_name)."""
    system, embedding, table = gprv_table
    x, u = table.signals(system)
    td_ls, td_reducer = fit_cell("pca-td-ls", system, table, 3, "std")
    same, _ = fit_pca_tdk_ls(embedding, system, table, 3, "std", position_emphasis=1.0)
    np.testing.assert_array_equal(same.M, td_ls.M)
    np.testing.assert_array_equal(same.schedule(x, u), td_ls.schedule(x, u))

    model, reducer = fit_cell("pca-tdk-ls", system, table, 3, "std")
    assert model.method == "pca-tdk-ls" and map_name("pca-tdk-ls") == "pca-tdk-ls" and POSITION_EMPHASIS > 1
    position_rows = np.isin([entry.row for entry in embedding.entries], flight_stops(system).position)  # ṙ = R(η)v
    assert position_rows.any() and not position_rows.all()
    ratio = np.asarray(reducer.normalizer_.scale_) / np.asarray(td_reducer.normalizer_.scale_)
    np.testing.assert_allclose(ratio[position_rows], POSITION_EMPHASIS, rtol=1e-13)
    np.testing.assert_allclose(ratio[~position_rows], 1.0, rtol=1e-13)
    assert not np.allclose(model.schedule(x, u), td_ls.schedule(x, u))

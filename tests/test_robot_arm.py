"""The second system: the two-link robot arm through the same embedding code, physical and FTC routes."""

from __future__ import annotations

import numpy as np
import pytest

EXACTNESS_RTOL = 1e-10


def _random_arm_points(n, seed):
    rng = np.random.default_rng(seed)
    x = np.hstack([rng.uniform(-np.pi, np.pi, (n, 2)), rng.uniform(-2 * np.pi, 2 * np.pi, (n, 2))])
    return x, rng.uniform(-1.0, 1.0, (n, 2))


@pytest.mark.parametrize("route", ["physical", "ftc"])
def test_arm_embedding_is_exact(arm_system, route):
    x, u = _random_arm_points(20_000, seed=0)
    emb = arm_system.embedding(route)
    f = arm_system.f(x, u)
    d = emb.derivative(x, u)
    assert np.max(np.abs(d - f)) < EXACTNESS_RTOL * np.abs(f).max()
    # the benchmark's n_ρ = 10 distinct functions (physical); the FTC route's Jacobian entries are 12, two repeated
    assert emb.n_theta == {"physical": 10, "ftc": 12}[route]


def test_physical_factorization_handles_the_removable_sinc_singularity(arm_system):
    emb = arm_system.embedding()
    x = np.array([[0.0, 1e-9, 0.0, 0.0], [1e-5, -1e-5, 0.1, 0.2]])
    A = emb.A(x, np.zeros((2, 2)))
    assert np.all(np.isfinite(A))
    np.testing.assert_allclose(emb.derivative(x, np.zeros((2, 2))), arm_system.f(x, np.zeros((2, 2))), rtol=1e-12, atol=1e-15)


def test_routes_agree_on_the_constant_structure(arm_system):
    physical, ftc = arm_system.embedding("physical"), arm_system.embedding("ftc")
    for a, b in zip(physical.constant_part(), ftc.constant_part()):
        np.testing.assert_array_equal(a, b)
    # the two routes are different factorizations: same f, different A(x)
    x, u = _random_arm_points(10, seed=1)
    assert not np.allclose(physical.A(x, u), ftc.A(x, u))


def test_arm_operating_hypercube_is_bounded(arm_system):
    bounds = arm_system.embedding().operating_hypercube(samples=5_000)
    assert not bounds.unbounded.any()
    assert np.all(bounds.outer_lower <= bounds.lower) and np.all(bounds.upper <= bounds.outer_upper)


def _benchmark_f(x, u, a=5.6794, b=1.473, c=1.7985, d=0.4, e=0.4, f=2.0, n=1.0):
    """The benchmark's equations (generalized_2DOF_robotarm.m), in NumPy: q̈ = M⁻¹ (n i − C − g), solved per row."""
    q1, q2, dq1, dq2 = x.T
    M = np.empty((x.shape[0], 2, 2))
    M[:, 0, 0], M[:, 1, 1] = a, c
    M[:, 0, 1] = M[:, 1, 0] = b * np.cos(q1 - q2)
    C = np.column_stack([b * np.sin(q1 - q2) * dq2**2 + f * dq1, -b * np.sin(q1 - q2) * dq1**2 + f * (dq2 - dq1)])
    g = np.column_stack([-d * np.sin(q1), -e * np.sin(q2)])
    qdd = np.linalg.solve(M, (n * u - C - g)[:, :, None])[:, :, 0]
    return np.column_stack([dq1, dq2, qdd])


def test_arm_f_matches_the_benchmark_equations(arm_system):
    x, u = _random_arm_points(5_000, seed=3)
    np.testing.assert_allclose(arm_system.f(x, u), _benchmark_f(x, u), rtol=0, atol=1e-12)


def test_arm_parameters_are_the_sourced_benchmark_values(arm_system):
    values = {k: p.value for k, p in arm_system.parameters.items()}
    assert values == {"a": 5.6794, "b": 1.473, "c": 1.7985, "d": 0.4, "e": 0.4, "f": 2.0, "n": 1.0}
    assert all("gen_robot_manual.m" in p.source for p in arm_system.parameters.values())


def test_arm_gamma_has_ten_distinct_columns(arm_system):
    emb = arm_system.embedding()
    x, u = _random_arm_points(2_000, seed=4)
    gamma = emb.gamma(x, u)
    assert gamma.shape == (2_000, 10) and np.linalg.matrix_rank(gamma) == 10
    # the two shared B positions follow their entries: B[3,0] = B[2,1], B[3,1] = (a/c) B[2,0]
    _, B, _ = emb.matrices(x, u)
    np.testing.assert_array_equal(B[:, 3, 0], B[:, 2, 1])
    np.testing.assert_allclose(B[:, 3, 1], 5.6794 / 1.7985 * B[:, 2, 0], rtol=1e-15)
    # assembling Γ back gives the same [A B] as the matrices themselves
    A, B, _ = emb.matrices(x, u)
    np.testing.assert_array_equal(emb.assemble(gamma), np.concatenate([A, B], axis=2))


def test_a_shared_entry_that_is_not_a_multiple_is_refused():
    import dataclasses

    import sympy as sp

    from lpvkit.systems import robot_arm
    from lpvkit.systems.base import Factorization

    def wrong_build(x, u, w, parameters):
        model = robot_arm.build(x, u, w, parameters)
        fac = model.factorization
        shared = {**fac.shared, ("B_u", 3, 1): (("B_u", 2, 0), 3.0)}  # a/c = 3.1579..., not 3
        return dataclasses.replace(model, factorization=Factorization(fac.A, fac.B_u, fac.B_w, fac.description, shared))

    arm = dataclasses.replace(robot_arm.system(), build=wrong_build)
    with pytest.raises(ValueError, match=r"shared entry \('B_u', 3, 1\) is not 3.0"):
        arm.embedding()
    assert sp  # sympy is what the check runs on


def test_arm_reduction_keeps_the_shared_positions_and_is_exact_at_full_order(arm_system, tmp_path):
    from lpvkit.reduction.lpv_model import derivative_from_gamma, from_pca, refit_least_squares
    from lpvkit.reduction.model_io import load_model, save_model
    from lpvkit.reduction.pca import PCAReducer

    emb = arm_system.embedding()
    x, u = _random_arm_points(3_000, seed=5)
    gamma = emb.gamma(x, u)
    constant = np.hstack(emb.constant_part()[:2])
    # ẋ from Γ with the copies equals f
    np.testing.assert_allclose(derivative_from_gamma(emb.entries, gamma, x, u, constant), arm_system.f(x, u), rtol=0, atol=1e-12)
    full = from_pca(emb, PCAReducer(n_components=10, normalization="std").fit(gamma, names=emb.names))
    np.testing.assert_allclose(full.derivative(x, u), arm_system.f(x, u), rtol=0, atol=1e-9)
    # a reduced model: its B̂ keeps B[3,0] = B[2,1] exactly (the copy follows its entry); pca-ls re-fits every position
    model = from_pca(emb, PCAReducer(n_components=2, normalization="std").fit(gamma, names=emb.names))
    np.testing.assert_array_equal(model.M[:, 2, 4 + 1], model.M[:, 3, 4 + 0])
    ls = refit_least_squares(model, gamma, model.schedule(x, u), target="derivative", x=x, u=u)
    xdot = arm_system.f(x, u)
    assert np.sum((ls.derivative(x, u) - xdot) ** 2) <= np.sum((model.derivative(x, u) - xdot) ** 2)
    # the copies survive a save and load
    save_model(model, tmp_path)
    loaded = load_model(tmp_path)
    assert loaded.copies == model.copies and any(loaded.copies)
    np.testing.assert_array_equal(loaded.derivative(x, u), model.derivative(x, u))


def test_dnn_xdot_loss_refuses_shared_entries(arm_system):
    from lpvkit.reduction.dnn.training_data import XdotLayout

    with pytest.raises(ValueError, match="shares entries"):
        XdotLayout.from_embedding(arm_system.embedding())

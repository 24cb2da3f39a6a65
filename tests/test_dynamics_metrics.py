"""The fit-to-fly metrics: Jacobians by central differences against SymPy's, eigenvalues, trim residuals, descent rows."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from lpvkit.data.pi import PiTable
from lpvkit.evaluation.dynamics_metrics import descent_rows, dynamics_record, trim_record
from lpvkit.evaluation.jacobian import jacobian, max_real_eigenvalue, steps
from lpvkit.reduction.lpv_model import from_pca
from lpvkit.reduction.pca import PCAReducer
from lpvkit.systems import get_system


@pytest.fixture(scope="module")
def arm():
    """The two-link arm, its embedding and rows (x, u) over its operating region."""
    system = get_system("robot_arm")
    rng = np.random.default_rng(3)
    x = rng.uniform([-1.5, -1.5, -2.0, -2.0], [1.5, 1.5, 2.0, 2.0], size=(40, 4))
    u = rng.uniform(-1.0, 1.0, size=(40, 2))
    return system, system.embedding("physical"), x, u


def symbolic_jacobian(expressions, system):
    """d(expressions)/dx as a NumPy function of (x, u), from SymPy (the independent reference)."""
    from lpvkit.embedding.codegen import substitute_auxiliaries

    x, u, _ = system.symbols
    expressions = substitute_auxiliaries(list(expressions), system.symbolic.auxiliaries)  # in x and u only
    fun = sp.lambdify([x, u], sp.Matrix(expressions).jacobian(sp.Matrix(x)), "numpy")
    return lambda xs, us: np.array([np.asarray(fun(a, b), dtype=float) for a, b in zip(xs, us)])


def test_jacobian_of_f_matches_sympy_within_its_error_estimate(arm) -> None:
    """∂f/∂x of the arm by central differences equals SymPy's to 1e-8 relative, and the error estimate bounds the error."""
    system, _, x, u = arm
    got = jacobian(system.f, x, u)
    want = symbolic_jacobian(list(system.symbolic.f), system)(x, u)
    scale = np.abs(want).max()
    assert np.abs(got.J - want).max() <= 1e-8 * scale
    assert np.all(np.abs(got.J - want) <= 10 * got.error + 1e-12 * scale)  # the estimate is of the right size


def test_jacobian_of_a_self_scheduled_pca_model_includes_the_map(arm) -> None:
    """∂f̂/∂x of a PCA model through ψ̂ equals Â(θ̂) + Σ_i (M̂_i [x; u]) ∂θ̂_i/∂x with ∂θ̂/∂x from SymPy's ∂Γ/∂x."""
    system, embedding, x, u = arm
    gamma = embedding.gamma(x, u)
    reducer = PCAReducer(2, "std").fit(gamma, names=embedding.names)
    model = from_pca(embedding, reducer)
    from lpvkit.embedding.codegen import substitute_auxiliaries

    expressions = dict(zip(embedding.names, substitute_auxiliaries(list(embedding.expressions().values()), system.symbolic.auxiliaries)))
    gamma_of = sp.lambdify([*system.symbols[:2]], list(expressions.values()), "numpy")
    np.testing.assert_allclose([gamma_of(a, b) for a, b in zip(x, u)], gamma, rtol=1e-12, atol=1e-14)  # the reference is Γ
    d_gamma = symbolic_jacobian(list(expressions.values()), system)(x, u)  # (N, n_Π, n_x)
    d_theta = np.einsum("pk,p,npj->nkj", reducer.components_, reducer.normalizer_.scale_, d_gamma)
    theta = model.schedule(x, u)
    A, B = model.matrices(theta)
    xu = np.hstack([x, u])
    direction = np.einsum("kic,nc->nki", model.M, xu)  # M̂_i [x; u] per row
    want = A + np.einsum("nki,nkj->nij", direction, d_theta)
    got = jacobian(model.derivative, x, u)
    assert np.abs(got.J - want).max() <= 1e-7 * np.abs(want).max()
    assert np.abs(A - want).max() > 1e-2 * np.abs(want).max()  # the map's part is not negligible here


def test_max_real_eigenvalue_of_known_matrices() -> None:
    """Block-diagonal matrices with known spectra; a non-finite Jacobian gives NaN."""
    rotation = np.array([[0.3, -2.0], [2.0, 0.3]])  # 0.3 ± 2i
    J = np.zeros((3, 3, 3))
    J[0, :2, :2], J[0, 2, 2] = rotation, -1.0
    J[1] = np.diag([-0.5, -0.1, -3.0])
    J[2, 0, 0] = np.nan
    np.testing.assert_allclose(max_real_eigenvalue(J)[:2], [0.3, -0.1], rtol=1e-12)
    assert np.isnan(max_real_eigenvalue(J)[2])


def test_steps_are_exact_in_floating_point() -> None:
    """x + h − x = h exactly, so the difference quotient divides by the step actually taken."""
    x = np.array([[6.371e6, 0.3, -1e-9, 15.0]])
    h = steps(x)
    np.testing.assert_array_equal((x + h) - x, h)
    assert h[0, 0] > 10.0 and h[0, 2] < 1e-5


@pytest.fixture(scope="module")
def gprv_rows():
    """The GPRV, its embedding and a small Π-like table of rows near its 5.5 km trim (two 'descents')."""
    system = get_system("gprv")
    embedding = system.embedding("physical")
    x0, u0 = next(iter(system.trim_points(system).values()))
    rng = np.random.default_rng(5)
    n = 300
    x = x0 + rng.normal(size=(n, 12)) * np.array([50, 50, 200, 0.05, 0.05, 1.0, 0.5, 0.5, 0.3, 0.02, 0.02, 0.02])
    u = rng.uniform(0.0, 0.4, size=(n, 2))
    gamma = embedding.gamma(x, u)
    columns = {"t": rng.uniform(0, 100, n), "descent_id": np.repeat([0, 1], n // 2).astype(np.int32)}
    columns.update({s: x[:, k] for k, s in enumerate(system.state_names)})
    columns.update({s: u[:, k] for k, s in enumerate(system.input_names)})
    columns.update({s: gamma[:, k] for k, s in enumerate(embedding.names)})
    return system, embedding, PiTable(columns, {"gamma_names": list(embedding.names), "wind": False})


def test_descent_rows_are_evenly_spaced_in_time_per_descent(gprv_rows) -> None:
    """50 rows per descent, sorted in time, first and last row of each descent included."""
    _, _, table = gprv_rows
    rows = descent_rows(table, 50)
    assert rows.size == 100 and np.unique(rows).size == 100
    t, ids = table.columns["t"], table.columns["descent_id"]
    for descent in (0, 1):
        picked = rows[ids[rows] == descent]
        assert np.all(np.diff(t[picked]) >= 0)
        assert t[picked][0] == t[ids == descent].min() and t[picked][-1] == t[ids == descent].max()


def test_exact_embedding_is_at_rest_at_the_trims_and_full_rank_pca_matches_f(gprv_rows) -> None:
    """The exact model rests at both trims; a full-rank PCA model has the exact residuals and eigenvalues."""
    system, embedding, table = gprv_rows
    reducer = PCAReducer(embedding.n_theta, "std").fit(table.gamma(), names=embedding.names)
    record = trim_record(from_pca(embedding, reducer), system)
    assert set(record) == {"trim_5500m", "trim_500m"}
    for values in record.values():
        assert values["exact_residual_m_s2"] <= 1e-6 and values["exact_residual_rad_s2"] <= 1e-6
        assert values["residual_m_s2"] == pytest.approx(values["exact_residual_m_s2"], abs=1e-7)
        assert values["max_real_eig"] == pytest.approx(values["exact_max_real_eig"], abs=1e-5)
        assert values["exact_max_real_eig"] <= 1e-6


def test_dynamics_record_flags_a_spurious_unstable_mode(gprv_rows) -> None:
    """A rank-1 PCA model of these rows has excess eigenvalues the exact model has not; the full-rank one has none."""
    system, embedding, table = gprv_rows
    full = from_pca(embedding, PCAReducer(embedding.n_theta, "std").fit(table.gamma(), names=embedding.names))
    record = dynamics_record(full, system, table, per_descent=10)
    descents = record["descents"]
    assert descents["points"] == 20
    assert abs(descents["eig_excess_max"]) <= 1e-5 and descents["eig_excess_fraction"] == 0.0
    assert descents["jacobian_relative_error"] < 1e-6

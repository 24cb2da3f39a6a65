"""The exact LPV embedding: A x + B_u u + B_w w = f, the scheduling entries, Γ order and Θ."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from conftest import sample_paper_box
from lpvkit.embedding.codegen import substitute_auxiliaries
from lpvkit.systems import gprv

# Backward-error tolerance: the residual relative to the magnitude of the summed terms.
EXACTNESS_RTOL = 1e-10


def _residual_ratio(embedding, x, u, w):
    A, B_u, B_w = embedding.matrices(x, u, w)
    f = embedding.system.f(x, u, w)
    lhs = np.einsum("nij,nj->ni", A, x) + np.einsum("nij,nj->ni", B_u, u) + np.einsum("nij,nj->ni", B_w, w)
    scale = np.einsum("nij,nj->ni", np.abs(A), np.abs(x)) + np.einsum("nij,nj->ni", np.abs(B_u), np.abs(u)) + np.einsum(
        "nij,nj->ni", np.abs(B_w), np.abs(w)
    )
    return np.abs(lhs - f) / np.maximum(scale, np.finfo(float).tiny), np.abs(lhs - f) / np.maximum(np.abs(f), 1e-300)


def test_gprv_factorization_is_exact_on_the_paper_box(gprv_system):
    # 1e5 random points of the paper's box, |η| < 80°, wind up to 18 m/s
    x, u, w = sample_paper_box(100_000, seed=1)
    embedding = gprv_system.embedding(wind=True)
    backward, pointwise = _residual_ratio(embedding, x, u, w)
    assert backward.max() < EXACTNESS_RTOL
    # pointwise relative error where f is not itself a cancellation of large terms
    assert np.median(pointwise) < 1e-13


def test_gprv_scheduling_count_and_names(gprv_embedding):
    emb = gprv_embedding
    assert emb.n_theta == 69
    assert len(set(emb.names)) == emb.n_theta
    assert emb.names[0] == "A[6,0]" and emb.names[-1] == "B[11,1]"
    # column-major order of [A B_u] (the paper's vec)
    keys = [(0 if e.matrix == "A" else 1, e.col, e.row) for e in emb.entries]
    assert keys == sorted(keys)
    A0, B0, Bw0 = emb.constant_part()
    assert A0[3, 9] == 1.0 and np.count_nonzero(A0) == 1  # J[0,0] = 1 is the only non-zero constant
    assert np.count_nonzero(B0) == 0 and Bw0.shape == (12, 3)
    assert gprv_embedding.system.symbolic.factorization.description  # recorded beside the model


def test_gamma_matches_matrices_and_assemble_inverts_it(gprv_embedding):
    x, u, _ = sample_paper_box(2_000, seed=2)
    gamma = gprv_embedding.gamma(x, u)
    A, B_u, _ = gprv_embedding.matrices(x, u)
    for k, entry in enumerate(gprv_embedding.entries):
        source = A if entry.matrix == "A" else B_u
        np.testing.assert_array_equal(gamma[:, k], source[:, entry.row, entry.col])
    M = gprv_embedding.assemble(gamma)
    np.testing.assert_array_equal(M, np.concatenate([A, B_u], axis=2))


def test_constant_entries_are_constant_under_perturbation(gprv_embedding):
    x, u, w = sample_paper_box(200, seed=3)
    emb = gprv_embedding.system.embedding(wind=True)
    A, B_u, B_w = emb.matrices(x, u, w)
    constant = {"A": np.ones((12, 12), bool), "B_u": np.ones((12, 2), bool), "B_w": np.ones((12, 3), bool)}
    for e in emb.entries:
        constant[e.matrix][e.row, e.col] = False
    A0, B0, Bw0 = emb.constant_part()
    for step in (1e-3, 1.0):
        for j in range(12 + 2 + 3):
            xp, up, wp = x.copy(), u.copy(), w.copy()
            target = xp if j < 12 else (up if j < 14 else wp)
            target[:, j if j < 12 else (j - 12 if j < 14 else j - 14)] += step * (0.5 if j in (12, 13) else 1.0)
            Ap, Bp, Bwp = emb.matrices(xp, np.clip(up, 0, 1), wp)
            np.testing.assert_array_equal(Ap[:, constant["A"]], np.broadcast_to(A0[constant["A"]], Ap[:, constant["A"]].shape))
            np.testing.assert_array_equal(Bp[:, constant["B_u"]], 0.0)
            np.testing.assert_array_equal(Bwp[:, constant["B_w"]], np.broadcast_to(Bw0[constant["B_w"]], Bwp[:, constant["B_w"]].shape))


def test_finite_difference_jacobian_structure_matches_factorization(gprv_system):
    """Independent check: ∂f_i/∂z_j (central differences of f) vanishes iff row i of the factorization
    neither multiplies z_j by a non-zero entry nor has an entry that depends on z_j."""
    fac = gprv_system.symbolic.factorization
    aux = gprv_system.symbolic.auxiliaries
    variables = [s for group in gprv_system.symbols for s in group]
    M = sp.Matrix.hstack(fac.A, fac.B_u, fac.B_w)
    depends = np.zeros((12, len(variables)), bool)
    for i in range(12):
        row = substitute_auxiliaries(list(M.row(i)), aux)
        free = set().union(*(e.free_symbols for e in row))
        for j, var in enumerate(variables):
            depends[i, j] = var in free or row[j] != 0
    x, u, w = sample_paper_box(50, seed=4, max_wind=10.0)
    z = np.hstack([x, np.clip(u, 0.05, 0.95), w])
    steps = np.maximum(np.abs(z).mean(axis=0) * 1e-6, 1e-6)
    steps[2] = 1.0  # |r| ~ 6.4e6 m
    observed = np.zeros_like(depends)
    for j in range(z.shape[1]):
        zp, zm = z.copy(), z.copy()
        zp[:, j] += steps[j]
        zm[:, j] -= steps[j]
        fp = gprv_system.f(zp[:, :12], zp[:, 12:14], zp[:, 14:])
        fm = gprv_system.f(zm[:, :12], zm[:, 12:14], zm[:, 14:])
        derivative = (fp - fm) / (2 * steps[j])
        scale = np.abs(gprv_system.f(x, z[:, 12:14], w)).max(axis=0) / max(np.abs(z[:, j]).max(), 1.0)
        observed[:, j] = (np.abs(derivative) > 1e-7 * (scale + 1e-12)).any(axis=0)
    np.testing.assert_array_equal(observed, depends)


def test_operating_hypercube_reports_unbounded_entries(gprv_embedding):
    bounds = gprv_embedding.operating_hypercube(samples=20_000, seed=0)
    unbounded = set(bounds.unbounded_names)
    # tan θ and 1/cos θ in J(η) have poles at θ = ±90°, inside η ∈ [-π, π]³
    assert {"A[3,10]", "A[3,11]", "A[5,10]", "A[5,11]"} <= unbounded
    # R(η) entries are bounded by 1 in magnitude
    r_entries = [n for n in gprv_embedding.names if n in {f"A[{i},{j}]" for i in range(3) for j in range(6, 9)}]
    for name in r_entries:
        k = bounds.names.index(name)
        assert not bounds.unbounded[k]
        assert bounds.outer_lower[k] <= bounds.lower[k] and bounds.upper[k] <= bounds.outer_upper[k]
        assert -1 - 1e-12 <= bounds.lower[k] < bounds.upper[k] <= 1 + 1e-12  # rotation-matrix entries
        assert bounds.outer_upper[k] <= 3.0  # the enclosure is loose (dependency effect) but finite
    finite = ~bounds.unbounded
    assert np.all(bounds.outer_lower[finite] <= bounds.lower[finite] + 1e-12 * np.abs(bounds.lower[finite]))
    assert np.all(bounds.upper[finite] <= bounds.outer_upper[finite] + 1e-12 * np.abs(bounds.upper[finite]))
    assert np.all(np.isinf(bounds.lower[~finite])) and np.all(np.isinf(bounds.upper[~finite]))


def test_data_hypercube_contains_the_data(gprv_embedding):
    x, u, _ = sample_paper_box(1_000, seed=5)
    bounds = gprv_embedding.hypercube(x, u)
    gamma = gprv_embedding.gamma(x, u)
    assert np.all(gamma >= bounds.lower) and np.all(gamma <= bounds.upper)
    assert bounds.rows()[0]["entry"] == "A[6,0]"


def test_ftc_route_refuses_systems_with_f0_nonzero(gprv_system):
    with pytest.raises(ValueError, match="f\\(0, 0, 0\\) = 0"):
        gprv_system.embedding("ftc")


def test_unknown_route_is_rejected(gprv_system):
    with pytest.raises(ValueError, match="for system 'gprv'; allowed: \\('physical', 'gravity-attitude', 'ftc'\\)"):
        gprv_system.embedding("lft")


def test_gravity_attitude_factorization_is_exact(gprv_system):
    """A x + B_u u + B_w w = f to 1e-12 on 1e5 points of the paper's box (wind included), and gravity leaves r."""
    x, u, w = sample_paper_box(100_000, seed=2)
    embedding = gprv_system.embedding("gravity-attitude", wind=True)
    backward, pointwise = _residual_ratio(embedding, x, u, w)
    assert backward.max() < 1e-12
    assert np.median(pointwise) < 1e-13
    physical, alternative = gprv_system.embedding("physical"), gprv_system.embedding("gravity-attitude")
    assert alternative.n_theta == physical.n_theta == 69
    moved = sorted(set(alternative.names) ^ set(physical.names))
    assert moved == ["A[6,2]", "A[6,4]", "A[7,2]", "A[7,3]"]  # u̇, v̇ leave r_z for θ, φ; ẇ keeps it
    A = embedding.A(x[:5], u[:5])
    g_z = 3.986004418e14 * x[:5, 2] / np.linalg.norm(x[:5, :3], axis=1) ** 3
    np.testing.assert_allclose(A[:, 6, 4], -g_z * np.sinc(x[:5, 4] / np.pi), rtol=1e-13)  # −g_z sinc θ
    np.testing.assert_allclose(A[:, 7, 3], g_z * np.cos(x[:5, 4]) * np.sinc(x[:5, 3] / np.pi), rtol=1e-13)


def test_trim_point_is_an_equilibrium_of_the_embedding(gprv_system, gprv_embedding):
    trim = gprv.trim(gprv_system, 2500.0)
    xdot = gprv_embedding.derivative(trim.x, trim.u)
    assert np.max(np.abs(xdot[6:12])) < 1e-8


def test_kernels_of_the_same_expression_objects_are_keyed_once_as_printing_them_keys_them(monkeypatch):
    """Every model loaded builds an embedding of the same expression objects: its kernel key is not printed again
    (srepr costs ~0.05 s an embedding) and is the key printing them gives; new expression objects are printed."""
    from lpvkit.embedding import codegen

    first = gprv.system().embedding()
    path = first._kernels.path
    with monkeypatch.context() as patched:
        patched.setattr(codegen.sp, "srepr", lambda expression: pytest.fail("the kernel key was printed again"))
        assert gprv.system().embedding()._kernels.path == path
    x, u, w = first.system.symbols
    groups = {"schedule": [e for _, e in first._scheduled], "wind": [e for _, e in first._wind_scheduled]}
    auxiliaries = first.system.symbolic.auxiliaries
    key = repr((codegen.CODEGEN_VERSION, f"{first.system.kernel_tag}_{first.route}", [s.name for s in (*x, *u, *w)],
                [(a.symbol.name, sp.srepr(a.expression)) for a in auxiliaries],
                {g: [sp.srepr(e) for e in exprs] for g, exprs in groups.items()}))
    assert path.name == f"{first.system.kernel_tag}_{first.route}_{codegen.hashlib.sha256(key.encode()).hexdigest()[:20]}.py"

    symbols = (sp.symbols("x0:2"), sp.symbols("u0:1"), ())
    kernels_expression = 2 * symbols[0][0]
    kernels = [codegen.compile_kernels("keytest", symbols, (), {"g": [e]}) for e in (kernels_expression, 2.0 * symbols[0][0])]
    assert kernels[0].path != kernels[1].path  # distinct expressions, distinct kernels
    printed = []
    with monkeypatch.context() as patched:  # the same expressions, built anew: printed again, the same kernels
        srepr = sp.srepr
        patched.setattr(codegen.sp, "srepr", lambda expression: printed.append(expression) or srepr(expression))
        sp.core.cache.clear_cache()  # else sympy hands back the cached object
        anew = 2 * sp.Symbol("x0")
        assert anew is not kernels_expression and anew == kernels_expression
        again = codegen.compile_kernels("keytest", symbols, (), {"g": [anew]})
    assert again.path == kernels[0].path and printed == [anew]

"""Tests of lpvkit.reduction: normalizers, PCA reducer, affine reduced model, model files."""

from __future__ import annotations

import sys
import types
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pytest
import scipy.io
from sklearn.decomposition import PCA

from lpvkit.reduction import (
    AffineLPV,
    ModelFormatError,
    Normalizer,
    PCAReducer,
    SchedulingMap,
    from_pca,
    load_model,
    refit_least_squares,
    save_model,
)
from lpvkit.reduction.model_io import FORMAT_VERSION, MODEL_MAT, MODEL_NPZ

SOLVERS = ("qr", "svd", "gram")


@dataclass(frozen=True)
class FakeSystem:
    """Stands in for lpvkit.systems' system object: a name and an embedding factory."""

    name: str = "fake3"

    def embedding(self, route: str = "factorization") -> FakeEmbedding:
        """Return the fake embedding (one route only, as the real API takes route=)."""
        assert route == "factorization"
        return FakeEmbedding(self)


class FakeEmbedding:
    """A 3-state, 1-input embedding whose 6 varying entries span exactly 3 functions: rank 3.

    Γ = [-9.81 cos x0, -0.3 x1², sin x2, 2 cos x0 - 3 x1², 1 + 0.5 cos x0, sin x2 - 0.2 x1² + 4 u²];
    the last entry brings u² in, so the rank is 4 when u varies and 3 when it does not.
    """

    names = ("A[1,0]", "A[1,1]", "A[2,0]", "A[1,2]", "B[1,0]", "B[2,0]")
    entries = (("A", 1, 0), ("A", 1, 1), ("A", 2, 0), ("A", 1, 2), ("B", 1, 0), ("B", 2, 0))
    n_x, n_u, n_theta = 3, 1, 6
    route = "factorization"

    def __init__(self, system: FakeSystem | None = None) -> None:
        """Keep the owning system (for its name)."""
        self.system = system or FakeSystem()

    def constant_part(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (A0, Bu0, Bw0) with zeros at the scheduling positions (no disturbance input)."""
        A0 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -0.5]])
        B0 = np.array([[0.7], [0.0], [0.0]])
        return A0, B0, np.zeros((3, 0))

    def gamma(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
        """Return Γ (N, 6)."""
        c0, s2, q1, uu = np.cos(x[:, 0]), np.sin(x[:, 2]), x[:, 1] ** 2, u[:, 0] ** 2
        return np.column_stack([-9.81 * c0, -0.3 * q1, s2, 2 * c0 - 3 * q1, 1 + 0.5 * c0, s2 - 0.2 * q1 + 4 * uu])

    def matrices(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | None = None):
        """Return (A (N,3,3), Bu (N,3,1), None)."""
        A0, B0, _ = self.constant_part()
        M = np.broadcast_to(np.hstack([A0, B0]), (x.shape[0], 3, 4)).copy()
        rows = [r for _, r, _ in self.entries]
        cols = [c + (3 if m == "B" else 0) for m, _, c in self.entries]
        M[:, rows, cols] = self.gamma(x, u, w)
        return M[:, :, :3], M[:, :, 3:], None


def fake_points(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random states and inputs for the fake embedding."""
    return rng.uniform(-1.5, 1.5, (n, 3)), rng.uniform(0.0, 1.0, (n, 1))


def rel_col_error(estimate: np.ndarray, reference: np.ndarray) -> float:
    """max_j max_k |estimate - reference| / max_k |reference_j|: per-column relative error."""
    return float(np.max(np.max(np.abs(estimate - reference), axis=0) / np.max(np.abs(reference), axis=0)))


def model_derivative(emb, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The full embedding's A(x,u) x + B_u(x,u) u."""
    A, B, _ = emb.matrices(x, u)
    return np.einsum("nij,nj->ni", A, x) + np.einsum("nij,nj->ni", B, u)


@pytest.fixture(scope="module")
def spread_pi() -> np.ndarray:
    """Π (20000 × 12) with distinct singular values 1 … 1e-2 in random directions, offsets and scales."""
    rng = np.random.default_rng(1)
    Q, _ = np.linalg.qr(rng.standard_normal((12, 12)))
    latent = rng.standard_normal((20000, 12)) * np.logspace(0, -2, 12)
    return (latent @ Q.T) * rng.uniform(0.1, 10.0, 12) + rng.uniform(-5.0, 5.0, 12)


# --- normalizers -------------------------------------------------------------------------------


def test_normalizer_std_against_numpy(spread_pi: np.ndarray) -> None:
    """kind="std": centre = mean, scale = 1/sample std (ddof=1); exact round trip (rtol 1e-13)."""
    norm = Normalizer("std").fit(spread_pi)
    np.testing.assert_allclose(norm.center_, spread_pi.mean(axis=0), rtol=1e-13)
    np.testing.assert_allclose(norm.scale_, 1.0 / np.std(spread_pi, axis=0, ddof=1), rtol=1e-13)
    Z = norm.transform(spread_pi)
    np.testing.assert_allclose(Z.std(axis=0, ddof=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(norm.inverse_transform(Z), spread_pi, rtol=1e-13, atol=1e-12)


def test_normalizer_minmax_against_numpy(spread_pi: np.ndarray) -> None:
    """kind="minmax": centre = mean, scale = 1/(max-min); normalized data lies in [-1, 1] (rtol 1e-13)."""
    norm = Normalizer("minmax").fit(spread_pi)
    np.testing.assert_allclose(norm.center_, spread_pi.mean(axis=0), rtol=1e-13)
    np.testing.assert_allclose(norm.scale_, 1.0 / np.ptp(spread_pi, axis=0), rtol=1e-13)
    Z = norm.fit_transform(spread_pi)
    assert np.all(np.abs(Z) <= 1.0)
    np.testing.assert_allclose(np.ptp(Z, axis=0), 1.0, rtol=1e-13)


def test_normalizer_constant_column_names_entry() -> None:
    """A constant entry is an error naming it (it belongs to A_0), not a division by zero."""
    Pi = np.column_stack([np.linspace(0, 1, 50), np.full(50, 3.0), np.linspace(1, 2, 50)])
    with pytest.raises(ValueError, match=r"constant part A_0.*A\[2,2\]") as info:
        Normalizer("std").fit(Pi, names=["A[0,1]", "A[2,2]", "B[0,0]"])
    assert "A[0,1]" not in str(info.value) and "B[0,0]" not in str(info.value)
    with pytest.raises(ValueError, match=r"column 1"):
        Normalizer("minmax").fit(Pi)


def test_normalizer_rejects_bad_kind_and_nonfinite() -> None:
    """Unknown kind names the allowed values; nan/inf entries are named."""
    Pi = np.column_stack([np.linspace(0, 1, 5), [0.0, 1.0, np.inf, 2.0, 3.0]])
    bad = Normalizer("zscore")  # stored unchanged (scikit-learn convention), refused by fit
    assert bad.kind == "zscore"
    with pytest.raises(ValueError, match=r"'zscore' \(parameter kind\); allowed: 'std', 'minmax'"):
        bad.fit(Pi)
    with pytest.raises(ValueError, match=r"non-finite.*B\[9,1\]"):
        Normalizer().fit(Pi, names=["A[6,7]", "B[9,1]"])


# --- PCA against scikit-learn ----------------------------------------------------------------


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("normalization", ["minmax", "std"])
def test_pca_matches_sklearn(spread_pi: np.ndarray, solver: str, normalization: str) -> None:
    """Singular values, variance ratios and components (up to sign) match sklearn PCA(full) to 1e-8 relative."""
    ours = PCAReducer(12, normalization=normalization, solver=solver).fit(spread_pi)
    Z = ours.normalizer_.transform(spread_pi)
    ref = PCA(svd_solver="full").fit(Z)
    np.testing.assert_allclose(ours.singular_values_, ref.singular_values_, rtol=1e-8)
    np.testing.assert_allclose(ours.explained_variance_ratio_, ref.explained_variance_ratio_, rtol=1e-8)
    signs = np.sign(np.sum(ours.components_ * ref.components_.T, axis=0))
    np.testing.assert_allclose(ours.components_, ref.components_.T * signs, rtol=0, atol=1e-8)
    assert ours.numerical_rank_ == 12
    np.testing.assert_allclose(ours.transform(spread_pi), ref.transform(Z) * signs, rtol=0, atol=1e-8 * ref.singular_values_[0])


def test_solvers_agree_with_each_other(spread_pi: np.ndarray) -> None:
    """gram, svd and qr give the same spectrum and components (same signs: largest entry positive), to 1e-8."""
    fits = {s: PCAReducer(5, solver=s).fit(spread_pi) for s in SOLVERS}
    for s in ("svd", "gram"):
        np.testing.assert_allclose(fits[s].singular_values_, fits["qr"].singular_values_, rtol=1e-8)
        np.testing.assert_allclose(fits[s].components_, fits["qr"].components_, rtol=0, atol=1e-8)
    pivot = np.abs(fits["qr"].components_).argmax(axis=0)
    assert np.all(fits["qr"].components_[pivot, np.arange(5)] > 0)


def test_numerical_rank_on_exact_low_rank() -> None:
    """Rank 7 of 20 (σ from 1 to 1e-6 plus exact dependencies): qr and svd count 7; gram refuses "rank"."""
    rng = np.random.default_rng(2)
    latent = rng.standard_normal((5000, 7)) * np.logspace(0, -6, 7)
    Pi = latent @ rng.standard_normal((7, 20)) + rng.uniform(-1, 1, 20)
    for solver in ("qr", "svd"):
        red = PCAReducer("rank", solver=solver).fit(Pi)
        assert red.numerical_rank_ == 7 and red.n_components_ == 7 and red.components_.shape == (20, 7)
        assert red.singular_values_.shape == (20,) and np.all(np.diff(red.singular_values_) <= 0)
    with pytest.raises(ValueError, match="gram"):
        PCAReducer("rank", solver="gram").fit(Pi)
    with pytest.raises(ValueError, match="allowed values are 'qr', 'svd', 'gram'"):
        PCAReducer(3, solver="lu").fit(Pi)
    with pytest.raises(ValueError, match="n_components"):
        PCAReducer(21).fit(Pi)


def test_fewer_samples_than_entries() -> None:
    """N < n_Π: the spectrum is padded with zeros, rank ≤ N - 1, and the qr and svd routes agree (1e-10)."""
    rng = np.random.default_rng(3)
    Pi = rng.standard_normal((6, 10))
    a, b = (PCAReducer("rank", solver=s).fit(Pi) for s in ("qr", "svd"))
    assert a.singular_values_.shape == (10,) and a.numerical_rank_ == 5 == b.numerical_rank_
    np.testing.assert_allclose(a.singular_values_, b.singular_values_, rtol=1e-10, atol=1e-12)


# --- reduced model on the fake embedding ------------------------------------------------------


@pytest.fixture(scope="module")
def fake_fit() -> tuple[FakeEmbedding, PCAReducer, np.ndarray, np.ndarray, np.ndarray]:
    """PCA of the fake embedding's Γ on 4000 random points, n = numerical rank."""
    emb = FakeSystem().embedding()
    x, u = fake_points(np.random.default_rng(4), 4000)
    Gamma = emb.gamma(x, u)
    return emb, PCAReducer("rank").fit(Gamma, names=emb.names), x, u, Gamma


def test_rank_model_reproduces_gamma_and_derivative(fake_fit) -> None:
    """n = numerical rank (4) reproduces Γ, the matrices and A x + B u on held-out points to 1e-8 relative."""
    emb, red, _, _, _ = fake_fit
    assert red.numerical_rank_ == 4
    model = from_pca(emb, red)
    assert (model.n_x, model.n_u, model.n_theta_hat) == (3, 1, 4) and model.M.shape == (4, 3, 4)
    x, u = fake_points(np.random.default_rng(5), 3000)
    Gamma = emb.gamma(x, u)
    theta = model.schedule(x, u)
    np.testing.assert_allclose(theta, red.transform(Gamma), rtol=0, atol=1e-12)
    assert rel_col_error(model.gamma_hat(theta), Gamma) < 1e-8
    assert rel_col_error(red.inverse_transform(theta), Gamma) < 1e-8
    A, B = model.matrices(theta)
    A_ref, B_ref, _ = emb.matrices(x, u)
    assert np.max(np.abs(A - A_ref)) < 1e-8 * np.max(np.abs(A_ref))
    assert np.max(np.abs(B - B_ref)) < 1e-8 * np.max(np.abs(B_ref))
    f_ref = model_derivative(emb, x, u)
    assert rel_col_error(model.derivative(x, u), f_ref) < 1e-8
    np.testing.assert_array_equal(model.derivative(x, u, theta_hat=theta), model.derivative(x, u))


def test_single_sample_calls(fake_fit) -> None:
    """1-D x, u, θ̂ (one sample) give 1-D/2-D results equal to the batched rows."""
    emb, red, x, u, _ = fake_fit
    model = from_pca(emb, red)
    theta = model.schedule(x[:3], u[:3])
    np.testing.assert_allclose(model.schedule(x[1], u[1]), theta[1], rtol=1e-14)
    np.testing.assert_allclose(model.derivative(x[1], u[1]), model.derivative(x[:3], u[:3])[1], rtol=1e-14)
    A, B = model.matrices(theta[1])
    assert A.shape == (3, 3) and B.shape == (3, 1)
    assert model.gamma_hat(theta[1]).shape == (6,)
    with pytest.raises(ValueError, match="x must be"):
        model.derivative(x[:3, :2], u[:3])


def test_model_keeps_constant_part(fake_fit) -> None:
    """Entries outside Γ are A_0/B_0 in M̂_0 and zero in every M̂_i."""
    emb, red, _, _, _ = fake_fit
    model = from_pca(emb, red)
    A0, B0, _ = emb.constant_part()
    mask = np.ones(model.M0.shape, bool)
    mask[model._rows, model._cols] = False
    np.testing.assert_array_equal(model.M0[mask], np.hstack([A0, B0])[mask])
    assert np.all(model.M[:, mask] == 0)
    np.testing.assert_allclose(model.M0[model._rows, model._cols], red.normalizer_.center_, rtol=1e-15)


def test_from_pca_rejects_other_layout(fake_fit) -> None:
    """A reducer fitted on entries with other names is refused."""
    emb, _, _, _, Gamma = fake_fit
    red = PCAReducer(2).fit(Gamma, names=[f"X{j}" for j in range(6)])
    with pytest.raises(ValueError, match="other names"):
        from_pca(emb, red)


def _sq_residual(estimate: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per-column sum of squared errors."""
    return np.sum((estimate - reference) ** 2, axis=0)


@pytest.mark.parametrize("normalization", ["minmax", "std"])
@pytest.mark.parametrize("n", [1, 2, 3])
def test_least_squares_refit_never_worse(fake_fit, normalization: str, n: int) -> None:
    """pca-ls (Γ target): un-normalized training residual ≤ PCA's per entry (rtol 1e-12), same map.

    On PCA's own training data it equals PCA (the projection is already the LS optimum, rtol 1e-9);
    re-fitted on more data than a 200-sample PCA fit saw, it is strictly better in total.
    """
    emb, _, x, u, Gamma = fake_fit
    model = from_pca(emb, PCAReducer(n, normalization=normalization).fit(Gamma, names=emb.names))
    theta = model.schedule(x, u)
    ls = refit_least_squares(model, Gamma, theta)
    assert ls.method == "pca-ls" and ls.scheduling_map is model.scheduling_map
    res_pca, res_ls = _sq_residual(model.gamma_hat(theta), Gamma), _sq_residual(ls.gamma_hat(theta), Gamma)
    assert np.all(res_ls <= res_pca * (1 + 1e-12))
    np.testing.assert_allclose(res_ls, res_pca, rtol=1e-9)
    small = from_pca(emb, PCAReducer(n, normalization=normalization).fit(Gamma[:200], names=emb.names))
    theta = small.schedule(x, u)
    ls = refit_least_squares(small, Gamma, theta)
    res_pca, res_ls = _sq_residual(small.gamma_hat(theta), Gamma), _sq_residual(ls.gamma_hat(theta), Gamma)
    assert np.all(res_ls <= res_pca * (1 + 1e-12)) and res_ls.sum() < res_pca.sum()


@pytest.mark.parametrize("n", [1, 2, 3])
def test_least_squares_derivative_target(fake_fit, n: int) -> None:
    """pca-ls (ẋ target): training ẋ residual ≤ PCA's per state (rtol 1e-12) and smaller in total."""
    emb, _, x, u, Gamma = fake_fit
    model = from_pca(emb, PCAReducer(n).fit(Gamma, names=emb.names))
    theta = model.schedule(x, u)
    ls = refit_least_squares(model, Gamma, theta, target="derivative", x=x, u=u, block_rows=1000)
    f_ref = model_derivative(emb, x, u)
    res_pca = _sq_residual(model.derivative(x, u, theta_hat=theta), f_ref)
    res_ls = _sq_residual(ls.derivative(x, u, theta_hat=theta), f_ref)
    assert np.all(res_ls <= res_pca * (1 + 1e-12)) and res_ls.sum() < res_pca.sum()
    with pytest.raises(ValueError, match="needs the states"):
        refit_least_squares(model, Gamma, theta, target="derivative")
    with pytest.raises(ValueError, match="'gamma'"):
        refit_least_squares(model, Gamma, theta, target="xdot")


@pytest.mark.parametrize("n", [1, 3])
def test_least_squares_sample_weights_count_as_copies_and_match_a_dense_weighted_solve(fake_fit, n: int) -> None:
    """sample_weight w: the same model as each row repeated w times (integer w; 1e-9 relative), and per state row the
    minimizer of Σ w_s (ẋ − ẋ̂)² found by a dense NumPy lstsq of √w-scaled rows (1e-9 relative); zero weights drop rows."""
    emb, _, x, u, Gamma = fake_fit
    model = from_pca(emb, PCAReducer(n).fit(Gamma[:200], names=emb.names))
    theta = model.schedule(x, u)
    weight = np.random.default_rng(3).integers(0, 4, x.shape[0])
    weighted = refit_least_squares(model, Gamma, theta, target="derivative", x=x, u=u, sample_weight=weight, block_rows=700)
    copies = np.repeat(np.arange(x.shape[0]), weight)
    repeated = refit_least_squares(model, Gamma[copies], theta[copies], target="derivative", x=x[copies], u=u[copies])
    np.testing.assert_allclose(weighted.derivative(x, u, theta_hat=theta), repeated.derivative(x, u, theta_hat=theta), rtol=1e-9, atol=1e-9)
    # independent: every state row's coefficients of [x; u] ⊗ [1, θ̂] by a dense lstsq on the √w-scaled rows
    xu, f_ref = np.hstack([x, u]), model_derivative(emb, x, u)
    rows, cols = model.layout.rows, model.layout.cols
    root = np.sqrt(weight)[:, None]
    fitted = weighted.derivative(x, u, theta_hat=theta)
    for i in np.unique(rows):
        sel = np.flatnonzero(rows == i)
        design = (xu[:, cols[sel], None] * np.hstack([np.ones((len(x), 1)), theta])[:, None, :]).reshape(len(x), -1)
        fixed = f_ref[:, i] - (model.layout.expand(Gamma)[:, sel] * xu[:, cols[sel]]).sum(axis=1)  # ẋ_i's constant part
        coef, *_ = np.linalg.lstsq(design * root, (f_ref[:, i] - fixed) * root[:, 0], rcond=None)
        np.testing.assert_allclose(fitted[:, i], fixed + design @ coef, rtol=1e-9, atol=1e-9 * np.abs(f_ref[:, i]).max())
    with pytest.raises(ValueError, match="one per sample"):
        refit_least_squares(model, Gamma, theta, target="derivative", x=x, u=u, sample_weight=-weight)
    with pytest.raises(ValueError, match="derivative"):
        refit_least_squares(model, Gamma, theta, sample_weight=weight)


def test_least_squares_derivative_exact_at_rank(fake_fit) -> None:
    """At n = numerical rank the ẋ-target refit stays exact: ẋ reproduced on held-out points to 1e-8 relative."""
    emb, red, x, u, Gamma = fake_fit
    model = from_pca(emb, red)
    ls = refit_least_squares(model, Gamma, model.schedule(x, u), target="derivative", x=x, u=u)
    xv, uv = fake_points(np.random.default_rng(9), 1000)
    assert rel_col_error(ls.derivative(xv, uv), model_derivative(emb, xv, uv)) < 1e-8


# --- model files ------------------------------------------------------------------------------


def _fake_systems_module(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make `from lpvkit.systems import get_system` resolve to the fake system, whatever state the real one is in."""
    module = types.ModuleType("lpvkit.systems")
    module.get_system = lambda name: FakeSystem(name)
    monkeypatch.setitem(sys.modules, "lpvkit.systems", module)


def test_save_load_round_trip(fake_fit, tmp_path, monkeypatch) -> None:
    """Saved then loaded (embedding rebuilt by system name): identical matrices, layout, schedule, extra; MATLAB file too."""
    emb, red, _, _, _ = fake_fit
    pca_model = from_pca(emb, red)
    x, u = fake_points(np.random.default_rng(6), 500)
    model = refit_least_squares(pca_model, emb.gamma(x, u), pca_model.schedule(x, u))
    box = {"lo": np.array([-1.0, -2.0, -3.0, -4.0]), "hi": np.array([1.0, 2.0, 3.0, 4.0])}
    path = save_model(model, tmp_path / "pca" / "minmax" / "n4", extra={"box": box, "note": "fake", "n": 4})
    assert sorted(p.name for p in path.parent.iterdir()) == [MODEL_MAT, MODEL_NPZ]
    _fake_systems_module(monkeypatch)
    loaded = load_model(path.parent)
    assert isinstance(loaded, AffineLPV) and loaded.method == "pca-ls"
    np.testing.assert_array_equal(loaded.M0, model.M0)
    np.testing.assert_array_equal(loaded.M, model.M)
    assert loaded.names == model.names and loaded.entries == model.entries
    assert (loaded.system_name, loaded.embedding_route) == ("fake3", "factorization")
    x, u = fake_points(np.random.default_rng(7), 200)
    np.testing.assert_array_equal(loaded.schedule(x, u), model.schedule(x, u))
    np.testing.assert_array_equal(loaded.derivative(x, u), model.derivative(x, u))
    np.testing.assert_array_equal(loaded.extra["box"]["hi"], box["hi"])
    assert loaded.extra["note"] == "fake" and loaded.extra["n"] == 4
    mat = scipy.io.loadmat(path.parent / MODEL_MAT)
    np.testing.assert_array_equal(mat["A_i"][:, :, 2], model.M[2, :, :3])
    np.testing.assert_array_equal(mat["B_i"][:, :, 0], model.M[0, :, 3:])
    np.testing.assert_array_equal(mat["A0"], model.M0[:, :3])
    assert [str(c[0]) for c in mat["names"][:, 0]] == list(model.names)
    r, c = mat["entry_index"][0].astype(int) - 1
    assert (r, c) == (1, 0)


def test_load_rejects_other_format_version(fake_fit, tmp_path) -> None:
    """A folder written with another format version fails with a message saying to rerun the cell."""
    emb, red, _, _, _ = fake_fit
    folder = save_model(from_pca(emb, red), tmp_path / "cell").parent
    with np.load(folder / MODEL_NPZ) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["format_version"] = np.int64(FORMAT_VERSION + 1)
    np.savez(folder / MODEL_NPZ, **arrays)
    with pytest.raises(ModelFormatError, match=rf"version {FORMAT_VERSION + 1}.*rerun the cell"):
        load_model(folder, embedding=emb)
    del arrays["format_version"]
    np.savez(folder / MODEL_NPZ, **arrays)
    with pytest.raises(ModelFormatError, match="rerun"):
        load_model(folder, embedding=emb)
    with pytest.raises(FileNotFoundError, match="model.npz"):
        load_model(tmp_path / "missing")


def test_load_rejects_changed_gamma_layout(fake_fit, tmp_path) -> None:
    """If the rebuilt embedding's Γ names differ from the saved ones, loading says to rerun."""
    emb, red, _, _, _ = fake_fit
    folder = save_model(from_pca(emb, red), tmp_path / "cell").parent
    other = FakeEmbedding()
    other.names = tuple(reversed(emb.names))
    with pytest.raises(ModelFormatError, match="rerun"):
        load_model(folder, embedding=other)


class AffineInputMap(SchedulingMap, kind="test-affine-input"):
    """θ̂ = [x u] W + b: a stand-in for a learned (DNN) map that needs no embedding."""

    def __init__(self, W: np.ndarray, b: np.ndarray) -> None:
        """Keep the weights."""
        self.W, self.b = np.asarray(W, float), np.asarray(b, float)

    @property
    def n_theta_hat(self) -> int:
        """Output width."""
        return self.W.shape[1]

    def __call__(self, x, u, w=None) -> np.ndarray:
        """Affine in the inputs."""
        return np.hstack([x, u]) @ self.W + self.b

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Weights as arrays."""
        return {"W": self.W, "b": self.b}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], embedding=None) -> AffineInputMap:
        """Rebuild."""
        return cls(arrays["W"], arrays["b"])


def test_pluggable_scheduling_map_round_trip(fake_fit, tmp_path) -> None:
    """A registered non-PCA map saves and loads without any embedding and schedules identically."""
    emb, red, _, _, _ = fake_fit
    pca_model = from_pca(emb, red)
    rng = np.random.default_rng(8)
    smap = AffineInputMap(rng.standard_normal((4, 4)), rng.standard_normal(4))
    model = AffineLPV(pca_model.M0, pca_model.M, emb.names, emb.entries, smap, method="dnn")
    loaded = load_model(save_model(model, tmp_path / "dnn").parent)
    assert isinstance(loaded.scheduling_map, AffineInputMap) and loaded.system_name is None
    x, u = fake_points(rng, 50)
    np.testing.assert_array_equal(loaded.derivative(x, u), model.derivative(x, u))


# --- the real GPRV embedding (skipped until lpvkit.systems provides it) ----------------------------


@pytest.fixture(scope="module")
def gprv():
    """The GPRV embedding, or a skip while lpvkit.systems does not provide it yet."""
    try:
        from lpvkit.systems import get_system

        return get_system("gprv").embedding()
    except Exception as exc:  # noqa: BLE001 - any failure to build it means "not available yet"
        pytest.skip(f"GPRV embedding not available: {type(exc).__name__}: {exc}")


def gprv_points(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random (x, u) near a trim: ±2 km around (0, 0, R_E + 3 km), |φ|,|θ| < 20°, any ψ, realistic v, ω, δ."""
    lo = np.array([-2e3, -2e3, 6371e3 + 1e3, -0.35, -0.35, -np.pi, 10.0, -3.0, 2.0, -0.1, -0.1, -0.1])
    hi = np.array([2e3, 2e3, 6371e3 + 5e3, 0.35, 0.35, np.pi, 25.0, 3.0, 7.0, 0.1, 0.1, 0.1])
    return rng.uniform(lo, hi, (n, 12)), rng.uniform(0.0, 1.0, (n, 2))


@pytest.fixture(scope="module")
def gprv_fit(gprv):
    """PCA (min-max, n = numerical rank) of GPRV Γ on 20000 random points near the trim."""
    x, u = gprv_points(np.random.default_rng(10), 20000)
    Gamma = gprv.gamma(x, u)
    return PCAReducer("rank", normalization="minmax").fit(Gamma, names=gprv.names), x, u, Gamma


def test_gprv_rank_model_is_exact(gprv, gprv_fit) -> None:
    """GPRV: n = numerical rank (qr and svd agree) reproduces Γ and A x + B u on separate points to 1e-8 relative."""
    red, _, _, Gamma = gprv_fit
    assert 1 <= red.numerical_rank_ < len(gprv.names)
    assert PCAReducer("rank", solver="svd").fit(Gamma).numerical_rank_ == red.numerical_rank_
    model = from_pca(gprv, red)
    xv, uv = gprv_points(np.random.default_rng(11), 5000)
    assert rel_col_error(model.gamma_hat(model.schedule(xv, uv)), gprv.gamma(xv, uv)) < 1e-8
    assert rel_col_error(model.derivative(xv, uv), model_derivative(gprv, xv, uv)) < 1e-8


def test_gprv_save_load_and_derivative_refit(gprv, gprv_fit, tmp_path) -> None:
    """GPRV, n = 5: the model file reloads through get_system('gprv') with an identical schedule; pca-ls (ẋ) lowers the ẋ residual."""
    _, x, u, Gamma = gprv_fit
    model = from_pca(gprv, PCAReducer(5).fit(Gamma, names=gprv.names))
    assert (model.system_name, model.embedding_route) == (gprv.system.name, gprv.route)
    loaded = load_model(save_model(model, tmp_path / "pca" / "minmax" / "n5").parent)
    xv, uv = gprv_points(np.random.default_rng(12), 500)
    np.testing.assert_array_equal(loaded.schedule(xv, uv), model.schedule(xv, uv))
    np.testing.assert_array_equal(loaded.M, model.M)
    xs, us, Gs = x[:5000], u[:5000], Gamma[:5000]
    theta = model.schedule(xs, us)
    ls = refit_least_squares(model, Gs, theta, target="derivative", x=xs, u=us)
    f_ref = model_derivative(gprv, xs, us)
    res_pca = _sq_residual(model.derivative(xs, us, theta_hat=theta), f_ref)
    res_ls = _sq_residual(ls.derivative(xs, us, theta_hat=theta), f_ref)
    assert np.all(res_ls <= res_pca * (1 + 1e-12)) and res_ls.sum() < res_pca.sum()

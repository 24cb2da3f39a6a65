"""The dynamics-aware PCA reductions: ẋ weights, the ẋ-weighted PCA, its trim-preserving variant and its LS re-fit."""

from __future__ import annotations

import numpy as np
import pytest

from lpvkit.cells import map_name
from lpvkit.reduction.lpv_model import derivative_from_gamma
from lpvkit.reduction.normalization import FixedNormalizer
from lpvkit.reduction.pca import PCAReducer
from lpvkit.reduction.pca_methods import fit_cell
from lpvkit.reduction.xdot_weighting import row_scales, xdot_weights

ENTRIES = [("A", 0, 0), ("A", 0, 1), ("A", 0, 2)]  # three entries of one ẋ row, multiplying x_0, x_1, x_2


def hand_built(n: int = 4000, seed: int = 0):
    """Γ where the paper's normalization hides the entry that matters for ẋ.

    Γ_0 varies little (std 0.01) but multiplies x_0 ~ 1000; Γ_1 ≈ Γ_2 vary a lot (std 1, correlated) and
    multiply x_1, x_2 ~ 1. After the std normalization every entry has unit variance and the correlated
    pair is PCA's first component (σ² ≈ 2 against 1), so one component drops Γ_0: a ẋ error of ≈ 1000·0.01 = 10.
    The ẋ weights make Γ_0 the first component (weighted variance ≈ 100 against ≈ 2); dropping the pair
    then errs ≈ (x_1 + x_2)·std(z) ≈ 2.
    """
    rng = np.random.default_rng(seed)
    z = rng.standard_normal(n)
    gamma = np.column_stack([0.01 * rng.standard_normal(n), z + 0.05 * rng.standard_normal(n), z + 0.05 * rng.standard_normal(n)])
    x = np.column_stack([1000.0 * (1 + 0.1 * rng.standard_normal(n)), 1 + 0.1 * rng.standard_normal(n), 1 + 0.1 * rng.standard_normal(n)])
    return gamma, x, np.zeros((n, 0))


def xdot_error(gamma_hat, gamma, x, u) -> float:
    """RMS of the ẋ_0 error that the Γ error causes (the constant part cancels)."""
    constant = np.zeros((x.shape[1], x.shape[1] + u.shape[1]))
    diff = derivative_from_gamma(ENTRIES, gamma_hat, x, u, constant) - derivative_from_gamma(ENTRIES, gamma, x, u, constant)
    return float(np.sqrt(np.mean(diff[:, 0] ** 2)))  # rows 1, 2 hold no entry


def test_xdot_weights_are_signal_rms_over_row_scale() -> None:
    """w_j = RMS(x_{c_j}) / d_{i_j}, checked entry by entry; d_i is std or max |ẋ_i|, and 1 for a constant row."""
    gamma, x, u = hand_built(200)
    xdot = derivative_from_gamma(ENTRIES, gamma, x, u, np.zeros((3, 3)))
    for kind, size in (("std", np.std(xdot[:, 0], ddof=1)), ("minmax", np.abs(xdot[:, 0]).max())):
        weights = xdot_weights(ENTRIES, x, u, xdot, kind)
        want = [np.sqrt(np.mean(x[:, j] ** 2)) / size for j in range(3)]
        np.testing.assert_allclose(weights, want, rtol=1e-13)
        np.testing.assert_array_equal(row_scales(xdot, kind)[1:], [1.0, 1.0])  # rows 1, 2 have no entries: ẋ = 0
    with pytest.raises(ValueError, match="multiply a signal that is 0 on every row"):
        xdot_weights(ENTRIES, np.column_stack([x[:, :2], np.zeros(200)]), u, xdot, "std")


def test_xdot_weighting_provably_matters_on_a_hand_built_gamma() -> None:
    """One component: the paper's PCA keeps the correlated pair and errs ≈ 10 in ẋ; the ẋ-weighted PCA keeps Γ_0 and errs ≈ 2."""
    gamma, x, u = hand_built()
    xdot = derivative_from_gamma(ENTRIES, gamma, x, u, np.zeros((3, 3)))
    paper = PCAReducer(1, "std").fit(gamma)
    weighted = PCAReducer(1, "std", normalizer=FixedNormalizer(xdot_weights(ENTRIES, x, u, xdot, "std"))).fit(gamma)
    paper_error = xdot_error(paper.inverse_transform(paper.transform(gamma)), gamma, x, u)
    weighted_error = xdot_error(weighted.inverse_transform(weighted.transform(gamma)), gamma, x, u)
    assert paper_error == pytest.approx(10.0, rel=0.05)  # 1000 · std(Γ_0)
    assert weighted_error == pytest.approx(2.0, rel=0.05)  # the dropped pair: (x_1 + x_2)·std(z) ≈ 2
    assert weighted_error < 0.25 * paper_error
    assert abs(weighted.components_[0, 0]) > 0.99 and abs(paper.components_[0, 0]) < 0.05


@pytest.mark.parametrize("normalization", ["std", "minmax", "none"])
def test_trim_preserving_pca_reproduces_f_at_the_trim(gprv_table, normalization: str) -> None:
    """pca-xdot-trim: θ̂ = 0 and f̂(x*, u*) = f(x*, u*) to 1e-10 at the 5.5 km trim; pca-xdot (mean-centred) is not at rest."""
    system, embedding, table = gprv_table
    x0, u0 = next(iter(system.trim_points(system).values()))
    trim_model, _ = fit_cell("pca-xdot-trim", system, table, 3, normalization)
    np.testing.assert_array_equal(trim_model.schedule(x0, u0), np.zeros(3))
    exact = system.f(x0, u0)
    assert np.abs(trim_model.derivative(x0, u0) - exact).max() <= 1e-10
    mean_model, _ = fit_cell("pca-xdot", system, table, 3, normalization)
    assert np.abs(mean_model.derivative(x0, u0) - exact)[6:].max() > 1e-6
    assert trim_model.method == "pca-xdot-trim" and mean_model.method == "pca-xdot"


def test_xdot_ls_keeps_the_xdot_map_and_does_not_raise_the_training_xdot_error(gprv_table) -> None:
    """pca-xdot-ls shares pca-xdot's map (and boxes) and its training e_ẋ is not above pca-xdot's."""
    system, embedding, table = gprv_table
    base, _ = fit_cell("pca-xdot", system, table, 3, "std")
    refit, _ = fit_cell("pca-xdot-ls", system, table, 3, "std")
    assert map_name("pca-xdot-ls") == "pca-xdot" and map_name("pca-xdot-trim") == "pca-xdot-trim"
    x, u = table.signals(system)
    np.testing.assert_array_equal(refit.schedule(x, u), base.schedule(x, u))
    xdot = derivative_from_gamma(embedding.entries, table.gamma(), x, u, np.hstack(embedding.constant_part()[:2]))
    err = lambda model: np.sum((model.derivative(x, u) - xdot) ** 2, axis=0)  # noqa: E731
    assert np.all(err(refit) <= err(base) * (1 + 1e-9) + 1e-18)
    assert refit.method == "pca-xdot-ls"


def test_derivative_from_gamma_is_the_embedding_derivative(gprv_table) -> None:
    """A(θ)x + B_u(θ)u rebuilt from Γ and the constant part equals the embedding's own derivative (and f) to 1e-12."""
    system, embedding, table = gprv_table
    x, u = table.signals(system)
    got = derivative_from_gamma(embedding.entries, table.gamma(), x, u, np.hstack(embedding.constant_part()[:2]))
    want = system.f(x, u)
    assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()

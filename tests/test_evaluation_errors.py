"""The paper's error measures (eqs. 13-14) on hand-computed examples."""

from __future__ import annotations

import numpy as np
import pytest

from lpvkit.evaluation import error_measures, normalized_row_errors, paper_rms


def test_entry_error_by_hand():
    # column 0: ref (1, -2, 2), approx (1, -2, 0): ‖(0, 0, 2)‖₂ / ‖ref‖_∞ = 2 / 2 = 1
    # column 1: ref (3, 0, 4), approx (0, 0, 0): 5 / 4 = 1.25
    ref = np.array([[1.0, 3.0], [-2.0, 0.0], [2.0, 4.0]])
    approx = np.array([[1.0, 0.0], [-2.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(normalized_row_errors(ref, approx), [1.0, 1.25], rtol=1e-15)


def test_paper_rms_is_the_root_of_the_sum_of_squares():
    assert paper_rms(np.array([3.0, 4.0])) == pytest.approx(5.0, rel=1e-15)


def test_zero_reference_columns():
    ref = np.zeros((4, 2))
    approx = np.zeros((4, 2))
    approx[0, 1] = 1e-3
    np.testing.assert_array_equal(normalized_row_errors(ref, approx), [0.0, np.inf])


def test_error_measures_aggregates_and_per_sample_forms():
    gamma = np.array([[1.0, 3.0], [-2.0, 0.0], [2.0, 4.0], [0.0, 0.0]])
    gamma_hat = np.array([[1.0, 0.0], [-2.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    xdot = np.array([[2.0], [0.0], [0.0], [0.0]])
    xdot_hat = np.array([[1.0], [0.0], [0.0], [1.0]])  # ‖(1, 0, 0, -1)‖₂ / 2 = √2 / 2
    m = error_measures(gamma, gamma_hat, xdot, xdot_hat)
    assert m.max_pi == pytest.approx(1.25, rel=1e-15)
    assert m.rms_pi == pytest.approx(np.sqrt(1 + 1.25**2), rel=1e-15)
    assert m.max_xdot == pytest.approx(np.sqrt(2) / 2, rel=1e-15)
    s = m.summary()
    assert s["n_samples"] == 4 and s["rms_e_pi_per_sample"] == pytest.approx(m.rms_pi / 2, rel=1e-15)


def test_measures_scale_with_sqrt_n_for_repeated_data():
    rng = np.random.default_rng(0)
    ref = rng.normal(size=(100, 3))
    approx = ref + 0.01 * rng.normal(size=(100, 3))
    once = normalized_row_errors(ref, approx)
    four_times = normalized_row_errors(np.tile(ref, (4, 1)), np.tile(approx, (4, 1)))
    np.testing.assert_allclose(four_times, 2 * once, rtol=1e-12)


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError, match="equal \\(N, n\\) arrays"):
        normalized_row_errors(np.zeros((3, 2)), np.zeros((3, 3)))


@pytest.mark.parametrize("cell", ["pca/minmax/n2", "pca-ls/std/n3"])
def test_cell_metrics_match_an_independent_numpy_computation(smoke_run, cell):
    """metrics.json of a smoke cell against eqs. 13-14 recomputed from model.npz and the Π table alone."""
    import json

    import pyarrow.parquet as pq

    results, _ = smoke_run
    metrics = json.loads((results / "sweep" / cell / "metrics.json").read_text())
    with np.load(results / "sweep" / cell / "model.npz", allow_pickle=False) as npz:
        M0, M = npz["M0"], npz["M"]
        names = [str(s) for s in npz["names"]]
        rows = npz["entry_row"]
        cols = npz["entry_col"] + np.where(npz["entry_matrix"] == "B", M0.shape[0], 0)
        center, scale, components = npz["map.center"], npz["map.scale"], npz["map.components"]
    table = pq.read_table(results / "data" / "pi_validation.parquet").to_pydict()
    states = ["r_x", "r_y", "r_z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"]
    xu = np.column_stack([table[c] for c in states + ["delta_l", "delta_r"]])
    gamma = np.column_stack([table[c] for c in names])
    theta = ((gamma - center) * scale) @ components  # the PCA map ψ̂ on the table's Γ (wind is off)
    gamma_hat = M0[rows, cols] + theta @ M[:, rows, cols]
    true = np.broadcast_to(M0, (gamma.shape[0], *M0.shape)).copy()
    true[:, rows, cols] = gamma  # [A B](θ): the constant entries of M̂_0, the scheduled ones from Γ
    f = np.einsum("nij,nj->ni", true, xu)
    f_hat = np.einsum("nij,nj->ni", M0 + np.einsum("nk,kij->nij", theta, M), xu)
    e_pi = np.linalg.norm(gamma - gamma_hat, axis=0) / np.abs(gamma).max(axis=0)
    e_xdot = np.linalg.norm(f - f_hat, axis=0) / np.abs(f).max(axis=0)
    assert metrics["n_samples"] == gamma.shape[0] and metrics["entries"] == names and metrics["states"] == states
    np.testing.assert_allclose(metrics["e_pi"], e_pi, rtol=1e-9)
    np.testing.assert_allclose(metrics["e_xdot"], e_xdot, rtol=1e-9)
    root_n = np.sqrt(gamma.shape[0])
    for key, values in (("pi", e_pi), ("xdot", e_xdot)):
        assert metrics[f"max_e_{key}"] == pytest.approx(values.max(), rel=1e-9)
        assert metrics[f"rms_e_{key}"] == pytest.approx(np.sqrt(np.sum(values**2)), rel=1e-9)
        assert metrics[f"rms_e_{key}_per_sample"] == pytest.approx(np.sqrt(np.sum(values**2)) / root_n, rel=1e-9)
    raw = np.linalg.norm(gamma - gamma_hat, axis=0)  # e_Π in the raw metric (normalization none) and in std's
    np.testing.assert_allclose(metrics["e_pi_raw"], raw, rtol=1e-9)
    np.testing.assert_allclose(metrics["e_pi_std"], raw / gamma.std(axis=0, ddof=1), rtol=1e-9)
    assert metrics["rms_e_pi_raw"] == pytest.approx(np.linalg.norm(gamma - gamma_hat), rel=1e-9)

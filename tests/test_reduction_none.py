"""Normalization "none" (raw, centred Γ) for every method, and e_Π in the raw, std and minmax metrics."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import pi_table
from sklearn.decomposition import PCA

from lpvkit.cells import CellKey, wildcard_constraints
from lpvkit.evaluation.errors import PI_METRICS, error_measures, metric_row_errors
from lpvkit.evaluation.metrics import cell_error_measures, metrics_record
from lpvkit.evaluation.summary import COLUMNS, cell_row
from lpvkit.plots.style import norm_color
from lpvkit.reduction import NORMALIZATION_KINDS, PCA_METHODS, Normalizer, PCAReducer
from lpvkit.reduction.pca_methods import fit_cell
from lpvkit.reduction.xdot_weighting import row_scales, xdot_weights
from lpvkit.systems import get_system

SOLVERS = ("qr", "svd", "gram")


@pytest.fixture(scope="module")
def raw_pi() -> np.ndarray:
    """Π (3000 × 8): distinct singular values, entries of very different sizes and offsets (as raw Γ has)."""
    rng = np.random.default_rng(7)
    Q, _ = np.linalg.qr(rng.standard_normal((8, 8)))
    latent = rng.standard_normal((3000, 8)) * np.logspace(0, -3, 8)
    return (latent @ Q.T) * np.logspace(-2, 3, 8) + rng.uniform(-50.0, 50.0, 8)


# --- the normalizer ----------------------------------------------------------------------------


def test_none_is_a_normalization_kind() -> None:
    assert NORMALIZATION_KINDS[:2] == ("std", "minmax") and "none" in NORMALIZATION_KINDS


def test_normalizer_none_against_numpy(raw_pi: np.ndarray) -> None:
    """kind="none": centre = the sample mean, scale = 1 (S = I); N(Γ) = Γ − mean, exact round trip."""
    norm = Normalizer("none").fit(raw_pi)
    np.testing.assert_array_equal(norm.center_, raw_pi.mean(axis=0))
    np.testing.assert_array_equal(norm.scale_, np.ones(raw_pi.shape[1]))
    np.testing.assert_array_equal(norm.transform(raw_pi), raw_pi - raw_pi.mean(axis=0))
    np.testing.assert_allclose(norm.inverse_transform(norm.transform(raw_pi)), raw_pi, rtol=1e-14, atol=1e-12)
    constant = np.column_stack([raw_pi[:, 0], np.full(raw_pi.shape[0], 2.0)])
    with pytest.raises(ValueError, match=r"constant part A_0.*column 1"):  # still the constant part's, not Γ's
        Normalizer("none").fit(constant)


# --- PCA in the raw metric ---------------------------------------------------------------------


@pytest.mark.parametrize("solver", SOLVERS)
def test_pca_none_is_sklearn_pca_of_the_raw_centred_data(raw_pi: np.ndarray, solver: str) -> None:
    """PCA with "none" = sklearn PCA(full) on the raw Γ (which centres it): spectrum, components, scores."""
    ours = PCAReducer(8, "none", solver).fit(raw_pi)
    ref = PCA(svd_solver="full").fit(raw_pi)
    atol = 1e-10 * ref.singular_values_[0] if solver == "gram" else 0.0  # gram: accurate to ~eps·σ_1²/σ_i only
    np.testing.assert_allclose(ours.singular_values_, ref.singular_values_, rtol=1e-10, atol=atol)
    signs = np.sign(np.sum(ours.components_ * ref.components_.T, axis=0))
    np.testing.assert_allclose(ours.components_[:, :5], (ref.components_.T * signs)[:, :5], rtol=0, atol=1e-8)
    np.testing.assert_allclose(ours.transform(raw_pi)[:, :5], (ref.transform(raw_pi) * signs)[:, :5], rtol=0,
                               atol=1e-8 * ref.singular_values_[0])


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_pca_none_is_the_best_affine_rank_n_fit_in_the_raw_frobenius_norm(raw_pi: np.ndarray, n: int) -> None:
    """‖Γ − Γ̂‖_F² = Σ_{i>n} σ_i² of the centred raw Γ (brute force: NumPy SVD), below every other affine rank-n fit
    tried: std and minmax PCA, and 200 random n-dimensional subspaces through the mean."""
    pca = PCAReducer(n, "none").fit(raw_pi)
    error = np.sum((pca.inverse_transform(pca.transform(raw_pi)) - raw_pi) ** 2)
    sigma = np.linalg.svd(raw_pi - raw_pi.mean(axis=0), compute_uv=False)
    assert error == pytest.approx(np.sum(sigma[n:] ** 2), rel=1e-9)
    for kind in ("std", "minmax"):
        other = PCAReducer(n, kind).fit(raw_pi)
        assert error <= np.sum((other.inverse_transform(other.transform(raw_pi)) - raw_pi) ** 2) * (1 + 1e-12)
    rng = np.random.default_rng(n)
    centred = raw_pi - raw_pi.mean(axis=0)
    for _ in range(200):
        U, _ = np.linalg.qr(rng.standard_normal((raw_pi.shape[1], n)))
        assert error <= np.sum((centred - centred @ U @ U.T) ** 2)


# --- every method, cells, plots, the ẋ weights ---------------------------------------------------


def test_cells_wildcards_and_colours_accept_none() -> None:
    assert CellKey.parse("pca-xdot-ls/none/n3") == CellKey("pca-xdot-ls", "none", 3)
    assert CellKey.from_stem("pca-xdot-none-n3") == CellKey("pca-xdot", "none", 3)
    assert CellKey.from_stem("dnn-none-n10") == CellKey("dnn", "none", 10)
    assert "none" in wildcard_constraints()["norm"].split("|")
    assert norm_color("none") not in {norm_color("std"), norm_color("minmax"), norm_color("unknown")}


def test_xdot_row_sizes_are_one_for_none() -> None:
    """"none" leaves ẋ in raw units too: d_i = 1, so the ẋ weights are the RMS of the signals alone."""
    rng = np.random.default_rng(3)
    x, u = rng.normal(size=(50, 2)) * [1.0, 10.0], rng.normal(size=(50, 1))
    xdot = rng.normal(size=(50, 2)) * [5.0, 0.1]
    np.testing.assert_array_equal(row_scales(xdot, "none"), np.ones(2))
    entries = (("A", 0, 1), ("B", 1, 0))
    rms = np.sqrt(np.mean(np.hstack([x, u]) ** 2, axis=0))
    np.testing.assert_allclose(xdot_weights(entries, x, u, xdot, "none"), [rms[1], rms[2]], rtol=1e-15)


def arm_table(n: int, seed: int):
    """The robot arm, its physical embedding and an n-row Π table of random states and inputs."""
    system = get_system("robot_arm")
    embedding = system.embedding("physical")
    rng = np.random.default_rng(seed)
    x = np.hstack([rng.uniform(-np.pi, np.pi, (n, 2)), rng.uniform(-2 * np.pi, 2 * np.pi, (n, 2))])
    u = rng.uniform(-1.0, 1.0, (n, 2))
    return system, embedding, pi_table(system, embedding, x, u)


@pytest.fixture(scope="module")
def arm():
    system, embedding, train = arm_table(600, 0)
    return system, embedding, train, arm_table(400, 1)[2]


@pytest.mark.parametrize("method", [m for m in PCA_METHODS if not m.endswith("-ga")])
def test_every_pca_method_fits_with_none(arm, method: str) -> None:
    """Each registered method (the GPRV-only -ga routes aside) fits the arm with "none"; its map is centred, unscaled."""
    system, embedding, train, _ = arm
    if method == "pca-xdot-trim" and system.trim_points is None:
        pytest.skip("the arm declares no trim point")
    if method.startswith("pca-td"):
        pytest.skip("touchdown weights are for descents (the arm raises: test_touchdown_weighting)")
    model, reducer = fit_cell(method, system, train, 2, "none", embedding=embedding)
    assert model.method == method and reducer.n_components_ == 2
    if method in ("pca", "pca-ls"):
        np.testing.assert_array_equal(reducer.normalizer_.scale_, 1.0)


def test_the_trim_held_refit_names_a_system_without_a_trim_family_and_a_bad_weight(arm, gprv_table) -> None:
    """`trim_held_refit` refuses the arm (no `System.trim_family`) naming the system and the attribute, and a weight
    that is not a finite number > 0."""
    from lpvkit.reduction.pca_methods import _rows, trim_held_refit

    system, embedding, train, _ = arm
    fit = fit_cell("pca", system, train, 2, "none", embedding=embedding)
    with pytest.raises(ValueError, match=r"'robot_arm' declares no trim family.*System.trim_family"):
        trim_held_refit(fit, embedding, system, _rows(system, train))
    gprv, gprv_embedding, table = gprv_table
    gprv_fit = fit_cell("pca", gprv, table, 2, "minmax", embedding=gprv_embedding)
    for weight in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="finite number > 0"):
            trim_held_refit(gprv_fit, gprv_embedding, gprv, _rows(gprv, table), weight)


# --- e_Π in the raw metric --------------------------------------------------------------------


def test_metric_row_errors_by_hand() -> None:
    ref = np.array([[1.0, 3.0], [-2.0, 0.0], [2.0, 4.0]])
    approx = np.array([[1.0, 0.0], [-2.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(metric_row_errors(ref, approx, "none"), [2.0, 5.0], rtol=1e-15)
    np.testing.assert_allclose(metric_row_errors(ref, approx, "minmax"), [2.0 / 4.0, 5.0 / 4.0], rtol=1e-15)
    np.testing.assert_allclose(metric_row_errors(ref, approx, "std"), [2.0, 5.0] / ref.std(axis=0, ddof=1), rtol=1e-15)
    flat = np.ones((3, 1))
    np.testing.assert_array_equal(metric_row_errors(flat, flat, "std"), [0.0])
    np.testing.assert_array_equal(metric_row_errors(flat, flat + 1.0, "minmax"), [np.inf])
    with pytest.raises(ValueError, match="unknown metric 'l2'"):
        metric_row_errors(ref, approx, "l2")


def test_paper_measures_unchanged_and_raw_keys_beside_them() -> None:
    """The paper's keys come first and keep their values; the metric keys follow (max, rms, per sample)."""
    rng = np.random.default_rng(0)
    g, x = rng.normal(size=(40, 3)), rng.normal(size=(40, 2))
    m = error_measures(g, g + 0.1 * rng.normal(size=g.shape), x, x + 0.1)
    s = m.summary()
    paper = ["n_samples", "max_e_pi", "rms_e_pi", "max_e_xdot", "rms_e_xdot", *(f"{k}_per_sample" for k in
             ("max_e_pi", "rms_e_pi", "max_e_xdot", "rms_e_xdot"))]
    assert list(s)[: len(paper)] == paper and s["rms_e_pi"] == np.sqrt(np.sum(m.per_entry**2))
    for kind, label in PI_METRICS.items():
        assert s[f"rms_e_pi_{label}"] == pytest.approx(np.sqrt(np.sum(m.per_entry_in[kind] ** 2)), rel=1e-15)
        assert s[f"max_e_pi_{label}_per_sample"] == pytest.approx(np.max(m.per_entry_in[kind]) / np.sqrt(40), rel=1e-15)


@pytest.mark.parametrize("normalization", NORMALIZATION_KINDS)
def test_cell_raw_e_pi_equals_numpy(arm, tmp_path, normalization: str) -> None:
    """A PCA cell's e_Π in the raw, std and minmax metric (metrics.json, summary) = NumPy on its map and the
    validation Γ; the "none" cell's raw RMS on its training Γ is √(Σ_{i>n} σ_i²) and the least of the three cells'."""
    system, embedding, train, validation = arm
    constant = np.hstack(embedding.constant_part()[:2])
    model, reducer = fit_cell("pca", system, train, 2, normalization, embedding=embedding)
    record = metrics_record(cell_error_measures(model, validation, system, constant), model, system)
    G = validation.gamma()
    c, S, U = reducer.normalizer_.center_, reducer.normalizer_.scale_, reducer.components_
    G_hat = (((G - c) * S) @ U @ U.T) / S + c  # N⁻¹(U_s U_sᵀ N(Γ)), the PCA map on the table's Γ
    raw = np.linalg.norm(G - G_hat, axis=0)
    np.testing.assert_allclose(record["e_pi_raw"], raw, rtol=1e-9)
    np.testing.assert_allclose(record["e_pi_std"], raw / G.std(axis=0, ddof=1), rtol=1e-9)
    np.testing.assert_allclose(record["e_pi_minmax"], raw / np.ptp(G, axis=0), rtol=1e-9)
    np.testing.assert_allclose(record["e_pi"], raw / np.abs(G).max(axis=0), rtol=1e-9)  # the paper's, unchanged
    assert record["rms_e_pi_raw"] == pytest.approx(np.linalg.norm(G - G_hat), rel=1e-9)
    assert record["max_e_pi_raw"] == pytest.approx(raw.max(), rel=1e-9)
    assert record["rms_e_pi_raw_per_sample"] == pytest.approx(np.linalg.norm(G - G_hat) / np.sqrt(G.shape[0]), rel=1e-9)
    folder = tmp_path / "sweep" / "pca" / normalization / "n2"
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text(json.dumps(record))
    row = cell_row(folder)
    for label in PI_METRICS.values():
        for key in (f"max_e_pi_{label}", f"rms_e_pi_{label}", f"rms_e_pi_{label}_per_sample"):
            assert key in COLUMNS and row[key] == record[key]
    on_train = metrics_record(cell_error_measures(model, train, system, constant), model, system)
    if normalization == "none":
        sigma = np.linalg.svd(train.gamma() - train.gamma().mean(axis=0), compute_uv=False)
        assert on_train["rms_e_pi_raw"] == pytest.approx(np.sqrt(np.sum(sigma[2:] ** 2)), rel=1e-9)
    else:
        best, _ = fit_cell("pca", system, train, 2, "none", embedding=embedding)
        raw_best = metrics_record(cell_error_measures(best, train, system, constant), best, system)["rms_e_pi_raw"]
        assert raw_best <= on_train["rms_e_pi_raw"] * (1 + 1e-12)


def test_summary_keeps_the_paper_columns_first() -> None:
    """The new columns come after the paper's measures (which keep their places)."""
    start = ["method", "normalization", "n", "n_samples", "max_e_pi", "rms_e_pi", "max_e_xdot", "rms_e_xdot"]
    assert list(COLUMNS[: len(start)]) == start
    assert COLUMNS.index("rms_e_pi_raw") > COLUMNS.index("rms_e_xdot_per_sample")


# --- the DNN in the raw metric -----------------------------------------------------------------


def test_dnn_fits_with_none_and_its_loss_is_the_raw_loss() -> None:
    """DNNReducer(normalization="none") trains on a tiny problem: Γ only centred (S = I), so its eq.-11 loss is the
    raw mean ‖Γ̂ − Γ‖²; the inputs are scaled as with "std"; the exported model reproduces Γ̂; the loss falls
    well below its PCA start."""
    from lpvkit.reduction.dnn.estimator import DNNReducer, from_dnn
    from lpvkit.reduction.dnn.forward import features
    from lpvkit.reduction.dnn.protocol import resolve_protocol
    from lpvkit.reduction.dnn.training_data import fit_input_normalizer

    rng = np.random.default_rng(5)
    X = rng.uniform(-1.0, 1.0, (600, 14))
    z = np.column_stack([np.sin(X[:, 3]) + X[:, 12], np.tanh(X[:, 6])])
    G = z @ rng.standard_normal((2, 6)) * np.logspace(-1, 2, 6) + rng.uniform(-10.0, 10.0, 6)
    protocol = resolve_protocol("fast-pca", epochs=30, batch_size=64, lr=3e-2, hidden=(16, 16))
    reducer = DNNReducer(2, "none", protocol, threads=1).fit(X, G)
    np.testing.assert_array_equal(reducer.normalizer_.scale_, 1.0)
    np.testing.assert_array_equal(reducer.normalizer_.center_, G.mean(axis=0))
    center, scale = fit_input_normalizer(features(X), "std")
    np.testing.assert_array_equal(reducer.input_center_, center)
    np.testing.assert_array_equal(reducer.input_scale_, scale)
    G_hat = reducer.inverse_transform(reducer.transform(X))
    assert reducer.loss(X, G) == pytest.approx(np.mean(np.sum((G_hat - G) ** 2, axis=1)), rel=1e-9)
    variance = np.mean(np.sum((G - G.mean(axis=0)) ** 2, axis=1))  # the raw loss of Γ̂ = mean (≈ 7e3)
    start = reducer.training_info_["initial"]["train_loss"]  # the raw PCA start (≈ 18)
    assert start < 0.01 * variance and reducer.history_["train_loss"][-1] < 0.25 * start  # measured: 1.5
    names = tuple(f"g{j}" for j in range(6))
    embedding = type("Emb", (), {"names": names, "entries": tuple(("A", 0, j) for j in range(6)), "n_x": 12, "n_u": 2,
                                 "constant_part": staticmethod(lambda: (np.zeros((12, 12)), np.zeros((12, 2)), np.zeros((12, 0))))})()
    model = from_dnn(embedding, reducer)
    np.testing.assert_allclose(model.gamma_hat(reducer.transform(X)), G_hat, rtol=1e-9, atol=1e-9 * np.abs(G).max())


def test_config_accepts_none_and_the_paper_default_is_unchanged() -> None:
    """sweep.normalizations and evaluation.regions_normalization accept "none"; the defaults stay the paper's two."""
    from lpvkit.config_checks import check_config
    from lpvkit.configuration import defaults, merge, with_defaults
    from lpvkit.reduction import PAPER_NORMALIZATIONS
    from lpvkit.reduction.dnn.cli import DEFAULT_CELLS

    assert defaults()["sweep"]["normalizations"] == list(PAPER_NORMALIZATIONS)
    assert len(DEFAULT_CELLS) == 20 and not any("/none/" in c for c in DEFAULT_CELLS)
    overlay = {"sweep": {"normalizations": ["std", "minmax", "none"]}, "evaluation": {"regions_normalization": "none"}}
    check_config(with_defaults(merge(defaults(), overlay)))
    with pytest.raises(ValueError, match="raw"):
        check_config(with_defaults(merge(defaults(), {"sweep": {"normalizations": ["raw"]}})))

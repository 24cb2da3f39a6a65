"""Tests of the DNN reduction trained on the ẋ loss (protocol loss "xdot", method dnn-xdot).

The ẋ loss is mean_rows Σ_i ((ẋ̂_i - ẋ_i) / s_i)² with ẋ = A(θ)x + B_u(θ)u; the engine computes it through
the identity r̃ = ((Γ̄̂ - Γ̄) ∘ Z) S. Checked here: the engine's hand-written gradient against autograd
(float64), the loss value against ẋ̂ of the exported model (`AffineLPV.derivative`) and an ẋ built entry
by entry, and a problem on which the ẋ loss provably pays off in e_ẋ.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from dnn_reference import ReferenceNetwork
from lpvkit.cells import methods
from lpvkit.evaluation.errors import error_measures
from lpvkit.reduction import load_model
from lpvkit.reduction.dnn.engine import StackedNetwork, Workspace, train_stack, train_step
from lpvkit.reduction.dnn.estimator import DNNReducer, fit_many, from_dnn
from lpvkit.reduction.dnn.protocol import PROTOCOLS, DNNProtocol, resolve_protocol
from lpvkit.reduction.dnn.training_data import XdotLayout, add_xdot_weights, loss_layout, prepare, state_scale
from lpvkit.reduction.dnn.weights import ModelSpec, TrainedWeights, initial_weights
from lpvkit.reduction.lpv_model import entry_positions
from lpvkit.reduction.pca_methods import POSITION_EMPHASIS
from lpvkit.reduction.touchdown_weighting import touchdown_row_sizes
from lpvkit.systems import gprv
from test_reduction_dnn import gprv_like, run_cli, write_pi


def independent_xdot(layout: XdotLayout, X: np.ndarray, Gamma: np.ndarray) -> np.ndarray:
    """ẋ = M(Γ) xu row by row: M_0 with Γ_j written into (row_j, col_j) of every row's M (no grouping matrix)."""
    M = np.repeat(layout.constant[None], X.shape[0], axis=0)
    M[:, layout.entry_rows, layout.entry_cols] = Gamma
    return np.einsum("nij,nj->ni", M, X)


# --- settings ----------------------------------------------------------------------------------


def test_loss_setting_presets_and_methods() -> None:
    """Loss "gamma" is the default of every old preset; the xdot presets are paper-pca (at lr 3e-4) and fast-pca
    with loss "xdot"; dnn-xdot and dnn-fast-xdot are sweep methods; a bad loss is a one-line ValueError."""
    assert DNNProtocol().loss == "gamma"
    assert all(p.loss == "gamma" for name, p in PROTOCOLS.items() if "xdot" not in name and name != "tdk")
    assert PROTOCOLS["tdk"] == PROTOCOLS["xdot"].replace(name="tdk", epochs=20, xdot_scale="touchdown")
    assert all(p.xdot_scale == "spread" for name, p in PROTOCOLS.items() if name != "tdk")
    assert PROTOCOLS["xdot"] == PROTOCOLS["paper-pca"].replace(name="xdot", loss="xdot", lr=3e-4)
    assert PROTOCOLS["fast-xdot"] == PROTOCOLS["fast-pca"].replace(name="fast-xdot", loss="xdot")
    assert {"dnn-xdot", "dnn-fast-xdot"} <= set(methods())
    assert resolve_protocol("xdot", hidden="64,64").hidden == (64, 64)  # the smoke config's override
    assert resolve_protocol("paper", loss="xdot").loss == "xdot"
    with pytest.raises(ValueError, match="unknown loss 'x'"):
        DNNProtocol(loss="x")


def test_state_scale_definition() -> None:
    """s_i = sample std, ddof 1 ("std") or max |ẋ_i| ("minmax"); a state with ẋ_i ≡ 0 (or constant) gets 1."""
    xdot = np.array([[1.0, 0.0, 2.0], [3.0, 0.0, 2.0], [-5.0, 0.0, 2.0]])
    np.testing.assert_array_equal(state_scale(xdot, "minmax"), [5.0, 1.0, 2.0])
    np.testing.assert_allclose(state_scale(xdot, "std"), [np.std([1.0, 3.0, -5.0], ddof=1), 1.0, 1.0], rtol=1e-15)


# --- the engine --------------------------------------------------------------------------------


def test_xdot_gradient_matches_autograd_float64() -> None:
    """train_step's hand-written ẋ-loss gradient (and loss) = autograd of mean_rows ‖((Γ̄̂ - Γ̄) ∘ Z) S‖² for a
    stack of 3 models (mixed n, two tables), float64 to rtol 1e-10; padded bottleneck slots get zero gradient."""
    rng = np.random.default_rng(3)
    F, P, n_x, N, b, hidden = 5, 7, 3, 40, 16, (6, 4)
    rows = np.array([0, 0, 1, 2, 2, 2, 1])
    S = np.zeros((P, n_x))
    S[np.arange(P), rows] = 1.0
    tables = [(rng.standard_normal((N, F)), rng.standard_normal((N, P)), rng.standard_normal((N, P)) * 3.0) for _ in range(2)]
    specs = [ModelSpec(3, 0, 1), ModelSpec(1, 1, 2), ModelSpec(2, 0, 3)]
    dtype = torch.float64
    net = StackedNetwork(specs, F, hidden, P, torch.device("cpu"), dtype)
    ws = Workspace(net, b, torch.device("cpu"), dtype, n_x)
    Z_t, Y_t, W_t = (torch.as_tensor(np.concatenate([t[k] for t in tables]), dtype=dtype) for k in range(3))
    picks = [rng.choice(N, b, replace=False) + s.table * N for s in specs]
    index = torch.as_tensor(np.concatenate(picks))
    loss_sum = torch.zeros(len(specs), dtype=dtype)
    train_step(net, ws, Z_t, Y_t, index, loss_sum, W_t, torch.as_tensor(S))
    for m, spec in enumerate(specs):
        ref = ReferenceNetwork(initial_weights(spec, F, hidden, P), hidden, dtype)
        idx = torch.as_tensor(picks[m])
        r = ((ref(Z_t[idx]) - Y_t[idx]) * W_t[idx]) @ torch.as_tensor(S)
        loss = r.square().sum(dim=1).mean()
        loss.backward()
        n = spec.n
        close = lambda got, want: torch.testing.assert_close(got, want, rtol=1e-10, atol=1e-12 * want.abs().max().item())  # noqa: E731
        assert loss_sum[m].item() / b == pytest.approx(loss.item(), rel=1e-12)
        for k in range(len(hidden)):
            close(net.g[f"W{k}"][m], ref.weights[k].grad)
            close(net.g[f"b{k}"][m, 0], ref.biases[k].grad)
        close(net.g["W_aug"][m, : hidden[-1], :n], ref.W_out.grad)
        close(net.g["W_aug"][m, hidden[-1] :, :n], ref.W_bypass.grad)
        close(net.g["b_out"][m, 0, :n], ref.b_out.grad)
        close(net.g["W_dec"][m, :n], ref.W_dec.grad)
        close(net.g["b_dec"][m, 0], ref.b_dec.grad)
        assert not net.g["W_aug"][m, :, n:].any() and not net.g["W_dec"][m, n:].any()


def test_train_stack_refuses_xdot_without_weights() -> None:
    """Protocol loss "xdot" with (z, Γ̄) tables or without the grouping: a one-line ValueError."""
    Z, Y = np.zeros((4, 2)), np.zeros((4, 3))
    with pytest.raises(ValueError, match="needs"):
        train_stack([ModelSpec(1, 0, 0)], [(Z, Y)], np.arange(4), resolve_protocol("fast-xdot", epochs=1, hidden=(2,)))


# --- the loss value on GPRV rows ---------------------------------------------------------------


@pytest.fixture(scope="module")
def small_pi(gprv_system, gprv_embedding):
    """400 GPRV-like rows (a small Π table) and the embedding's ẋ layout."""
    X, G, _ = gprv_like(gprv_embedding, gprv.trim(gprv_system, 5500.0), 400, 4, 5)
    return X, G, XdotLayout.from_embedding(gprv_embedding)


def test_layout_derivative_is_the_evaluation_one(gprv_embedding, small_pi) -> None:
    """XdotLayout.derivative (grouping matrix) = ẋ written entry by entry, and its positions are the model's."""
    X, G, layout = small_pi
    rows, cols = entry_positions(gprv_embedding.entries, 12, 2)
    np.testing.assert_array_equal(layout.entry_rows, rows)
    np.testing.assert_array_equal(layout.entry_cols, cols)
    want = independent_xdot(layout, X, G)
    np.testing.assert_allclose(layout.derivative(X, G), want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("norm", ["std", "minmax", "none"])
def test_xdot_loss_equals_derivative_of_the_exported_model(gprv_embedding, small_pi, norm) -> None:
    """The engine's ẋ loss (float64) and DNNReducer.loss = mean Σ_i ((Â(θ̂)x + B̂(θ̂)u - ẋ)_i / s_i)², with ẋ̂ from
    the exported AffineLPV's `derivative` and ẋ built entry by entry (rtol 1e-9): the identity holds."""
    X, G, layout = small_pi
    protocol = resolve_protocol("fast-xdot", hidden=(8, 8))
    data = add_xdot_weights(prepare([norm], X, G, (3, 4, 5), None, None, None), X, G, layout, np.arange(X.shape[0]), None)
    spec = ModelSpec(3, 0, 17)
    w = initial_weights(spec, data.tables[0][0].shape[1], protocol.hidden, G.shape[1])
    w["b_dec"] = np.random.default_rng(0).standard_normal(G.shape[1]) * 0.1  # a nonzero decoder bias
    net = StackedNetwork([ModelSpec(3, 0, 17, w)], w["W_bypass"].shape[0], protocol.hidden, G.shape[1], torch.device("cpu"), torch.float64)
    Z, Y, W = (torch.as_tensor(a, dtype=torch.float64)[None] for a in data.tables[0])
    engine_loss = net.losses(Z, Y, 128, W, torch.as_tensor(layout.grouping())).item()
    weights = TrainedWeights([w["W0"], w["W1"]], [w["b0"], w["b1"]], w["W_out"], w["b_out"], w["W_bypass"], w["W_dec"], w["b_dec"])
    reducer = DNNReducer(3, norm, protocol).set_fitted(
        weights, data.normalizers[norm], *data.inputs[norm], X.shape[1], protocol, layout, data.state_scales[norm]
    )
    model = from_dnn(gprv_embedding, reducer, method="dnn-fast-xdot")
    xdot = independent_xdot(layout, X, G)
    s = {"std": xdot.std(axis=0, ddof=1), "minmax": np.abs(xdot).max(axis=0), "none": np.ones(xdot.shape[1])}[norm]
    s[s == 0] = 1.0
    np.testing.assert_allclose(reducer.state_scale_, s, rtol=1e-12)
    want = np.mean(np.sum(((model.derivative(X[:, :12], X[:, 12:]) - xdot) / s) ** 2, axis=1))
    assert engine_loss == pytest.approx(want, rel=1e-9)
    assert reducer.loss(X, G) == pytest.approx(want, rel=1e-9)
    assert model.method == "dnn-fast-xdot" and model.extra["dnn"]["loss"] == "xdot"


# --- where the ẋ loss matters ------------------------------------------------------------------


def two_state_problem(n_rows: int, seed: int):
    """ẋ_0 = Γ_0 x_0, ẋ_1 = 100 x_1 + Γ_1 x_0 + Γ_2 u, with Γ_0 = 1 + x_1, Γ_1 = u, Γ_2 = 0.5 - u (x_0 in [1, 2]).

    Under minmax normalization the three entries vary alike, and Γ_1, Γ_2 move together: with n_θ̂ = 1 the
    best line through the normalized Γ̄ (the eq.-11 optimum, whatever the encoder) is along Γ_1, Γ_2 and
    ignores Γ_0. In ẋ, Γ_0 carries all of ẋ_0, while Γ_1, Γ_2 are a small part of ẋ_1 next to 100 x_1.
    """
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(1.0, 2.0, n_rows), rng.uniform(-1.0, 1.0, n_rows), rng.uniform(-1.0, 1.0, n_rows)])
    G = np.column_stack([1.0 + X[:, 1], X[:, 2], 0.5 - X[:, 2]])
    entries = (("A", 0, 0), ("A", 1, 0), ("B", 1, 0))
    A0 = np.array([[0.0, 0.0], [0.0, 100.0]])
    embedding = SimpleNamespace(
        names=("g0", "g1", "g2"), entries=entries, constant_part=lambda: (A0.copy(), np.zeros((2, 1)), np.zeros((2, 0))),
        system=None, route=None,
    )
    return X, G, embedding


def test_xdot_loss_beats_gamma_loss_in_e_xdot() -> None:
    """Same seed, epochs and settings, n_θ̂ = 1: the ẋ-loss fit has a lower validation e_ẋ (rms over states)
    than the Γ-loss fit (less than a fifth; measured 0.34 vs 7.0), which in turn has the lower e_Π; the exported models load back."""
    X, G, embedding = two_state_problem(2000, 0)
    Xv, Gv, _ = two_state_problem(1000, 1)
    layout = XdotLayout.from_embedding(embedding)
    base = {"epochs": 15, "batch_size": 64, "lr": 3e-3, "hidden": (16, 16), "init": "random", "freeze_decoder_epochs": 0}
    errors = {}
    for loss in ("gamma", "xdot"):
        protocol = resolve_protocol("fast", loss=loss, **base)
        reducer = DNNReducer(1, "minmax", protocol, random_state=4, angle_columns=(), threads=1, device="cpu")
        reducer.fit(X, G, X_val=Xv, Gamma_val=Gv, layout=layout)
        model = from_dnn(embedding, reducer, method=f"dnn-{loss}")
        theta = model.schedule(Xv[:, :2], Xv[:, 2:])
        errors[loss] = error_measures(Gv, model.gamma_hat(theta), layout.derivative(Xv, Gv), model.derivative(Xv[:, :2], Xv[:, 2:]))
        assert np.isfinite(reducer.history_["val_loss"]).all()
    assert errors["xdot"].rms_xdot < 0.2 * errors["gamma"].rms_xdot
    assert errors["gamma"].rms_pi < errors["xdot"].rms_pi


def test_xdot_cells_stacked_equal_each_alone_with_early_stopping() -> None:
    """Two ẋ-loss cells (n 1 and 2, std and minmax) in one stack = each trained alone (θ̂ and decoder to 1e-5);
    early stopping watches the held-out ẋ loss and restores the best epoch; s_i comes from the fit rows only."""
    X, G, embedding = two_state_problem(600, 2)
    groups = np.repeat(np.arange(6), 100)
    layout = XdotLayout.from_embedding(embedding)
    protocol = resolve_protocol("fast-xdot", epochs=6, hidden=(8,), batch_size=64, early_stopping=True, holdout_fraction=0.34, patience=2)
    make = lambda n, norm: DNNReducer(n, norm, protocol, random_state=n, angle_columns=(), threads=1, device="cpu")  # noqa: E731
    stacked = fit_many([make(1, "std"), make(2, "minmax")], X, G, groups=groups, layout=layout)
    for r in stacked:
        alone = make(r.n_components, r.normalization).fit(X, G, groups=groups, layout=layout)
        np.testing.assert_allclose(alone.transform(X), r.transform(X), rtol=0, atol=1e-5 * np.abs(r.transform(X)).max())
        np.testing.assert_allclose(alone.decoder_weight_, r.decoder_weight_, rtol=0, atol=1e-5)
        held = np.isin(groups, r.training_info_["holdout_descents"])
        xdot = layout.derivative(X[~held], G[~held])
        want = xdot.std(axis=0, ddof=1) if r.normalization == "std" else np.abs(xdot).max(axis=0)
        np.testing.assert_allclose(r.state_scale_, want, rtol=1e-12)
        curve = np.concatenate([[r.training_info_["initial"]["holdout_loss"]], r.history_["holdout_loss"]])
        assert curve[r.training_info_["best_epoch"]] == curve.min()  # epoch 0: the PCA start
        assert r.loss(X[held], G[held]) == pytest.approx(curve.min(), rel=1e-4)


def test_fit_needs_the_layout_for_xdot() -> None:
    """fit with loss "xdot" and no layout, or a layout of another size: a one-line ValueError."""
    X, G, embedding = two_state_problem(50, 0)
    reducer = DNNReducer(1, "std", resolve_protocol("fast-xdot", epochs=1, hidden=(2,)), angle_columns=(), threads=1, device="cpu")
    with pytest.raises(ValueError, match="needs layout="):
        reducer.fit(X, G)
    with pytest.raises(ValueError, match="ẋ layout has"):
        reducer.fit(X, G[:, :2], layout=XdotLayout.from_embedding(embedding))


# --- the ẋ loss in metres of touchdown (xdot_scale "touchdown", method dnn-tdk) ----------------------------


def test_the_touchdown_scale_is_pca_tdk_ls_row_sizes(gprv_system, gprv_embedding) -> None:
    """loss_layout: the touchdown preset's s_i are touchdown_row_sizes at POSITION_EMPHASIS (pca-tdk-ls's, bit for bit),
    the spread presets have none (s_i from the data), the Γ loss no layout; a bad fixed scale is a one-line error."""
    assert PROTOCOLS["tdk"].xdot_scale == "touchdown" and "dnn-tdk" in methods()
    layout = loss_layout(gprv_embedding, gprv_system, PROTOCOLS["tdk"])
    np.testing.assert_array_equal(layout.row_size, touchdown_row_sizes(gprv_system, POSITION_EMPHASIS))
    plain = loss_layout(gprv_embedding, gprv_system, PROTOCOLS["xdot"])
    assert plain.row_size is None
    np.testing.assert_array_equal(plain.entry_rows, layout.entry_rows)
    assert loss_layout(gprv_embedding, gprv_system, PROTOCOLS["paper"]) is None
    with pytest.raises(ValueError, match="unknown xdot_scale 'metres'"):
        DNNProtocol(xdot_scale="metres")
    with pytest.raises(ValueError, match="row_size must be 12 finite numbers > 0"):
        XdotLayout.from_embedding(gprv_embedding, np.zeros(12))


def test_touchdown_scaled_cells_train_on_the_fixed_scale(gprv_system, gprv_embedding, small_pi) -> None:
    """A std and a minmax cell of the touchdown preset, stacked: both train on the same s_i (the layout's, not the
    data's spread), and DNNReducer.loss = mean Σ_i ((ẋ̂ - ẋ)_i / s_i)² of the exported model (NumPy, rtol 1e-9)."""
    X, G, _ = small_pi
    layout = loss_layout(gprv_embedding, gprv_system, PROTOCOLS["tdk"])
    protocol = resolve_protocol("tdk", epochs=1, hidden=(8,), batch_size=64)
    reducers = [DNNReducer(2, norm, protocol, random_state=3, threads=1, device="cpu") for norm in ("std", "minmax")]
    fit_many(reducers, X, G, names=gprv_embedding.names, layout=layout)
    xdot = independent_xdot(layout, X, G)
    for reducer in reducers:
        np.testing.assert_array_equal(reducer.state_scale_, layout.row_size)
        model = from_dnn(gprv_embedding, reducer, method="dnn-tdk")
        want = np.mean(np.sum(((model.derivative(X[:, :12], X[:, 12:]) - xdot) / layout.row_size) ** 2, axis=1))
        assert reducer.loss(X, G) == pytest.approx(want, rel=1e-9)


def test_a_fixed_row_scale_steers_the_fit_to_the_rows_it_prices() -> None:
    """n_θ̂ = 1 on the two-state problem, where one component cannot serve both rows: pricing row 0 a thousand times
    row 1 gives ẋ_0 under a fifth of its error when row 1 is priced so (and the other way round for ẋ_1)."""
    X, G, embedding = two_state_problem(2000, 0)
    protocol = resolve_protocol("fast", loss="xdot", epochs=15, batch_size=64, lr=3e-3, hidden=(16, 16), freeze_decoder_epochs=0)
    errors = {}
    for priced, size in (("row 0", [1e-3, 1.0]), ("row 1", [1.0, 1e-3])):
        layout = XdotLayout.from_embedding(embedding, size)
        reducer = DNNReducer(1, "minmax", protocol, random_state=4, angle_columns=(), threads=1, device="cpu").fit(X, G, layout=layout)
        model = from_dnn(embedding, reducer, method="dnn-x")
        errors[priced] = np.sqrt(np.mean((model.derivative(X[:, :2], X[:, 2:]) - layout.derivative(X, G)) ** 2, axis=0))
    assert errors["row 0"][0] < 0.2 * errors["row 1"][0]
    assert errors["row 1"][1] < 0.2 * errors["row 0"][1]


# --- the command line --------------------------------------------------------------------------


def test_cli_trains_dnn_xdot_beside_gamma_cells(gprv_system, gprv_embedding, small_pi, tmp_path) -> None:
    """train-dnn trains dnn-fast-xdot and dnn-fast cells in one job (one stack per protocol): the xdot cell's
    curves and final loss are its ẋ loss (= reducer loss of the saved model's ẋ), its model has method
    dnn-fast-xdot; the gamma cell equals the same cell trained without the xdot cell beside it (bitwise)."""
    X, G, layout = small_pi
    names = gprv_embedding.names
    descent = np.zeros(X.shape[0], dtype=np.int32)
    write_pi(tmp_path / "pi.parquet", gprv_system, names, X, G, descent)
    common = ["train-dnn", "--train", str(tmp_path / "pi.parquet"), "--threads", "1", "--set", "epochs=2", "--set", "hidden=8"]
    assert run_cli([*common, "--out", str(tmp_path / "both"), "--cells", "dnn-fast-xdot/minmax/n2", "dnn-fast/minmax/n2"]) == 0
    assert run_cli([*common, "--out", str(tmp_path / "one"), "--cells", "dnn-fast/minmax/n2"]) == 0
    folder = tmp_path / "both/dnn-fast-xdot/minmax/n2"
    record = json.loads((folder / "training.json").read_text())
    assert record["protocol"]["loss"] == "xdot" and record["loss"].startswith("ẋ loss")
    s = np.asarray(record["training"]["state_scale"])
    model = load_model(folder)
    assert model.method == "dnn-fast-xdot" and model.n_theta_hat == 2
    xdot = independent_xdot(layout, X, G)
    want = np.mean(np.sum(((model.derivative(X[:, :12], X[:, 12:]) - xdot) / s) ** 2, axis=1))
    assert record["final"]["train_loss"] == pytest.approx(want, rel=1e-9)
    assert record["history"]["train_loss"][-1] == pytest.approx(want, rel=1e-3)  # float32 monitor pass
    both, one = (load_model(tmp_path / d / "dnn-fast/minmax/n2") for d in ("both", "one"))
    np.testing.assert_array_equal(both.M, one.M)
    np.testing.assert_array_equal(both.schedule(X[:, :12], X[:, 12:]), one.schedule(X[:, :12], X[:, 12:]))

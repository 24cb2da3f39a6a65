"""Tests of the DNN scheduling reduction: network, batched trainer, protocols, export, CLI."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import textwrap

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import scipy.io
import torch

from dnn_reference import ReferenceNetwork, train_reference
from lpvkit.reduction import PCAReducer, load_model, save_model
from lpvkit.reduction.dnn.cli import parse_cell, register
from lpvkit.reduction.dnn.engine import _tanh_layer, train_stack
from lpvkit.reduction.dnn.estimator import DNNReducer, fit_many, from_dnn
from lpvkit.reduction.dnn.forward import features
from lpvkit.reduction.dnn.protocol import PROTOCOLS, cell_seed, resolve_protocol
from lpvkit.reduction.dnn.scheduling_map import DNNSchedulingMap
from lpvkit.reduction.dnn.training_data import holdout_split
from lpvkit.reduction.dnn.weights import ModelSpec
from lpvkit.systems import gprv

TINY = {"hidden": (16, 16), "batch_size": 64, "lr": 3e-3}


def unexplained(reducer: DNNReducer, X: np.ndarray, Gamma: np.ndarray) -> float:
    """Normalized error: eq.-11 loss over the total variance of normalized Γ (0 = exact, 1 = the mean)."""
    G = reducer.normalizer_.transform(Gamma)
    return reducer.loss(X, Gamma) / float(np.mean(np.sum((G - G.mean(axis=0)) ** 2, axis=1)))


def pca_unexplained(n: int, Gamma: np.ndarray, norm: str = "std") -> float:
    """The same measure for PCA with n components (on the data it was fitted on)."""
    pca = PCAReducer(n, norm).fit(Gamma)
    G = pca.normalizer_.transform(Gamma)
    R = pca.normalizer_.transform(pca.inverse_transform(pca.transform(Gamma))) - G
    return float(np.mean(np.sum(R**2, axis=1)) / np.mean(np.sum((G - G.mean(axis=0)) ** 2, axis=1)))


def synthetic_2d(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """[x u] rows (GPRV layout, angles in columns 3-5) and Γ (12 entries) affine in a nonlinear 2-D z(x, u)."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.5, 1.5, (n, 14))
    X[:, 3:6] = rng.uniform(-np.pi, np.pi, (n, 3))
    X[:, 12:] = rng.uniform(0.0, 1.0, (n, 2))
    z = np.column_stack([np.sin(X[:, 3]) * np.cos(X[:, 4]) + 0.5 * X[:, 12], np.tanh(X[:, 6] + X[:, 9] ** 2)])
    A = np.random.default_rng(99).standard_normal((12, 2))
    return X, np.random.default_rng(98).uniform(-3.0, 3.0, 12) + z @ A.T


@pytest.fixture(scope="module")
def trim_5500(gprv_system):
    """The GPRV trim at 5.5 km (state and brakes)."""
    return gprv.trim(gprv_system, 5500.0)


def gprv_like(embedding, trim, n: int, descents: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States scattered around the trimmed glide at 0-5.5 km with brakes in [0, 0.5]: ([x u], Γ, descent ids)."""
    rng = np.random.default_rng(seed)
    x = np.tile(trim.x, (n, 1))
    x[:, 0:2] = rng.uniform(-3e3, 3e3, (n, 2))
    x[:, 2] = gprv.EARTH_RADIUS + rng.uniform(0.0, 5500.0, n)
    x[:, 3:5] += rng.normal(0.0, 0.1, (n, 2))
    x[:, 5] = rng.uniform(-np.pi, np.pi, n)
    x[:, 6:9] += rng.normal(0.0, 1.0, (n, 3))
    x[:, 9:12] = rng.normal(0.0, 0.03, (n, 3))
    u = rng.uniform(0.0, 0.5, (n, 2))
    return np.hstack([x, u]), embedding.gamma(x, u), np.sort(rng.integers(0, descents, n))


@pytest.fixture(scope="module")
def gprv_data(gprv_embedding, trim_5500):
    """Small GPRV-like training and validation sets."""
    return gprv_like(gprv_embedding, trim_5500, 1500, 8, 0), gprv_like(gprv_embedding, trim_5500, 500, 3, 1)


# --- pieces ------------------------------------------------------------------------------------


def test_features_are_r_sin_cos_eta_v_omega_delta() -> None:
    """The 14 GPRV columns become the paper's 17 inputs in the order r, sin η, cos η, v, ω, δ (exact)."""
    X = np.arange(28, dtype=float).reshape(2, 14) / 10
    F = features(X)
    assert F.shape == (2, 17)
    np.testing.assert_array_equal(F[:, :3], X[:, :3])
    np.testing.assert_array_equal(F[:, 3:6], np.sin(X[:, 3:6]))
    np.testing.assert_array_equal(F[:, 6:9], np.cos(X[:, 3:6]))
    np.testing.assert_array_equal(F[:, 9:], X[:, 6:])
    np.testing.assert_array_equal(features(X, ()), X)


def test_protocol_presets_overrides_and_schedule() -> None:
    """Paper defaults as §4.2.2; overrides coerce strings; the one-cycle lr warms up, peaks, decays to the floor."""
    paper = PROTOCOLS["paper"]
    assert (paper.epochs, paper.batch_size, paper.lr, paper.l2, paper.hidden) == (200, 128, 1e-5, 1e-4, (128,) * 4)
    p = resolve_protocol("fast", epochs="5", hidden="8,4", early_stopping="true")
    assert p.epochs == 5 and p.hidden == (8, 4) and p.early_stopping is True and p.name == "fast"
    assert resolve_protocol({"preset": "fast", "lr": 1e-3}).lr == 1e-3
    with pytest.raises(ValueError, match="unknown DNN protocol setting"):
        resolve_protocol("paper", learning_rate=1)
    with pytest.raises(ValueError, match="presets"):
        resolve_protocol("slow")
    lrs = np.array([p.lr_at(s, 1000) for s in range(1000)])
    peak = int(np.argmax(lrs))
    assert peak == 100 and lrs[peak] == pytest.approx(p.lr)
    assert lrs[0] == pytest.approx(p.lr * p.start_lr_fraction) and lrs[-1] == pytest.approx(p.lr * p.final_lr_fraction)
    assert np.all(np.diff(lrs[:peak]) > 0) and np.all(np.diff(lrs[peak:]) <= 0)
    assert all(paper.lr_at(s, 10) == 1e-5 for s in range(10))


def test_cli_module_is_light() -> None:
    """Importing the CLI module (every `lpvkit` command does) loads neither torch nor scikit-learn nor scipy."""
    code = "import sys, lpvkit.reduction.dnn.cli; print(sorted(m for m in ('torch', 'sklearn', 'scipy') if m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip() == "[]"


def test_cell_seed_and_names() -> None:
    """Cell seeds depend on (seed, norm, n) only; cell names parse or raise."""
    assert cell_seed(1, "std", 3) == cell_seed(1, "std", 3) != cell_seed(1, "minmax", 3) != cell_seed(2, "minmax", 3)
    assert parse_cell("dnn/minmax/n3") == ("dnn", "minmax", 3)
    assert parse_cell("dnn-fast/std/n10") == ("dnn-fast", "std", 10)
    for bad in ("pca/std/n3", "dnn/zscore/n3", "dnn-slow/std/n1", "dnn/std/3"):
        with pytest.raises(ValueError):
            parse_cell(bad)


# --- what the method can and cannot do ---------------------------------------------------------


@pytest.mark.slow
def test_learns_a_nonlinear_2d_scheduling() -> None:
    """Γ affine in a nonlinear 2-D z(x, u): the DNN with n = 2 recovers it from (x, u) (unexplained < 2e-3,
    train and validation), a linear encoder with n = 2 cannot (> 0.3), and nothing with n = 1 can (> 0.3).

    PCA with n = 2 is exact here too (< 1e-20): PCA maps Γ itself, and Eckart-Young makes its training
    error a lower bound for any model with an affine n-dimensional decoder, the DNN included (checked at
    n = 1). What the DNN adds is a map from (x, u) alone, which the linear encoder shows is not trivial.
    """
    X, G = synthetic_2d(3000, 0)
    Xv, Gv = synthetic_2d(1000, 1)
    protocol = resolve_protocol("fast", epochs=100, batch_size=128, lr=1e-2, hidden=(48, 48))
    one, two = fit_many([DNNReducer(n, "std", protocol, random_state=n, threads=1) for n in (1, 2)], X, G, X_val=Xv, Gamma_val=Gv)
    linear = DNNReducer(2, "std", protocol.replace(hidden=()), random_state=5, threads=1).fit(X, G)
    assert unexplained(two, X, G) < 2e-3 and unexplained(two, Xv, Gv) < 2e-3
    assert unexplained(linear, X, G) > 0.3 and unexplained(one, X, G) > 0.3
    assert pca_unexplained(2, G) < 1e-20
    assert unexplained(one, X, G) >= pca_unexplained(1, G) - 1e-9
    assert two.history_["val_loss"][-1] < 1e-2 * two.history_["val_loss"][0]


# --- the trainer -------------------------------------------------------------------------------


def test_tanh_layer_is_tanh_to_float32_round_off() -> None:
    """The step's hidden layer, 2 σ(2a) - 1 with a = hW + b (torch's tanh is ~10× slower than sigmoid on CPU), against
    tanh in float64 of the same float32 pre-activation a: within 3e-7 absolute (two roundings of values ≤ 2, where
    torch.tanh keeps 1.2e-7), for |a| from ~1e-6 to ~30 (saturation: ±1 to an ulp), also into a strided view."""
    rng = np.random.default_rng(3)
    h = torch.as_tensor(rng.standard_normal((3, 50, 8)) * np.logspace(-6, 1, 50)[:, None], dtype=torch.float32)
    W = torch.as_tensor(rng.standard_normal((3, 8, 6)), dtype=torch.float32)
    b = torch.as_tensor(rng.standard_normal((3, 1, 6)) * 1e-6, dtype=torch.float32)
    a = torch.bmm(h, W).add_(b)
    exact = torch.tanh(a.double())
    assert a.abs().max() > 20 and a.abs().min() < 1e-5
    minus_one = torch.tensor(-1.0)
    out = _tanh_layer(h, W, b, torch.empty(3, 50, 6), minus_one)
    assert (out.double() - exact).abs().max() < 3e-7
    assert (torch.tanh(a).double() - exact).abs().max() < 1.2e-7
    block = torch.zeros(3, 50, 9)
    _tanh_layer(h, W, b, block[:, :, :6], minus_one)
    assert (block[:, :, :6].double() - exact).abs().max() < 3e-7
    assert not block[:, :, 6:].any()


def test_stacked_gradients_match_autograd_reference() -> None:
    """Hand-written backward + fused Adam on the stack = torch.nn + autograd + Adam with λΣ‖W‖² in the loss:
    same weights after 3 epochs (100 steps) of a one-cycle schedule, to 2e-6 absolute (float32 round-off), with
    the backward pass in float32 (the bfloat16 products: test_bfloat16_backward_products_are_the_float32_ones_rounded)."""
    rng = np.random.default_rng(0)
    Z = rng.standard_normal((2100, 17))
    Y = np.tanh(Z @ rng.standard_normal((17, 20)))
    protocol = resolve_protocol("fast", epochs=3, batch_size=64, lr=3e-3, hidden=(32, 32), l2=1e-2, backward_precision="float32")
    specs = [ModelSpec(3, 0, 11), ModelSpec(1, 0, 12), ModelSpec(5, 0, 13)]
    stacked = train_stack(specs, [(Z, Y)], np.arange(Z.shape[0]), protocol, threads=1)
    for spec, got in zip(specs, stacked):
        ref, _, steps = train_reference(spec, Z, Y, protocol, threads=1)
        assert steps == got.info["steps"] == 3 * 33
        np.testing.assert_allclose(got.hidden_weights[0], ref["W0"], atol=2e-6, rtol=0)
        np.testing.assert_allclose(got.hidden_weights[1], ref["W1"], atol=2e-6, rtol=0)
        np.testing.assert_allclose(got.bypass_weight, ref["W_bypass"], atol=2e-6, rtol=0)
        np.testing.assert_allclose(got.decoder_weight, ref["W_dec"], atol=2e-6, rtol=0)
        np.testing.assert_allclose(got.decoder_bias, ref["b_dec"], atol=2e-6, rtol=0)


MIXED_CELLS = [(1, "std"), (3, "minmax"), (2, "std")]  # (n, normalization)


def mixed_reducers(protocol, threads: int) -> list[DNNReducer]:
    """DNNReducers of MIXED_CELLS (seeded from 7) on `threads` torch threads."""
    return [DNNReducer(n, norm, protocol, cell_seed(7, norm, n), 7, threads=threads) for n, norm in MIXED_CELLS]


def test_more_workers_than_threads_train_the_same_sub_stacks_bit_for_bit(gprv_data) -> None:
    """Two sub-stacks on one thread (a one-core job, as the workflow's DNN wind cells) give the bits of the same two
    sub-stacks on two threads: each op of a sub-stack runs on one thread either way."""
    (X, G, _), _ = gprv_data
    protocol = resolve_protocol("paper", epochs=2, **TINY)
    two_threads = fit_many(mixed_reducers(protocol, 2), X, G, workers=2)
    one_thread = fit_many(mixed_reducers(protocol, 1), X, G, workers=2)
    for shared, alone in zip(two_threads, one_thread):
        assert (alone.training_info_["threads"], alone.training_info_["workers"], shared.training_info_["workers"]) == (1, 2, 2)
        np.testing.assert_array_equal(alone.transform(X), shared.transform(X))
        np.testing.assert_array_equal(alone.decoder_weight_, shared.decoder_weight_)
        np.testing.assert_array_equal(alone.history_["train_loss"], shared.history_["train_loss"])


def test_batched_equals_each_cell_alone_and_is_deterministic(gprv_data) -> None:
    """Three cells (mixed n and normalization) in one stack = split over 2 worker threads = each trained alone:
    θ̂ to 1e-5 of its scale and decoder to 1e-5; a repeated fit is bitwise identical."""
    (X, G, _), _ = gprv_data
    protocol = resolve_protocol("paper", epochs=3, **TINY)
    together = fit_many(mixed_reducers(protocol, 1), X, G, workers=1)
    split = fit_many(mixed_reducers(protocol, 2), X, G, workers=2)
    for (n, norm), stacked, other in zip(MIXED_CELLS, together, split):
        alone = DNNReducer(n, norm, protocol, cell_seed(7, norm, n), 7, threads=1).fit(X, G)
        for fit in (alone, other):
            theta, ref = fit.transform(X), stacked.transform(X)
            np.testing.assert_allclose(theta, ref, atol=1e-5 * np.abs(ref).max(), rtol=0)
            np.testing.assert_allclose(fit.decoder_weight_, stacked.decoder_weight_, atol=1e-5, rtol=0)
        again = DNNReducer(n, norm, protocol, cell_seed(7, norm, n), 7, threads=1).fit(X, G)
        np.testing.assert_array_equal(again.transform(X), alone.transform(X))
        np.testing.assert_array_equal(again.history_["train_loss"], alone.history_["train_loss"])
    assert together[0].history_["train_loss"].shape == (3,)


def test_early_stopping_holds_out_whole_descents_and_restores_best(gprv_data) -> None:
    """Held-out rows are whole descents disjoint from the fit rows; the kept weights are the best epoch's
    (their held-out loss equals the curve's minimum to 1e-4 relative; float32 training vs float64 check)."""
    (X, G, descent), _ = gprv_data
    fit_rows, held_rows, held = holdout_split(descent, 0.25, 3)
    assert held.size == 2 and np.intersect1d(descent[fit_rows], descent[held_rows]).size == 0
    assert fit_rows.size + held_rows.size == X.shape[0] and set(descent[held_rows]) == set(held)
    protocol = resolve_protocol("paper-es", epochs=12, patience=3, holdout_fraction=0.25, **{**TINY, "lr": 3e-2})
    reducer = DNNReducer(2, "minmax", protocol, random_state=1, split_seed=3, threads=1).fit(X, G, groups=descent)
    info, curve = reducer.training_info_, reducer.history_["holdout_loss"]
    assert info["holdout_descents"] == held.tolist() and info["n_holdout_rows"] == held_rows.size
    assert 1 <= info["best_epoch"] <= info["epochs_run"] <= 12
    assert info["best_epoch"] == int(np.argmin(curve)) + 1
    assert reducer.loss(X[held_rows], G[held_rows]) == pytest.approx(curve.min(), rel=1e-4)
    with pytest.raises(ValueError, match="groups="):
        DNNReducer(2, "minmax", protocol, threads=1).fit(X, G)


def test_pca_init_starts_at_the_pca_error() -> None:
    """init="pca": the first loss is PCA's with a least-squares linear encoder (1e-4 relative); when the PCA
    scores are linear in the features that is PCA's own error, and a frozen decoder stays U_sᵀ (exact)."""
    rng = np.random.default_rng(4)
    X = rng.uniform(-1.0, 1.0, (2000, 14))
    Gamma = np.column_stack([X[:, [0, 1, 6, 7, 12]] @ rng.standard_normal((5, 6)), X[:, 6] ** 2, X[:, 0] * X[:, 7], np.sin(X[:, 3])])
    protocol = resolve_protocol("paper-pca", epochs=1, freeze_decoder_epochs=1, **TINY)
    reducer = DNNReducer(4, "std", protocol, threads=1).fit(X, Gamma)
    Gb = reducer.normalizer_.transform(Gamma)
    Z = (features(X) - reducer.input_center_) * reducer.input_scale_
    mean = Gb.mean(axis=0)
    U = np.linalg.svd(Gb - mean, full_matrices=False)[2][:4].T
    Z1 = np.hstack([Z, np.ones((Z.shape[0], 1))])
    coef = np.linalg.lstsq(Z1, (Gb - mean) @ U, rcond=None)[0]
    start = np.mean(np.sum((mean + Z1 @ coef @ U.T - Gb) ** 2, axis=1))
    assert reducer.training_info_["initial"]["train_loss"] == pytest.approx(start, rel=1e-4)
    np.testing.assert_allclose(np.abs(reducer.decoder_weight_), np.abs(U.T), atol=1e-6)
    G_lin = X[:, [0, 1, 6, 7, 12]] @ rng.standard_normal((5, 7))
    fitted = DNNReducer(3, "std", protocol.replace(freeze_decoder_epochs=0), threads=1).fit(X, G_lin)
    pca_loss = pca_unexplained(3, G_lin) * np.mean(np.sum((fitted.normalizer_.transform(G_lin)) ** 2, axis=1))
    assert fitted.training_info_["initial"]["train_loss"] == pytest.approx(pca_loss, rel=1e-4, abs=1e-6)


# --- export ------------------------------------------------------------------------------------


def test_export_round_trip(gprv_embedding, gprv_data, tmp_path) -> None:
    """NumPy schedule = torch encoder (float64: 1e-10; float32: 1e-5 of scale); Γ̂ of matrices(θ̂) = the
    de-normalized decoder output (1e-10 relative) with the constant part elsewhere; model files round-trip."""
    (X, G, _), _ = gprv_data
    reducer = DNNReducer(3, "minmax", resolve_protocol("paper", epochs=2, **TINY), threads=1).fit(X, G, names=gprv_embedding.names)
    model = from_dnn(gprv_embedding, reducer)
    x, u = X[:, :12], X[:, 12:]
    theta = model.schedule(x, u)
    smap = reducer.scheduling_map_
    weights = {f"W{k}": W for k, W in enumerate(smap.hidden_weights)} | {f"b{k}": b for k, b in enumerate(smap.hidden_biases)}
    weights |= {"W_out": smap.out_weight, "b_out": smap.out_bias, "W_bypass": smap.bypass_weight}
    weights |= {"W_dec": reducer.decoder_weight_, "b_dec": reducer.decoder_bias_}
    Z = smap.normalized_features(X)
    for dtype, tol in ((torch.float32, 1e-5), (torch.float64, 1e-10)):
        net = ReferenceNetwork(weights, (16, 16), dtype)
        with torch.no_grad():
            ref = net.encode(torch.as_tensor(Z, dtype=dtype)).double().numpy()
            out = net(torch.as_tensor(Z, dtype=dtype)).double().numpy()
        np.testing.assert_allclose(theta, ref, atol=tol * np.abs(ref).max(), rtol=0)
    decoded = reducer.normalizer_.inverse_transform(out)
    A, B = model.matrices(theta)
    M = np.concatenate([A, B], axis=2)
    rows, cols = model._rows, model._cols
    scale = np.abs(decoded).max(axis=0)
    assert np.all(np.abs(M[:, rows, cols] - decoded) <= 1e-10 * scale)
    assert np.all(np.abs(M[:, rows, cols] - reducer.predict(X)) <= 1e-12 * scale)
    A0, B0, _ = gprv_embedding.constant_part()
    mask = np.ones(M.shape[1:], dtype=bool)
    mask[rows, cols] = False
    np.testing.assert_array_equal(M[:, mask], np.broadcast_to(np.hstack([A0, B0])[mask], (M.shape[0], mask.sum())))
    save_model(model, tmp_path)
    loaded = load_model(tmp_path)
    assert isinstance(loaded.scheduling_map, DNNSchedulingMap) and loaded.method == "dnn"
    np.testing.assert_array_equal(loaded.schedule(x, u), theta)
    np.testing.assert_array_equal(loaded.M, model.M)
    mat = scipy.io.loadmat(tmp_path / "model.mat")
    assert mat["map_hidden_weight_0"].shape == (17, 16) and str(mat["map_kind"][0]) == "dnn"


def test_saved_model_schedules_without_torch(gprv_embedding, gprv_data, tmp_path) -> None:
    """A saved DNN model loads and schedules in a process where importing torch fails (same θ̂, exact)."""
    (X, G, _), _ = gprv_data
    reducer = DNNReducer(2, "std", resolve_protocol("paper", epochs=1, **TINY), threads=1).fit(X, G, names=gprv_embedding.names)
    save_model(from_dnn(gprv_embedding, reducer), tmp_path)
    np.save(tmp_path / "X.npy", X[:50])
    np.save(tmp_path / "theta.npy", reducer.transform(X[:50]))
    script = textwrap.dedent(
        f"""
        import sys

        class NoTorch:
            def find_spec(self, name, path=None, target=None):
                if name == "torch" or name.startswith("torch."):
                    raise ImportError("torch is blocked in this process")

        sys.meta_path.insert(0, NoTorch())
        import numpy as np
        import lpvkit.reduction.dnn.scheduling_map
        from lpvkit.reduction import load_model
        X = np.load({str(tmp_path / "X.npy")!r})
        theta = load_model({str(tmp_path)!r}).schedule(X[:, :12], X[:, 12:])
        assert np.array_equal(theta, np.load({str(tmp_path / "theta.npy")!r})), "schedule differs"
        assert "torch" not in sys.modules
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


# --- command line ------------------------------------------------------------------------------


def write_pi(path, system, names, X, G, descent) -> None:
    """Write a Π table as the data stage does: descent_id, states, inputs, one column per Γ entry."""
    columns = {"descent_id": descent.astype(np.int32)}
    columns |= {s: X[:, k] for k, s in enumerate([*system.state_names, *system.input_names])}
    columns |= {name: G[:, j] for j, name in enumerate(names)}
    pq.write_table(pa.table(columns), path)


def run_cli(argv: list[str]) -> int:
    """Run `lpvkit <argv>` through this module's register() (the lead adds it to STAGE_MODULES)."""
    parser = argparse.ArgumentParser(prog="lpvkit")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.handler(args)


def test_cli_trains_cells_together_and_one_alone(gprv_system, gprv_embedding, gprv_data, tmp_path) -> None:
    """train-dnn writes request.json, training.json, model.npz/.mat and reduction.json per cell (the regions
    stage follows); a cell rebuilt alone equals the stacked one (M̂ and θ̂ to 1e-6 relative); early-stopping
    cells use the descent_id column."""
    (X, G, descent), (Xv, Gv, dv) = gprv_data
    names = gprv_embedding.names
    write_pi(tmp_path / "pi_train.parquet", gprv_system, names, X, G, descent)
    write_pi(tmp_path / "pi_validation.parquet", gprv_system, names, Xv, Gv, dv)
    common = ["train-dnn", "--train", str(tmp_path / "pi_train.parquet"), "--validation", str(tmp_path / "pi_validation.parquet")]
    common += ["--threads", "1", "--set", "epochs=2", "--set", "hidden=16,16", "--set", "batch_size=64", "--set", "patience=1"]
    cells = ["dnn/std/n1", "dnn/minmax/n2", "dnn-paper-es/minmax/n2"]
    assert run_cli([*common, "--threads", "2", "--out", str(tmp_path / "group"), "--cells", *cells]) == 0
    assert run_cli([*common, "--out", str(tmp_path / "alone"), "--cells", "dnn/minmax/n2"]) == 0
    files = ["model.mat", "model.npz", "reduction.json", "request.json", "training.json"]
    for cell in cells:
        folder = tmp_path / "group" / cell
        assert sorted(p.name for p in folder.iterdir()) == files
        record = json.loads((folder / "training.json").read_text())
        assert record["cell"] == cell and record["protocol"]["epochs"] == 2 and len(record["history"]["val_loss"]) == 2
        assert record["final"]["validation_loss"] > 0 and record["timings"]["group_train_time_s"] > 0
        summary = json.loads((folder / "reduction.json").read_text())
        assert summary["name"] == cell and summary["n_train"] == X.shape[0] and summary["n_validation"] == Xv.shape[0]
    assert sorted(p.name for p in (tmp_path / "alone/dnn/minmax/n2").iterdir()) == files
    record = json.loads((tmp_path / "group/dnn-paper-es/minmax/n2/training.json").read_text())
    assert record["protocol"]["early_stopping"] and len(record["training"]["holdout_descents"]) == 1
    group, alone = load_model(tmp_path / "group/dnn/minmax/n2"), load_model(tmp_path / "alone/dnn/minmax/n2")
    np.testing.assert_allclose(alone.M, group.M, rtol=1e-6, atol=1e-6 * np.abs(group.M).max())
    np.testing.assert_allclose(alone.schedule(Xv[:, :12], Xv[:, 12:]), group.schedule(Xv[:, :12], Xv[:, 12:]), rtol=1e-6, atol=1e-6)
    assert load_model(tmp_path / "group/dnn/std/n1").n_theta_hat == 1
    with pytest.raises(ValueError, match="lacks columns"):
        pq.write_table(pa.table({"r_x": X[:, 0]}), tmp_path / "bad.parquet")
        run_cli(["train-dnn", "--train", str(tmp_path / "bad.parquet"), "--cells", "dnn/std/n1", "--out", str(tmp_path)])


def test_cli_takes_stacked_cells_once_and_only_when_their_settings_match(gprv_system, gprv_embedding, gprv_data, tmp_path, capsys) -> None:
    """--from-stack moves a matching stacked cell into the sweep (newer than the manifest, used once); a cell
    whose settings differ from the stacked run is trained anew and the stacked entry is left alone."""
    (X, G, descent), (Xv, Gv, dv) = gprv_data
    write_pi(tmp_path / "pi_train.parquet", gprv_system, gprv_embedding.names, X, G, descent)
    common = ["train-dnn", "--train", str(tmp_path / "pi_train.parquet"), "--threads", "1"]
    common += ["--set", "epochs=2", "--set", "hidden=16,16", "--set", "batch_size=64"]
    stack, sweep, manifest = tmp_path / "stack", tmp_path / "sweep", tmp_path / "stack" / "manifest.json"
    cells = ["dnn/std/n1", "dnn/minmax/n2"]
    assert run_cli([*common, "--out", str(stack), "--cells", *cells, "--manifest", str(manifest)]) == 0
    assert json.loads(manifest.read_text())["cells"] == cells
    stacked = load_model(stack / "dnn/minmax/n2")
    progress = capsys.readouterr().out
    assert "epoch 2/2:" in progress and "cell-samples/s, ETA 0 s; median" in progress  # the last epoch always reports
    assert run_cli([*common, "--out", str(sweep), "--from-stack", str(stack), "--cells", *cells]) == 0
    assert capsys.readouterr().out.count("taken from the stacked training") == 2
    assert not (stack / "dnn/minmax/n2").exists() and manifest.is_file()
    for cell in cells:
        assert sorted(p.name for p in (sweep / cell).iterdir()) == ["model.mat", "model.npz", "reduction.json", "request.json", "training.json"]
        assert min(p.stat().st_mtime_ns for p in (sweep / cell).iterdir()) >= manifest.stat().st_mtime_ns
    np.testing.assert_array_equal(load_model(sweep / "dnn/minmax/n2").M, stacked.M)
    assert run_cli([*common, "--out", str(sweep), "--from-stack", str(stack), "--cells", "dnn/minmax/n2"]) == 0
    assert "1 cell(s) with protocol" in capsys.readouterr().out  # used once: a rerun trains the cell alone
    assert run_cli([*common, "--out", str(stack), "--cells", "dnn/std/n1"]) == 0
    assert run_cli([*common, "--set", "epochs=3", "--out", str(sweep), "--from-stack", str(stack), "--cells", "dnn/std/n1"]) == 0
    assert "taken from" not in capsys.readouterr().out
    assert (stack / "dnn/std/n1/reduction.json").is_file()
    assert json.loads((sweep / "dnn/std/n1/training.json").read_text())["protocol"]["epochs"] == 3

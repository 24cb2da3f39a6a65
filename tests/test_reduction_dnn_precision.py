"""The DNN trainer's backward precision: the bfloat16 products between hidden layers, and when "auto" uses them."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lpvkit.reduction.dnn import engine
from lpvkit.reduction.dnn.engine import StackedNetwork, Workspace, backward_dtype, cpu_has_native_bf16, train_stack, train_step
from lpvkit.reduction.dnn.protocol import DNNProtocol, resolve_protocol
from lpvkit.reduction.dnn.weights import ModelSpec

BF16_ULP = 2.0**-8  # bfloat16 keeps 8 significant bits: a rounded value is within half of this, relative


def as_bf16(array: torch.Tensor) -> np.ndarray:
    """The tensor rounded to bfloat16 (round to nearest even, torch's cast), as float64."""
    return array.to(torch.bfloat16).double().numpy()


def one_step(backward: torch.dtype) -> tuple[StackedNetwork, Workspace, torch.Tensor]:
    """One train_step of a 3-model stack (hidden 32 × 3, mixed n, two tables) with the given backward dtype."""
    rng = np.random.default_rng(4)
    F, P, N, b, hidden = 9, 13, 200, 48, (32, 32, 32)
    tables = [(rng.standard_normal((N, F)), rng.standard_normal((N, P))) for _ in range(2)]
    specs = [ModelSpec(3, 0, 1), ModelSpec(1, 1, 2), ModelSpec(5, 0, 3)]
    net = StackedNetwork(specs, F, hidden, P, torch.device("cpu"), torch.float32)
    ws = Workspace(net, b, torch.device("cpu"), torch.float32, backward=backward)
    Z_t, Y_t = (torch.as_tensor(np.concatenate([t[k] for t in tables]), dtype=torch.float32) for k in range(2))
    picks = np.concatenate([np.random.default_rng(10 + m).choice(N, b, replace=False) + s.table * N for m, s in enumerate(specs)])
    loss = torch.zeros(len(specs))
    train_step(net, ws, Z_t, Y_t, torch.as_tensor(picks), loss)
    return net, ws, loss


def test_bfloat16_backward_products_are_the_float32_ones_rounded() -> None:
    """With the bfloat16 backward, each hidden layer k ≥ 1's weight gradient is (actᵀ dz) of its operands rounded to
    bfloat16, to a bfloat16 ulp of the float64 product, and so is the gradient it passes down (dz Wᵀ); everything
    computed before the first such product (loss, decoder, readout and the top layer's bias gradients) is float32's
    bit for bit; the gradients further down are float32's to 2 % of their largest entry."""
    exact, _, exact_loss = one_step(torch.float32)
    net, ws, loss = one_step(torch.bfloat16)
    torch.testing.assert_close(loss, exact_loss, rtol=0, atol=0)
    for name in ("W_dec", "b_dec", "W_aug", "b_out", "b2"):
        torch.testing.assert_close(net.g[name], exact.g[name], rtol=0, atol=0)
    assert sorted(ws.low) == [1, 2] and all(t.dtype == torch.bfloat16 for low in ws.low.values() for t in low.values())
    for k, low in ws.low.items():
        act, dz, W = (low[name].double().numpy() for name in ("act", "dz", "W"))
        assert np.array_equal(act, as_bf16(ws.acts[k - 1])) and np.array_equal(W, as_bf16(net.p[f"W{k}"]))
        for got, product in ((net.g[f"W{k}"], np.swapaxes(act, 1, 2) @ dz), (low["dh"], dz @ np.swapaxes(W, 1, 2))):
            error = np.abs(got.double().numpy() - product)
            assert np.all(error <= BF16_ULP * np.abs(product) + 1e-30), error.max()
            assert got.abs().max() > 0
        # the layer below starts from that gradient, in float32: its dz = dh ∘ (1 − act²) (tanh's derivative)
        below = torch.ops.aten.tanh_backward(low["dh"].float(), ws.acts[k - 1])
        torch.testing.assert_close(ws.dh[k - 1], below, rtol=0, atol=0)
    for name in ("W0", "W1", "W2", "b0", "b1"):
        scale = exact.g[name].abs().max().item()
        assert 0 < (net.g[name] - exact.g[name]).abs().max().item() <= 0.02 * scale, name


def test_training_with_the_bfloat16_backward_reaches_the_float32_loss() -> None:
    """Three cells trained 8 epochs on a smooth rank-2 target (the paper's 4 × 128 network at its lr × 100, batch 64) end
    at validation losses within 0.2 % of the float32 backward's (the issue's bound for the paper protocol), each below a
    tenth of its start; the training record says which precision ran."""
    rng = np.random.default_rng(1)
    A = rng.standard_normal((12, 2)) @ rng.standard_normal((2, 20)) / 3.0  # rank 2: every cell can fit it
    Z, Zv = rng.standard_normal((3000, 12)), rng.standard_normal((1000, 12))
    Y, Yv = np.tanh(Z @ A), np.tanh(Zv @ A)
    specs = [ModelSpec(2, 0, 5), ModelSpec(4, 0, 6), ModelSpec(8, 0, 7)]
    finals = {}
    for precision in ("float32", "bfloat16"):
        protocol = resolve_protocol("paper", epochs=8, batch_size=64, lr=1e-3, backward_precision=precision)
        trained = train_stack(specs, [(Z, Y)], np.arange(Z.shape[0]), protocol, monitors={"val": [(Zv, Yv)]}, threads=1)
        assert all(t.info["backward_precision"] == precision for t in trained)
        final = np.array([t.history["val_loss"][-1] for t in trained])
        assert np.all(final < 0.1 * np.array([t.info["initial"]["val_loss"] for t in trained]))
        finals[precision] = final
    np.testing.assert_allclose(finals["bfloat16"], finals["float32"], rtol=0.002)  # 3e-5–1.3e-4 apart (2026-12-25)


def test_auto_is_bfloat16_only_on_a_cpu_with_native_bfloat16(monkeypatch, tmp_path) -> None:
    """`backward_dtype`: explicit settings as given (on any device); "auto" bfloat16 on a CPU whose flags name
    avx512_bf16 or amx_bf16, float32 on one without and on CUDA; an unknown setting is refused by the protocol."""
    cpu, cuda = torch.device("cpu"), torch.device("cuda")
    assert backward_dtype("float32", cpu) == torch.float32 and backward_dtype("bfloat16", cuda) == torch.bfloat16
    with_flag, without, empty = tmp_path / "with", tmp_path / "without", tmp_path / "empty"
    with_flag.write_text("processor\t: 0\nflags\t\t: fpu avx512f avx512_bf16 avx512_vnni\n")
    without.write_text("processor\t: 0\nflags\t\t: fpu avx2 avx512f\n")
    empty.write_text("")
    assert cpu_has_native_bf16(str(with_flag)) and not cpu_has_native_bf16(str(without))
    assert not cpu_has_native_bf16(str(empty)) and not cpu_has_native_bf16(str(tmp_path / "missing"))
    for native, expected in ((True, torch.bfloat16), (False, torch.float32)):
        monkeypatch.setattr(engine, "cpu_has_native_bf16", lambda native=native: native)
        assert backward_dtype("auto", cpu) == expected
        assert backward_dtype("auto", cuda) == torch.float32
    with pytest.raises(ValueError, match="unknown backward_precision 'float16'"):
        DNNProtocol(backward_precision="float16")
    assert DNNProtocol().backward_precision == "auto"

"""The one forward pass of the DNN network (lpvkit.reduction.dnn.forward) against its other implementations.

NumPy (`features`, `normalize`, `encode`, `decode`) is the reference. Held to it on random weights,
all in float64: the torch pass (`torch_features`, `torch_encode`, `torch_decode`, a stack of M networks)
and the numba kernel of the compiled flights
(`lpvkit.evaluation.kernels.mlp_theta`, reached through `compile_model`'s derivative). The MLflow module
built on the torch pass (`SchedulingEncoder`) is held to the map in tests/test_tracking.py.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
import torch

from lpvkit.reduction.dnn.forward import (
    GPRV_ANGLE_COLUMNS,
    decode,
    encode,
    feature_columns,
    features,
    normalize,
    readout_weight,
    torch_decode,
    torch_encode,
    torch_features,
)
from lpvkit.reduction.dnn.scheduling_map import DNNSchedulingMap
from lpvkit.reduction.lpv_model import AffineLPV

N_X, N_U = 12, 2  # the GPRV's [x u] layout: η in columns 3-5
# float64 products of widths <= 32 with O(1) terms: the implementations differ by summation order only,
# which bounds their difference by a few hundred ulps of the largest term.
RTOL = 1e-13


def random_network(rng: np.random.Generator, n_features: int, hidden: tuple[int, ...], n: int, n_out: int) -> dict:
    """Random weights of one network (W scaled by 1/sqrt(fan_in), so activations stay O(1))."""
    widths = (n_features, *hidden)
    return {
        "hidden_weights": [rng.normal(size=(a, b)) / np.sqrt(a) for a, b in pairwise(widths)],
        "hidden_biases": [0.3 * rng.normal(size=b) for b in hidden],
        "out_weight": rng.normal(size=(widths[-1], n)) / np.sqrt(widths[-1]),
        "out_bias": 0.3 * rng.normal(size=n),
        "bypass_weight": rng.normal(size=(n_features, n)) / np.sqrt(n_features),
        "decoder_weight": rng.normal(size=(n, n_out)),
        "decoder_bias": rng.normal(size=n_out),
    }


def random_map(seed: int, hidden: tuple[int, ...], n: int, angles: tuple[int, ...] = GPRV_ANGLE_COLUMNS):
    """(DNN map, its network, rows [x u]) with random weights and an input normalization fitted on the rows."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(300, N_X + N_U))
    X[:, list(angles)] = rng.uniform(-np.pi, np.pi, (300, len(angles)))
    F = features(X, angles)
    net = random_network(rng, F.shape[1], hidden, n, 5)
    smap = DNNSchedulingMap(angles, F.mean(axis=0), 1.0 / F.std(axis=0), net["hidden_weights"], net["hidden_biases"],
                            net["out_weight"], net["out_bias"], net["bypass_weight"], N_X + N_U)
    return smap, net, X


def stacked(arrays, bias: bool = False) -> torch.Tensor:
    """Float64 tensors of one network as a stack of one: a matrix (1, a, b), a bias (1, 1, b)."""
    a = np.asarray(arrays, dtype=np.float64)
    return torch.from_numpy(a.reshape(1, 1, -1) if bias else a[None])


def assert_close(got: np.ndarray, want: np.ndarray) -> None:
    """|got - want| <= RTOL · max(1, max|want|) everywhere."""
    np.testing.assert_allclose(got, want, rtol=0, atol=RTOL * max(1.0, float(np.abs(want).max())))


@pytest.mark.parametrize("angles", [GPRV_ANGLE_COLUMNS, (), (0, 7)])
def test_features_layout_is_head_sin_cos_tail_in_numpy_and_torch(angles):
    """φ = [head, sin(angles), cos(angles), tail] (exact in NumPy); the torch features equal it to 1 ulp-level (1e-15)."""
    X = np.random.default_rng(1).normal(size=(50, N_X + N_U))
    head, cols, tail = feature_columns(X.shape[1], angles)
    assert sorted([*head, *cols, *tail]) == list(range(X.shape[1])) and all(h < min(cols, default=99) for h in head)
    F = features(X, angles)
    np.testing.assert_array_equal(F, np.hstack([X[:, head], np.sin(X[:, cols]), np.cos(X[:, cols]), X[:, tail]]))
    T = torch_features(torch.from_numpy(X), *(torch.from_numpy(c.astype(np.int64)) for c in (head, cols, tail))).numpy()
    np.testing.assert_allclose(T, F, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="distinct columns"):
        feature_columns(X.shape[1], (3, 3))


@pytest.mark.parametrize("hidden", [(), (16,), (32, 16, 8)])
def test_torch_forward_equals_numpy_forward_float64(hidden):
    """θ̂ and Γ̄̂ of torch_encode / torch_decode (float64, a stack of one) = encode / decode to 1e-13 of max(1, |θ̂|)."""
    smap, net, X = random_map(2, hidden, 3)
    Z = smap.normalized_features(X)
    theta = encode(Z, net["hidden_weights"], net["hidden_biases"], net["out_weight"], net["out_bias"], net["bypass_weight"])
    gamma = decode(theta, net["decoder_weight"], net["decoder_bias"])
    readout = stacked(readout_weight(net["out_weight"], net["bypass_weight"]))
    with torch.no_grad():
        t_theta = torch_encode(torch.from_numpy(Z)[None], [stacked(W) for W in net["hidden_weights"]],
                               [stacked(b, bias=True) for b in net["hidden_biases"]], readout, stacked(net["out_bias"], bias=True))
        t_gamma = torch_decode(t_theta, stacked(net["decoder_weight"]), stacked(net["decoder_bias"], bias=True))
    assert t_theta.shape == (1, X.shape[0], 3) and t_gamma.dtype == torch.float64
    assert_close(t_theta[0].numpy(), theta)
    assert_close(t_gamma[0].numpy(), gamma)
    assert_close(smap.encode(Z), theta)  # the map is this forward pass
    assert np.abs(theta).max() > 0.1  # a non-trivial output


def test_a_stack_of_networks_is_each_network_alone():
    """torch_encode over M = 3 stacked networks (same widths) = each network's NumPy encode, to 1e-13."""
    rng = np.random.default_rng(3)
    nets = [random_network(rng, 17, (8, 8), 2, 4) for _ in range(3)]
    Z = rng.normal(size=(3, 40, 17))
    stack = lambda key: torch.from_numpy(np.stack([np.asarray(n[key]) for n in nets]))  # noqa: E731
    layer = lambda key, k: torch.from_numpy(np.stack([n[key][k] for n in nets]))  # noqa: E731
    readout = torch.from_numpy(np.stack([readout_weight(n["out_weight"], n["bypass_weight"]) for n in nets]))
    theta = torch_encode(torch.from_numpy(Z), [layer("hidden_weights", k) for k in range(2)],
                         [layer("hidden_biases", k)[:, None] for k in range(2)], readout, stack("out_bias")[:, None]).numpy()
    for m, n in enumerate(nets):
        assert_close(theta[m], encode(Z[m], n["hidden_weights"], n["hidden_biases"], n["out_weight"], n["out_bias"], n["bypass_weight"]))


def test_normalize_is_the_same_arithmetic_for_arrays_and_tensors():
    """(φ - c) ⊙ s on arrays and on float64 tensors: bitwise equal."""
    rng = np.random.default_rng(4)
    F, c, s = rng.normal(size=(20, 5)), rng.normal(size=5), rng.uniform(0.5, 2.0, 5)
    got = normalize(torch.from_numpy(F), torch.from_numpy(c), torch.from_numpy(s)).numpy()
    np.testing.assert_array_equal(got, normalize(F, c, s))


@pytest.mark.parametrize("hidden", [(), (32, 32, 32, 32), (16, 8, 24)])
def test_numba_mlp_theta_equals_numpy_forward(hidden):
    """The compiled flights' MLP kernel (numba, fastmath reassociation) gives the NumPy θ̂ to 1e-13 of max(1, |θ̂|).

    θ̂ is read off the compiled derivative of a model built to expose it: M̂_0 = 0 and M̂_k = e_k e_{n_x}ᵀ
    (θ̂_k times the first input), flown at u_0 = 1, so ẋ_k = θ̂_k exactly and ẋ_k = 0 for k ≥ n.
    """
    from lpvkit.evaluation.compiled import compile_model

    n = 3
    smap, _, X = random_map(6, hidden, n)
    M = np.zeros((n, N_X, N_X + N_U))
    M[np.arange(n), np.arange(n), N_X] = 1.0
    entries = [("B", k, 0) for k in range(n)]
    model = AffineLPV(np.zeros((N_X, N_X + N_U)), M, [f"B[{k},0]" for k in range(n)], entries, smap, "dnn")
    x, u = X[:, :N_X], X[:, N_X:].copy()
    u[:, 0] = 1.0
    derivative = compile_model(model)(x, u)
    assert compile_model(model).family == "mlp"
    Z = smap.normalized_features(np.hstack([x, u]))
    theta = encode(Z, smap.hidden_weights, smap.hidden_biases, smap.out_weight, smap.out_bias, smap.bypass_weight)
    assert_close(derivative[:, :n], theta)
    np.testing.assert_array_equal(derivative[:, n:], 0.0)

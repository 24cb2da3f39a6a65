"""The textbook DNN trainer the tests hold the stacked engine to: torch autograd and torch.optim.Adam.

`ReferenceNetwork` is one network (torch parameters, the torch forward pass of
`lpvkit.reduction.dnn.forward` as a stack of one, gradients by autograd); `train_reference` trains it
with torch.optim.Adam and the ℓ2 penalty added to the loss. Same initial weights and shuffles as the
engine gives a `ModelSpec`, so the hand-written backward and fused Adam of `engine.train_step` /
`FlatAdam` must reach the same weights (to float32 round-off).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import torch
from numpy.typing import NDArray

from lpvkit.reduction.dnn.engine import resolve_threads
from lpvkit.reduction.dnn.forward import readout_weight, torch_decode, torch_encode
from lpvkit.reduction.dnn.protocol import DNNProtocol
from lpvkit.reduction.dnn.weights import ModelSpec, initial_weights, shuffle_generator


class ReferenceNetwork(torch.nn.Module):
    """The textbook single network (torch parameters, autograd): the baseline the stacked trainer must match."""

    def __init__(self, weights: dict[str, NDArray[np.float64]], hidden: Sequence[int], dtype: torch.dtype = torch.float32) -> None:
        """Build the parameters from unpadded weights (as `initial_weights` returns them)."""
        super().__init__()
        as_param = lambda a: torch.nn.Parameter(torch.as_tensor(np.asarray(a), dtype=dtype).clone())  # noqa: E731
        self.weights = torch.nn.ParameterList([as_param(weights[f"W{k}"]) for k in range(len(hidden))])
        self.biases = torch.nn.ParameterList([as_param(weights[f"b{k}"]) for k in range(len(hidden))])
        self.W_out, self.b_out, self.W_bypass = as_param(weights["W_out"]), as_param(weights["b_out"]), as_param(weights["W_bypass"])
        self.W_dec, self.b_dec = as_param(weights["W_dec"]), as_param(weights["b_dec"])

    def encode(self, Z: torch.Tensor) -> torch.Tensor:
        """Return θ̂ (N, n) for normalized features Z (N, F)."""
        row = lambda b: b.view(1, 1, -1)  # noqa: E731
        theta = torch_encode(
            Z.unsqueeze(0), [W.unsqueeze(0) for W in self.weights], [row(b) for b in self.biases],
            readout_weight(self.W_out, self.W_bypass).unsqueeze(0), row(self.b_out),
        )
        return theta[0]

    def forward(self, Z: torch.Tensor) -> torch.Tensor:
        """Return the normalized Γ̄̂ (N, n_Π)."""
        return torch_decode(self.encode(Z).unsqueeze(0), self.W_dec.unsqueeze(0), self.b_dec.view(1, 1, -1))[0]

    def penalty(self) -> torch.Tensor:
        """Return Σ‖W‖_F² over every weight matrix (not the biases)."""
        return sum(W.square().sum() for W in [*self.weights, self.W_out, self.W_bypass, self.W_dec])

    def export(self) -> dict[str, NDArray[np.float64]]:
        """Return the weights as float64 arrays keyed as `initial_weights`."""
        get = lambda t: t.detach().to(torch.float64).numpy().copy()  # noqa: E731
        out = {f"W{k}": get(W) for k, W in enumerate(self.weights)}
        out.update({f"b{k}": get(b) for k, b in enumerate(self.biases)})
        out.update(W_out=get(self.W_out), b_out=get(self.b_out), W_bypass=get(self.W_bypass), W_dec=get(self.W_dec), b_dec=get(self.b_dec))
        return out


def train_reference(
    spec: ModelSpec,
    Z: NDArray[np.float64],
    Y: NDArray[np.float64],
    protocol: DNNProtocol,
    threads: int | None = None,
    max_steps: int | None = None,
) -> tuple[dict[str, NDArray[np.float64]], float, int]:
    """Train one network the textbook way on all rows of (Z, Γ̄); return (weights, seconds, steps).

    Same initial weights and the same per-epoch shuffles as `train_stack` gives the spec; the loss is
    eq. 11 plus λ·Σ‖W‖² built with autograd, torch.optim.Adam (PyTorch's default implementation) on the
    module's parameters. Supports the constant and scheduled learning rates; no early stopping.
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(resolve_threads(threads))
    try:
        model = ReferenceNetwork(initial_weights(spec, Z.shape[1], protocol.hidden, Y.shape[1]), protocol.hidden)
        opt = torch.optim.Adam(model.parameters(), lr=protocol.lr, betas=protocol.betas, eps=protocol.eps)
        Zt, Yt = torch.as_tensor(Z, dtype=torch.float32), torch.as_tensor(Y, dtype=torch.float32)
        rng = shuffle_generator(spec.seed)
        N, B = Z.shape[0], protocol.batch_size
        total = protocol.epochs * -(-N // B)
        step, start = 0, time.perf_counter()
        for _ in range(protocol.epochs):
            perm = torch.from_numpy(rng.permutation(N))
            for a in range(0, N, B):
                if max_steps is not None and step >= max_steps:
                    break
                for group in opt.param_groups:
                    group["lr"] = protocol.lr_at(step, total)
                idx = perm[a : a + B]
                loss = (model(Zt[idx]) - Yt[idx]).square().sum(dim=1).mean() + protocol.l2 * model.penalty()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                step += 1
        return model.export(), time.perf_counter() - start, step
    finally:
        torch.set_num_threads(previous)

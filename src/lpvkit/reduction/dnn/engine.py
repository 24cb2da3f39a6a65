"""The DNN training engine (torch): several networks trained in one process as one stacked network.

What it holds: the torch thread and device setup (`resolve_threads`, `resolve_device`,
`resolve_workers`), the stacked network (`StackedNetwork`) with its hand-written training step
(`Workspace`, `train_step`), Adam (`FlatAdam`), the CUDA-graph step (`CudaGraphStep`) and the training
loop (`train_stack`). Initial weights and shuffles come from `weights`, the forward pass of the
monitor losses from `forward`; it imports nothing of the estimator.

M networks (cells) train together on the same rows, each with its own weights, its own seeded
shuffling (so its own batches) and its own Adam state. Parameters are stacked along a leading model
axis and every layer is one batched matrix product (torch.bmm / baddbmm) over the M models; the bottleneck
is as wide as the group's largest n_θ̂ rounded up to a multiple of 16 (thin products are slow), and each
cell carries zero columns beyond its own n_θ̂ there (output layer, bypass, bias) and zero decoder rows.
Those stay exactly zero: their gradients are zero (they meet zero weights on both sides) and the ℓ2 term
2λW of a zero weight is zero, so a padded cell computes the same function as the cell trained alone.

The training step's forward and backward passes are written out by hand (no autograd graph): each step
is about 40 kernels writing into preallocated buffers, which keeps the host overhead small. On CPU the
models are dealt to one sub-stack per thread, trained concurrently in Python threads (see
`train_stack`). On CUDA the whole full-batch step, Adam included, is captured once as a CUDA graph and
replayed (`CudaGraphStep`; it falls back to eager steps if the capture raises). The tests check the
hand-written gradients against a textbook autograd trainer (tests/dnn_reference.py). Adam is
PyTorch's fused kernel (`FlatAdam`) on four flat tensors (encoder weights, encoder biases, decoder
weight, decoder bias) with weight_decay = 2λ on the weight groups, which is exactly the gradient of
λ·Σ‖W‖² added to the loss (classic L2, not AdamW).

The backward pass's products between hidden layers (each one's weight gradient and the gradient it passes
down: six of the paper network's nine 128 × 128 products per step) run in bfloat16 where the protocol's
`backward_precision` asks for it (`backward_dtype`; "auto" does on a CPU with native bfloat16 dot products):
their float32 operands are rounded to bfloat16, MKL accumulates in float32, and the results, rounded to
bfloat16, are stored in float32 (`_low_precision_products`). On this project's 2-core machine (AVX512_BF16) a
128 × 128 product of 10 models takes ~150 µs in bfloat16 against ~570 µs in float32. The forward pass, the
loss, the thin products and Adam stay float32, so the loss minimized is float32's and only the gradient's
direction carries the rounding (~0.4 %): `benchmarks/train_dnn.py` compares both.

The data term is the protocol's loss, one for the whole stack: "gamma" (eq. 11, the residual
e = Γ̄̂ - Γ̄ itself) or "xdot" (the ẋ loss: per-row weights Z beside Γ̄ and the 0/1 grouping S of the
entries by state row, r̃ = (e ∘ Z) S, loss Σ‖r̃‖², ∂/∂Γ̄̂ = 2 (r̃ Sᵀ) ∘ Z; see
`training_data.XdotLayout`). The gamma path runs exactly the kernels it ran before the ẋ loss existed.

Deterministic on CPU for a fixed thread count: initial weights and shuffles come from NumPy generators
seeded per model, and no reduction depends on timing.
"""

from __future__ import annotations

import functools
import os
import time
from concurrent.futures import ThreadPoolExecutor
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from .forward import readout_weight, torch_decode, torch_encode
from .protocol import DNNProtocol
from .weights import ModelSpec, TrainedWeights, initial_weights, shuffle_generator

_tanh_backward = torch.ops.aten.tanh_backward.grad_input
_BOTTLENECK_MULTIPLE = 16


def _tanh_layer(h: torch.Tensor, W: torch.Tensor, b: torch.Tensor, out: torch.Tensor, minus_one: torch.Tensor) -> torch.Tensor:
    """Write tanh(h W + b) into `out` (batched over the model axis) as 2 σ(2 (h W + b)) - 1.

    tanh(a) = 2 σ(2a) - 1 exactly; in float32 it is within 3e-7 (absolute) of tanh in float64, where torch.tanh
    is within 1.2e-7: two roundings of values up to 2, below what the float32 matmul before it carries. On CPU torch's tanh costs about 2 ns per
    element against 0.2 ns for sigmoid (torch 2.13, AVX-512), a fifth of the paper protocol's step
    (benchmarks/train_dnn.py). 2s - 1 is one add with alpha = 2 onto a preallocated -1 (`Workspace.minus_one`:
    nothing is allocated per step, so a CUDA graph can capture it).

    Parameters
    ----------
    h : torch.Tensor, shape (M, b, a)
        The layer's input.
    W : torch.Tensor, shape (M, a, c)
        Its weights.
    b : torch.Tensor, shape (M, 1, c)
        Its biases.
    out : torch.Tensor, shape (M, b, c)
        Where the activation is written.
    minus_one : torch.Tensor, shape ()
        -1 in `out`'s dtype, on its device.

    Returns
    -------
    torch.Tensor
        `out`.
    """
    torch.bmm(h, W, out=out)  # not baddbmm: into the strided view of the last layer, CPU baddbmm loops over the models
    out.add_(b).mul_(2.0).sigmoid_()
    return torch.add(minus_one, out, alpha=2.0, out=out)


def resolve_threads(threads: int | None = None) -> int:
    """Return the torch thread count: `threads`, else $OMP_NUM_THREADS, else torch's current setting.

    Parameters
    ----------
    threads : int, optional
        Threads asked for (>= 1).

    Returns
    -------
    int
        The thread count.
    """
    if threads is None:
        env = os.environ.get("OMP_NUM_THREADS", "").strip()
        threads = int(env) if env.isdigit() and int(env) > 0 else torch.get_num_threads()
    if int(threads) < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    return int(threads)


def resolve_device(device: str | torch.device = "auto") -> torch.device:
    """Return the torch device: "auto" picks CUDA when present, else the CPU.

    Parameters
    ----------
    device : str or torch.device, default "auto"
        "auto", "cpu", "cuda", "cuda:1", ...

    Returns
    -------
    torch.device
        The device.
    """
    if str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


BF16_FLAGS = ("avx512_bf16", "amx_bf16")
"""CPU flags (Linux /proc/cpuinfo) of native bfloat16 dot products: where "auto" uses bfloat16 in the backward pass."""


@functools.cache
def cpu_has_native_bf16(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """Whether the CPU advertises native bfloat16 dot products (`BF16_FLAGS`); False where that cannot be read.

    Parameters
    ----------
    cpuinfo : str, default "/proc/cpuinfo"
        The file listing the CPU's flags (Linux).

    Returns
    -------
    bool
        True if a line of flags names one of `BF16_FLAGS`.
    """
    try:
        with open(cpuinfo) as file:
            flags = next((line.split(":", 1)[1].split() for line in file if line.startswith("flags")), [])
    except (OSError, IndexError):
        return False
    return any(flag in flags for flag in BF16_FLAGS)


def backward_dtype(precision: str, device: torch.device) -> torch.dtype:
    """The dtype of the backward pass's products between hidden layers for a protocol's `backward_precision`.

    Parameters
    ----------
    precision : {"auto", "float32", "bfloat16"}
        The protocol setting: "auto" is bfloat16 on a CPU with native bfloat16 dot products
        (`cpu_has_native_bf16`), float32 elsewhere (CUDA included).
    device : torch.device
        The training device.

    Returns
    -------
    torch.dtype
        torch.bfloat16 or torch.float32.
    """
    if precision == "auto":
        precision = "bfloat16" if device.type == "cpu" and cpu_has_native_bf16() else "float32"
    return {"float32": torch.float32, "bfloat16": torch.bfloat16}[precision]  # a protocol's value: checked there


def train_flop_per_sample(n_features: int, hidden: Sequence[int], n: int, n_out: int) -> int:
    """Return the training FLOP of one sample for one network: 6 × multiply-adds of all weight matrices.

    2 FLOP per multiply-add forward and twice that backward (input and weight gradients), the usual
    3× rule; biases, tanh and Adam are not counted (they are what separates a run from the roofline).

    Parameters
    ----------
    n_features : int
        Input features.
    hidden : sequence of int
        Hidden layer widths.
    n : int
        n_θ̂.
    n_out : int
        Decoded entries n_Π.

    Returns
    -------
    int
        FLOP per training sample.
    """
    widths = [n_features, *hidden]
    macs = sum(a * b for a, b in zip(widths[:-1], widths[1:])) + (widths[-1] + n_features) * n + n * n_out
    return 6 * macs


class StackedNetwork:
    """M networks with parameters stacked on a model axis, views into four flat tensors (Adam's groups).

    Parameters
    ----------
    specs : sequence of ModelSpec
        The M networks (their n, seeds and initial-weight overrides).
    n_features : int
        Input features F.
    hidden : sequence of int
        Hidden layer widths (shared by the stack).
    n_out : int
        Decoded entries P = n_Π.
    device : torch.device
        Where the parameters live.
    dtype : torch.dtype, default torch.float32
        Parameter dtype.
    """

    def __init__(
        self,
        specs: Sequence[ModelSpec],
        n_features: int,
        hidden: Sequence[int],
        n_out: int,
        device: torch.device,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        """Allocate the stacked parameters and copy each model's (padded) initial weights in."""
        self.M, self.F, self.hidden, self.P = len(specs), n_features, tuple(hidden), n_out
        self.n = [s.n for s in specs]
        # the bottleneck's width: the largest n rounded up to a multiple of 16, zero columns beyond each model's n;
        # MKL's batched sgemm runs the thin (b × 142) @ (142 × n) products 2.6× faster at 16 columns than at 10
        self.n_width = -(-max(self.n) // _BOTTLENECK_MULTIPLE) * _BOTTLENECK_MULTIPLE
        self.L = len(self.hidden)
        self.H_last = self.hidden[-1] if self.hidden else n_features
        widths = [n_features, *self.hidden]
        shapes = {
            "enc_w": [(f"W{k}", (a, b)) for k, (a, b) in enumerate(zip(widths[:-1], widths[1:]))]
            + [("W_aug", (self.H_last + n_features, self.n_width))],
            "enc_b": [(f"b{k}", (1, b)) for k, b in enumerate(self.hidden)] + [("b_out", (1, self.n_width))],
            "dec_w": [("W_dec", (self.n_width, n_out))],
            "dec_b": [("b_dec", (1, n_out))],
        }
        self.flat: dict[str, torch.Tensor] = {}
        self.grad: dict[str, torch.Tensor] = {}
        self.p: dict[str, torch.Tensor] = {}
        self.g: dict[str, torch.Tensor] = {}
        for group, items in shapes.items():
            size = sum(self.M * a * b for _, (a, b) in items)
            flat = torch.zeros(size, device=device, dtype=dtype)
            self.flat[group], self.grad[group] = flat, torch.zeros_like(flat)
            offset = 0
            for name, (a, b) in items:
                count = self.M * a * b
                self.p[name] = flat[offset : offset + count].view(self.M, a, b)
                self.g[name] = self.grad[group][offset : offset + count].view(self.M, a, b)
                offset += count
        for m, spec in enumerate(specs):
            self.load(m, initial_weights(spec, n_features, self.hidden, n_out))

    def load(self, m: int, w: dict[str, NDArray[np.float64]]) -> None:
        """Copy one model's unpadded weights into slot m (zeros beyond its n).

        Parameters
        ----------
        m : int
            The slot.
        w : dict of str to ndarray
            The weights, keyed as `weights.initial_weights`.
        """
        n = self.n[m]
        with torch.no_grad():
            for k in range(self.L):
                self.p[f"W{k}"][m].copy_(torch.as_tensor(w[f"W{k}"]))
                self.p[f"b{k}"][m, 0].copy_(torch.as_tensor(w[f"b{k}"]))
            aug = np.zeros((self.H_last + self.F, self.n_width))
            aug[:, :n] = readout_weight(w["W_out"], w["W_bypass"])
            self.p["W_aug"][m].copy_(torch.as_tensor(aug))
            self.p["b_out"][m].zero_()
            self.p["b_out"][m, 0, :n].copy_(torch.as_tensor(w["b_out"]))
            self.p["W_dec"][m].zero_()
            self.p["W_dec"][m, :n].copy_(torch.as_tensor(w["W_dec"]))
            self.p["b_dec"][m, 0].copy_(torch.as_tensor(w["b_dec"]))

    def export(self, m: int, params: dict[str, torch.Tensor] | None = None) -> dict[str, NDArray[np.float64]]:
        """Return model m's unpadded weights as float64 arrays.

        Parameters
        ----------
        m : int
            The slot.
        params : dict of str to torch.Tensor, optional
            Stacked parameters to read (a `snapshot`); default the live ones.

        Returns
        -------
        dict of str to ndarray
            The weights, keyed as `weights.initial_weights`.
        """
        p = self.p if params is None else params
        n = self.n[m]
        get = lambda name: p[name][m].detach().to("cpu", torch.float64).numpy()  # noqa: E731
        out = {f"W{k}": get(f"W{k}") for k in range(self.L)}
        out.update({f"b{k}": get(f"b{k}")[0] for k in range(self.L)})
        aug = get("W_aug")
        out["W_out"], out["W_bypass"] = aug[: self.H_last, :n].copy(), aug[self.H_last :, :n].copy()
        out["b_out"] = get("b_out")[0, :n].copy()
        out["W_dec"], out["b_dec"] = get("W_dec")[:n].copy(), get("b_dec")[0].copy()
        return out

    def snapshot(self) -> dict[str, torch.Tensor]:
        """Return a copy of all stacked parameters.

        Returns
        -------
        dict of str to torch.Tensor
            Parameter name to a detached clone.
        """
        return {k: v.detach().clone() for k, v in self.p.items()}

    @torch.no_grad()
    def forward(self, Z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Return θ̂ and Γ̄̂ of every model (`forward.torch_encode`, `forward.torch_decode`), allocating freely.

        Parameters
        ----------
        Z : torch.Tensor, shape (M, b, F)
            Normalized features of each model's rows.

        Returns
        -------
        theta : torch.Tensor, shape (M, b, n_width)
            θ̂ (zero beyond each model's n).
        gamma : torch.Tensor, shape (M, b, P)
            Γ̄̂.
        """
        p = self.p
        theta = torch_encode(Z, [p[f"W{k}"] for k in range(self.L)], [p[f"b{k}"] for k in range(self.L)], p["W_aug"], p["b_out"])
        return theta, torch_decode(theta, p["W_dec"], p["b_dec"])

    @torch.no_grad()
    def losses(
        self, Z: torch.Tensor, Y: torch.Tensor, chunk: int, W: torch.Tensor | None = None, S: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Return each model's loss in row chunks: eq. 11 mean_rows ‖Γ̄̂ - Γ̄‖², or with W and S the ẋ loss.

        The ẋ loss is mean_rows ‖((Γ̄̂ - Γ̄) ∘ W) S‖² = mean_rows Σ_i ((ẋ̂_i - ẋ_i) / s_i)².

        Parameters
        ----------
        Z : torch.Tensor, shape (M, N, F)
            Normalized features.
        Y : torch.Tensor, shape (M, N, P)
            Normalized targets Γ̄.
        chunk : int
            Rows per forward pass.
        W : torch.Tensor, shape (M, N, P), optional
            ẋ-loss weights z_j of the rows (`training_data.xdot_weights`).
        S : torch.Tensor, shape (P, n_x), optional
            0/1 grouping of the entries by state row (with W).

        Returns
        -------
        torch.Tensor, shape (M,)
            The losses (dimensionless), float64.
        """
        total = torch.zeros(self.M, device=Z.device, dtype=torch.float64)
        for a in range(0, Z.shape[1], chunk):
            _, out = self.forward(Z[:, a : a + chunk])
            res = out - Y[:, a : a + chunk]
            if W is not None:
                res = (res * W[:, a : a + chunk]) @ S
            total += res.square().sum(dim=(1, 2), dtype=torch.float64)
        return total / max(Z.shape[1], 1)


class FlatAdam:
    """Adam on a stack's four flat groups through PyTorch's fused kernel, with little Python per step.

    The same update as torch.optim.Adam(fused=True): per group one step counter, first and second
    moments, weight_decay = 2λ on the weight groups (the gradient of λ·Σ‖W‖² in the loss) and 0 on the
    biases. Calling the kernel directly instead of through torch.optim keeps the interpreter (and the
    GIL the worker threads share) out of the way: about 5 calls per step instead of a few hundred
    Python lines. On CUDA the learning rates and steps are device tensors, so a CUDA graph can replay it.

    Parameters
    ----------
    net : StackedNetwork
        The stack whose flat groups it updates.
    protocol : DNNProtocol
        lr, betas, eps and l2.
    """

    def __init__(self, net: StackedNetwork, protocol: DNNProtocol) -> None:
        """Allocate the moments and counters of each flat group."""
        if not hasattr(torch, "_fused_adam_"):
            raise RuntimeError(f"torch {torch.__version__} has no fused Adam kernel: lpvkit's DNN trainer needs torch >= 2.4")
        self.beta1, self.beta2 = protocol.betas
        self.eps = protocol.eps
        self.param_groups: list[dict[str, Any]] = []
        for name, flat in net.flat.items():
            cuda = flat.device.type == "cuda"
            self.param_groups.append(
                {
                    "name": name,
                    "params": [flat],
                    "grads": [net.grad[name]],
                    "exp_avg": [torch.zeros_like(flat)],
                    "exp_avg_sq": [torch.zeros_like(flat)],
                    "step": [torch.zeros((), dtype=torch.float32, device=flat.device)],
                    "lr": torch.tensor(protocol.lr, dtype=torch.float32, device=flat.device) if cuda else protocol.lr,
                    "weight_decay": 2.0 * protocol.l2 if name.endswith("_w") else 0.0,
                }
            )
        self._steps = [g["step"][0] for g in self.param_groups]

    def step(self) -> None:
        """Apply one Adam update to every group."""
        torch._foreach_add_(self._steps, 1)
        for g in self.param_groups:
            torch._fused_adam_(
                g["params"], g["grads"], g["exp_avg"], g["exp_avg_sq"], [], g["step"], lr=g["lr"], beta1=self.beta1,
                beta2=self.beta2, weight_decay=g["weight_decay"], eps=self.eps, amsgrad=False, maximize=False,
            )

    def reset(self) -> None:
        """Zero the moments and step counters (the state before the first step)."""
        with torch.no_grad():
            for g in self.param_groups:
                g["exp_avg"][0].zero_()
                g["exp_avg_sq"][0].zero_()
                g["step"][0].zero_()


class Workspace:
    """Preallocated buffers of one training step for a batch of b rows per model.

    Parameters
    ----------
    net : StackedNetwork
        The stack (its sizes).
    b : int
        Rows per model in the batch.
    device : torch.device
        Where the buffers live.
    dtype : torch.dtype
        Their dtype.
    n_states : int, default 0
        Columns of the ẋ loss's grouping S (its per-state residuals); 0 for the Γ loss.
    backward : torch.dtype, optional
        The dtype of the backward products between hidden layers (`backward_dtype`); default `dtype`. With
        another, buffers for their operands and results in it (`low`: layer k ≥ 1 → its five buffers).
    """

    def __init__(self, net: StackedNetwork, b: int, device: torch.device, dtype: torch.dtype, n_states: int = 0,
                 backward: torch.dtype | None = None) -> None:
        """Allocate the gathered rows, activations, the [h_L | Z] block and the backward buffers."""
        M = net.M
        self.Z = torch.empty(M, b, net.F, device=device, dtype=dtype)
        self.Y = torch.empty(M, b, net.P, device=device, dtype=dtype)
        self.acts = [torch.empty(M, b, h, device=device, dtype=dtype) for h in net.hidden[:-1]]
        self.cat = torch.empty(M, b, net.H_last + net.F, device=device, dtype=dtype)
        self.theta = torch.empty(M, b, net.n_width, device=device, dtype=dtype)
        self.res = torch.empty(M, b, net.P, device=device, dtype=dtype)
        self.dtheta = torch.empty(M, b, net.n_width, device=device, dtype=dtype)
        self.dh = [torch.empty(M, b, h, device=device, dtype=dtype) for h in net.hidden]
        self.sq = torch.empty(M, device=device, dtype=dtype)
        self.minus_one = torch.tensor(-1.0, device=device, dtype=dtype)
        if n_states:
            self.W = torch.empty(M, b, net.P, device=device, dtype=dtype)
            self.r = torch.empty(M, b, n_states, device=device, dtype=dtype)
        self.low: dict[int, dict[str, torch.Tensor]] = {}
        if backward is not None and backward != dtype:
            for k in range(1, net.L):
                a, c = net.hidden[k - 1], net.hidden[k]
                shapes = {"dz": (M, b, c), "act": (M, b, a), "W": (M, a, c), "gW": (M, a, c), "dh": (M, b, a)}
                self.low[k] = {name: torch.empty(shape, device=device, dtype=backward) for name, shape in shapes.items()}


def train_step(
    net: StackedNetwork,
    ws: Workspace,
    Z_table: torch.Tensor,
    Y_table: torch.Tensor,
    index: torch.Tensor,
    loss_sum: torch.Tensor,
    W_table: torch.Tensor | None = None,
    S: torch.Tensor | None = None,
) -> None:
    """Gather the rows of a batch, run forward and backward into net.g, add Σ‖residual‖² to loss_sum.

    The forward pass is `forward.torch_encode`'s, fused with the hand-written backward into the
    workspace's buffers (the tests hold the result to autograd's). With W_table and S the residual is
    the ẋ loss's r̃ = (e ∘ Z) S and the output gradient 2 (r̃ Sᵀ) ∘ Z / b; without, e = Γ̄̂ - Γ̄ and 2 e / b.

    Parameters
    ----------
    net : StackedNetwork
        The stack.
    ws : Workspace
        Buffers for b = index.numel() / M rows per model.
    Z_table : torch.Tensor, shape (T·N, F)
        Normalized features of every table, stacked.
    Y_table : torch.Tensor, shape (T·N, P)
        Normalized targets of every table, stacked.
    index : torch.Tensor of int64, shape (M·b,)
        Rows of the tables, model by model.
    loss_sum : torch.Tensor, shape (M,)
        Accumulator of each model's summed squared residuals.
    W_table : torch.Tensor, shape (T·N, P), optional
        ẋ-loss weights of every table, stacked (the ẋ loss; ws must have n_states = S's columns).
    S : torch.Tensor, shape (P, n_x), optional
        0/1 grouping of the entries by state row (with W_table).
    """
    M, L = net.M, net.L
    b = index.numel() // M
    Z, Y = ws.Z, ws.Y
    torch.index_select(Z_table, 0, index, out=Z.view(M * b, -1))
    torch.index_select(Y_table, 0, index, out=Y.view(M * b, -1))
    p, g = net.p, net.g
    ws.cat[:, :, net.H_last :].copy_(Z)
    h_last = ws.cat[:, :, : net.H_last]
    if not L:
        h_last.copy_(Z)
    acts = [*ws.acts, h_last] if L else []
    h = Z
    for k in range(L):
        _tanh_layer(h, p[f"W{k}"], p[f"b{k}"], acts[k], ws.minus_one)
        h = acts[k]
    torch.baddbmm(p["b_out"], ws.cat, p["W_aug"], out=ws.theta)
    torch.baddbmm(p["b_dec"], ws.theta, p["W_dec"], out=ws.res)
    ws.res.sub_(Y)
    if W_table is None:
        torch.linalg.vector_norm(ws.res.view(M, -1), dim=1, out=ws.sq)
        ws.sq.square_()
        loss_sum += ws.sq
    else:
        torch.index_select(W_table, 0, index, out=ws.W.view(M * b, -1))
        ws.res.mul_(ws.W)
        torch.mm(ws.res.view(M * b, -1), S, out=ws.r.view(M * b, -1))
        torch.linalg.vector_norm(ws.r.view(M, -1), dim=1, out=ws.sq)
        ws.sq.square_()
        loss_sum += ws.sq
        torch.mm(ws.r.view(M * b, -1), S.T, out=ws.res.view(M * b, -1))
        ws.res.mul_(ws.W)
    ws.res.mul_(2.0 / b)
    torch.bmm(ws.theta.mT, ws.res, out=g["W_dec"])
    torch.sum(ws.res, dim=1, keepdim=True, out=g["b_dec"])
    torch.bmm(ws.res, p["W_dec"].mT, out=ws.dtheta)
    torch.bmm(ws.cat.mT, ws.dtheta, out=g["W_aug"])
    torch.sum(ws.dtheta, dim=1, keepdim=True, out=g["b_out"])
    if not L:
        return
    torch.bmm(ws.dtheta, p["W_aug"][:, : net.H_last].mT, out=ws.dh[L - 1])
    for k in range(L - 1, -1, -1):
        dz = _tanh_backward(ws.dh[k], acts[k], grad_input=ws.dh[k])
        torch.sum(dz, dim=1, keepdim=True, out=g[f"b{k}"])
        if k in ws.low:
            _low_precision_products(ws.low[k], acts[k - 1], dz, p[f"W{k}"], g[f"W{k}"], ws.dh[k - 1])
            continue
        torch.bmm((acts[k - 1] if k else Z).mT, dz, out=g[f"W{k}"])
        if k:
            torch.bmm(dz, p[f"W{k}"].mT, out=ws.dh[k - 1])


def _low_precision_products(low: dict[str, torch.Tensor], act: torch.Tensor, dz: torch.Tensor, W: torch.Tensor,
                            grad_W: torch.Tensor, dh: torch.Tensor) -> None:
    """A hidden layer's two backward products, ∂L/∂W = actᵀ dz and ∂L/∂act = dz Wᵀ, in the buffers' lower precision.

    The operands are rounded into `low`'s buffers, each product is accumulated by the BLAS and rounded to their
    dtype, and the results are written into the float32 `grad_W` and `dh`.

    Parameters
    ----------
    low : dict of str to torch.Tensor
        The layer's buffers "dz", "act", "W", "gW", "dh" (`Workspace.low`).
    act : torch.Tensor, shape (M, b, a)
        The layer's input (the activation of the layer below).
    dz : torch.Tensor, shape (M, b, c)
        The loss's gradient at the layer's pre-activation.
    W : torch.Tensor, shape (M, a, c)
        The layer's weights.
    grad_W : torch.Tensor, shape (M, a, c)
        Where ∂L/∂W is written.
    dh : torch.Tensor, shape (M, b, a)
        Where the gradient at the layer's input is written.
    """
    low["dz"].copy_(dz)
    low["act"].copy_(act)
    low["W"].copy_(W)
    torch.bmm(low["act"].mT, low["dz"], out=low["gW"])
    grad_W.copy_(low["gW"])
    torch.bmm(low["dz"], low["W"].mT, out=low["dh"])
    dh.copy_(low["dh"])


def set_learning_rates(opt: FlatAdam, rates: Sequence[float], current: list[float]) -> None:
    """Set each group's learning rate where it changed (in place for tensor rates, so a captured graph sees it).

    Parameters
    ----------
    opt : FlatAdam
        The optimizer.
    rates : sequence of float
        The new rate of every group.
    current : list of float
        The rates set last (updated in place).
    """
    for k, (group, rate) in enumerate(zip(opt.param_groups, rates)):
        if current[k] != rate:
            if isinstance(group["lr"], torch.Tensor):
                group["lr"].fill_(rate)
            else:
                group["lr"] = rate
            current[k] = rate


class CudaGraphStep:
    """A full-batch training step (gather, forward, backward, Adam) captured once as a CUDA graph, then replayed.

    Follows PyTorch's whole-network capture recipe: a few warm-up steps on a side stream (which create
    Adam's state and the library handles), then the parameters, gradients, Adam state and the loss
    accumulator are put back to their values before the warm-up, so the captured run starts exactly
    where the eager one would. Each call copies the step's row indices into the static index buffer and
    replays; the learning rates are read from the optimizer's per-group tensors.

    Parameters
    ----------
    net : StackedNetwork
        The stack.
    opt : FlatAdam
        Its optimizer.
    ws : Workspace
        Buffers of a full batch.
    Z_table : torch.Tensor
        Normalized features of every table (CUDA).
    Y_table : torch.Tensor
        Normalized targets of every table (CUDA).
    loss_sum : torch.Tensor, shape (M,)
        Loss accumulator.
    warmup : int, default 3
        Eager steps on a side stream before the capture.
    W_table : torch.Tensor, optional
        ẋ-loss weights of every table (CUDA; the ẋ loss).
    S : torch.Tensor, optional
        Grouping of the entries by state row (with W_table).
    """

    def __init__(
        self, net: StackedNetwork, opt: FlatAdam, ws: Workspace, Z_table, Y_table, loss_sum, warmup: int = 3, W_table=None, S=None
    ) -> None:
        """Warm up, restore the state, and capture one step into a CUDA graph."""
        device = Z_table.device
        self.index = torch.zeros(net.M * ws.Z.shape[1], dtype=torch.long, device=device)
        saved = {k: v.clone() for k, v in net.flat.items()}
        loss_saved = loss_sum.clone()
        try:
            side = torch.cuda.Stream(device)
            side.wait_stream(torch.cuda.current_stream(device))
            with torch.cuda.stream(side):
                for _ in range(warmup):
                    train_step(net, ws, Z_table, Y_table, self.index, loss_sum, W_table, S)
                    opt.step()
            torch.cuda.current_stream(device).wait_stream(side)
            self._restore(net, opt, saved, loss_sum, loss_saved)
            self.graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(self.graph):
                train_step(net, ws, Z_table, Y_table, self.index, loss_sum, W_table, S)
                opt.step()
        finally:
            torch.cuda.synchronize(device)
            self._restore(net, opt, saved, loss_sum, loss_saved)

    @staticmethod
    def _restore(net, opt, saved, loss_sum, loss_saved) -> None:
        """Put parameters, gradients, Adam's moments and steps, and the loss accumulator back to the saved start."""
        with torch.no_grad():
            for k, v in net.flat.items():
                v.copy_(saved[k])
                net.grad[k].zero_()
            opt.reset()
            loss_sum.copy_(loss_saved)

    def __call__(self, index: torch.Tensor) -> None:
        """Run one captured step.

        Parameters
        ----------
        index : torch.Tensor of int64, shape (M·B,)
            Rows of the tables, model by model.
        """
        self.index.copy_(index)
        self.graph.replay()


def _monitor(data: Sequence[tuple[NDArray, ...]], specs: Sequence[ModelSpec], device, dtype) -> tuple[torch.Tensor, ...]:
    """Stack per-model (Z, Γ̄) (or (Z, Γ̄, W)) arrays of one monitored subset as (M, N, ·) tensors."""
    return tuple(
        torch.stack([torch.as_tensor(data[s.table][k], dtype=dtype) for s in specs]).to(device) for k in range(len(data[0]))
    )


def resolve_workers(workers: int | None, threads: int, n_models: int, device: torch.device) -> int:
    """Return how many sub-stacks train concurrently: 1 on CUDA; on CPU `workers`, default one per thread.

    More workers than threads share the threads (each sub-stack's ops still run on one thread of its own), so a
    job given fewer cores trains the same sub-stacks, with the same numbers, as one given a thread per worker.

    Parameters
    ----------
    workers : int, optional
        Sub-stacks asked for.
    threads : int
        Torch threads.
    n_models : int
        Models in the stack.
    device : torch.device
        The training device.

    Returns
    -------
    int
        Between 1 and n_models: `workers`, or `threads` when it is None.
    """
    if device.type != "cpu":
        return 1
    workers = threads if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    return max(1, min(workers, n_models))


def train_stack(
    specs: Sequence[ModelSpec],
    tables: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]],
    fit_rows: NDArray[np.int64],
    protocol: DNNProtocol,
    monitors: dict[str, Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]]] | None = None,
    device: str | torch.device = "auto",
    threads: int | None = None,
    max_steps: int | None = None,
    progress: Callable[[int, dict[str, NDArray]], None] | None = None,
    workers: int | None = None,
    grouping: NDArray[np.float64] | None = None,
) -> list[TrainedWeights]:
    """Train the models of `specs` together and return each one's weights, curves and timings.

    `tables[k]` = (Z, Γ̄) normalized features and targets of all training rows for normalization k
    (with protocol loss "xdot": (Z, Γ̄, W), W the ẋ-loss weights, and `grouping` the entries' S);
    `fit_rows` the rows that are trained on (the rest may be held out); `monitors` maps a curve name
    ("val", "holdout", "train") to per-table (Z, Γ̄) subsets whose loss is recorded at the end of every
    epoch as "{name}_loss" ("holdout" drives early stopping when the protocol asks for it), and
    "batch_loss" is the running mean of the batch losses over the epoch (before each update, as Keras
    reports it). `max_steps` stops after that many
    optimizer steps (for benchmarks); `progress(epoch, curves)` is called after each epoch (from the
    worker's thread).

    Parallelism on CPU: the models are dealt round-robin to `workers` sub-stacks that train
    concurrently in Python threads (torch releases the GIL inside kernels), each op using
    max(1, threads // workers) intra-op threads (more workers than threads share them). With workers = threads
    (the default) no op waits on a thread
    barrier, which is what small per-step kernels need; workers=1 gives one stack with intra-op
    threading instead. A model's result does not depend on which sub-stack it is in. The worker
    threads flush denormal floats to zero (torch.set_flush_denormal, per thread, so the caller's
    floating-point mode is untouched): without it, tiny Adam moments late in a run can make steps
    several times slower on x86.

    Parameters
    ----------
    specs : sequence of ModelSpec
        The models.
    tables : sequence of (ndarray, ndarray)
        Per normalization k, (z, Γ̄) of all training rows; `ModelSpec.table` picks one.
    fit_rows : ndarray of int
        The rows trained on.
    protocol : DNNProtocol
        Training settings.
    monitors : dict of str to sequence of (ndarray, ndarray), optional
        Curve name to per-table monitored (z, Γ̄).
    device : str or torch.device, default "auto"
        Training device.
    threads : int, optional
        Torch threads (`resolve_threads`).
    max_steps : int, optional
        Stop after this many optimizer steps.
    progress : callable, optional
        progress(epoch, curves) after each epoch.
    workers : int, optional
        Concurrent sub-stacks on CPU (`resolve_workers`).
    grouping : ndarray, shape (n_Π, n_x), optional
        0/1 matrix of the entries by state row (`training_data.XdotLayout.grouping`); needed, and used,
        with protocol loss "xdot" only.

    Returns
    -------
    list of TrainedWeights
        One per spec, in order: weights (float64), curves and timings.
    """
    xdot = protocol.loss == "xdot"
    if xdot and (grouping is None or any(len(t) != 3 for t in [*tables, *(d for v in (monitors or {}).values() for d in v)])):
        raise ValueError("protocol loss 'xdot' needs (z, Γ̄, W) tables and the entries' grouping (training_data.add_xdot_weights)")
    device = resolve_device(device)
    threads = resolve_threads(threads)
    workers = resolve_workers(workers, threads, len(specs), device)
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(max(1, threads // workers))
    try:
        start = time.perf_counter()
        Z_table = torch.cat([torch.as_tensor(t[0], dtype=torch.float32) for t in tables]).to(device)
        Y_table = torch.cat([torch.as_tensor(t[1], dtype=torch.float32) for t in tables]).to(device)
        W_table = torch.cat([torch.as_tensor(t[2], dtype=torch.float32) for t in tables]).to(device) if xdot else None
        S = torch.as_tensor(grouping, dtype=torch.float32).to(device) if xdot else None
        parts = [list(range(w, len(specs), workers)) for w in range(workers)]

        def run(part: list[int]) -> list[TrainedWeights]:
            """Train one sub-stack in this worker thread, with denormals flushed to zero (this thread only)."""
            torch.set_flush_denormal(True)
            return _train_stack(
                [specs[i] for i in part], Z_table, Y_table, tables[0][0].shape[0], fit_rows, protocol, monitors or {}, device,
                max_steps, progress, W_table, S,
            )

        with ThreadPoolExecutor(workers, thread_name_prefix="dnn-train") as pool:
            outputs = list(pool.map(run, parts))
        wall = time.perf_counter() - start
    finally:
        torch.set_num_threads(previous_threads)
    results: list[TrainedWeights | None] = [None] * len(specs)
    for part, out in zip(parts, outputs):
        for i, r in zip(part, out):
            results[i] = r
    train_time = max(r.info["train_time_s"] for r in results)
    group_flop = sum(r.info["cell_flop"] for r in results)
    for r in results:
        r.info.update(
            threads=threads,
            workers=workers,
            group_size=len(specs),
            group_wall_s=wall,
            group_train_time_s=train_time,
            group_gflop_per_s=group_flop / max(train_time, 1e-12) / 1e9,
            group_steps_per_s=r.info["steps"] / max(r.info["train_time_s"], 1e-12),
        )
    return results


def _train_stack(
    specs, Z_table, Y_table, n_rows, fit_rows, protocol, monitors, device, max_steps, progress, W_table=None, S=None
) -> list[TrainedWeights]:
    """Train one sub-stack on the shared device tables (threads already set); see `train_stack`."""
    dtype = Z_table.dtype
    n_features, n_out = Z_table.shape[1], Y_table.shape[1]
    net = StackedNetwork(specs, n_features, protocol.hidden, n_out, device, dtype)
    opt = FlatAdam(net, protocol)
    mon = {name: _monitor(data, specs, device, dtype) for name, data in monitors.items()}
    M, B = len(specs), protocol.batch_size
    fit_rows = np.asarray(fit_rows, dtype=np.int64)
    N = fit_rows.size
    steps_per_epoch = -(-N // B)
    total_steps = protocol.epochs * steps_per_epoch
    offsets = np.array([s.table * n_rows for s in specs], dtype=np.int64)[:, None]
    shufflers = [shuffle_generator(s.seed) for s in specs]
    spaces: dict[int, Workspace] = {}
    curves: dict[str, list[NDArray]] = {f"{k}_loss": [] for k in ["batch", *mon]}
    curves.update(lr=[], epoch_time=[])
    n_states = 0 if S is None else S.shape[1]
    backward = backward_dtype(protocol.backward_precision, device)

    def mon_loss(name: str) -> torch.Tensor:
        """The protocol's loss of every model on one monitored subset."""
        Z_mon, Y_mon, *W_mon = mon[name]
        return net.losses(Z_mon, Y_mon, protocol.eval_batch, W_mon[0] if S is not None else None, S)

    initial = {f"{k}_loss": mon_loss(k).cpu().numpy() for k in mon}
    watch = "holdout" if protocol.early_stopping else None
    if protocol.early_stopping and watch not in mon:
        raise ValueError("early stopping needs a held-out monitor set")
    best_loss = initial[f"{watch}_loss"].copy() if watch else None
    best_epoch = np.zeros(M, dtype=np.int64)
    stopped = np.zeros(M, dtype=bool)
    best = net.snapshot() if watch else None
    step = samples = 0
    train_time = 0.0
    epochs_run = 0
    loss_sum = torch.zeros(M, device=device, dtype=dtype)
    rates = [float("nan")] * len(opt.param_groups)
    graph: CudaGraphStep | None = None
    use_cuda_graph = True  # until a capture fails
    graph_note = "not used (CPU)" if device.type != "cuda" else "not captured (no full batch)"
    for epoch in range(protocol.epochs):
        t_epoch = time.perf_counter()
        perm = np.stack([fit_rows[rng.permutation(N)] for rng in shufflers]) + offsets
        perm_t = torch.from_numpy(perm).to(device)
        loss_sum.zero_()
        frozen = epoch < protocol.freeze_decoder_epochs
        seen = 0
        for a in range(0, N, B):
            if max_steps is not None and step >= max_steps:
                break
            lr = protocol.lr_at(step, total_steps)
            set_learning_rates(opt, [0.0 if frozen and g["name"].startswith("dec") else lr for g in opt.param_groups], rates)
            index = perm_t[:, a : a + B].reshape(-1)
            b = index.numel() // M
            if b not in spaces:
                spaces[b] = Workspace(net, b, device, dtype, n_states, backward)
            if device.type == "cuda" and step == 0 and b == B and use_cuda_graph:
                try:
                    graph = CudaGraphStep(net, opt, spaces[b], Z_table, Y_table, loss_sum, W_table=W_table, S=S)
                    graph_note = "captured"
                except RuntimeError as error:
                    use_cuda_graph, graph_note = False, f"capture failed, eager steps: {error}"
            if graph is not None and b == B:
                graph(index)
            else:
                train_step(net, spaces[b], Z_table, Y_table, index, loss_sum, W_table, S)
                opt.step()
            step += 1
            seen += b
        samples += seen
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        train_time += time.perf_counter() - t_epoch
        epochs_run += 1
        curves["batch_loss"].append(loss_sum.to("cpu", torch.float64).numpy() / max(seen, 1))
        for name in mon:
            curves[f"{name}_loss"].append(mon_loss(name).cpu().numpy())
        curves["lr"].append(np.full(M, protocol.lr_at(max(step - 1, 0), total_steps)))
        curves["epoch_time"].append(np.full(M, time.perf_counter() - t_epoch))
        if watch:
            current = curves[f"{watch}_loss"][-1]
            improved = (current < best_loss - protocol.min_delta) & ~stopped
            if improved.any():
                mask = torch.as_tensor(improved, device=device)
                for name, value in net.p.items():
                    best[name][mask] = value[mask]
                best_loss[improved], best_epoch[improved] = current[improved], epoch + 1
            stopped |= (epoch + 1 - best_epoch) >= protocol.patience
        if progress is not None:
            progress(epoch, {k: v[-1] for k, v in curves.items()})
        if (watch and stopped.all()) or (max_steps is not None and step >= max_steps):
            break
    results = []
    for m, spec in enumerate(specs):
        w = net.export(m, best if watch else None)
        flop = train_flop_per_sample(n_features, protocol.hidden, spec.n, n_out) * samples
        info: dict[str, Any] = {
            "seed": int(spec.seed),
            "device": str(device),
            "torch_version": torch.__version__,
            "backward_precision": str(backward).removeprefix("torch."),
            "stack_size": M,
            "epochs_run": epochs_run,
            "steps": step,
            "samples": samples,
            "steps_per_epoch": steps_per_epoch,
            "n_fit_rows": int(N),
            "best_epoch": int(best_epoch[m]) if watch else epochs_run,
            "stopped_early": bool(stopped[m]) if watch else False,
            "cuda_graph": graph_note,
            "train_time_s": train_time,
            "cell_flop": float(flop),
            "initial": {k: float(v[m]) for k, v in initial.items()},
        }
        history = {k: np.array([c[m] for c in v], dtype=np.float64) for k, v in curves.items()}
        results.append(
            TrainedWeights(
                [w[f"W{k}"] for k in range(net.L)],
                [w[f"b{k}"] for k in range(net.L)],
                w["W_out"],
                w["b_out"],
                w["W_bypass"],
                w["W_dec"],
                w["b_dec"],
                history,
                info,
            )
        )
    return results

"""The DNN scheduling map ψ̂ as a torch module, rebuilt from the NumPy weights a cell's model.npz holds.

`DNNSchedulingMap` (lpvkit.reduction.dnn) evaluates the encoder in NumPy so that evaluating a model
needs no torch. MLflow's pytorch flavour wants a `torch.nn.Module`: `SchedulingEncoder` is the same
computation in float64 torch, from raw rows [x u] (system state order, then inputs) to θ̂:
features φ (angle columns replaced by their sines, then cosines), N_in, tanh hidden layers, output
layer plus linear bypass. `check_encoder` verifies it against the NumPy map before it is logged.
"""

from __future__ import annotations

import numpy as np
import torch
from numpy.typing import NDArray

from lpvkit.reduction.dnn.estimator import DNNSchedulingMap

TOLERANCE = 1e-6


def _tensor(values: NDArray) -> torch.Tensor:
    """A float64 tensor copy of an array."""
    return torch.tensor(np.asarray(values, dtype=np.float64), dtype=torch.float64)


def _linear(weight: NDArray, bias: NDArray | None) -> torch.nn.Linear:
    """A float64 Linear layer computing h @ weight + bias (lpvkit stores weights as (in, out))."""
    layer = torch.nn.Linear(weight.shape[0], weight.shape[1], bias=bias is not None, dtype=torch.float64)
    with torch.no_grad():
        layer.weight.copy_(_tensor(weight).T)
        if bias is not None:
            layer.bias.copy_(_tensor(bias))
    return layer


class SchedulingEncoder(torch.nn.Module):
    """θ̂ = ψ̂([x u]) (N, n) from rows [x u] (N, n_x + n_u), float64, equal to `DNNSchedulingMap`."""

    def __init__(self, scheduling_map: DNNSchedulingMap) -> None:
        """Copy the map's arrays into buffers and layers."""
        super().__init__()
        angles = np.asarray(scheduling_map.angle_columns, dtype=np.int64)
        rest = np.setdiff1d(np.arange(scheduling_map.n_inputs), angles)
        first = angles.min() if angles.size else scheduling_map.n_inputs
        self.register_buffer("angles", torch.from_numpy(angles))
        self.register_buffer("head", torch.from_numpy(rest[rest < first].astype(np.int64)))
        self.register_buffer("tail", torch.from_numpy(rest[rest > first].astype(np.int64)))
        self.register_buffer("center", _tensor(scheduling_map.input_center))
        self.register_buffer("scale", _tensor(scheduling_map.input_scale))
        self.hidden = torch.nn.ModuleList(
            _linear(W, b) for W, b in zip(scheduling_map.hidden_weights, scheduling_map.hidden_biases)
        )
        self.out = _linear(scheduling_map.out_weight, scheduling_map.out_bias)
        self.bypass = _linear(scheduling_map.bypass_weight, None)

    def forward(self, rows: torch.Tensor) -> torch.Tensor:
        """θ̂ for rows [x u]."""
        angles = rows[:, self.angles]
        z = torch.cat([rows[:, self.head], torch.sin(angles), torch.cos(angles), rows[:, self.tail]], dim=1)
        z = (z - self.center) * self.scale
        h = z
        for layer in self.hidden:
            h = torch.tanh(layer(h))
        return self.out(h) + self.bypass(z)


def encoder_output(module: torch.nn.Module, rows: NDArray[np.float64]) -> NDArray[np.float64]:
    """The module's θ̂ for rows [x u] as a NumPy array."""
    with torch.no_grad():
        return module(torch.from_numpy(np.ascontiguousarray(rows, dtype=np.float64))).numpy()


def check_encoder(module: torch.nn.Module, scheduling_map: DNNSchedulingMap, rows: NDArray[np.float64]) -> float:
    """The largest |θ̂_torch - θ̂_numpy| over `rows`; raise ValueError above 1e-6 (relative to max(1, |θ̂|))."""
    expected = scheduling_map.encode(scheduling_map.normalized_features(rows))
    error = float(np.max(np.abs(encoder_output(module, rows) - expected), initial=0.0))
    if error > TOLERANCE * max(1.0, float(np.max(np.abs(expected), initial=0.0))):
        raise ValueError(f"the torch encoder differs from the NumPy DNN map by {error:.3g} (tolerance {TOLERANCE:g})")
    return error

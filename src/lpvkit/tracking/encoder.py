"""The DNN scheduling map ψ̂ as a torch module, rebuilt from the NumPy weights a cell's model.npz holds.

`DNNSchedulingMap` (lpvkit.reduction.dnn.scheduling_map) evaluates the encoder in NumPy so that
evaluating a model needs no torch. MLflow's pytorch flavour wants a `torch.nn.Module`:
`SchedulingEncoder` is the same computation in float64 torch, from raw rows [x u] (system state order,
then inputs) to θ̂, built on the torch forward pass of `lpvkit.reduction.dnn.forward` (one network as
a stack of one). `check_encoder` verifies it against the NumPy map before it is logged.
"""

from __future__ import annotations

import numpy as np
import torch
from numpy.typing import NDArray

from lpvkit.reduction.dnn.forward import feature_columns, normalize, readout_weight, torch_encode, torch_features
from lpvkit.reduction.dnn.scheduling_map import DNNSchedulingMap

TOLERANCE = 1e-6


def _stacked(values: NDArray, rows: bool = True) -> torch.nn.Parameter:
    """A float64 parameter of one network in the stacked layout: a matrix as (1, a, b), a bias as (1, 1, b)."""
    array = np.asarray(values, dtype=np.float64)
    shape = (1, *array.shape) if rows else (1, 1, array.size)
    return torch.nn.Parameter(torch.tensor(array.reshape(shape), dtype=torch.float64), requires_grad=False)


class SchedulingEncoder(torch.nn.Module):
    """θ̂ = ψ̂([x u]) (N, n) from rows [x u] (N, n_x + n_u), float64, equal to `DNNSchedulingMap`.

    Parameters
    ----------
    scheduling_map : DNNSchedulingMap
        The map whose arrays the module copies.
    """

    def __init__(self, scheduling_map: DNNSchedulingMap) -> None:
        """Copy the map's arrays into buffers and parameters."""
        super().__init__()
        head, angles, tail = feature_columns(scheduling_map.n_inputs, scheduling_map.angle_columns)
        # one buffer of every feature's column, split in forward: a part can be empty (no leading column before
        # the first angle, as for the arm), and torch.export cannot save an empty buffer (numel overflow)
        self.register_buffer("columns", torch.tensor(np.concatenate([head, angles, tail]), dtype=torch.int64))
        self.split = (int(head.size), int(head.size + angles.size))
        self.register_buffer("center", torch.tensor(scheduling_map.input_center, dtype=torch.float64))
        self.register_buffer("scale", torch.tensor(scheduling_map.input_scale, dtype=torch.float64))
        self.hidden_weights = torch.nn.ParameterList(_stacked(W) for W in scheduling_map.hidden_weights)
        self.hidden_biases = torch.nn.ParameterList(_stacked(b, rows=False) for b in scheduling_map.hidden_biases)
        self.readout = _stacked(readout_weight(scheduling_map.out_weight, scheduling_map.bypass_weight))
        self.out_bias = _stacked(scheduling_map.out_bias, rows=False)

    def forward(self, rows: torch.Tensor) -> torch.Tensor:
        """Return θ̂ for rows [x u].

        Parameters
        ----------
        rows : torch.Tensor, shape (N, n_x + n_u)
            Rows [x u], float64, in the system's units.

        Returns
        -------
        torch.Tensor, shape (N, n)
            θ̂.
        """
        first, last = self.split
        head, angles, tail = self.columns[:first], self.columns[first:last], self.columns[last:]
        z = normalize(torch_features(rows, head, angles, tail), self.center, self.scale)
        return torch_encode(z.unsqueeze(0), list(self.hidden_weights), list(self.hidden_biases), self.readout, self.out_bias)[0]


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

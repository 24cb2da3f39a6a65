"""Compiled right-hand sides for flights: the nonlinear model, or a reduced model self-scheduled by its map.

`compile_model(model)` turns an AffineLPV with a PCA, DNN (MLP) or zero-wind scheduling map into the arrays the
numba kernels of `lpvkit.evaluation.kernels` take; `compile_nonlinear(system)` wraps the system's f.
Both give a `CompiledDerivative` whose `__call__` evaluates the compiled derivative on rows (for tests
and checks) and whose `loop` is the compiled RK4 flight loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.polynomial.legendre import leggauss

from lpvkit.evaluation.kernels import bound_functions
from lpvkit.reduction.dnn.forward import feature_columns
from lpvkit.reduction.lpv_model import AffineLPV
from lpvkit.systems import get_system
from lpvkit.systems.base import System

OP_IDENTITY, OP_SIN, OP_COS = 0, 1, 2


@dataclass(frozen=True)
class CompiledDerivative:
    """A compiled ẋ = derivative(x, u, w): its family, kernel arguments, bound loops and the scalar kernel bound in them
    (the system's f, the embedding's Γ, or None for the MLP family)."""

    family: str
    params: tuple
    loop: numba.core.registry.CPUDispatcher
    many: numba.core.registry.CPUDispatcher
    n_x: int
    n_u: int
    n_w: int
    kernel: Any = None

    def __call__(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
        """Evaluate the compiled derivative on rows.

        Parameters
        ----------
        x : ndarray, shape (N, n_x) or (n_x,)
            States.
        u : ndarray, shape (N, n_u) or (n_u,)
            Inputs.
        w : ndarray, shape (n_w,), or None
            Wind [m/s], the same for every row; None: no wind.

        Returns
        -------
        ndarray, shape (N, n_x)
            ẋ per row.
        """
        x = np.ascontiguousarray(np.atleast_2d(x), dtype=np.float64)
        u = np.ascontiguousarray(np.atleast_2d(u), dtype=np.float64)
        w = np.zeros(self.n_w) if w is None else np.ascontiguousarray(w, dtype=np.float64)
        out = np.empty((x.shape[0], self.n_x))
        self.many(x, u, w, self.params, out)
        return out


def _c(a: Any, dtype=np.float64) -> np.ndarray:
    """A C-contiguous copy-or-view (the kernels' argument layout)."""
    return np.ascontiguousarray(a, dtype=dtype)


def compile_nonlinear(system: System) -> CompiledDerivative:
    """The nonlinear model f(x, u, w) of ``system``, compiled for flights.

    Parameters
    ----------
    system : System
        The model; its scalar kernel ``f_point`` is bound into the loop.

    Returns
    -------
    CompiledDerivative
        Family "nonlinear".
    """
    loop, many = bound_functions("nonlinear", system.f_point)
    return CompiledDerivative("nonlinear", (np.zeros(1),), loop, many, system.n_x, system.n_u, system.n_w, system.f_point)


def quadrature(embedding: Any) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights that turn the Γ kernel into Γ: one node for the physical route, Gauss–Legendre on [0, 1] for FTC.

    Parameters
    ----------
    embedding : Embedding
        The LPV embedding (its ``route`` and, for FTC, ``quadrature_nodes``).

    Returns
    -------
    tuple of ndarray
        (nodes λ in [0, 1], weights), summing to 1.
    """
    if embedding.route != "ftc":
        return np.ones(1), np.ones(1)
    nodes, weights = leggauss(embedding.quadrature_nodes)
    return (nodes + 1.0) / 2.0, weights / 2.0


def feature_layout(n_inputs: int, angle_columns: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(source column of [x u], operation) per DNN input feature, in the order of lpvkit.reduction.dnn.features.

    Parameters
    ----------
    n_inputs : int
        Columns of [x u].
    angle_columns : tuple of int
        The columns that enter as (sin, cos) pairs (angles in rad).

    Returns
    -------
    tuple of ndarray of int
        Source column and operation (OP_IDENTITY, OP_SIN, OP_COS) per feature.
    """
    head, angles, tail = feature_columns(n_inputs, angle_columns)
    source = np.concatenate([head, angles, angles, tail]).astype(np.int64)
    op = np.concatenate([np.full(head.size, OP_IDENTITY), np.full(angles.size, OP_SIN), np.full(angles.size, OP_COS),
                         np.full(tail.size, OP_IDENTITY)]).astype(np.int64)
    return source, op


def mlp_params(smap: Any) -> tuple[np.ndarray, ...]:
    """The DNN map's arrays as the MLP kernel takes them: padded, transposed hidden layers, output and bypass.

    Parameters
    ----------
    smap : DNNSchedulingMap
        The trained map.

    Returns
    -------
    tuple of ndarray
        (source, op, input center, input scale, hidden weights (L, wide, wide), biases (L, wide),
        widths, output weights, output bias, bypass weights), the layout `mlp_theta` reads.
    """
    source, op = feature_layout(smap.n_inputs, tuple(smap.angle_columns))
    widths = np.array([W.shape[1] for W in smap.hidden_weights], dtype=np.int64)
    n_features = source.size
    wide = int(max([n_features, *widths.tolist()]))
    WT = np.zeros((widths.size, wide, wide))
    B = np.zeros((widths.size, wide))
    for layer, (W, b) in enumerate(zip(smap.hidden_weights, smap.hidden_biases)):
        WT[layer, : W.shape[1], : W.shape[0]] = W.T
        B[layer, : b.size] = b
    return (source, op, _c(smap.input_center), _c(smap.input_scale), WT, B, widths, _c(smap.out_weight.T), _c(smap.out_bias),
            _c(smap.bypass_weight.T))


def sparse_matrices(model: AffineLPV) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(M̂_0, rows, cols, values (n, P)): the positions where any M̂_k is non-zero and the M̂_k there.

    Parameters
    ----------
    model : AffineLPV
        The reduced model.

    Returns
    -------
    tuple of ndarray
        M̂_0 (n_x, n_x + n_u), rows and cols (P,) and the values (n_θ̂, P).
    """
    rows, cols = np.nonzero(np.any(model.M != 0.0, axis=0))
    return _c(model.M0), _c(rows, np.int64), _c(cols, np.int64), _c(model.M[:, rows, cols])


def compile_model(model: AffineLPV, system: System | None = None) -> CompiledDerivative:
    """The reduced model self-scheduled by its own map: Â(ψ̂(x, u))x + B̂_u(ψ̂(x, u))u.

    Parameters
    ----------
    model : AffineLPV
        A reduced model with a PCA, DNN (MLP) or zero-wind (MLP joined by exact B_w entries) scheduling map.
    system : System, optional
        The model's system, for its n_w where the map does not name an embedding (MLP); default: the
        registered system of ``model.system_name`` (a derived system such as a wind-as-input view is not
        registered: pass it).

    Returns
    -------
    CompiledDerivative
        Family "pca", "mlp" or "mlp-zero-wind".
    """
    smap = model.scheduling_map
    if smap is None:
        raise ValueError("the model has no scheduling map: a self-scheduled flight needs ψ̂(x, u)")
    matrices = sparse_matrices(model)
    if smap.kind == "pca":
        embedding = smap.embedding
        nodes, weights = quadrature(embedding)
        params = (*matrices, _c(smap.center), _c(smap.scale), _c(smap.components.T), nodes, weights)
        kernel = embedding._kernels.point("schedule")
        loop, many = bound_functions("pca", kernel)
        family, n_w = "pca", embedding.n_w
    elif smap.kind == "dnn":
        params = (*matrices, *mlp_params(smap))
        kernel = None
        loop, many = bound_functions("mlp")
        if system is None:
            system = get_system(model.system_name) if model.system_name else None
        family, n_w = "mlp", system.n_w if system is not None else 0
    elif smap.kind == "zero-wind" and smap.base.kind == "dnn":
        embedding = smap.embedding
        nodes, weights = quadrature(embedding)
        n_gamma = np.array([len(embedding.names)], dtype=np.int64)
        params = (*matrices, *mlp_params(smap.base), _c(smap.passthrough, np.int64), nodes, weights, n_gamma)
        kernel = embedding._kernels.point("schedule")
        loop, many = bound_functions("mlp-zero-wind", kernel)
        family, n_w = "mlp-zero-wind", embedding.n_w
    else:
        raise ValueError(f"no compiled flight kernel for scheduling map kind {smap.kind!r} (known: pca, dnn, zero-wind of a dnn map)")
    return CompiledDerivative(family, params, loop, many, model.n_x, model.n_u, n_w, kernel)


def with_disturbance_input(compiled: CompiledDerivative, n_u: int) -> CompiledDerivative:
    """A compiled model of a wind-as-input view (u' = [u; w], no disturbances) taking the wind as w again.

    Loops that pass the wind as the derivative's w (the landing loop's wind field,
    `lpvkit.control.landing`) then fly the view's model as they fly the base system.

    Parameters
    ----------
    compiled : CompiledDerivative
        The view's model (`compile_model`, `compile_nonlinear`), n_w = 0.
    n_u : int
        The base system's inputs: the first n_u of u', the rest are w.

    Returns
    -------
    CompiledDerivative
        Family ``DISTURBANCE_INPUT + compiled.family``, n_u inputs and n_w = compiled.n_u − n_u.
    """
    from lpvkit.evaluation.kernels import DISTURBANCE_INPUT

    if compiled.n_w != 0 or not 0 < n_u < compiled.n_u:
        raise ValueError(f"a wind-as-input view's model takes u' = [u; w] and no w; got n_u = {compiled.n_u}, n_w = {compiled.n_w}, "
                         f"and {n_u} of its inputs as u")
    family = DISTURBANCE_INPUT + compiled.family
    loop, many = bound_functions(family, compiled.kernel)
    params = (compiled.params, np.array([compiled.n_u], dtype=np.int64))
    return CompiledDerivative(family, params, loop, many, compiled.n_x, n_u, compiled.n_u - n_u, compiled.kernel)


def check_against(compiled: CompiledDerivative, model: AffineLPV, x: np.ndarray, u: np.ndarray, rtol: float = 1e-9) -> None:
    """Raise if the compiled derivative differs from the model's NumPy derivative on rows (x, u) (w = 0).

    Entries where the NumPy derivative is not finite (a diverging map) are skipped: the flight stops there.

    Parameters
    ----------
    compiled : CompiledDerivative
        The compiled model.
    model : AffineLPV
        The model it was compiled from.
    x : ndarray, shape (N, n_x)
        States.
    u : ndarray, shape (N, n_u)
        Inputs.
    rtol : float
        Largest difference allowed, relative to each column's largest magnitude.

    Raises
    ------
    RuntimeError
        If the difference exceeds ``rtol`` (a kernel is out of date).
    """
    got = compiled(x, u)
    with np.errstate(all="ignore"):
        want = model.derivative(x, u)
        finite = np.isfinite(want)
        if not finite.any():
            return
        magnitude = np.where(finite, np.abs(want), 0.0)
        scale = np.maximum(magnitude.max(axis=0), 1e-12 * magnitude.max() + 1e-300)
        worst = float(np.max(np.where(finite, np.abs(got - want), 0.0) / scale))
    if not worst <= rtol:
        raise RuntimeError(f"compiled derivative differs from the model's by {worst:.3g} (relative): a kernel is out of date")

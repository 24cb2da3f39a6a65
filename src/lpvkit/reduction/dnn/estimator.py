"""DNN scheduling reduction (paper §3.2 and §4.2.2, after Koelewijn & Tóth 2020), samples in rows.

Network, per model: input features z = N_in(φ(x, u)), φ = (r, sin η, cos η, v, ω, δ) for the GPRV
(17 features: the angle columns are replaced by their sines, then their cosines), hidden layers
h_k = tanh(h_{k-1} W_k + b_k) (4 × 128 by default), the reduced scheduling
θ̂ = h_L W_out + b_out + z W_bypass (a linear layer plus a linear bypass from the input), and an affine
decoder Γ̄̂ = θ̂ W_dec + b_dec in normalized Γ space. With Γ = N⁻¹(Γ̄) = Γ̄ / S + Π_c the model is
affine in θ̂ by construction: M̂_0 = [A_0 B_0] + vec⁻¹(Π_c + b_dec / S), M̂_i = vec⁻¹(W_dec[i] / S).

The estimator and `fit_many` (several reducers trained as one stack) are here; the training engine
(torch) lives in `dnn_train`, which `fit_many` imports when it trains and which imports nothing of this
module. Code that only evaluates a saved model (GNC, evaluation) never imports torch. `DNNSchedulingMap` (kind "dnn") is the saved encoder.

Loss and penalty (our reading of the paper, recorded here once): the data term is eq. 11 on the
normalized entries, mean over samples of the squared 2-norm over the n_Π entries (a sum over entries,
not the element-wise mean of Keras/PyTorch "MSE", which is n_Π times smaller); the ℓ2 weight penalty is
added to that loss as λ·Σ‖W‖_F² over every weight matrix (hidden, output, bypass and decoder; biases
are not penalized), λ = 1e-4. With Adam this is classic L2 (its gradient 2λW passes through the
adaptive scaling), not AdamW's decoupled decay. Weights start Glorot-uniform, biases at zero (Keras'
defaults; our choice); Adam's β = (0.9, 0.999), ε = 1e-8 (PyTorch's defaults).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from ..lpv_model import AffineLPV, entry_positions
from ..normalization import NormalizationKind, Normalizer, as_samples, check_kind
from ..scheduling_map import SchedulingMap
from .protocol import INITS, PROTOCOLS, SCHEDULES, DNNProtocol, cell_seed, resolve_protocol

if TYPE_CHECKING:
    from .engine import TrainedWeights

__all__ = [
    "GPRV_ANGLE_COLUMNS",
    "INITS",
    "PROTOCOLS",
    "SCHEDULES",
    "DNNProtocol",
    "DNNReducer",
    "DNNSchedulingMap",
    "fit_many",
    "cell_seed",
    "features",
    "fit_input_normalizer",
    "from_dnn",
    "resolve_protocol",
]

GPRV_ANGLE_COLUMNS: tuple[int, ...] = (3, 4, 5)


def features(X: ArrayLike, angle_columns: Sequence[int] = GPRV_ANGLE_COLUMNS) -> NDArray[np.float64]:
    """Return the network input φ(x, u) (N, n_in + n_angles): the angle columns replaced by [sin, cos] blocks.

    The columns before the first angle come first, then sin of every angle, cos of every angle, then the
    remaining non-angle columns: for the GPRV [x u] this is (r, sin η, cos η, v, ω, δ), 17 columns.
    """
    X = as_samples(X, "X")
    angles = np.asarray(angle_columns, dtype=np.intp)
    if angles.size == 0:
        return X.copy()
    if angles.min() < 0 or angles.max() >= X.shape[1] or np.unique(angles).size != angles.size:
        raise ValueError(f"angle columns {tuple(angles)} must be distinct columns of the {X.shape[1]}-column input")
    rest = np.setdiff1d(np.arange(X.shape[1]), angles)
    head, tail = rest[rest < angles.min()], rest[rest > angles.min()]
    A = X[:, angles]
    return np.hstack([X[:, head], np.sin(A), np.cos(A), X[:, tail]])


def fit_input_normalizer(F: NDArray[np.float64], kind: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return (center, scale) of the input features; a feature constant over the data keeps scale 1."""
    F = as_samples(F, "features")
    spread = F.max(axis=0) - F.min(axis=0)
    varying = spread > 1e-12 * np.maximum(np.abs(F).max(axis=0), 1e-300)
    center, scale = F.mean(axis=0), np.ones(F.shape[1])
    if varying.any():
        fitted = Normalizer(kind).fit(F[:, varying])
        center[varying], scale[varying] = fitted.center_, fitted.scale_
    return center, scale


class DNNSchedulingMap(SchedulingMap, kind="dnn"):
    """ψ̂(x, u) = encoder(N_in(φ(x, u))) in plain NumPy (float64) from the saved weights; no torch, no embedding."""

    needs_embedding = False

    def __init__(
        self,
        angle_columns: ArrayLike,
        input_center: ArrayLike,
        input_scale: ArrayLike,
        hidden_weights: Sequence[ArrayLike],
        hidden_biases: Sequence[ArrayLike],
        out_weight: ArrayLike,
        out_bias: ArrayLike,
        bypass_weight: ArrayLike,
        n_inputs: int,
    ) -> None:
        """Keep the encoder arrays as float64 and check that their shapes chain."""
        self.angle_columns = tuple(int(a) for a in np.atleast_1d(np.asarray(angle_columns, dtype=np.int64)))
        self.input_center = np.asarray(input_center, dtype=np.float64).ravel().copy()
        self.input_scale = np.asarray(input_scale, dtype=np.float64).ravel().copy()
        self.hidden_weights = [np.asarray(W, dtype=np.float64).copy() for W in hidden_weights]
        self.hidden_biases = [np.asarray(b, dtype=np.float64).ravel().copy() for b in hidden_biases]
        self.out_weight = np.atleast_2d(np.asarray(out_weight, dtype=np.float64)).copy()
        self.out_bias = np.asarray(out_bias, dtype=np.float64).ravel().copy()
        self.bypass_weight = np.atleast_2d(np.asarray(bypass_weight, dtype=np.float64)).copy()
        self.n_inputs = int(n_inputs)
        width = self.input_center.size
        for W, b in zip(self.hidden_weights, self.hidden_biases, strict=True):
            if W.shape[0] != width or b.shape != (W.shape[1],):
                raise ValueError(f"hidden layer shapes do not chain: {W.shape} after width {width}, bias {b.shape}")
            width = W.shape[1]
        n = self.out_bias.size
        if self.out_weight.shape != (width, n) or self.bypass_weight.shape != (self.input_center.size, n):
            raise ValueError(
                f"output weight {self.out_weight.shape} / bypass {self.bypass_weight.shape} do not match widths "
                f"({width}, {self.input_center.size}) and n = {n}"
            )
        if self.input_scale.shape != self.input_center.shape:
            raise ValueError("input_center and input_scale must have the same length")
        expected = self.n_inputs + len(self.angle_columns)
        if expected != self.input_center.size:
            raise ValueError(f"{self.n_inputs} inputs with {len(self.angle_columns)} angles give {expected} features, not {width}")

    @property
    def n_theta_hat(self) -> int:
        """Number of reduced scheduling variables."""
        return self.out_bias.size

    def encode(self, Z: ArrayLike) -> NDArray[np.float64]:
        """Return θ̂ for already normalized features Z (N, n_features)."""
        Z = as_samples(Z, "Z")
        h = Z
        for W, b in zip(self.hidden_weights, self.hidden_biases):
            h = np.tanh(h @ W + b)
        return h @ self.out_weight + self.out_bias + Z @ self.bypass_weight

    def normalized_features(self, X: ArrayLike) -> NDArray[np.float64]:
        """Return N_in(φ(X)) for X = [x u] (N, n_x + n_u)."""
        X = as_samples(X, "X")
        if X.shape[1] != self.n_inputs:
            raise ValueError(f"the DNN map takes {self.n_inputs} columns [x u], got {X.shape[1]}")
        return (features(X, self.angle_columns) - self.input_center) * self.input_scale

    def __call__(self, x: ArrayLike, u: ArrayLike, w: ArrayLike | None = None) -> NDArray[np.float64]:
        """Return θ̂ (N, n) for states x (N, n_x) and inputs u (N, n_u); wind is not an input of the map."""
        return self.encode(self.normalized_features(np.hstack([as_samples(x, "x"), as_samples(u, "u")])))

    def to_arrays(self) -> dict[str, NDArray]:
        """Return the encoder as named plain arrays (hidden layer k as hidden_weight_k / hidden_bias_k)."""
        arrays: dict[str, NDArray] = {
            "angle_columns": np.asarray(self.angle_columns, dtype=np.int64),
            "input_center": self.input_center,
            "input_scale": self.input_scale,
            "out_weight": self.out_weight,
            "out_bias": self.out_bias,
            "bypass_weight": self.bypass_weight,
            "n_inputs": np.int64(self.n_inputs),
            "n_hidden": np.int64(len(self.hidden_weights)),
        }
        for k, (W, b) in enumerate(zip(self.hidden_weights, self.hidden_biases)):
            arrays[f"hidden_weight_{k}"], arrays[f"hidden_bias_{k}"] = W, b
        return arrays

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, NDArray], embedding: Any = None) -> DNNSchedulingMap:
        """Rebuild from `to_arrays` output (the embedding is not needed)."""
        n_hidden = int(arrays["n_hidden"])
        return cls(
            arrays["angle_columns"],
            arrays["input_center"],
            arrays["input_scale"],
            [arrays[f"hidden_weight_{k}"] for k in range(n_hidden)],
            [arrays[f"hidden_bias_{k}"] for k in range(n_hidden)],
            arrays["out_weight"],
            arrays["out_bias"],
            arrays["bypass_weight"],
            int(arrays["n_inputs"]),
        )


class DNNReducer(BaseEstimator):
    """Learn θ̂ = ψ̂(x, u) with n components and an affine decoder θ̂ → Γ (paper §3.2), scikit-learn style.

    X is [x u] (N, n_x + n_u), Γ is (N, n_Π). Parameters: `n_components`, `normalization` ("std" or
    "minmax", used for the input features and for Γ, fitted on all training rows), `protocol` (a
    preset name from PROTOCOLS, a DNNProtocol or a mapping with optional "preset"), `random_state`
    (initial weights and shuffling), `split_seed` (which descents are held out for early stopping),
    `angle_columns` (columns of [x u] given to the network as sin/cos; the GPRV's η by default),
    `threads` (torch threads; None: $OMP_NUM_THREADS, else torch's default) and `device`
    ("auto": CUDA when present).

    Fitted attributes: `normalizer_` (Γ), `input_center_`, `input_scale_`, `scheduling_map_`
    (DNNSchedulingMap), `decoder_weight_` (n, n_Π) and `decoder_bias_` (n_Π,) in normalized Γ space,
    `history_` (per-epoch arrays: batch_loss (running mean over the epoch's batches), train_loss,
    val_loss and holdout_loss (at the epoch's end on seeded subsamples, where given), lr, epoch_time),
    `training_info_` (timings, epochs run, best epoch, seeds, device), `protocol_`, `n_components_`,
    `names_`, `n_features_in_`.
    """

    def __init__(
        self,
        n_components: int = 3,
        normalization: NormalizationKind = "minmax",
        protocol: str | DNNProtocol | Mapping[str, Any] = "paper",
        random_state: int = 0,
        split_seed: int = 0,
        angle_columns: Sequence[int] = GPRV_ANGLE_COLUMNS,
        threads: int | None = None,
        device: str = "auto",
    ) -> None:
        """Store the settings (the normalization and protocol are checked here and again in fit)."""
        self.n_components = n_components
        self.normalization = check_kind(normalization)
        self.protocol = protocol
        self.random_state = random_state
        self.split_seed = split_seed
        self.angle_columns = angle_columns
        self.threads = threads
        self.device = device
        resolve_protocol(protocol)

    def fit(
        self,
        X: ArrayLike,
        Gamma: ArrayLike,
        groups: ArrayLike | None = None,
        names: Sequence[str] | None = None,
        X_val: ArrayLike | None = None,
        Gamma_val: ArrayLike | None = None,
    ) -> DNNReducer:
        """Train on [x u] rows X and their Γ; `groups` are descent ids (needed for early stopping)."""
        fit_many([self], X, Gamma, groups=groups, names=names, X_val=X_val, Gamma_val=Gamma_val)
        return self

    def set_fitted(
        self,
        weights: TrainedWeights,
        normalizer: Normalizer,
        input_center: NDArray[np.float64],
        input_scale: NDArray[np.float64],
        n_inputs: int,
        protocol: DNNProtocol,
    ) -> DNNReducer:
        """Install trained weights and normalizers as the fitted state (what the trainer calls)."""
        self.protocol_ = protocol
        self.normalizer_ = normalizer
        self.input_center_, self.input_scale_ = input_center, input_scale
        self.scheduling_map_ = DNNSchedulingMap(
            self.angle_columns,
            input_center,
            input_scale,
            weights.hidden_weights,
            weights.hidden_biases,
            weights.out_weight,
            weights.out_bias,
            weights.bypass_weight,
            n_inputs,
        )
        self.decoder_weight_ = np.asarray(weights.decoder_weight, dtype=np.float64)
        self.decoder_bias_ = np.asarray(weights.decoder_bias, dtype=np.float64)
        self.history_ = dict(weights.history)
        self.training_info_ = dict(weights.info)
        self.n_components_ = self.decoder_weight_.shape[0]
        self.names_ = normalizer.names_
        self.n_features_in_ = int(n_inputs)
        return self

    def transform(self, X: ArrayLike) -> NDArray[np.float64]:
        """Return θ̂ = ψ̂(x, u) (N, n) for rows X = [x u]."""
        check_is_fitted(self, "scheduling_map_")
        return self.scheduling_map_.encode(self.scheduling_map_.normalized_features(X))

    def inverse_transform(self, theta_hat: ArrayLike) -> NDArray[np.float64]:
        """Return Γ̂ = N⁻¹(θ̂ W_dec + b_dec) (N, n_Π)."""
        check_is_fitted(self, "decoder_weight_")
        theta_hat = as_samples(theta_hat, "theta_hat")
        if theta_hat.shape[1] != self.n_components_:
            raise ValueError(f"theta_hat has {theta_hat.shape[1]} columns, the reducer has {self.n_components_}")
        return self.normalizer_.inverse_transform(theta_hat @ self.decoder_weight_ + self.decoder_bias_)

    def predict(self, X: ArrayLike) -> NDArray[np.float64]:
        """Return Γ̂(ψ̂(x, u)) (N, n_Π) for rows X = [x u]."""
        return self.inverse_transform(self.transform(X))

    def loss(self, X: ArrayLike, Gamma: ArrayLike) -> float:
        """Return the data term of eq. 11 on normalized Γ: mean over rows of ‖Γ̄̂ - Γ̄‖²."""
        check_is_fitted(self, "decoder_weight_")
        residual = self.transform(X) @ self.decoder_weight_ + self.decoder_bias_ - self.normalizer_.transform(Gamma)
        return float(np.mean(np.sum(residual**2, axis=1)))


@dataclass
class PreparedData:
    """Normalizers and normalized arrays shared by a group of reducers."""

    kinds: list[str]
    normalizers: dict[str, Normalizer]
    inputs: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]
    tables: list[tuple[NDArray[np.float64], NDArray[np.float64]]]
    val: list[tuple[NDArray[np.float64], NDArray[np.float64]]] | None


def prepare(
    kinds: Sequence[str],
    X: NDArray[np.float64],
    Gamma: NDArray[np.float64],
    angle_columns: Sequence[int],
    names: Sequence[str] | None,
    X_val: NDArray[np.float64] | None,
    Gamma_val: NDArray[np.float64] | None,
) -> PreparedData:
    """Fit the input and Γ normalizers of each kind on all training rows and normalize train and validation."""
    F = features(X, angle_columns)
    F_val = features(X_val, angle_columns) if X_val is not None else None
    kinds = sorted(set(kinds))
    normalizers, inputs, tables, val = {}, {}, [], [] if X_val is not None else None
    for kind in kinds:
        normalizers[kind] = Normalizer(kind).fit(Gamma, names)
        inputs[kind] = fit_input_normalizer(F, kind)
        c, s = inputs[kind]
        tables.append(((F - c) * s, normalizers[kind].transform(Gamma)))
        if val is not None:
            val.append(((F_val - c) * s, normalizers[kind].transform(Gamma_val)))
    return PreparedData(kinds, normalizers, inputs, tables, val)


def fit_many(
    reducers: Sequence[DNNReducer],
    X: ArrayLike,
    Gamma: ArrayLike,
    groups: ArrayLike | None = None,
    names: Sequence[str] | None = None,
    X_val: ArrayLike | None = None,
    Gamma_val: ArrayLike | None = None,
    max_steps: int | None = None,
    progress: Callable[[int, dict[str, NDArray]], None] | None = None,
    workers: int | None = None,
) -> list[DNNReducer]:
    """Fit several DNNReducers on the same data as one stacked network; each ends as if fitted alone.

    All reducers must share the protocol, split_seed, angle_columns, threads and device (what the stack
    shares); n_components, normalization and random_state may differ. `max_steps`, `progress` and
    `workers` are passed to `train_stack`.
    """
    from .engine import ModelSpec, holdout_split, monitor_rows, pca_init, train_stack  # torch: only to train

    if not reducers:
        return []
    protocols = [resolve_protocol(r.protocol) for r in reducers]
    protocol = protocols[0]
    shared = {(p, r.split_seed, tuple(r.angle_columns), r.threads, str(r.device)) for p, r in zip(protocols, reducers)}
    if len(shared) != 1:
        raise ValueError("reducers trained together must share protocol, split_seed, angle_columns, threads and device")
    X, Gamma = as_samples(X, "X"), as_samples(Gamma, "Gamma")
    if X.shape[0] != Gamma.shape[0]:
        raise ValueError(f"X has {X.shape[0]} rows and Gamma {Gamma.shape[0]}")
    if (X_val is None) != (Gamma_val is None):
        raise ValueError("give both X_val and Gamma_val, or neither")
    X_val = as_samples(X_val, "X_val") if X_val is not None else None
    Gamma_val = as_samples(Gamma_val, "Gamma_val") if Gamma_val is not None else None
    first = reducers[0]
    for r in reducers:
        n = r.n_components
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= Gamma.shape[1]:
            raise ValueError(f"n_components must be an int in 1..{Gamma.shape[1]}, got {n!r}")
    data = prepare([r.normalization for r in reducers], X, Gamma, first.angle_columns, names, X_val, Gamma_val)
    if protocol.early_stopping:
        if groups is None:
            raise ValueError("early stopping holds out whole descents: pass groups= (the descent id of each row)")
        fit_rows, held_rows, held_ids = holdout_split(groups, protocol.holdout_fraction, first.split_seed)
    else:
        fit_rows, held_rows, held_ids = np.arange(X.shape[0]), np.zeros(0, dtype=np.int64), np.zeros(0)
    cap = protocol.monitor_samples
    subsets = {"train": fit_rows[monitor_rows(fit_rows.size, cap, first.split_seed, 0)]}
    if held_rows.size:
        subsets["holdout"] = held_rows[monitor_rows(held_rows.size, cap, first.split_seed, 1)]
    monitors = {name: [(Z[rows], Y[rows]) for Z, Y in data.tables] for name, rows in subsets.items()}
    if data.val is not None:
        rows = monitor_rows(data.val[0][0].shape[0], cap, first.split_seed, 2)
        monitors["val"] = [(Z[rows], Y[rows]) for Z, Y in data.val]
    table_of = {k: i for i, k in enumerate(data.kinds)}
    hidden_last = protocol.hidden[-1] if protocol.hidden else data.tables[0][0].shape[1]
    specs = []
    for r in reducers:
        k = table_of[r.normalization]
        init = None
        if protocol.init == "pca":
            Z, Y = data.tables[k]
            init = pca_init(Z[fit_rows], Y[fit_rows], int(r.n_components), hidden_last)
        specs.append(ModelSpec(int(r.n_components), k, int(r.random_state), init))
    results = train_stack(
        specs, data.tables, fit_rows, protocol, monitors, first.device, first.threads, max_steps, progress, workers
    )
    for r, res in zip(reducers, results):
        res.info.update(
            split_seed=int(first.split_seed),
            n_holdout_rows=int(held_rows.size),
            holdout_descents=np.asarray(held_ids).tolist(),
            monitor_rows={name: int(rows.size) for name, rows in subsets.items()},
        )
        c, s = data.inputs[r.normalization]
        r.set_fitted(res, data.normalizers[r.normalization], c, s, X.shape[1], protocol)
    return list(reducers)


def from_dnn(embedding: Any, reducer: DNNReducer, method: str = "dnn") -> AffineLPV:
    """Build the DNN model: M̂_0 = [A_0 B_0] + vec⁻¹(Π_c + b_dec / S), M̂_i = vec⁻¹(W_dec[i] / S)."""
    check_is_fitted(reducer, "decoder_weight_")
    names = tuple(embedding.names)
    if tuple(reducer.names_) != names and not all(s == f"column {j}" for j, s in enumerate(reducer.names_)):
        raise ValueError("the reducer was fitted on entries with other names (or order) than the embedding's Γ")
    if reducer.decoder_weight_.shape[1] != len(names):
        raise ValueError(f"the reducer decodes {reducer.decoder_weight_.shape[1]} entries, the embedding has {len(names)}")
    A0, B0 = (np.asarray(a, dtype=np.float64) for a in embedding.constant_part()[:2])
    M0 = np.hstack([A0, B0])
    n_x, n_u = A0.shape[0], B0.shape[1]
    if reducer.n_features_in_ != n_x + n_u:
        raise ValueError(f"the reducer takes {reducer.n_features_in_} inputs, the embedding has n_x + n_u = {n_x + n_u}")
    rows, cols = entry_positions(embedding.entries, n_x, n_u)
    center, scale = reducer.normalizer_.center_, reducer.normalizer_.scale_
    M0[rows, cols] += center + reducer.decoder_bias_ / scale
    M = np.zeros((reducer.n_components_, *M0.shape))
    M[:, rows, cols] = reducer.decoder_weight_ / scale
    system = getattr(embedding, "system", None)
    extra = {"dnn": {"protocol": reducer.protocol_.name, "normalization": reducer.normalization}}
    return AffineLPV(
        M0,
        M,
        names,
        embedding.entries,
        reducer.scheduling_map_,
        method,
        getattr(system, "name", None),
        getattr(embedding, "route", None),
        extra,
    )

"""The DNN reducer as a scikit-learn estimator (paper §3.2 and §4.2.2, after Koelewijn & Tóth 2020), samples in rows.

`DNNReducer` learns θ̂ = ψ̂(x, u) (the network of `forward`) with an affine decoder θ̂ → Γ̄;
`fit_many` fits several reducers on the same data as one stacked network (the torch engine, `engine`,
imported only when training; it imports nothing of this module); `from_dnn` turns a fitted reducer into
the reduced affine LPV model. With Γ = N⁻¹(Γ̄) = Γ̄ / S + Π_c the model is affine in θ̂ by
construction: M̂_0 = [A_0 B_0] + vec⁻¹(Π_c + b_dec / S), M̂_i = vec⁻¹(W_dec[i] / S). Code that only
evaluates a saved model (GNC, evaluation) needs `scheduling_map` alone and never imports torch.

Loss and penalty (our reading of the paper, recorded here once): the data term is eq. 11 on the
normalized entries, mean over samples of the squared 2-norm over the n_Π entries (a sum over entries,
not the element-wise mean of Keras/PyTorch "MSE", which is n_Π times smaller); the ℓ2 weight penalty is
added to that loss as λ·Σ‖W‖_F² over every weight matrix (hidden, output, bypass and decoder; biases
are not penalized), λ = 1e-4. With Adam this is classic L2 (its gradient 2λW passes through the
adaptive scaling), not AdamW's decoupled decay. Weights start Glorot-uniform, biases at zero (Keras'
defaults; our choice); Adam's β = (0.9, 0.999), ε = 1e-8 (PyTorch's defaults).

With protocol loss "xdot" the data term is the ẋ loss instead, mean over rows of Σ_i ((ẋ̂_i - ẋ_i) / s_i)²
with ẋ = A(θ)x + B_u(θ)u (`training_data.XdotLayout`, `training_data.state_scale`); `fit` then needs the
embedding's layout (``layout=XdotLayout.from_embedding(embedding)``). The model is exported the same way.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, check_X_y, validate_data

from ..lpv_model import AffineLPV, entry_layout
from ..normalization import NormalizationKind, Normalizer, as_samples, check_kind
from .forward import GPRV_ANGLE_COLUMNS, decode
from .protocol import DNNProtocol, resolve_protocol
from .scheduling_map import DNNSchedulingMap
from .training_data import XdotLayout, add_xdot_weights, holdout_split, monitor_sets, prepare, xdot_weights
from .weights import ModelSpec, TrainedWeights, pca_init

__all__ = ["DNNReducer", "fit_many", "from_dnn"]


class DNNReducer(TransformerMixin, BaseEstimator):
    """Learn θ̂ = ψ̂(x, u) with n components and an affine decoder θ̂ → Γ (paper §3.2), scikit-learn style.

    X is [x u] (N, n_x + n_u) in the system's units, Γ is (N, n_Π). The parameters are stored as given
    and checked in `fit`.

    Parameters
    ----------
    n_components : int, default 3
        Number of reduced scheduling variables n_θ̂, 1..n_Π.
    normalization : {"std", "minmax", "none"}, default "minmax"
        Normalization of the input features and of Γ, fitted on all training rows. With "none" Γ is only
        centred (S = I), so the Γ̄ loss is the raw ‖Γ̂ - Γ‖² and the ẋ loss has s_i = 1; the inputs are
        then scaled as with "std" (`training_data.fit_input_normalizer`).
    protocol : str, DNNProtocol or mapping, default "paper"
        A preset name from PROTOCOLS, a DNNProtocol, or a mapping of settings with an optional "preset".
    random_state : int, default 0
        Seed of the initial weights and the shuffles.
    split_seed : int, default 0
        Seed of the held-out descents (early stopping) and the monitored subsamples.
    angle_columns : sequence of int, default (3, 4, 5)
        Columns of [x u] given to the network as sin and cos (rad); the GPRV's η by default.
    threads : int, optional
        torch threads; None: $OMP_NUM_THREADS, else torch's default.
    device : str, default "auto"
        torch device; "auto": CUDA when present, else the CPU.

    Attributes
    ----------
    normalizer_ : Normalizer
        The Γ normalizer.
    input_center_, input_scale_ : ndarray, shape (n_features,)
        The input normalization N_in.
    scheduling_map_ : DNNSchedulingMap
        The trained encoder ψ̂.
    decoder_weight_ : ndarray, shape (n, n_Π)
        W_dec in normalized Γ space.
    decoder_bias_ : ndarray, shape (n_Π,)
        b_dec in normalized Γ space.
    history_ : dict of str to ndarray
        Per-epoch curves: batch_loss (running mean over the epoch's batches), train_loss, val_loss and
        holdout_loss (at the epoch's end on seeded subsamples, where given), lr, epoch_time (s).
    training_info_ : dict
        Timings (s), epochs run, best epoch, seeds, device.
    xdot_layout_ : XdotLayout or None
        The entries' layout trained with (loss "xdot"), else None.
    state_scale_ : ndarray, shape (n_x,), or None
        The ẋ loss's per-state scale s_i (units of ẋ_i; loss "xdot"), else None.
    protocol_ : DNNProtocol
        The protocol trained with.
    n_components_ : int
        n_θ̂.
    names_ : tuple of str
        Names of the Γ entries.
    n_features_in_ : int
        Number of columns of X (n_x + n_u).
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
        """Store the parameters unchanged (scikit-learn convention; `fit` checks them)."""
        self.n_components = n_components
        self.normalization = normalization
        self.protocol = protocol
        self.random_state = random_state
        self.split_seed = split_seed
        self.angle_columns = angle_columns
        self.threads = threads
        self.device = device

    def __sklearn_tags__(self):
        """Return the scikit-learn tags: a transformer whose fit needs the targets Γ (one column or more)."""
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        tags.target_tags.multi_output = True
        return tags

    def fit(
        self,
        X: ArrayLike,
        Gamma: ArrayLike,
        groups: ArrayLike | None = None,
        names: Sequence[str] | None = None,
        X_val: ArrayLike | None = None,
        Gamma_val: ArrayLike | None = None,
        layout: XdotLayout | None = None,
    ) -> DNNReducer:
        """Train on rows [x u] and their Γ.

        Parameters
        ----------
        X : array_like, shape (N, n_x + n_u)
            Training rows [x u].
        Gamma : array_like, shape (N, n_Π)
            Their scheduling entries Γ.
        groups : array_like, shape (N,), optional
            Descent id of every row (needed for early stopping).
        names : sequence of str, optional
            Names of the Γ entries (default "column j").
        X_val : array_like, shape (N_val, n_x + n_u), optional
            Validation rows (the val_loss curve).
        Gamma_val : array_like, shape (N_val, n_Π), optional
            Their Γ.
        layout : XdotLayout, optional
            Positions of the Γ entries in [A B_u] and the constant part; needed with protocol loss "xdot".

        Returns
        -------
        DNNReducer
            self, fitted.
        """
        fit_many([self], X, Gamma, groups=groups, names=names, X_val=X_val, Gamma_val=Gamma_val, layout=layout)
        return self

    def set_fitted(
        self,
        weights: TrainedWeights,
        normalizer: Normalizer,
        input_center: NDArray[np.float64],
        input_scale: NDArray[np.float64],
        n_inputs: int,
        protocol: DNNProtocol,
        layout: XdotLayout | None = None,
        state_scale: NDArray[np.float64] | None = None,
    ) -> DNNReducer:
        """Install trained weights and normalizers as the fitted state (what `fit_many` calls).

        Parameters
        ----------
        weights : TrainedWeights
            The trained network in normalized coordinates.
        normalizer : Normalizer
            The fitted Γ normalizer.
        input_center : ndarray, shape (n_features,)
            Center of the input features.
        input_scale : ndarray, shape (n_features,)
            Scale of the input features.
        n_inputs : int
            Number of columns of [x u].
        protocol : DNNProtocol
            The protocol trained with.
        layout : XdotLayout, optional
            The entries' layout (loss "xdot").
        state_scale : ndarray, shape (n_x,), optional
            The ẋ loss's s_i (loss "xdot"; units of ẋ_i).

        Returns
        -------
        DNNReducer
            self, fitted.
        """
        if protocol.loss == "xdot" and (layout is None or state_scale is None):
            raise ValueError("a reducer trained on the ẋ loss needs its layout and state scale")
        self.protocol_ = protocol
        self.xdot_layout_ = layout if protocol.loss == "xdot" else None
        self.state_scale_ = np.asarray(state_scale, dtype=np.float64) if protocol.loss == "xdot" else None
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
        """Return θ̂ = ψ̂(x, u).

        Parameters
        ----------
        X : array_like, shape (N, n_x + n_u)
            Rows [x u].

        Returns
        -------
        ndarray, shape (N, n)
            θ̂.
        """
        check_is_fitted(self, "scheduling_map_")
        X = validate_data(self, X, reset=False, dtype=np.float64)
        return self.scheduling_map_.encode(self.scheduling_map_.normalized_features(X))

    def inverse_transform(self, theta_hat: ArrayLike) -> NDArray[np.float64]:
        """Return Γ̂ = N⁻¹(θ̂ W_dec + b_dec).

        Parameters
        ----------
        theta_hat : array_like, shape (N, n)
            Reduced scheduling variables θ̂.

        Returns
        -------
        ndarray, shape (N, n_Π)
            Γ̂ in Γ's units.
        """
        check_is_fitted(self, "decoder_weight_")
        theta_hat = as_samples(theta_hat, "theta_hat")
        if theta_hat.shape[1] != self.n_components_:
            raise ValueError(f"theta_hat has {theta_hat.shape[1]} columns, the reducer has {self.n_components_}")
        return self.normalizer_.inverse_transform(decode(theta_hat, self.decoder_weight_, self.decoder_bias_))

    def predict(self, X: ArrayLike) -> NDArray[np.float64]:
        """Return Γ̂(ψ̂(x, u)) (N, n_Π) for rows [x u]: `inverse_transform` of `transform`.

        Parameters
        ----------
        X : array_like, shape (N, n_x + n_u)
            Rows [x u] (as for `transform`).

        Returns
        -------
        ndarray, shape (N, n_Π)
            The decoded scheduling entries Γ̂.
        """
        return self.inverse_transform(self.transform(X))

    def loss(self, X: ArrayLike, Gamma: ArrayLike) -> float:
        """Return the protocol's data term: eq. 11, mean over rows of ‖Γ̄̂ - Γ̄‖², or the ẋ loss.

        The ẋ loss (protocol loss "xdot") is mean over rows of Σ_i ((ẋ̂_i - ẋ_i) / s_i)² with the s_i of
        `state_scale_`, computed as Σ_i (Σ_{j in row i} (Γ̄̂_j - Γ̄_j) z_j)² (`training_data.xdot_weights`).

        Parameters
        ----------
        X : array_like, shape (N, n_x + n_u)
            Rows [x u].
        Gamma : array_like, shape (N, n_Π)
            Their Γ.

        Returns
        -------
        float
            The loss (dimensionless).
        """
        check_is_fitted(self, "decoder_weight_")
        residual = decode(self.transform(X), self.decoder_weight_, self.decoder_bias_) - self.normalizer_.transform(Gamma)
        if self.protocol_.loss == "xdot":
            layout = self.xdot_layout_
            X = as_samples(X, "X")
            residual = (residual * xdot_weights(X, layout, self.normalizer_.scale_, self.state_scale_)) @ layout.grouping()
        return float(np.mean(np.sum(residual**2, axis=1)))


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
    layout: XdotLayout | None = None,
) -> list[DNNReducer]:
    """Fit several DNNReducers on the same data as one stacked network; each ends as if fitted alone.

    All reducers must share the protocol, split_seed, angle_columns, threads and device (what the stack
    shares); n_components, normalization and random_state may differ.

    Parameters
    ----------
    reducers : sequence of DNNReducer
        The reducers to fit (in place).
    X : array_like, shape (N, n_x + n_u)
        Training rows [x u].
    Gamma : array_like, shape (N, n_Π)
        Their Γ.
    groups : array_like, shape (N,), optional
        Descent id of every row (needed for early stopping).
    names : sequence of str, optional
        Names of the Γ entries.
    X_val : array_like, shape (N_val, n_x + n_u), optional
        Validation rows.
    Gamma_val : array_like, shape (N_val, n_Π), optional
        Their Γ.
    max_steps : int, optional
        Stop after this many optimizer steps (benchmarks).
    progress : callable, optional
        progress(epoch, curves), called after each epoch (from a worker thread).
    workers : int, optional
        Concurrent sub-stacks on CPU (`engine.train_stack`).
    layout : XdotLayout, optional
        Positions of the Γ entries in [A B_u] and the constant part (`XdotLayout.from_embedding`);
        needed with protocol loss "xdot", ignored otherwise.

    Returns
    -------
    list of DNNReducer
        The reducers, fitted.

    Raises
    ------
    ValueError
        If a parameter is invalid or the reducers do not share what the stack shares.
    """
    if not reducers:
        return []
    for r in reducers:
        check_kind(r.normalization)
    protocols = [resolve_protocol(r.protocol) for r in reducers]
    protocol = protocols[0]
    shared = {(p, r.split_seed, tuple(r.angle_columns), r.threads, str(r.device)) for p, r in zip(protocols, reducers)}
    if len(shared) != 1:
        raise ValueError("reducers trained together must share protocol, split_seed, angle_columns, threads and device")
    if protocol.loss == "xdot" and layout is None:
        raise ValueError("protocol loss 'xdot' needs layout= (XdotLayout.from_embedding(embedding))")
    X, Gamma = check_X_y(X, Gamma, dtype=np.float64, multi_output=True, y_numeric=True, ensure_min_samples=2, estimator=reducers[0])
    Gamma = Gamma.reshape(Gamma.shape[0], -1)  # one entry may come as a 1-D array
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
    if protocol.loss == "xdot":
        data = add_xdot_weights(data, X, Gamma, layout, fit_rows, X_val)
    subsets, monitors = monitor_sets(data, fit_rows, held_rows, protocol.monitor_samples, first.split_seed)
    table_of = {k: i for i, k in enumerate(data.kinds)}
    hidden_last = protocol.hidden[-1] if protocol.hidden else data.tables[0][0].shape[1]
    specs = []
    for r in reducers:
        k = table_of[r.normalization]
        init = None
        if protocol.init == "pca":
            Z, Y = data.tables[k][:2]
            init = pca_init(Z[fit_rows], Y[fit_rows], int(r.n_components), hidden_last)
        specs.append(ModelSpec(int(r.n_components), k, int(r.random_state), init))
    from .engine import train_stack  # torch: only to train

    grouping = layout.grouping() if protocol.loss == "xdot" else None
    results = train_stack(
        specs, data.tables, fit_rows, protocol, monitors, first.device, first.threads, max_steps, progress, workers, grouping
    )
    for r, res in zip(reducers, results):
        res.info.update(
            split_seed=int(first.split_seed),
            n_holdout_rows=int(held_rows.size),
            holdout_descents=np.asarray(held_ids).tolist(),
            monitor_rows={name: int(rows.size) for name, rows in subsets.items()},
        )
        c, s = data.inputs[r.normalization]
        scale = data.state_scales[r.normalization] if data.state_scales is not None else None
        if scale is not None:
            res.info["state_scale"] = scale.tolist()
        r.set_fitted(res, data.normalizers[r.normalization], c, s, X.shape[1], protocol, layout, scale)
    return list(reducers)


def from_dnn(embedding: Any, reducer: DNNReducer, method: str = "dnn") -> AffineLPV:
    """Build the reduced model: M̂_0 = [A_0 B_0] + vec⁻¹(Π_c + b_dec / S), M̂_i = vec⁻¹(W_dec[i] / S).

    Parameters
    ----------
    embedding : Embedding
        The system's embedding whose Γ the reducer was fitted on.
    reducer : DNNReducer
        A fitted reducer.
    method : str, default "dnn"
        Method name recorded in the model (e.g. "dnn-fast").

    Returns
    -------
    AffineLPV
        The model, scheduled by the reducer's `DNNSchedulingMap`.

    Raises
    ------
    ValueError
        If the reducer was fitted on other entries or inputs than the embedding's.
    """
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
    layout = entry_layout(embedding.entries, n_x, n_u)
    center, scale = reducer.normalizer_.center_, reducer.normalizer_.scale_
    M0[layout.rows, layout.cols] += layout.expand(center + reducer.decoder_bias_ / scale)
    M = layout.scatter(reducer.decoder_weight_ / scale, np.zeros((reducer.n_components_, *M0.shape)))
    system = getattr(embedding, "system", None)
    extra = {"dnn": {"protocol": reducer.protocol_.name, "normalization": reducer.normalization, "loss": reducer.protocol_.loss}}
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

"""The training data of a stack of DNN reducers: normalized tables, held-out descents and monitored rows.

NumPy only (no torch). The input features and Γ are normalized per normalization kind on all training
rows (`prepare`); early stopping holds out whole descents (`holdout_split`); the per-epoch curves are
evaluated on seeded subsamples (`monitor_rows`, `monitor_sets`). Every draw is seeded by the split seed
and a stream number, so a cell's rows do not depend on the cells it trains beside.

The ẋ loss (protocol loss "xdot") needs where each Γ entry sits in M = [A B_u] and the constant part
(`XdotLayout`) and per-row weights beside Γ̄ (`add_xdot_weights`): with e = Γ̄̂ - Γ̄ the ẋ residual of
state i, scaled by 1/s_i, is r̃_i = Σ_{j in row i} e_j z_j with z_j = xu_{c_j} / (scale_j · s_{row_j}),
because the constant part cancels and Γ̂_j - Γ_j = e_j / scale_j. The tables then hold (z, Γ̄, Z).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..normalization import Normalizer, as_samples
from .forward import features, normalize

__all__ = [
    "PreparedData", "XdotLayout", "add_xdot_weights", "fit_input_normalizer", "holdout_split", "loss_layout", "monitor_rows",
    "monitor_sets", "prepare", "state_scale",
]

INPUT_KIND = {"none": "std"}  # the input normalization of a cell kind where it is not the kind itself
Table = tuple[NDArray[np.float64], ...]  # (z, Γ̄), or (z, Γ̄, Z) with the ẋ-loss weights


@dataclass(frozen=True)
class XdotLayout:
    """Where the Γ entries sit in M = [A B_u], and the constant part: what the ẋ loss needs of the embedding.

    ẋ = M(Γ) xu with xu = [x u] and M(Γ) = M_0 plus Γ_j at (entry_rows[j], entry_cols[j]).

    Parameters
    ----------
    entry_rows : ndarray of int, shape (n_Π,)
        State row of each Γ entry in M.
    entry_cols : ndarray of int, shape (n_Π,)
        Column of each Γ entry in M (B_u columns offset by n_x): the signal of xu it multiplies.
    constant : ndarray, shape (n_x, n_x + n_u)
        The constant part M_0 = [A_0 B_0] (zeros where an entry varies), in the system's units.
    row_size : ndarray, shape (n_x,), optional
        A fixed per-state scale s_i of the ẋ loss (units of ẋ_i), the same for every cell kind (protocol
        ``xdot_scale`` "touchdown", `loss_layout`); None: s_i from the fit rows per kind (`state_scale`).
    """

    entry_rows: NDArray[np.intp]
    entry_cols: NDArray[np.intp]
    constant: NDArray[np.float64]
    row_size: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        """Check the shapes: one row and column per entry, inside M_0."""
        rows, cols = np.asarray(self.entry_rows, dtype=np.intp), np.asarray(self.entry_cols, dtype=np.intp)
        constant = np.atleast_2d(np.asarray(self.constant, dtype=np.float64))
        if rows.shape != cols.shape or rows.ndim != 1:
            raise ValueError(f"entry_rows and entry_cols must be equal 1-D arrays, got {rows.shape} and {cols.shape}")
        if rows.size and (rows.min() < 0 or rows.max() >= constant.shape[0] or cols.min() < 0 or cols.max() >= constant.shape[1]):
            raise ValueError(f"an entry lies outside the {constant.shape} constant part M_0")
        object.__setattr__(self, "entry_rows", rows)
        object.__setattr__(self, "entry_cols", cols)
        object.__setattr__(self, "constant", constant)
        if self.row_size is not None:
            size = np.asarray(self.row_size, dtype=np.float64)
            if size.shape != (constant.shape[0],) or not np.all(np.isfinite(size) & (size > 0)):
                raise ValueError(f"row_size must be {constant.shape[0]} finite numbers > 0 (one per state), got {size}")
            object.__setattr__(self, "row_size", size)

    @classmethod
    def from_embedding(cls, embedding: Any, row_size: ArrayLike | None = None) -> XdotLayout:
        """Return the layout of an embedding (its entries' positions and [A_0 B_0]).

        Parameters
        ----------
        embedding : Embedding
            The embedding whose Γ is reduced.
        row_size : array_like, shape (n_x,), optional
            A fixed per-state scale s_i of the ẋ loss (see the class); None: from the fit rows.

        Returns
        -------
        XdotLayout
            The layout.
        """
        from ..lpv_model import entry_layout

        A0, B0 = (np.asarray(a, dtype=np.float64) for a in embedding.constant_part()[:2])
        layout = entry_layout(embedding.entries, A0.shape[0], B0.shape[1])
        if layout.shared:
            raise ValueError(
                f"the DNN ẋ loss needs one position per Γ entry, but {getattr(embedding.system, 'name', 'this system')}'s "
                "factorization shares entries (Factorization.shared): reduce it with the Γ loss (method dnn) or a PCA ẋ method"
            )
        return cls(layout.rows, layout.cols, np.hstack([A0, B0]), row_size)  # __post_init__ checks and converts row_size

    @property
    def n_x(self) -> int:
        """Number of states (rows of M)."""
        return int(self.constant.shape[0])

    @property
    def n_inputs(self) -> int:
        """Number of columns of xu = [x u] (n_x + n_u)."""
        return int(self.constant.shape[1])

    def grouping(self) -> NDArray[np.float64]:
        """Return the 0/1 matrix S (n_Π, n_x), S[j, i] = 1 if entry j sits in state row i.

        Returns
        -------
        ndarray, shape (n_Π, n_x)
            The grouping of the entries by state.
        """
        from ..lpv_model import state_grouping

        return state_grouping(self.entry_rows, self.n_x)

    def derivative(self, X: ArrayLike, Gamma: ArrayLike) -> NDArray[np.float64]:
        """Return ẋ = M(Γ) xu of each row (`evaluation.metrics.derivative_from_gamma`'s formula).

        Parameters
        ----------
        X : array_like, shape (N, n_x + n_u)
            Rows xu = [x u] in the system's units.
        Gamma : array_like, shape (N, n_Π)
            Their Γ.

        Returns
        -------
        ndarray, shape (N, n_x)
            ẋ in the states' units per second.
        """
        from ..lpv_model import assemble_derivative

        return assemble_derivative(self.entry_rows, self.entry_cols, as_samples(Gamma, "Gamma"), as_samples(X, "X"), self.constant)


def loss_layout(embedding: Any, system: Any, protocol: Any) -> XdotLayout | None:
    """Return what `estimator.fit_many` needs of the embedding for a protocol's loss: None for the Γ loss.

    For the ẋ loss, the embedding's `XdotLayout`; with ``protocol.xdot_scale`` "touchdown" its ``row_size`` is
    the touchdown row sizes of ``pca-tdk-ls`` (`lpvkit.reduction.touchdown_weighting.touchdown_row_sizes` with
    `lpvkit.reduction.pca_methods.POSITION_EMPHASIS`): s_i in units of ẋ_i per metre of touchdown.

    Parameters
    ----------
    embedding : Embedding
        The embedding whose Γ is reduced.
    system : System
        Its system (the trim points of the touchdown sizes).
    protocol : DNNProtocol
        The training protocol.

    Returns
    -------
    XdotLayout or None
        The layout, or None for loss "gamma".

    Raises
    ------
    ValueError
        As `touchdown_row_sizes` for a system without trim points (scale "touchdown"), or as
        `XdotLayout.from_embedding`.
    """
    if protocol.loss != "xdot":
        return None
    row_size = None
    if protocol.xdot_scale == "touchdown":
        from ..pca_methods import POSITION_EMPHASIS
        from ..touchdown_weighting import touchdown_row_sizes

        row_size = touchdown_row_sizes(system, POSITION_EMPHASIS)
    return XdotLayout.from_embedding(embedding, row_size)


def state_scale(xdot: ArrayLike, kind: str) -> NDArray[np.float64]:
    """Return the per-state scale s of the ẋ loss: std of ẋ_i ("std"), max |ẋ_i| ("minmax") over the rows, or 1 ("none").

    The row sizes d_i of the ẋ-weighted PCA (`lpvkit.reduction.xdot_weighting.row_scales`): the sample
    standard deviation (ddof 1, as the std normalization of Γ) for kind "std" and max_rows |ẋ_i| for kind
    "minmax", on the rows given (the fit rows), and s_i = 1 for kind "none" (the raw ẋ loss, in the states'
    units per second); a state whose s_i is 0 (ẋ_i constant, e.g. identically 0) gets s_i = 1.

    Parameters
    ----------
    xdot : array_like, shape (N, n_x)
        ẋ of the fit rows (states' units per second).
    kind : {"std", "minmax", "none"}
        Normalization kind of the cell.

    Returns
    -------
    ndarray, shape (n_x,)
        s_i, in the units of ẋ_i.
    """
    from ..xdot_weighting import row_scales

    return row_scales(xdot, kind)


def xdot_weights(X: NDArray[np.float64], layout: XdotLayout, gamma_scale: NDArray[np.float64], s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Return the ẋ-loss weights z_j = xu_{c_j} / (scale_j · s_{row_j}) of each row.

    Parameters
    ----------
    X : ndarray, shape (N, n_x + n_u)
        Rows xu = [x u].
    layout : XdotLayout
        Positions of the entries.
    gamma_scale : ndarray, shape (n_Π,)
        The Γ normalizer's scale_ (Γ̄ = (Γ - center) · scale).
    s : ndarray, shape (n_x,)
        The per-state scale (`state_scale`).

    Returns
    -------
    ndarray, shape (N, n_Π)
        The weights (dimensionless: ẋ residual over s per unit of normalized Γ error).
    """
    return X[:, layout.entry_cols] / (gamma_scale * s[layout.entry_rows])


def add_xdot_weights(
    data: PreparedData,
    X: NDArray[np.float64],
    Gamma: NDArray[np.float64],
    layout: XdotLayout,
    fit_rows: NDArray[np.int64],
    X_val: NDArray[np.float64] | None,
) -> PreparedData:
    """Append the ẋ-loss weights to every table (z, Γ̄) → (z, Γ̄, Z), with s_i per kind from the fit rows.

    Parameters
    ----------
    data : PreparedData
        The normalized tables (`prepare`).
    X : ndarray, shape (N, n_x + n_u)
        Training rows [x u].
    Gamma : ndarray, shape (N, n_Π)
        Their Γ.
    layout : XdotLayout
        Positions of the entries and the constant part.
    fit_rows : ndarray of int
        Rows trained on: s_i is computed on their ẋ.
    X_val : ndarray or None, shape (N_val, n_x + n_u)
        Validation rows.

    Returns
    -------
    PreparedData
        The same normalizers with 3-tuple tables and `state_scales` set (the layout's ``row_size`` for every kind
        where it has one).
    """
    if layout.n_inputs != X.shape[1] or layout.entry_rows.size != Gamma.shape[1]:
        raise ValueError(
            f"the ẋ layout has {layout.n_inputs} inputs and {layout.entry_rows.size} entries, "
            f"the data {X.shape[1]} columns and {Gamma.shape[1]} entries"
        )
    if layout.row_size is not None:
        scales = {kind: layout.row_size.copy() for kind in data.kinds}
    else:
        xdot = layout.derivative(X[fit_rows], Gamma[fit_rows])
        scales = {kind: state_scale(xdot, kind) for kind in data.kinds}
    weight = lambda rows, kind: xdot_weights(rows, layout, data.normalizers[kind].scale_, scales[kind])  # noqa: E731
    tables = [(*t[:2], weight(X, kind)) for t, kind in zip(data.tables, data.kinds)]
    val = None if data.val is None else [(*t[:2], weight(X_val, kind)) for t, kind in zip(data.val, data.kinds)]
    return PreparedData(data.kinds, data.normalizers, data.inputs, tables, val, scales)


def fit_input_normalizer(F: ArrayLike, kind: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the center and scale of the input features; a feature constant over the data keeps scale 1.

    Kind "none" scales the inputs as "std" does: "none" leaves Γ (and so the loss) in raw units, but the
    network's inputs are only conditioned by their normalization (it is undone in ψ̂), and raw inputs of
    very different sizes (an altitude in m beside an angle in rad) would saturate the tanh layers.

    Parameters
    ----------
    F : array_like, shape (N, n_features)
        Features φ of the training rows.
    kind : {"std", "minmax", "none"}
        Normalization kind of the cell (`Normalizer`; "none" scales the inputs as "std").

    Returns
    -------
    center : ndarray, shape (n_features,)
        Feature means (their units).
    scale : ndarray, shape (n_features,)
        1/std or 1/(max - min) of the varying features, 1 for the constant ones (1 / their units).
    """
    F = as_samples(F, "features")
    spread = F.max(axis=0) - F.min(axis=0)
    varying = spread > 1e-12 * np.maximum(np.abs(F).max(axis=0), 1e-300)
    center, scale = F.mean(axis=0), np.ones(F.shape[1])
    if varying.any():
        fitted = Normalizer(INPUT_KIND.get(kind, kind)).fit(F[:, varying])
        center[varying], scale[varying] = fitted.center_, fitted.scale_
    return center, scale


@dataclass
class PreparedData:
    """Normalizers and normalized arrays shared by a group of reducers.

    Parameters
    ----------
    kinds : list of str
        The normalization kinds, sorted; table k belongs to kinds[k].
    normalizers : dict of str to Normalizer
        The Γ normalizer of each kind.
    inputs : dict of str to (ndarray, ndarray)
        The input (center, scale) of each kind.
    tables : list of (ndarray, ndarray)
        Per kind, (z, Γ̄) of all training rows.
    val : list of (ndarray, ndarray) or None
        Per kind, (z, Γ̄) of the validation rows, if given.
    state_scales : dict of str to ndarray, optional
        Per kind, the ẋ loss's s (n_x,) when the tables carry the ẋ weights (`add_xdot_weights`).
    """

    kinds: list[str]
    normalizers: dict[str, Normalizer]
    inputs: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]
    tables: list[Table]
    val: list[Table] | None
    state_scales: dict[str, NDArray[np.float64]] | None = None


def prepare(
    kinds: Sequence[str],
    X: NDArray[np.float64],
    Gamma: NDArray[np.float64],
    angle_columns: Sequence[int],
    names: Sequence[str] | None,
    X_val: NDArray[np.float64] | None,
    Gamma_val: NDArray[np.float64] | None,
) -> PreparedData:
    """Fit the input and Γ normalizers of each kind on all training rows and normalize train and validation.

    Parameters
    ----------
    kinds : sequence of str
        Normalization kinds wanted (repeats allowed).
    X : ndarray, shape (N, n_x + n_u)
        Training rows [x u].
    Gamma : ndarray, shape (N, n_Π)
        Their Γ.
    angle_columns : sequence of int
        Columns of [x u] given as sin and cos.
    names : sequence of str or None
        Names of the Γ entries.
    X_val : ndarray or None, shape (N_val, n_x + n_u)
        Validation rows.
    Gamma_val : ndarray or None, shape (N_val, n_Π)
        Their Γ.

    Returns
    -------
    PreparedData
        The normalizers and normalized tables.
    """
    F = features(X, angle_columns)
    F_val = features(X_val, angle_columns) if X_val is not None else None
    kinds = sorted(set(kinds))
    normalizers, inputs, tables, val = {}, {}, [], [] if X_val is not None else None
    for kind in kinds:
        normalizers[kind] = Normalizer(kind).fit(Gamma, names=names)
        inputs[kind] = fit_input_normalizer(F, kind)
        c, s = inputs[kind]
        tables.append((normalize(F, c, s), normalizers[kind].transform(Gamma)))
        if val is not None:
            val.append((normalize(F_val, c, s), normalizers[kind].transform(Gamma_val)))
    return PreparedData(kinds, normalizers, inputs, tables, val)


def holdout_split(groups: ArrayLike, fraction: float, seed: int) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray]:
    """Hold out whole descents: round(fraction · #descents), at least 1 and at most all but one.

    Parameters
    ----------
    groups : array_like, shape (N,)
        Descent id of every row.
    fraction : float
        Fraction of the descents held out.
    seed : int
        Split seed.

    Returns
    -------
    fit_rows : ndarray of int
        Rows trained on.
    held_rows : ndarray of int
        Held-out rows.
    held_ids : ndarray
        Held-out descent ids, sorted.

    Raises
    ------
    ValueError
        With fewer than two descents.
    """
    groups = np.asarray(groups)
    ids = np.unique(groups)
    if ids.size < 2:
        raise ValueError(f"early stopping holds out whole descents: need at least 2 descent ids, got {ids.size}")
    count = min(max(int(round(fraction * ids.size)), 1), ids.size - 1)
    held = np.sort(np.random.default_rng(np.random.SeedSequence([int(seed), 1])).choice(ids, count, replace=False))
    mask = np.isin(groups, held)
    return np.flatnonzero(~mask), np.flatnonzero(mask), held


def monitor_rows(n_rows: int, cap: int, seed: int, stream: int) -> NDArray[np.int64]:
    """Return a sorted seeded subsample of at most `cap` row indices (all rows when fewer).

    Parameters
    ----------
    n_rows : int
        Number of rows to draw from.
    cap : int
        Largest subsample.
    seed : int
        Split seed.
    stream : int
        Which subsample (0 train, 1 held out, 2 validation).

    Returns
    -------
    ndarray of int
        Row indices, sorted.
    """
    return seeded_subsample(n_rows, cap, [int(seed), 2, int(stream)])


def seeded_subsample(n_rows: int, cap: int | None, entropy: list[int]) -> NDArray[np.int64]:
    """Return a sorted subsample of at most `cap` row indices drawn from ``SeedSequence(entropy)`` (all rows when fewer).

    Parameters
    ----------
    n_rows : int
        Number of rows to draw from.
    cap : int or None
        Largest subsample (None: all rows).
    entropy : list of int
        The seed sequence's entropy: the run's seed and the draw's stream.

    Returns
    -------
    ndarray of int
        Row indices, sorted.
    """
    if cap is None or n_rows <= cap:
        return np.arange(n_rows)
    return np.sort(np.random.default_rng(np.random.SeedSequence(entropy)).choice(n_rows, cap, replace=False))


def monitor_sets(
    data: PreparedData, fit_rows: NDArray[np.int64], held_rows: NDArray[np.int64], cap: int, seed: int
) -> tuple[dict[str, NDArray[np.int64]], dict[str, list[Table]]]:
    """Return the monitored training rows and the per-table monitor data of the per-epoch curves.

    Parameters
    ----------
    data : PreparedData
        The normalized tables.
    fit_rows : ndarray of int
        Rows trained on.
    held_rows : ndarray of int
        Held-out rows (may be empty).
    cap : int
        Largest monitored subsample (`DNNProtocol.monitor_samples`).
    seed : int
        Split seed.

    Returns
    -------
    subsets : dict of str to ndarray
        "train" (and "holdout" where rows are held out): the monitored training rows.
    monitors : dict of str to list of tuple of ndarray
        Per curve ("train", "holdout", "val"), the (z, Γ̄) (or (z, Γ̄, Z)) of every table on its monitored rows.
    """
    subsets = {"train": fit_rows[monitor_rows(fit_rows.size, cap, seed, 0)]}
    if held_rows.size:
        subsets["holdout"] = held_rows[monitor_rows(held_rows.size, cap, seed, 1)]
    monitors = {name: [tuple(a[rows] for a in t) for t in data.tables] for name, rows in subsets.items()}
    if data.val is not None:
        rows = monitor_rows(data.val[0][0].shape[0], cap, seed, 2)
        monitors["val"] = [tuple(a[rows] for a in t) for t in data.val]
    return subsets, monitors

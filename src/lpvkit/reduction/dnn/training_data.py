"""The training data of a stack of DNN reducers: normalized tables, held-out descents and monitored rows.

NumPy only (no torch). The input features and Γ are normalized per normalization kind on all training
rows (`prepare`); early stopping holds out whole descents (`holdout_split`); the per-epoch curves are
evaluated on seeded subsamples (`monitor_rows`, `monitor_sets`). Every draw is seeded by the split seed
and a stream number, so a cell's rows do not depend on the cells it trains beside.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..normalization import Normalizer, as_samples
from .forward import features, normalize

__all__ = ["PreparedData", "fit_input_normalizer", "holdout_split", "monitor_rows", "monitor_sets", "prepare"]

Table = tuple[NDArray[np.float64], NDArray[np.float64]]


def fit_input_normalizer(F: ArrayLike, kind: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the center and scale of the input features; a feature constant over the data keeps scale 1.

    Parameters
    ----------
    F : array_like, shape (N, n_features)
        Features φ of the training rows.
    kind : {"std", "minmax"}
        Normalization kind (`Normalizer`).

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
        fitted = Normalizer(kind).fit(F[:, varying])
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
    """

    kinds: list[str]
    normalizers: dict[str, Normalizer]
    inputs: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]
    tables: list[Table]
    val: list[Table] | None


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
    monitors : dict of str to list of (ndarray, ndarray)
        Per curve ("train", "holdout", "val"), the (z, Γ̄) of every table on its monitored rows.
    """
    subsets = {"train": fit_rows[monitor_rows(fit_rows.size, cap, seed, 0)]}
    if held_rows.size:
        subsets["holdout"] = held_rows[monitor_rows(held_rows.size, cap, seed, 1)]
    monitors = {name: [(Z[rows], Y[rows]) for Z, Y in data.tables] for name, rows in subsets.items()}
    if data.val is not None:
        rows = monitor_rows(data.val[0][0].shape[0], cap, seed, 2)
        monitors["val"] = [(Z[rows], Y[rows]) for Z, Y in data.val]
    return subsets, monitors

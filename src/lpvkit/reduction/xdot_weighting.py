"""ẋ weights of the Γ entries: how much an error in each entry moves ẋ (docs/reduction.md, "ẋ-weighted PCA").

Entry j of Γ sits at (i_j, c_j) of M = [A B_u] and enters ẋ_{i_j} multiplied by the signal s_{c_j} (a
state or an input), so an error ΔΓ_j changes ẋ_{i_j} by ΔΓ_j·s_{c_j}. Over the data, per ẋ row scaled
by its size d_i, the squared ẋ error of row i is Σ_rows (Σ_{j∈i} ΔΓ_j s_{c_j})² / d_i², at most
n_i·Σ_{j∈i} Σ_rows ΔΓ_j² s_{c_j}² / d_i² (Cauchy–Schwarz, n_i entries in the row). Replacing s_{c_j}²
by its mean over the data (exact when ΔΓ_j² and s_{c_j}² are uncorrelated) gives the weighted Γ loss
Σ_j w_j² ‖ΔΓ_j‖² with

    w_j = RMS(s_{c_j}) / d_{i_j},

and, for an entry the factorization shares (it also sits at positions p with coefficients k_p, e.g. the
arm's B = n M⁻¹(q)), the root sum of squares over its positions, w_j = (Σ_p k_p² RMS(s_{c_p})² / d_{i_p}²)^½,

which is what PCA minimizes when it is run on (Γ − Π_c)·w instead of the paper's normalized Γ. The row
size d_i follows the cell's normalization: the sample standard deviation of ẋ_i for "std", max |ẋ_i| for
"minmax" (the scale e_ẋ divides by, paper eq. 14), and d_i = 1 for "none" (the raw ẋ error in the states'
own units per second, as "none" leaves Γ in its own units); a row whose ẋ never varies gets d_i = 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpvkit.reduction import check_kind
from lpvkit.reduction.lpv_model import entry_layout
from lpvkit.reduction.samples import as_samples

SIGNAL_SIZES = ("rms", "max")


def row_scales(xdot: ArrayLike, kind: str) -> NDArray[np.float64]:
    """The size d_i of each ẋ row: std (ddof=1) for "std", max |ẋ_i| for "minmax", 1 for "none"; 1 where that is 0.

    Parameters
    ----------
    xdot : array_like, shape (N, n_x)
        ẋ on the data rows, in the states' units per second.
    kind : {"std", "minmax", "none"}
        The cell's normalization.

    Returns
    -------
    ndarray, shape (n_x,)
        d_i, in the units of ẋ_i.
    """
    check_kind(kind, "kind")
    xdot = as_samples(xdot, "xdot")
    if kind == "none":
        return np.ones(xdot.shape[1])
    size = xdot.std(axis=0, ddof=1) if kind == "std" else np.abs(xdot).max(axis=0)
    return np.where(np.isfinite(size) & (size > 0), size, 1.0)


def xdot_weights(entries: Sequence[Any], x: ArrayLike, u: ArrayLike, xdot: ArrayLike | None, kind: str,
                 row_size: ArrayLike | None = None, signal_size: str = "rms") -> NDArray[np.float64]:
    """Return w_j = RMS(s_{c_j}) / d_{i_j} for every Γ entry (the module docstring's weights).

    Parameters
    ----------
    entries : sequence of Entry or tuple
        The n_Π Γ entries, as for `entry_positions`.
    x : array_like, shape (N, n_x)
        States of the data rows.
    u : array_like, shape (N, n_u)
        Inputs of the data rows.
    xdot : array_like, shape (N, n_x), or None
        ẋ on the same rows (what `row_scales` sizes the rows by); None with ``row_size``.
    kind : {"std", "minmax", "none"}
        The normalization that sets the row sizes d_i (`row_scales`).
    row_size : array_like, shape (n_x,), optional
        d_i given instead [units of ẋ_i], all > 0 (the touchdown-weighted PCA's 1/s_i,
        `lpvkit.reduction.touchdown_weighting`); ``kind`` is then only checked.
    signal_size : {"rms", "max"}
        The size of each signal: its RMS over the rows (the weights above), or its largest |value|.

    Returns
    -------
    ndarray, shape (n_Π,)
        w_j, in units of (signal) / (ẋ row), all > 0.

    Raises
    ------
    ValueError
        If an entry multiplies a signal that is zero on every row (its weight would be 0).
    """
    x, u = as_samples(x, "x"), as_samples(u, "u")
    layout = entry_layout(entries, x.shape[1], u.shape[1])
    signals = np.hstack([x, u])
    if signal_size not in SIGNAL_SIZES:
        raise ValueError(f"unknown signal_size {signal_size!r}: allowed values are {', '.join(map(repr, SIGNAL_SIZES))}")
    size = (np.sqrt(np.mean(signals**2, axis=0)) if signal_size == "rms" else np.abs(signals).max(axis=0))[layout.cols]
    if row_size is None:
        if xdot is None:
            raise ValueError("xdot_weights needs xdot (the rows' sizes) or row_size")
        row_size = row_scales(xdot, kind)
    else:
        check_kind(kind, "kind")
        row_size = np.asarray(row_size, dtype=np.float64)
        if row_size.shape != (x.shape[1],) or not (np.isfinite(row_size) & (row_size > 0)).all():
            raise ValueError(f"row_size must hold {x.shape[1]} finite sizes > 0, got {row_size}")
    weights = np.abs(layout.coefficient) * size / row_size[layout.rows]  # per position
    if layout.shared:  # an entry with copies moves several ẋ rows: the root sum of squares of its positions' weights
        weights = np.sqrt(np.bincount(layout.source, weights=weights**2, minlength=layout.n_gamma))
    if not (weights > 0).all():
        raise ValueError(f"{int(np.count_nonzero(weights <= 0))} Γ entries multiply a signal that is 0 on every row: "
                         "they cannot change ẋ on this data; drop them from the embedding or use more data")
    return weights

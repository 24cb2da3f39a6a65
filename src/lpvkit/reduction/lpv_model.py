"""Reduced affine LPV model M̂(θ̂) = M̂_0 + Σ θ̂_i M̂_i (paper eq. 12), its construction from PCA and its LS re-fit.

Layout: M̂ = [Â B̂_u] has shape (n_x, n_x + n_u); an entry ("B", i, j) sits at column n_x + j.
Samples are in rows everywhere: x (N, n_x), u (N, n_u), θ̂ (N, n), Γ (N, n_Π).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike, NDArray

from .samples import as_samples
from .scheduling_map import PCASchedulingMap, SchedulingMap

Entry = tuple[str, int, int]
Copy = tuple[str, int, int, float]


def _matrix_key(matrix: Any) -> str:
    """"A" or "B" for an entry's matrix name ("B_u" means B); ValueError for B_w or anything else."""
    key = {"A": "A", "B": "B", "B_u": "B"}.get(str(matrix))
    if key is None:
        raise ValueError(
            f"entry matrix must be 'A' or 'B'/'B_u', got {matrix!r}: the reduced model is [A B_u]; "
            "reduce the embedding built with wind=False (B_w entries are not scheduled)"
        )
    return key


def as_entry(entry: Any) -> Entry:
    """Return an entry as ("A" | "B", row, col) from a tuple or an object with matrix/row/col ("B_u" means B)."""
    matrix, row, col = (entry.matrix, entry.row, entry.col) if hasattr(entry, "matrix") else entry
    return _matrix_key(matrix), int(row), int(col)


def entry_copies(entry: Any) -> tuple[Copy, ...]:
    """Return the further positions of an entry, ((“A” | “B”, row, col, coefficient), ...): its ``copies``, else ()."""
    return tuple((_matrix_key(m), int(r), int(c), float(k)) for m, r, c, k in getattr(entry, "copies", ()))


def entry_positions(entries: Sequence[Any], n_x: int, n_u: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Return (rows, cols) of the Γ entries inside M = [A B_u] (B columns offset by n_x).

    Parameters
    ----------
    entries : sequence of Entry or tuple
        The Γ entries, as `Entry` objects or ("A" | "B" | "B_u", row, col) tuples (0-based).
    n_x : int
        The number of states.
    n_u : int
        The number of inputs.

    Returns
    -------
    tuple of ndarray of intp
        The rows and the columns of the entries in M, in Γ order.

    Raises
    ------
    ValueError
        If an entry lies outside its matrix or two entries coincide.
    """
    rows, cols = [], []
    for matrix, row, col in map(as_entry, entries):
        width = n_x if matrix == "A" else n_u
        if not (0 <= row < n_x and 0 <= col < width):
            raise ValueError(f"entry {matrix}[{row},{col}] is outside the ({n_x}, {width}) matrix")
        rows.append(row)
        cols.append(col + (n_x if matrix == "B" else 0))
    if len(set(zip(rows, cols))) != len(rows):
        raise ValueError("Γ entries must be distinct")
    return np.asarray(rows, dtype=np.intp), np.asarray(cols, dtype=np.intp)


@dataclass(frozen=True)
class EntryLayout:
    """Every position of M = [A B_u] that holds a multiple of a Γ column: the Γ entries, then their copies.

    A Γ column j sits at its entry's position with coefficient 1 and, where the factorization shares it
    (`lpvkit.systems.Factorization.shared`), at further positions with their coefficients. Positions
    0 .. n_Π − 1 are the entries themselves, in Γ order.

    Parameters
    ----------
    rows : ndarray of intp, shape (P,)
        The rows of the positions in M.
    cols : ndarray of intp, shape (P,)
        Their columns in M (B columns offset by n_x).
    source : ndarray of intp, shape (P,)
        The Γ column each position holds a multiple of.
    coefficient : ndarray, shape (P,)
        The multiple (1 for the entries themselves).
    n_gamma : int
        The number n_Π of Γ columns.
    """

    rows: NDArray[np.intp]
    cols: NDArray[np.intp]
    source: NDArray[np.intp]
    coefficient: NDArray[np.float64]
    n_gamma: int

    @property
    def shared(self) -> bool:
        """True when some Γ column sits at more than one position."""
        return self.rows.size > self.n_gamma

    def expand(self, gamma: NDArray[np.float64]) -> NDArray[np.float64]:
        """Return the values at every position, (N, P), from Γ rows (N, n_Π): Γ itself when nothing is shared."""
        return gamma if not self.shared else gamma[..., self.source] * self.coefficient

    def scatter(self, values: NDArray[np.float64], out: NDArray[np.float64]) -> NDArray[np.float64]:
        """Write Γ-space values (..., n_Π) into ``out`` (..., n_x, n_x + n_u) at every position; return ``out``."""
        out[..., self.rows, self.cols] = self.expand(values)
        return out


def entry_layout(entries: Sequence[Any], n_x: int, n_u: int, copies: Sequence[Sequence[Copy]] | None = None) -> EntryLayout:
    """Return the `EntryLayout` of the Γ entries: their positions in M = [A B_u] and their copies'.

    Parameters
    ----------
    entries : sequence of Entry or tuple
        The n_Π Γ entries, as for `entry_positions`; their ``copies`` (`lpvkit.embedding.Entry`) unless
        `copies` is given.
    n_x : int
        The number of states.
    n_u : int
        The number of inputs.
    copies : sequence of sequence of (str, int, int, float), optional
        Per entry, its further positions (matrix, row, col, coefficient).

    Returns
    -------
    EntryLayout
        The positions, entries first.

    Raises
    ------
    ValueError
        If a position lies outside its matrix or two positions coincide.
    """
    rows, cols = entry_positions(entries, n_x, n_u)
    copies = [entry_copies(e) for e in entries] if copies is None else [tuple(c) for c in copies]
    if len(copies) != rows.size:
        raise ValueError(f"{len(copies)} copy lists for {rows.size} entries")
    extra = [(j, _matrix_key(m), int(r), int(c), float(k)) for j, group in enumerate(copies) for m, r, c, k in group]
    if extra:
        e_rows, e_cols = entry_positions([(m, r, c) for _, m, r, c, _ in extra], n_x, n_u)
        rows, cols = np.concatenate([rows, e_rows]), np.concatenate([cols, e_cols])
        if len(set(zip(rows.tolist(), cols.tolist()))) != rows.size:
            raise ValueError("a copy of a Γ entry coincides with another position")
    source = np.concatenate([np.arange(len(copies)), [j for j, *_ in extra]]).astype(np.intp)
    coefficient = np.concatenate([np.ones(len(copies)), [k for *_, k in extra]])
    return EntryLayout(rows, cols, source, coefficient, len(copies))


def derivative_from_gamma(
    entries: Sequence[Any], gamma: ArrayLike, x: ArrayLike, u: ArrayLike, constant: ArrayLike,
    copies: Sequence[Sequence[Copy]] | None = None,
) -> NDArray[np.float64]:
    """Return ẋ = A(θ)x + B_u(θ)u on rows from the Γ rows and the constant part [A_0 B_0].

    Parameters
    ----------
    entries : sequence of Entry or tuple
        The n_Π Γ entries, as for `entry_positions`.
    gamma : array_like, shape (N, n_Π)
        Γ, one sample per row, in the entries' units.
    x : array_like, shape (N, n_x)
        States.
    u : array_like, shape (N, n_u)
        Inputs.
    constant : array_like, shape (n_x, n_x + n_u)
        [A_0 B_0], the constant part of the embedding.
    copies : sequence of sequence of (str, int, int, float), optional
        Per entry, its further positions, as for `entry_layout` (default: the entries' own ``copies``).

    Returns
    -------
    ndarray, shape (N, n_x)
        ẋ per row, in the states' units per second.
    """
    xu = np.hstack([as_samples(x, "x"), as_samples(u, "u")])
    constant = np.asarray(constant, dtype=np.float64)
    n_x = constant.shape[0]
    layout = entry_layout(entries, n_x, xu.shape[1] - n_x, copies)
    return assemble_derivative(layout.rows, layout.cols, layout.expand(as_samples(gamma, "gamma")), xu, constant)


def state_grouping(rows: NDArray[np.intp], n_x: int) -> NDArray[np.float64]:
    """The 0/1 matrix S (n_Π, n_x) with S[j, i] = 1 where Γ entry j sits in state row i."""
    S = np.zeros((rows.size, n_x))
    S[np.arange(rows.size), rows] = 1.0
    return S


def assemble_derivative(
    rows: NDArray[np.intp], cols: NDArray[np.intp], gamma: NDArray[np.float64], xu: NDArray[np.float64], constant: NDArray[np.float64]
) -> NDArray[np.float64]:
    """ẋ = [A_0 B_0] xu + Σ_j Γ_j xu_{c_j} e_{r_j} on rows, for entries at (rows, cols) of M = [A B_u]."""
    return xu @ constant.T + (gamma * xu[:, cols]) @ state_grouping(rows, constant.shape[0])


class AffineLPV:
    """Reduced model M̂(θ̂) = M̂_0 + Σ_i θ̂_i M̂_i with M̂ = [Â B̂_u], scheduled by ψ̂(x, u).

    Attributes: `M0` (n_x, n_x + n_u), `M` (n, n_x, n_x + n_u), `n_x`, `n_u`, `n_theta_hat`,
    `names` and `entries` (the Γ entries in Γ order, as ("A" | "B", row, col), B meaning B_u), `scheduling_map`, `method` ("pca", "pca-ls", ...),
    `system_name`, `embedding_route` and `extra` (free-form metadata saved with the model).

    Parameters
    ----------
    M0 : array_like, shape (n_x, n_x + n_u)
        M̂_0 = [Â_0 B̂_u0].
    M : array_like, shape (n, n_x, n_x + n_u)
        M̂_1 .. M̂_n.
    names : sequence of str
        The n_Π Γ entry names, in Γ order.
    entries : sequence of Entry or tuple
        The n_Π Γ entries, as for `entry_positions`.
    scheduling_map : SchedulingMap, optional
        ψ̂(x, u) -> θ̂ with n outputs; None for a model evaluated on given θ̂ only.
    method : str
        The reduction that built the model: "pca", "pca-ls", "dnn", ...
    system_name : str, optional
        The registered system the model reduces (to rebuild its embedding on load).
    embedding_route : str, optional
        The embedding's factorization route, "physical" or "ftc".
    extra : Mapping of str to Any, optional
        Free-form metadata saved with the model.
    copies : sequence of sequence of (str, int, int, float), optional
        Per entry, the further positions of M that hold multiples of it (`entry_layout`); default: the
        entries' own ``copies`` (none for plain tuples).

    Raises
    ------
    ValueError
        If the shapes of M0, M, names, entries and the map's output do not agree.
    """

    def __init__(
        self,
        M0: ArrayLike,
        M: ArrayLike,
        names: Sequence[str],
        entries: Sequence[Any],
        scheduling_map: SchedulingMap | None = None,
        method: str = "pca",
        system_name: str | None = None,
        embedding_route: str | None = None,
        extra: Mapping[str, Any] | None = None,
        copies: Sequence[Sequence[Copy]] | None = None,
    ) -> None:
        self.M0 = np.array(M0, dtype=np.float64)
        self.M = np.array(M, dtype=np.float64)
        if self.M0.ndim != 2 or self.M0.shape[1] < self.M0.shape[0]:
            raise ValueError(f"M0 must be (n_x, n_x + n_u), got {self.M0.shape}")
        if self.M.ndim != 3 or self.M.shape[1:] != self.M0.shape:
            raise ValueError(f"M must be (n, {self.M0.shape[0]}, {self.M0.shape[1]}), got {self.M.shape}")
        self.n_x = self.M0.shape[0]
        self.n_u = self.M0.shape[1] - self.n_x
        self.names = tuple(str(s) for s in names)
        self.entries = tuple(map(as_entry, entries))
        if len(self.names) != len(self.entries):
            raise ValueError(f"{len(self.names)} names for {len(self.entries)} entries")
        self.layout = entry_layout(entries, self.n_x, self.n_u, copies)
        self.copies = tuple(entry_copies(e) for e in entries) if copies is None else tuple(tuple(c) for c in copies)
        self._rows, self._cols = self.layout.rows[: len(self.entries)], self.layout.cols[: len(self.entries)]
        if scheduling_map is not None and scheduling_map.n_theta_hat != self.n_theta_hat:
            raise ValueError(f"scheduling map gives {scheduling_map.n_theta_hat} variables, the model has {self.n_theta_hat}")
        self.scheduling_map = scheduling_map
        self.method = method
        self.system_name = system_name
        self.embedding_route = embedding_route
        self.extra = dict(extra or {})

    @property
    def n_theta_hat(self) -> int:
        """Number of reduced scheduling variables n."""
        return self.M.shape[0]

    def __repr__(self) -> str:
        """Summarize sizes and provenance."""
        return (
            f"AffineLPV(method={self.method!r}, n_theta_hat={self.n_theta_hat}, n_x={self.n_x}, n_u={self.n_u}, "
            f"n_Pi={len(self.names)}, system={self.system_name!r})"
        )

    def replace(self, M0: ArrayLike, M: ArrayLike, method: str) -> AffineLPV:
        """Return a copy with new matrices (same layout, map and provenance).

        Parameters
        ----------
        M0 : array_like, shape (n_x, n_x + n_u)
            The new M̂_0.
        M : array_like, shape (n, n_x, n_x + n_u)
            The new M̂_1 .. M̂_n.
        method : str
            The method name of the copy, e.g. "pca-ls".

        Returns
        -------
        AffineLPV
            The new model.
        """
        return AffineLPV(
            M0, M, self.names, self.entries, self.scheduling_map, method, self.system_name, self.embedding_route, self.extra,
            self.copies,
        )

    def _theta(self, theta_hat: ArrayLike) -> NDArray[np.float64]:
        """Validate θ̂ as (N, n)."""
        theta_hat = as_samples(theta_hat, "theta_hat")
        if theta_hat.shape[1] != self.n_theta_hat:
            raise ValueError(f"theta_hat has {theta_hat.shape[1]} columns, the model has {self.n_theta_hat}")
        return theta_hat

    def _xu(self, x: ArrayLike, u: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Validate x (N, n_x) and u (N, n_u)."""
        x, u = as_samples(x, "x"), as_samples(u, "u")
        if x.shape[1] != self.n_x or u.shape[1] != self.n_u or x.shape[0] != u.shape[0]:
            raise ValueError(f"x must be (N, {self.n_x}) and u (N, {self.n_u}), got {x.shape} and {u.shape}")
        return x, u

    def matrices(self, theta_hat: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return (Â, B̂_u) at each row of θ̂.

        Parameters
        ----------
        theta_hat : array_like, shape (N, n) or (n,)
            Reduced scheduling values.

        Returns
        -------
        tuple of ndarray
            Â (N, n_x, n_x) and B̂_u (N, n_x, n_u); 2-D matrices for one sample θ̂ (n,).
        """
        single = np.ndim(theta_hat) == 1
        theta = self._theta(np.atleast_2d(theta_hat))
        Mh = (theta @ self.M.reshape(self.n_theta_hat, -1)).reshape(-1, *self.M0.shape) + self.M0
        A, B = Mh[:, :, : self.n_x], Mh[:, :, self.n_x :]
        return (A[0], B[0]) if single else (A, B)

    def gamma_hat(self, theta_hat: ArrayLike) -> NDArray[np.float64]:
        """Return the reconstructed Γ̂ in Γ order.

        Parameters
        ----------
        theta_hat : array_like, shape (N, n) or (n,)
            Reduced scheduling values.

        Returns
        -------
        ndarray, shape (N, n_Π) or (n_Π,)
            Γ̂, one row per sample.
        """
        single = np.ndim(theta_hat) == 1
        theta = self._theta(np.atleast_2d(theta_hat))
        out = self.M0[self._rows, self._cols] + theta @ self.M[:, self._rows, self._cols]
        return out[0] if single else out

    def schedule(self, x: ArrayLike, u: ArrayLike, w: ArrayLike | None = None) -> NDArray[np.float64]:
        """Return θ̂ = ψ̂(x, u) through the scheduling map.

        Parameters
        ----------
        x : array_like, shape (N, n_x) or (n_x,)
            States, in the states' units.
        u : array_like, shape (N, n_u) or (n_u,)
            Inputs, in the inputs' units.
        w : array_like, shape (N, n_w) or (n_w,), optional
            Disturbances (wind, m/s), for maps that use them; None otherwise.

        Returns
        -------
        ndarray, shape (N, n) or (n,)
            θ̂, one row per sample (1-D for one sample).

        Raises
        ------
        ValueError
            If the model has no scheduling map, or x and u have the wrong shapes.
        """
        if self.scheduling_map is None:
            raise ValueError("this model has no scheduling map: pass theta_hat explicitly")
        single = np.ndim(x) == 1
        x, u = self._xu(np.atleast_2d(x), np.atleast_2d(u))
        theta = self.scheduling_map(x, u, None if w is None else np.atleast_2d(w))
        return theta[0] if single else theta

    def derivative(
        self, x: ArrayLike, u: ArrayLike, w: ArrayLike | None = None, theta_hat: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Return Â(θ̂)x + B̂_u(θ̂)u with θ̂ = ψ̂(x, u) unless given.

        Parameters
        ----------
        x, u, w : array_like
            States, inputs and disturbances (w optional), as for `schedule`.
        theta_hat : array_like, shape (N, n), optional
            θ̂ to use instead of ψ̂(x, u).

        Returns
        -------
        ndarray, shape (N, n_x) or (n_x,)
            The model's ẋ, one row per sample (1-D in, 1-D out).
        """
        single = np.ndim(x) == 1
        x, u = self._xu(np.atleast_2d(x), np.atleast_2d(u))
        theta = self._theta(np.atleast_2d(self.schedule(x, u, w) if theta_hat is None else theta_hat))
        xu = np.hstack([x, u])
        out = xu @ self.M0.T
        for i in range(self.n_theta_hat):
            out += theta[:, i : i + 1] * (xu @ self.M[i].T)
        return out[0] if single else out


def from_pca(embedding: Any, reducer: Any, method: str = "pca") -> AffineLPV:
    """Build the PCA model: M̂_0 = [A_0 B_0] + vec⁻¹(Π_c), M̂_i = vec⁻¹(S⁻¹ U_{s,i}) (paper eq. 12).

    Parameters
    ----------
    embedding : Embedding
        The embedding whose Γ the reducer was fitted on.
    reducer : PCAReducer
        A reducer fitted on that Γ, with the embedding's entry names.
    method : str
        The model's method name.

    Returns
    -------
    AffineLPV
        The reduced model, scheduled by the `PCASchedulingMap`.

    Raises
    ------
    ValueError
        If the reducer was fitted on other entries (count or names) than the embedding's.
    """
    names = tuple(embedding.names)
    if reducer.n_features_in_ != len(names):
        raise ValueError(f"the reducer was fitted on {reducer.n_features_in_} entries, the embedding has {len(names)}")
    fitted_names = tuple(reducer.names_)
    if not all(s == f"column {j}" for j, s in enumerate(fitted_names)) and fitted_names != names:
        raise ValueError("the reducer was fitted on entries with other names (or order) than the embedding's Γ")
    A0, B0 = (np.asarray(a, dtype=np.float64) for a in embedding.constant_part()[:2])
    M0 = np.hstack([A0, B0])
    n_x, n_u = A0.shape[0], B0.shape[1]
    layout = entry_layout(embedding.entries, n_x, n_u)
    center, scale = reducer.normalizer_.center_, reducer.normalizer_.scale_
    M0[layout.rows, layout.cols] += layout.expand(center)
    M = layout.scatter((reducer.components_ / scale[:, None]).T, np.zeros((reducer.n_components_, *M0.shape)))
    system = getattr(embedding, "system", None)
    return AffineLPV(
        M0,
        M,
        names,
        embedding.entries,
        PCASchedulingMap.from_reducer(embedding, reducer),
        method,
        getattr(system, "name", None),
        getattr(embedding, "route", None),
    )


LS_TARGETS: tuple[str, ...] = ("gamma", "derivative")


def _refit_gamma(
    theta: NDArray[np.float64], Gamma: NDArray[np.float64], slopes0: NDArray[np.float64], offsets0: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-entry least squares Γ_j ≈ c_j + θ̂ m_j; an entry keeps (offsets0, slopes0) where that is not worse."""
    theta_mean, gamma_mean = theta.mean(axis=0), Gamma.mean(axis=0)
    theta_c = theta - theta_mean
    col_norm = np.linalg.norm(theta_c, axis=0)
    col_norm[col_norm == 0] = 1.0
    coef, *_ = sla.lstsq(theta_c / col_norm, Gamma - gamma_mean, check_finite=False)
    slopes = coef / col_norm[:, None]
    offsets = gamma_mean - theta_mean @ slopes
    new_res = np.sum((Gamma - offsets - theta @ slopes) ** 2, axis=0)
    old_res = np.sum((Gamma - offsets0 - theta @ slopes0) ** 2, axis=0)
    keep = new_res > old_res
    slopes[:, keep], offsets[keep] = slopes0[:, keep], offsets0[keep]
    return slopes, offsets


def _row_blocks(
    theta1: NDArray[np.float64], xu_k: NDArray[np.float64], r: NDArray[np.float64], col_norm: NDArray[np.float64], rows: int
):
    """Yield [D / col_norm, r] in sample blocks, D[s] = vec(xu_k[s] ⊗ [1, θ̂[s]]): one state row's LS system."""
    for a in range(0, theta1.shape[0], rows):
        D = (xu_k[a : a + rows, :, None] * theta1[a : a + rows, None, :]).reshape(-1, col_norm.size)
        yield np.hstack([D / col_norm, r[a : a + rows, None]])


def _refit_derivative(
    model: AffineLPV, theta: NDArray[np.float64], Gamma: NDArray[np.float64], xu: NDArray[np.float64], block_rows: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-state least squares of ẋ_i = Σ_k M̂(θ̂)[i,k] xu_k over the Γ entries of row i (corrections to the model's).

    Each row is solved by TSQR of [D r] in sample blocks (memory: one block), on column-scaled D, with
    the minimum-norm correction, so entries the data cannot identify keep the model's coefficients.
    """
    from .pca import tsqr_r

    rows, cols = model.layout.rows, model.layout.cols  # every position: a copy is re-fitted as an entry of its own
    slopes, offsets = model.M[:, rows, cols].copy(), model.M0[rows, cols].copy()
    n_samples, n = theta.shape
    theta1 = np.hstack([np.ones((n_samples, 1)), theta])
    norms_sq = (xu**2).T @ theta1**2
    contribution = (model.layout.expand(Gamma) - (offsets + theta @ slopes)) * xu[:, cols]
    eps = np.finfo(np.float64).eps
    for i in np.unique(rows):
        sel = np.flatnonzero(rows == i)
        p = sel.size * (n + 1)
        col_norm = np.sqrt(norms_sq[cols[sel]]).reshape(p)
        col_norm[col_norm == 0] = 1.0
        r = contribution[:, sel].sum(axis=1)
        R = tsqr_r(_row_blocks(theta1, xu[:, cols[sel]], r, col_norm, block_rows), p + 1)
        R = np.vstack([R, np.zeros((p + 1 - R.shape[0], p + 1))])
        R11, z = R[:p, :p], R[:p, p]
        delta, *_ = sla.lstsq(R11, z, cond=max(n_samples, p) * eps, check_finite=False)
        if np.linalg.norm(z - R11 @ delta) < np.linalg.norm(z):
            delta = (delta / col_norm).reshape(sel.size, n + 1)
            offsets[sel] += delta[:, 0]
            slopes[:, sel] += delta[:, 1:].T
    return slopes, offsets


def refit_least_squares(
    model: AffineLPV,
    Gamma: ArrayLike,
    theta_hat: ArrayLike,
    target: str = "gamma",
    x: ArrayLike | None = None,
    u: ArrayLike | None = None,
    block_rows: int = 8192,
    sample_weight: ArrayLike | None = None,
) -> AffineLPV:
    """Re-fit M̂_0, M̂_i by linear least squares with the scheduling map fixed (method "<method>-ls").

    target="gamma" minimizes the un-normalized Σ‖Γ - Γ̂(θ̂)‖² entry by entry (separable, so it is also
    the normalized optimum). On the very data PCA was fitted on this returns the PCA model itself
    (PCA's Γ̂ is already the orthogonal projection onto span{1, θ̂}); it helps when re-fitting on
    other or more data than the PCA fit saw (e.g. PCA on a subsample, re-fit on all of Π).

    target="derivative" (needs x, u) minimizes Σ‖ẋ - (M̂_0 + Σ θ̂_i M̂_i)[x; u]‖² state by state, with
    ẋ = A(θ)x + B_u(θ)u rebuilt from Γ and the constant part: it weights each entry by the size of
    the state or input it multiplies, i.e. it targets e_ẋ (paper eq. 14) rather than e_Π.

    Either way the model's own coefficients are one candidate of the problem, and an entry (gamma) or
    state row (derivative) where the solution is not better keeps them, so the training residual of
    the chosen target never grows.

    Parameters
    ----------
    model : AffineLPV
        The model to re-fit (its scheduling map stays).
    Gamma : array_like, shape (N, n_Π)
        The true Γ of the fitting samples.
    theta_hat : array_like, shape (N, n)
        θ̂ = ψ̂(x, u) of the same samples.
    target : {"gamma", "derivative"}
        The residual minimized: Γ - Γ̂, or ẋ - ẋ̂.
    x : array_like, shape (N, n_x), optional
        The states of the samples (target "derivative" only).
    u : array_like, shape (N, n_u), optional
        The inputs of the samples (target "derivative" only).
    block_rows : int
        The sample-block size of the "derivative" least squares.
    sample_weight : array_like, shape (N,), optional
        Non-negative weights of the samples' squared residuals (target "derivative" only; None: all 1). A sample of
        weight w counts as w copies of itself, e.g. rows the fit should hold nearly exactly (`lpvkit.reduction.
        pca_methods`' trim-held re-fit).

    Returns
    -------
    AffineLPV
        The re-fitted model, method "<method>-ls".

    Raises
    ------
    ValueError
        If `target` is unknown, the shapes disagree, "derivative" lacks x or u, or the weights are not finite
        numbers ≥ 0, one per sample (or are given for target "gamma").
    """
    if target not in LS_TARGETS:
        raise ValueError(f"unknown target {target!r}: allowed values are {', '.join(map(repr, LS_TARGETS))}")
    Gamma = as_samples(Gamma, "Gamma")
    theta = model._theta(theta_hat)
    if Gamma.shape != (theta.shape[0], len(model.names)):
        raise ValueError(f"Gamma must be ({theta.shape[0]}, {len(model.names)}), got {Gamma.shape}")
    layout = model.layout
    if sample_weight is not None and target != "derivative":
        raise ValueError('sample_weight is supported for target="derivative" only')
    if target == "gamma":
        rows, cols = model._rows, model._cols
        slopes, offsets = _refit_gamma(theta, Gamma, model.M[:, rows, cols], model.M0[rows, cols])
        slopes, offsets = layout.expand(slopes), layout.expand(offsets)  # a copy follows its entry
    else:
        if x is None or u is None:
            raise ValueError('target="derivative" needs the states x and inputs u of the samples')
        xu = np.hstack([as_samples(x, "x"), as_samples(u, "u")])
        if xu.shape != (theta.shape[0], model.n_x + model.n_u):
            raise ValueError(f"x and u must be ({theta.shape[0]}, {model.n_x}) and ({theta.shape[0]}, {model.n_u})")
        if sample_weight is not None:  # w·residual² = (√w·residual)², and the residual is linear in [x; u]
            weight = np.asarray(sample_weight, dtype=np.float64)
            if weight.shape != (theta.shape[0],) or not np.all(np.isfinite(weight) & (weight >= 0)):
                raise ValueError(f"sample_weight must be {theta.shape[0]} finite numbers >= 0, one per sample")
            xu = xu * np.sqrt(weight)[:, None]
        slopes, offsets = _refit_derivative(model, theta, Gamma, xu, int(block_rows))
    M0, M = model.M0.copy(), model.M.copy()
    M0[layout.rows, layout.cols] = offsets
    M[:, layout.rows, layout.cols] = slopes
    return model.replace(M0, M, f"{model.method}-ls")

"""The exact LPV embedding ẋ = A(θ)x + B_u(θ)u + B_w(θ)w with θ = ψ(x, u, w) (paper eqs. 3-5).

Every entry of [A B_u] (and of B_w with ``wind=True``) that depends on (x, u, w) is one scheduling
variable; the constant entries form the constant part. Γ = the scheduling entries in the order of the
paper's column vectorization vec([A B_u]) (then vec(B_w)), named ``A[i,j]``, ``B[i,j]``, ``Bw[i,j]``
with 0-based indices.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp
from numpy.polynomial.legendre import leggauss

from lpvkit.embedding.codegen import KernelSet, compile_kernels, substitute_auxiliaries
from lpvkit.embedding.intervals import IntervalEvaluator
from lpvkit.signal_checks import as_batch

if TYPE_CHECKING:
    from lpvkit.systems.base import Factorization, OperatingRegion, System

_MATRIX_PREFIX = {"A": "A", "B_u": "B", "B_w": "Bw"}


@dataclass(frozen=True)
class Entry:
    """One scheduling entry: its matrix position and the other positions that hold multiples of it.

    ``matrix`` is "A", "B_u" or "B_w"; indices are 0-based. ``copies`` lists the further positions
    whose value is a constant multiple of this entry (the factorization's `Factorization.shared`),
    so one scheduling function that appears several times in [A B_u] is one column of Γ.

    Parameters
    ----------
    matrix : {"A", "B_u", "B_w"}
        The matrix the entry belongs to.
    row : int
        Its 0-based row.
    col : int
        Its 0-based column.
    copies : tuple of (str, int, int, float)
        (matrix, row, col, coefficient): each further position holds coefficient × this entry.
    """

    matrix: str
    row: int
    col: int
    copies: tuple[tuple[str, int, int, float], ...] = ()

    @property
    def name(self) -> str:
        return f"{_MATRIX_PREFIX[self.matrix]}[{self.row},{self.col}]"


@dataclass(frozen=True)
class ThetaBounds:
    """Per-entry bounds of θ: the hypercube Θ.

    ``lower``/``upper`` are the bounds reported (data min/max, or over a region the sampled extremes,
    set to ±inf for unbounded entries); over a region ``outer_lower``/``outer_upper`` hold the interval
    enclosure and ``unbounded`` flags entries whose enclosure is infinite (a pole inside the region).

    Parameters
    ----------
    names : tuple of str
        The n_θ entry names, in Γ order.
    lower : ndarray, shape (n_θ,)
        The reported lower bounds, in each entry's unit.
    upper : ndarray, shape (n_θ,)
        The reported upper bounds.
    source : str
        Where the bounds come from (data, or the operating region).
    outer_lower : ndarray, shape (n_θ,), optional
        The interval enclosure's lower bounds (over a region only).
    outer_upper : ndarray, shape (n_θ,), optional
        The interval enclosure's upper bounds (over a region only).
    unbounded : ndarray of bool, shape (n_θ,), optional
        True where the enclosure is infinite (over a region only).
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    source: str
    outer_lower: np.ndarray | None = None
    outer_upper: np.ndarray | None = None
    unbounded: np.ndarray | None = None

    def rows(self) -> list[dict]:
        """Return one dict per entry, for tables, CSV and JSON.

        Returns
        -------
        list of dict
            Keys "entry", "lower", "upper", and over a region "outer_lower", "outer_upper", "unbounded".
        """
        rows = []
        for k, name in enumerate(self.names):
            row = {"entry": name, "lower": float(self.lower[k]), "upper": float(self.upper[k])}
            if self.outer_lower is not None:
                row.update(outer_lower=float(self.outer_lower[k]), outer_upper=float(self.outer_upper[k]), unbounded=bool(self.unbounded[k]))
            rows.append(row)
        return rows

    @property
    def unbounded_names(self) -> tuple[str, ...]:
        return () if self.unbounded is None else tuple(n for n, u in zip(self.names, self.unbounded) if u)


class Embedding:
    """The exact LPV embedding of a system, by its physical factorization or by the FTC route.

    Parameters
    ----------
    system : System
        The nonlinear system ẋ = f(x, u, w).
    route : str
        "physical": the system's own factorization; the name of one of its alternatives
        (`System.routes`, e.g. the GPRV's "gravity-attitude"): that factorization; "ftc":
        A = ∫₀¹ ∂f/∂x(λx, λu, λw) dλ from the fundamental theorem of calculus (needs f(0, 0, 0) = 0).
    wind : bool
        Whether the varying B_w entries join the scheduling vector Γ.
    quadrature_nodes : int
        The Gauss-Legendre nodes of the "ftc" route's integral over λ ∈ [0, 1].

    Raises
    ------
    ValueError
        If `route` is unknown, or "physical" for a system without a factorization.
    """

    def __init__(self, system: System, route: str = "physical", *, wind: bool = False, quadrature_nodes: int = 48):
        if route == "physical" and system.symbolic.factorization is None:
            raise ValueError(f"system {system.name!r} declares no physical factorization; use route='ftc'")
        if route not in system.routes:
            raise ValueError(f"unknown embedding route {route!r} for system {system.name!r}; allowed: {system.routes}")
        self.system = system
        self.route = route
        self.wind = wind
        self.quadrature_nodes = quadrature_nodes
        if route == "ftc":
            self._check_origin()
        matrices = self._symbolic_matrices()
        shapes = {"A": (system.n_x, system.n_x), "B_u": (system.n_x, system.n_u), "B_w": (system.n_x, system.n_w)}
        self._constants = {k: np.zeros(shapes[k]) for k in shapes}
        varying: dict[str, list[tuple[Entry, sp.Expr]]] = {k: [] for k in shapes}
        dependent = set().union(*system.symbols) | {a.symbol for a in system.symbolic.auxiliaries}
        shared = self._shared_positions(matrices, dependent)
        for key, matrix in matrices.items():
            for col in range(matrix.shape[1]):  # column-major: the paper's vec()
                for row in range(matrix.shape[0]):
                    if (key, row, col) in shared:
                        continue  # a multiple of another entry: that entry's column of Γ
                    expr = sp.sympify(matrix[row, col])
                    if expr.free_symbols & dependent:
                        copies = tuple((*pos, coef) for pos, (primary, coef) in shared.items() if primary == (key, row, col))
                        varying[key].append((Entry(key, row, col, copies), expr))
                    else:
                        self._constants[key][row, col] = float(expr)
        self._scheduled = varying["A"] + varying["B_u"]
        self._wind_scheduled = varying["B_w"]

    # --- structure -----------------------------------------------------------------------------
    def _factorization(self) -> Factorization | None:
        """The route's declared factorization (None for "ftc")."""
        model = self.system.symbolic
        if self.route == "ftc":
            return None
        return model.factorization if self.route == "physical" else model.alternatives[self.route]

    def _symbolic_matrices(self) -> dict[str, sp.Matrix]:
        model = self.system.symbolic
        fac = self._factorization()
        if fac is not None:
            return {"A": fac.A, "B_u": fac.B_u, "B_w": fac.B_w}
        x, u, w = self.system.symbols
        f = sp.Matrix(substitute_auxiliaries(list(model.f), model.auxiliaries))
        jac = lambda v: f.jacobian(sp.Matrix(v)) if len(v) else sp.zeros(self.system.n_x, 0)  # noqa: E731
        return {"A": jac(x), "B_u": jac(u), "B_w": jac(w)}

    def _shared_positions(self, matrices: dict[str, sp.Matrix], dependent: set) -> dict[tuple[str, int, int], tuple[tuple[str, int, int], float]]:
        """The factorization's shared positions {copy: (primary, coefficient)}, each checked to be exact."""
        fac = self._factorization()
        if fac is None:
            return {}
        model = self.system.symbolic
        shared = {tuple(copy): (tuple(primary), float(coef)) for copy, (primary, coef) in fac.shared.items()}
        aux = model.auxiliaries
        for copy, (primary, coef) in shared.items():
            if primary in shared or "B_w" in (primary[0], copy[0]):
                raise ValueError(f"shared entry {copy} -> {primary}: both must be A or B_u entries, the primary unshared")
            primary_expr, copy_expr = (sp.sympify(matrices[m][r, c]) for m, r, c in (primary, copy))
            if not primary_expr.free_symbols & dependent:
                raise ValueError(f"shared entry {copy} -> {primary}: the primary {primary} is constant")
            ratio = sp.simplify(copy_expr / primary_expr)
            if ratio.free_symbols:
                ratio = sp.simplify(substitute_auxiliaries([copy_expr / primary_expr], aux)[0])
            if ratio.free_symbols or abs(float(ratio) - coef) > 1e-12 * max(abs(coef), 1e-300):
                raise ValueError(f"shared entry {copy} is not {coef} × {primary}: their ratio is {ratio}")
        return shared

    def _check_origin(self) -> None:
        zeros = (np.zeros(self.system.n_x), np.zeros(self.system.n_u), np.zeros(self.system.n_w))
        try:
            with np.errstate(all="ignore"):
                f0 = self.system.f(*zeros)
        except ArithmeticError:  # e.g. 0 ** -1.5 in a compiled kernel
            f0 = np.full(self.system.n_x, np.nan)
        if not np.all(np.isfinite(f0)) or np.max(np.abs(f0)) > 1e-12:
            raise ValueError(
                f"the FTC route needs f(0, 0, 0) = 0, but {self.system.name} has f(0) = {f0}; "
                "shift the state to an equilibrium first or use the physical factorization"
            )

    @property
    def entries(self) -> tuple[Entry, ...]:
        """The scheduling entries, in Γ order."""
        scheduled = self._scheduled + (self._wind_scheduled if self.wind else [])
        return tuple(e for e, _ in scheduled)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.entries)

    @property
    def n_theta(self) -> int:
        return len(self.entries)

    @property
    def n_x(self) -> int:
        return self.system.n_x

    @property
    def n_u(self) -> int:
        return self.system.n_u

    @property
    def n_w(self) -> int:
        return self.system.n_w

    def constant_part(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (A_0, B_u0, B_w0): the constant entries, zeros where an entry varies.

        Returns
        -------
        tuple of ndarray
            A_0 (n_x, n_x), B_u0 (n_x, n_u), B_w0 (n_x, n_w), copies.
        """
        return tuple(self._constants[k].copy() for k in ("A", "B_u", "B_w"))

    def expressions(self) -> dict[str, sp.Expr]:
        """Return the symbolic expression of every scheduling entry (in x, u, w and the system's auxiliaries).

        Returns
        -------
        dict of str to sympy.Expr
            The expressions by entry name, in Γ order.
        """
        scheduled = self._scheduled + (self._wind_scheduled if self.wind else [])
        return {e.name: expr for e, expr in scheduled}

    # --- compiled evaluation -----------------------------------------------------------------
    @cached_property
    def _kernels(self) -> KernelSet:
        model = self.system.symbolic
        groups = {"schedule": [e for _, e in self._scheduled], "wind": [e for _, e in self._wind_scheduled]}
        aux = model.auxiliaries
        if self.route == "ftc":
            groups = {g: substitute_auxiliaries(exprs, aux) for g, exprs in groups.items()}
            aux = ()
        return compile_kernels(f"{self.system.kernel_tag}_{self.route}", self.system.symbols, aux, groups)

    def _evaluate(self, group: str, X: np.ndarray, U: np.ndarray, W: np.ndarray) -> np.ndarray:
        if self.route != "ftc":
            return self._kernels.evaluate(group, X, U, W)
        nodes, weights = leggauss(self.quadrature_nodes)
        nodes, weights = (nodes + 1) / 2, weights / 2  # Gauss-Legendre on [0, 1]
        total = np.zeros((X.shape[0], self._kernels.sizes[group]))
        for lam, weight in zip(nodes, weights):
            total += weight * self._kernels.evaluate(group, lam * X, lam * U, lam * W)
        return total

    def gamma(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
        """Return Γ(x, u, w): the scheduling entries for rows of (x, u, w).

        Parameters
        ----------
        x : ndarray, shape (N, n_x) or (n_x,)
            States, in the states' units (m, m/s, rad, rad/s).
        u : ndarray, shape (N, n_u) or (n_u,)
            Inputs, in the inputs' units.
        w : ndarray, shape (N, n_w) or (n_w,), optional
            Disturbances (wind, m/s); None for zero.

        Returns
        -------
        ndarray, shape (N, n_θ) or (n_θ,)
            Γ, one row per sample (1-D for a single sample).
        """
        X, U, W, single = as_batch(self.system, x, u, w)
        out = self._evaluate("schedule", X, U, W)
        if self.wind:
            out = np.hstack([out, self._evaluate("wind", X, U, W)])
        return out[0] if single else out

    def matrices(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return A, B_u and B_w at rows of (x, u, w).

        Parameters
        ----------
        x, u, w : ndarray
            States, inputs and disturbances (w optional), as for `gamma`.

        Returns
        -------
        tuple of ndarray
            A (N, n_x, n_x), B_u (N, n_x, n_u), B_w (N, n_x, n_w); without the N axis for a single sample.
        """
        X, U, W, single = as_batch(self.system, x, u, w)
        values = np.hstack([self._evaluate("schedule", X, U, W), self._evaluate("wind", X, U, W)])
        out = {k: np.broadcast_to(c, (X.shape[0], *c.shape)).copy() for k, c in self._constants.items()}
        for k, (entry, _) in enumerate(self._scheduled + self._wind_scheduled):
            out[entry.matrix][:, entry.row, entry.col] = values[:, k]
            for matrix, row, col, coef in entry.copies:
                out[matrix][:, row, col] = coef * values[:, k]
        result = (out["A"], out["B_u"], out["B_w"])
        return tuple(m[0] for m in result) if single else result

    def A(self, x, u, w=None) -> np.ndarray:
        """Return A(x, u, w) at rows of (x, u, w).

        Parameters
        ----------
        x, u, w : ndarray
            States, inputs and disturbances (w optional), as for `gamma`.

        Returns
        -------
        ndarray, shape (N, n_x, n_x)
            A, one matrix per sample.
        """
        return self.matrices(x, u, w)[0]

    def B_u(self, x, u, w=None) -> np.ndarray:
        """Return B_u(x, u, w) at rows of (x, u, w).

        Parameters
        ----------
        x, u, w : ndarray
            States, inputs and disturbances (w optional), as for `gamma`.

        Returns
        -------
        ndarray, shape (N, n_x, n_u)
            B_u, one matrix per sample.
        """
        return self.matrices(x, u, w)[1]

    def B_w(self, x, u, w=None) -> np.ndarray:
        """Return B_w(x, u, w) at rows of (x, u, w).

        Parameters
        ----------
        x, u, w : ndarray
            States, inputs and disturbances (w optional), as for `gamma`.

        Returns
        -------
        ndarray, shape (N, n_x, n_w)
            B_w, one matrix per sample.
        """
        return self.matrices(x, u, w)[2]

    def derivative(self, x, u, w=None) -> np.ndarray:
        """Return A x + B_u u + B_w w: equals f(x, u, w) up to round-off (the embedding is exact).

        Parameters
        ----------
        x, u, w : ndarray
            States, inputs and disturbances (w optional), as for `gamma`.

        Returns
        -------
        ndarray, shape (N, n_x) or (n_x,)
            ẋ from the embedding, one row per sample.
        """
        X, U, W, single = as_batch(self.system, x, u, w)
        A, B_u, B_w = self.matrices(X, U, W)
        out = np.einsum("nij,nj->ni", A, X) + np.einsum("nij,nj->ni", B_u, U) + np.einsum("nij,nj->ni", B_w, W)
        return out[0] if single else out

    def assemble(self, gamma: np.ndarray) -> np.ndarray:
        """Return [A B_u (B_w)] from Γ rows and the constant part.

        Parameters
        ----------
        gamma : array_like, shape (N, n_θ) or (n_θ,)
            Scheduling values Γ, one row per sample.

        Returns
        -------
        ndarray, shape (N, n_x, n_x + n_u) or (N, n_x, n_x + n_u + n_w)
            The stacked matrices (with B_w when the embedding schedules wind).

        Raises
        ------
        ValueError
            If `gamma` does not have n_θ columns.
        """
        gamma = np.atleast_2d(np.asarray(gamma, dtype=float))
        if gamma.shape[1] != self.n_theta:
            raise ValueError(f"gamma must have {self.n_theta} columns, got {gamma.shape[1]}")
        blocks = [self._constants["A"], self._constants["B_u"]] + ([self._constants["B_w"]] if self.wind else [])
        M = np.broadcast_to(np.hstack(blocks), (gamma.shape[0], self.n_x, sum(b.shape[1] for b in blocks))).copy()
        offset = {"A": 0, "B_u": self.n_x, "B_w": self.n_x + self.n_u}
        rows = np.array([e.row for e in self.entries], dtype=int)
        cols = np.array([offset[e.matrix] + e.col for e in self.entries], dtype=int)
        M[:, rows, cols] = gamma
        for k, entry in enumerate(self.entries):
            for matrix, row, col, coef in entry.copies:
                M[:, row, offset[matrix] + col] = coef * gamma[:, k]
        return M

    # --- the hypercube Θ ----------------------------------------------------------------------
    def hypercube(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | None = None) -> ThetaBounds:
        """Return Θ over data: the per-entry min/max of Γ on the given rows.

        Parameters
        ----------
        x, u, w : ndarray
            States, inputs and disturbances (w optional), as for `gamma`.

        Returns
        -------
        ThetaBounds
            The bounds, with source "data (N samples)".
        """
        gamma = np.atleast_2d(self.gamma(x, u, w))
        return ThetaBounds(self.names, gamma.min(axis=0), gamma.max(axis=0), source=f"data ({gamma.shape[0]} samples)")

    def operating_hypercube(self, region: OperatingRegion | None = None, *, samples: int = 200_000, seed: int = 0) -> ThetaBounds:
        """Θ over an operating box (default: the system's, the paper's for the GPRV).

        Reports the sampled extremes over ``samples`` uniform points as the bounds (an inner estimate),
        the interval enclosure as the outer bounds, and flags entries whose enclosure is infinite: those
        get ±inf as bounds, since a pole of the factorization lies inside the box.

        Parameters
        ----------
        region : OperatingRegion, optional
            The box in (x, u, w); None for the system's own `operating_region`.
        samples : int
            The number of uniform sample points in the box.
        seed : int
            The seed of the sample points.

        Returns
        -------
        ThetaBounds
            Sampled bounds, outer (interval) bounds and the unbounded flags.
        """
        region = region or self.system.operating_region
        intervals = region.intervals()
        x_syms, u_syms, w_syms = self.system.symbols
        w_intervals = intervals[self.n_x + self.n_u :] if self.wind else [(0.0, 0.0)] * self.n_w
        variables = dict(zip((*x_syms, *u_syms, *w_syms), [*intervals[: self.n_x + self.n_u], *w_intervals]))
        aux = self.system.symbolic.auxiliaries
        exprs = list(self.expressions().values())
        if self.route == "ftc":
            # the FTC entries are averages of the Jacobian over λ ∈ [0, 1]: enclose the Jacobian over the
            # box's hull with the origin
            variables = {s: (min(lo, 0.0), max(hi, 0.0)) for s, (lo, hi) in variables.items()}
            exprs, aux = substitute_auxiliaries(exprs, aux), ()
        evaluator = IntervalEvaluator(variables, aux)
        outer = np.array([evaluator(e) for e in exprs], dtype=float).reshape(-1, 2)
        rng = np.random.default_rng(seed)
        lo = np.array([v[0] for v in variables.values()])
        hi = np.array([v[1] for v in variables.values()])
        points = lo + (hi - lo) * rng.random((samples, lo.size))
        with np.errstate(all="ignore"):
            gamma = self.gamma(points[:, : self.n_x], points[:, self.n_x : self.n_x + self.n_u], points[:, self.n_x + self.n_u :])
        unbounded = ~np.isfinite(outer).all(axis=1)
        lower = np.where(unbounded, -np.inf, np.nanmin(gamma, axis=0))
        upper = np.where(unbounded, np.inf, np.nanmax(gamma, axis=0))
        return ThetaBounds(self.names, lower, upper, source=f"operating region: {region.description}",
                           outer_lower=outer[:, 0], outer_upper=outer[:, 1], unbounded=unbounded)

"""A nonlinear system as a small declarative object: signals, parameters, symbolic f and its factorization.

A system module (``gprv.py``, ``robot_arm.py``) declares *what* the model is; this module turns that
declaration into compiled NumPy-in, NumPy-out evaluators and into an LPV embedding. Nothing here knows
about parafoils.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from lpvkit.signal_checks import as_batch

if TYPE_CHECKING:
    from lpvkit.embedding import Embedding


@dataclass(frozen=True)
class Signal:
    """One state, input or disturbance channel, with its SI unit."""

    name: str
    unit: str
    description: str


@dataclass(frozen=True)
class Parameter:
    """A model constant with its unit and where the value comes from."""

    value: float | tuple[float, ...]
    unit: str
    source: str


@dataclass(frozen=True)
class Auxiliary:
    """An intermediate quantity (airspeed, angle of attack, ...) defined once and reused by f and A.

    ``bounds`` are the quantity's known range (e.g. cos α ∈ [-1, 1]); interval bounds of the
    embedding intersect with it, which keeps the enclosure from blowing up on removable issues.
    """

    symbol: sp.Symbol
    expression: sp.Expr
    bounds: tuple[float, float] | None = None


@dataclass(frozen=True)
class Factorization:
    """ẋ = A x + B_u u + B_w w with matrix entries that may depend on (x, u, w) and auxiliaries."""

    A: sp.Matrix
    B_u: sp.Matrix
    B_w: sp.Matrix
    description: str


@dataclass(frozen=True)
class SymbolicModel:
    """What a system's ``build`` function returns: f, the auxiliaries it uses, and its factorization."""

    f: sp.Matrix
    auxiliaries: tuple[Auxiliary, ...] = ()
    factorization: Factorization | None = None


@dataclass(frozen=True)
class OperatingRegion:
    """A box in (x, u, w): the operating region over which the scheduling hypercube Θ is bounded."""

    x: tuple[tuple[float, float], ...]
    u: tuple[tuple[float, float], ...]
    w: tuple[tuple[float, float], ...]
    description: str

    def intervals(self) -> list[tuple[float, float]]:
        """The bounds of every variable in (x, u, w) order."""
        return [*self.x, *self.u, *self.w]


BuildFunction = Callable[[Sequence[sp.Symbol], Sequence[sp.Symbol], Sequence[sp.Symbol], Mapping[str, Parameter]], SymbolicModel]


@dataclass(frozen=True, eq=False)
class System:
    """A nonlinear system ẋ = f(x, u, w), declared by its signals, parameters and a symbolic ``build``."""

    name: str
    description: str
    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    disturbances: tuple[Signal, ...]
    parameters: Mapping[str, Parameter]
    build: BuildFunction
    operating_region: OperatingRegion
    input_bounds: tuple[tuple[float, float], ...] | None = None
    variant: str = "default"
    reference_point: Callable[[System], str] | None = None

    @property
    def n_x(self) -> int:
        return len(self.states)

    @property
    def n_u(self) -> int:
        return len(self.inputs)

    @property
    def n_w(self) -> int:
        return len(self.disturbances)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.inputs)

    @property
    def disturbance_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.disturbances)

    @cached_property
    def symbols(self) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Symbol, ...], tuple[sp.Symbol, ...]]:
        """Real sympy symbols for (x, u, w), named after the signals."""
        make = lambda signals: tuple(sp.Symbol(s.name, real=True) for s in signals)  # noqa: E731
        return make(self.states), make(self.inputs), make(self.disturbances)

    @cached_property
    def symbolic(self) -> SymbolicModel:
        """The symbolic model, built once per system object."""
        x, u, w = self.symbols
        model = self.build(x, u, w, self.parameters)
        if model.f.shape != (self.n_x, 1):
            raise ValueError(f"{self.name}: f has shape {model.f.shape}, expected ({self.n_x}, 1)")
        return model

    @cached_property
    def parameter_hash(self) -> str:
        """A short hash of every parameter value: stored in data files to catch model-version mismatches."""
        payload = {k: p.value for k, p in sorted(self.parameters.items())}
        payload["__system__"] = self.name
        digest = hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()
        return digest[:16]

    @property
    def kernel_tag(self) -> str:
        """A file-name-safe tag of the system and its parameter set, for its compiled kernels."""
        return f"{self.name}_{self.parameter_hash}"

    @cached_property
    def _kernels(self):
        """The compiled kernel of f itself."""
        from lpvkit.embedding.codegen import compile_kernels

        model = self.symbolic
        return compile_kernels(f"{self.kernel_tag}_f", self.symbols, model.auxiliaries, {"f": list(model.f)})

    @property
    def f_point(self):
        """The compiled scalar kernel ``f_point(x, u, w, out)`` (numba), for compiled integrators."""
        return self._kernels.point("f")

    def f(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
        """ẋ = f(x, u, w) for rows of x (N, n_x), u (N, n_u), w (N, n_w); returns (N, n_x)."""
        xb, ub, wb, single = as_batch(self, x, u, w)
        out = self._kernels.evaluate("f", xb, ub, wb)
        return out[0] if single else out

    def embedding(self, route: str = "physical", *, wind: bool = False, quadrature_nodes: int = 48) -> Embedding:
        """The exact LPV embedding of this system.

        ``route="physical"`` uses the system's own factorization; ``route="ftc"`` the automatic one from
        the fundamental theorem of calculus, A = ∫₀¹ ∂f/∂x(λx, λu, λw) dλ (needs f(0, 0, 0) = 0).
        ``wind=True`` adds the B_w entries to the scheduling vector.
        """
        from lpvkit.embedding import Embedding

        return Embedding(self, route=route, wind=wind, quadrature_nodes=quadrature_nodes)

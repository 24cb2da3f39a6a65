"""A nonlinear system as a small declarative object: signals, parameters, symbolic f and its factorization.

A system module (``gprv.py``, ``robot_arm.py``) declares *what* the model is; this module turns that
declaration into compiled NumPy-in, NumPy-out evaluators and into an LPV embedding. Nothing here knows
about parafoils.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp

from lpvkit.signal_checks import as_batch
from lpvkit.systems.auxiliary import Auxiliary

if TYPE_CHECKING:
    from lpvkit.embedding import Embedding


@dataclass(frozen=True)
class Signal:
    """One state, input or disturbance channel, with its SI unit.

    Parameters
    ----------
    name : str
        The channel's name (also its sympy symbol's name).
    unit : str
        Its SI unit, e.g. "m", "m/s", "rad".
    description : str
        What the channel is.
    """

    name: str
    unit: str
    description: str


@dataclass(frozen=True)
class Parameter:
    """A model constant with its unit and where the value comes from.

    Parameters
    ----------
    value : float or tuple of float
        The value (a tuple for a vector constant), in `unit`.
    unit : str
        Its SI unit, e.g. "kg", "m^2", "1/rad", or "1" for a dimensionless one.
    source : str
        Where the value comes from (paper, table, measurement).
    """

    value: float | tuple[float, ...]
    unit: str
    source: str


@dataclass(frozen=True)
class Factorization:
    """ẋ = A x + B_u u + B_w w with matrix entries that may depend on (x, u, w) and auxiliaries.

    Parameters
    ----------
    A : sympy.Matrix, shape (n_x, n_x)
        The state matrix.
    B_u : sympy.Matrix, shape (n_x, n_u)
        The input matrix.
    B_w : sympy.Matrix, shape (n_x, n_w)
        The disturbance matrix.
    description : str
        How the factorization was chosen.
    shared : Mapping, optional
        {(matrix, row, col): ((matrix, row, col), coefficient)}: positions whose entry is the coefficient
        times another varying entry (the primary), e.g. the two-link arm's B = n M⁻¹(q) with
        B[3,0] = B[2,1]. A shared position is not a column of Γ of its own: it follows its primary's
        (`lpvkit.embedding.Entry.copies`). The embedding checks each one symbolically.
    """

    A: sp.Matrix
    B_u: sp.Matrix
    B_w: sp.Matrix
    description: str
    shared: Mapping[tuple[str, int, int], tuple[tuple[str, int, int], float]] = field(default_factory=dict)


@dataclass(frozen=True)
class SymbolicModel:
    """What a system's ``build`` function returns: f, the auxiliaries it uses, and its factorization.

    Parameters
    ----------
    f : sympy.Matrix, shape (n_x, 1)
        The right-hand side ẋ = f(x, u, w).
    auxiliaries : tuple of Auxiliary
        The intermediate quantities f uses, in definition order.
    factorization : Factorization, optional
        The physical factorization of f; None if the system has none (then only the "ftc" route).
    alternatives : Mapping of str to Factorization, optional
        Other exact factorizations of f, by route name (e.g. the GPRV's "gravity-attitude"): each is an
        embedding route of its own beside "physical" and "ftc".
    """

    f: sp.Matrix
    auxiliaries: tuple[Auxiliary, ...] = ()
    factorization: Factorization | None = None
    alternatives: Mapping[str, Factorization] = field(default_factory=dict)


@dataclass(frozen=True)
class OperatingRegion:
    """A box in (x, u, w): the operating region over which the scheduling hypercube Θ is bounded.

    Parameters
    ----------
    x : tuple of (float, float)
        The (lower, upper) bounds of each state, in the states' units.
    u : tuple of (float, float)
        The bounds of each input, in the inputs' units.
    w : tuple of (float, float)
        The bounds of each disturbance, in the disturbances' units.
    description : str
        Where the bounds come from.
    """

    x: tuple[tuple[float, float], ...]
    u: tuple[tuple[float, float], ...]
    w: tuple[tuple[float, float], ...]
    description: str

    def intervals(self) -> list[tuple[float, float]]:
        """The bounds of every variable in (x, u, w) order.

        Returns
        -------
        list of (float, float)
            The (lower, upper) bounds of the n_x + n_u + n_w variables.
        """
        return [*self.x, *self.u, *self.w]


@dataclass(frozen=True)
class StateLimit:
    """A bound that stops an open-loop flight: |x_j| > ``limit`` for any of the named states.

    Parameters
    ----------
    states : tuple of str
        The states it bounds (names of `System.states`).
    limit : float
        The bound, in the states' unit, > 0.
    reason : {"blow-up", "euler-singularity"}
        How a flight stopped by it ended (a blown-up state, or an attitude near a singular Euler angle).
    """

    states: tuple[str, ...]
    limit: float
    reason: str = "blow-up"

    def __post_init__(self) -> None:
        if not self.states or not self.limit > 0 or self.reason not in STOP_REASONS:
            raise ValueError(f"StateLimit needs states, a limit > 0 and a reason in {STOP_REASONS}; got {self}")


STOP_REASONS = ("blow-up", "euler-singularity")
"""How a `StateLimit` may stop a flight (`lpvkit.evaluation.kernels` has a status for each)."""


@dataclass(frozen=True)
class FlightSpec:
    """How open-loop flights of a system are stopped and compared (`lpvkit.evaluation.flight`).

    Parameters
    ----------
    position : tuple of str
        The states whose difference from the nonlinear flight is a flight's position error, all of one
        unit (the GPRV's inertial position r [m]; the arm's joint angles [rad]).
    limits : tuple of StateLimit
        The bounds beyond which a flight is stopped as diverged (besides a non-finite state).
    touchdown : bool
        Stop at touchdown, |r| − R ≤ 0 with r the ``position`` states and R the ``earth_radius`` parameter
        (a descent system); False: a flight runs to the end of its inputs unless it diverges.
    """

    position: tuple[str, ...] = ()
    limits: tuple[StateLimit, ...] = ()
    touchdown: bool = False


_SYMBOLIC_MODELS: dict[tuple, SymbolicModel] = {}
"""The symbolic models built in this process, by (build function, parameter hash, signal names): `System.symbolic`."""

BuildFunction = Callable[[Sequence[sp.Symbol], Sequence[sp.Symbol], Sequence[sp.Symbol], Mapping[str, Parameter]], SymbolicModel]


@dataclass(frozen=True, eq=False)
class System:
    """A nonlinear system ẋ = f(x, u, w), declared by its signals, parameters and a symbolic ``build``.

    Parameters
    ----------
    name : str
        The registry name, e.g. "gprv".
    description : str
        What the system is.
    states : tuple of Signal
        The n_x states x, in order.
    inputs : tuple of Signal
        The n_u inputs u, in order.
    disturbances : tuple of Signal
        The n_w disturbances w, in order.
    parameters : Mapping of str to Parameter
        The model constants by name.
    build : callable
        ``build(x, u, w, parameters)`` returns the `SymbolicModel` for the symbols of x, u, w.
    operating_region : OperatingRegion
        The box in (x, u, w) over which Θ is bounded.
    input_bounds : tuple of (float, float), optional
        The actuator limits of each input, in the inputs' units; None if unlimited.
    variant : str
        The name of the parameter set (e.g. "default").
    reference_point : callable, optional
        ``reference_point(system)`` describes the reference operating point; None if there is none.
    trim_points : callable, optional
        ``trim_points(system)`` returns the named equilibria {name: (x, u)} at which reduced models are
        checked for rest and stability (`lpvkit.evaluation.dynamics_metrics`); names start with "trim_"
        (the summary's columns); the first is the one trim-preserving reductions keep. None if there are none.
    trim_family : callable, optional
        ``trim_family(system)`` returns steady states spread over the operating envelope as rows (X (K, n_x),
        U (K, n_u)), e.g. the GPRV's steady glides and turns at several altitudes, brake settings and headings:
        the rows the trim-held re-fits hold (`lpvkit.reduction.pca_methods`). None if there are none.
    trajectories : str, optional
        How the system's typical trajectories (the data Π is sampled from) are made, a key of
        `lpvkit.simulation.TRAJECTORY_KINDS`: "guided-descent" (the GPRV's guided descents to touchdown),
        "excitation" (seeded random-step inputs over the operating region, e.g. the robot arm); None
        if the system declares none.
    flight : FlightSpec
        How its open-loop flights are stopped and compared; the default has no position, no limits and
        no touchdown (a flight then stops only on a non-finite state or at the end of its inputs).
    """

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
    trim_points: Callable[[System], Mapping[str, tuple[np.ndarray, np.ndarray]]] | None = None
    trim_family: Callable[[System], tuple[np.ndarray, np.ndarray]] | None = None
    trajectories: str | None = None
    flight: FlightSpec = FlightSpec()

    def __post_init__(self) -> None:
        names = set(self.state_names)
        declared = [*self.flight.position, *(s for limit in self.flight.limits for s in limit.states)]
        unknown = [s for s in declared if s not in names]
        if unknown:
            raise ValueError(f"system {self.name!r}: its flight spec names unknown states {unknown}; states: {list(self.state_names)}")
        units = {self.states[self.state_names.index(s)].unit for s in self.flight.position}
        if len(units) > 1:
            raise ValueError(f"system {self.name!r}: the flight's position states {list(self.flight.position)} mix units {sorted(units)}")
        if self.flight.touchdown and (len(self.flight.position) != 3 or "earth_radius" not in self.parameters):
            raise ValueError(f"system {self.name!r}: touchdown needs a 3-state position r and an earth_radius parameter")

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
        """The symbolic model, built once per process for each build function, signal set and parameter set.

        Building the GPRV's model takes ~0.45 s and several objects of one system are made in a job (each
        `lpvkit.systems.get_system` call returns a new one): they share the build, which is immutable
        (SymPy expressions).
        """
        x, u, w = self.symbols
        key = (self.build, self.parameter_hash, *(tuple(s.name for s in group) for group in (x, u, w)))
        model = _SYMBOLIC_MODELS.get(key)
        if model is None:
            model = self.build(x, u, w, self.parameters)
            if model.f.shape != (self.n_x, 1):
                raise ValueError(f"{self.name}: f has shape {model.f.shape}, expected ({self.n_x}, 1)")
            _SYMBOLIC_MODELS[key] = model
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
        """Return ẋ = f(x, u, w) for rows of x, u and w.

        Parameters
        ----------
        x : ndarray, shape (N, n_x) or (n_x,)
            States, in the states' units.
        u : ndarray, shape (N, n_u) or (n_u,)
            Inputs, in the inputs' units.
        w : ndarray, shape (N, n_w) or (n_w,), optional
            Disturbances (e.g. wind, m/s); None for zero.

        Returns
        -------
        ndarray, shape (N, n_x) or (n_x,)
            ẋ, one row per sample (1-D for a single sample).
        """
        xb, ub, wb, single = as_batch(self, x, u, w)
        out = self._kernels.evaluate("f", xb, ub, wb)
        return out[0] if single else out

    @property
    def routes(self) -> tuple[str, ...]:
        """The embedding routes of this system: "physical" (if it has a factorization), its alternatives, "ftc"."""
        model = self.symbolic
        return (*(("physical",) if model.factorization is not None else ()), *model.alternatives, "ftc")

    def embedding(self, route: str = "physical", *, wind: bool = False, quadrature_nodes: int = 48) -> Embedding:
        """Return the exact LPV embedding of this system.

        ``route="physical"`` uses the system's own factorization, an alternative's name (`routes`) that
        factorization; ``route="ftc"`` the automatic one from the fundamental theorem of calculus,
        A = ∫₀¹ ∂f/∂x(λx, λu, λw) dλ (needs f(0, 0, 0) = 0). ``wind=True`` adds the B_w entries to the
        scheduling vector.

        Parameters
        ----------
        route : str
            The factorization route, one of `routes`.
        wind : bool
            Whether the B_w entries join the scheduling vector Γ.
        quadrature_nodes : int
            The Gauss-Legendre nodes of the "ftc" route's integral over λ.

        Returns
        -------
        Embedding
            The embedding (see `lpvkit.embedding.Embedding`).
        """
        from lpvkit.embedding import Embedding

        return Embedding(self, route=route, wind=wind, quadrature_nodes=quadrature_nodes)

    def load_kernels(self, routes: Sequence[str] | None = None) -> None:
        """Load f's compiled kernel and the Γ kernels of `routes` into this process.

        numba reads each kernel from its cache on its first call: the preload server calls this once, so the jobs
        it forks find them loaded.

        Parameters
        ----------
        routes : sequence of str, optional
            Embedding routes (`routes`); None: every factorization route ("physical" and the alternatives, not "ftc").
        """
        origin = np.zeros((1, self.n_x)), np.zeros((1, self.n_u))
        names = [route for route in self.routes if route != "ftc"] if routes is None else routes
        for kernel in (self.f, *(self.embedding(name).gamma for name in names)):
            with contextlib.suppress(ArithmeticError):  # f at the origin may divide by zero (the GPRV's airspeed)
                kernel(*origin)

"""An inner-loop state feedback for a reduced LPV model over a box, beside the LQR at the trim.

The controller acts on deviations from a trim (x*, u*): u = u* + K(λ) z, z = [x_s − x*_s; ∫ (y − y_ref) dt],
with x_s the controlled states (positions are the guidance's: the GPRV's inner loop holds attitude,
velocities and rates) and y the tracked outputs whose integral is augmented (the GPRV's heading ψ). The
box's vertex systems restricted to x_s and augmented with the integrators form the polytope the LMIs of
`lpvkit.control.lmi` are solved over. The reduced model ẋ = Â(θ̂) x + B̂(θ̂) u is used as the family of
frozen linear models of the deviation: the rest term Â(θ̂) x* + B̂(θ̂) u* (zero at the trim for an exact
model) and the coupling into x_s from the dropped states are left to the integral action; `coupling`
reports the latter.

Weights follow Bryson's rule: each state and input has a scale, the deviation that costs 1 (Q = diag(1/scale²),
R likewise); the same scales condition the LMIs, and the cost bound is averaged over initial deviations of
those sizes (W = diag(scale²)), so the bound of a box and the trim LQR's optimal cost compare directly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpvkit.control.lmi import Synthesis, max_decay_rate, synthesize
from lpvkit.control.lqr import lqr
from lpvkit.control.polytope import coupling, subsystem


@dataclass(frozen=True)
class InnerLoop:
    """What the controller acts on and how its deviations are weighted.

    Parameters
    ----------
    states : tuple of str
        The controlled states x_s, by name.
    integral : tuple of str
        The tracked outputs among ``states`` whose integral is augmented (integral action).
    scales : mapping of str to float
        Bryson scale of every state in ``states`` [its unit] and of every integral, keyed "int_<state>"
        [unit·s]: the deviation that costs 1.
    input_scales : tuple of float
        Bryson scale of each input [its unit]: the input deviation that costs 1.
    """

    states: tuple[str, ...]
    integral: tuple[str, ...]
    scales: Mapping[str, float]
    input_scales: tuple[float, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """The controller's state z: the controlled states, then the integrals ("int_psi")."""
        return self.states + tuple(f"int_{s}" for s in self.integral)

    def state_scale(self) -> NDArray:
        """The scales of z, in `names` order."""
        missing = [name for name in self.names if name not in self.scales]
        if missing:
            raise ValueError(f"the inner loop has no scale for {missing}: give one per controlled state and integral")
        return np.array([float(self.scales[name]) for name in self.names])

    def weights(self) -> tuple[NDArray, NDArray]:
        """Bryson's Q = diag(1/scale²) over z and R = diag(1/input_scale²)."""
        return np.diag(self.state_scale() ** -2.0), np.diag(np.asarray(self.input_scales, dtype=float) ** -2.0)


GPRV_INNER_LOOP = InnerLoop(
    states=("phi", "theta", "psi", "u", "v", "w", "p", "q", "r"),
    integral=("psi",),
    scales={"phi": 0.35, "theta": 0.2, "psi": 0.5, "u": 3.0, "v": 3.0, "w": 3.0, "p": 0.2, "q": 0.2, "r": 0.2,
            "int_psi": 5.0},
    input_scales=(0.25, 0.25),
)
"""The GPRV's inner loop: attitude, velocities and rates, with integral action on the heading; brakes weighted
at ±0.25 about a braked trim (δ* ≈ 0.25 leaves that much authority both ways)."""


def augment(A: ArrayLike, B: ArrayLike, state_names: Sequence[str], loop: InnerLoop) -> tuple[NDArray, NDArray]:
    """Restrict stacked systems (A, B) to the loop's states and append the integrators of its tracked outputs.

    Parameters
    ----------
    A : array_like, shape (..., n_x, n_x)
    B : array_like, shape (..., n_x, n_u)
    state_names : sequence of str
        The system's states, in the model's order.
    loop : InnerLoop
        The controlled states and the integrated outputs.

    Returns
    -------
    tuple of ndarray
        A_z (..., n_z, n_z) and B_z (..., n_z, n_u) of z = [x_s; ∫ y dt], n_z = len(loop.names).
    """
    index = _indices(state_names, loop.states)
    A_s, B_s = subsystem(A, B, index)
    n_s, n_i = len(loop.states), len(loop.integral)
    A_z = np.zeros((*A_s.shape[:-2], n_s + n_i, n_s + n_i))
    A_z[..., :n_s, :n_s] = A_s
    for k, name in enumerate(loop.integral):
        A_z[..., n_s + k, loop.states.index(name)] = 1.0
    B_z = np.zeros((*B_s.shape[:-2], n_s + n_i, B_s.shape[-1]))
    B_z[..., :n_s, :] = B_s
    return A_z, B_z


def _indices(state_names: Sequence[str], wanted: Sequence[str]) -> list[int]:
    names = list(state_names)
    unknown = [s for s in wanted if s not in names]
    if unknown:
        raise ValueError(f"unknown state(s) {unknown}; the system's states are {names}")
    return [names.index(s) for s in wanted]


@dataclass(frozen=True)
class BoxDesign:
    """The syntheses over one box, and what they are compared with.

    Attributes
    ----------
    box : str
        The box construction ("hypercube", "min-volume", ...).
    best_decay : Synthesis
        The largest guaranteed decay rate (GEVP bisection), common gain.
    guaranteed_cost : Synthesis
        The guaranteed-cost design at the requested decay rate (the controller to fly), common gain.
    coupling : float
        The largest vertex entry from a dropped state into a controlled row [unit of ẋ per unit of x].
    """

    box: str
    best_decay: Synthesis
    guaranteed_cost: Synthesis
    coupling: float

    def to_record(self, lqr_cost: float | None) -> dict[str, Any]:
        """JSON-ready figures: feasibility, α_max, the bound and its ratio to the trim LQR's optimal cost."""
        bound = self.guaranteed_cost.cost_bound
        return {
            "box": self.box,
            "feasible": self.guaranteed_cost.feasible,
            "status": self.guaranteed_cost.status,
            "max_decay_rate": self.best_decay.decay_rate if self.best_decay.feasible else None,
            "decay_rate": self.guaranteed_cost.decay_rate,
            "cost_bound": bound,
            "cost_bound_over_lqr": None if bound is None or not lqr_cost else bound / lqr_cost,
            "cost_lower_bound": self.guaranteed_cost.info.get("cost_lower_bound"),  # where the bound came by bisection
            "check": None if self.guaranteed_cost.check is None else self.guaranteed_cost.check.to_record(),
            "coupling": self.coupling,
            "seconds": self.best_decay.seconds + self.guaranteed_cost.seconds,
        }


def design_box(A_vertices: ArrayLike, B_vertices: ArrayLike, state_names: Sequence[str], loop: InnerLoop, *,
               box: str = "box", decay_rate: float = 0.0, decay_tol: float = 1e-2) -> BoxDesign:
    """The best decay rate and the guaranteed-cost controller over one box's vertex systems.

    Parameters
    ----------
    A_vertices, B_vertices : array_like, shapes (V, n_x, n_x) and (V, n_x, n_u)
        The box's vertex systems of the full model (`lpvkit.control.polytope.box_vertex_systems`).
    state_names : sequence of str
        The model's states, in order.
    loop : InnerLoop
        The controlled states, integrals and Bryson scales.
    box : str
        The box's name, for the record.
    decay_rate : float
        The decay rate the flown controller must guarantee [1/s].
    decay_tol : float
        Relative accuracy of the best decay rate.

    Returns
    -------
    BoxDesign
    """
    A_z, B_z = augment(A_vertices, B_vertices, state_names, loop)
    Q, R = loop.weights()
    scale, input_scale = loop.state_scale(), np.asarray(loop.input_scales, dtype=float)
    options = {"state_scale": scale, "input_scale": input_scale}
    best = max_decay_rate(A_z, B_z, tol=decay_tol, **options)
    proved = best.info["proved_infeasible_from"]
    if proved is not None and proved <= decay_rate:  # no gain meets that decay rate: nor one with a cost bound
        cost = Synthesis(False, f"infeasible: no gain guarantees a decay rate of {proved:g} 1/s over the box (the "
                         f"decay problem's largest margin is ≤ 0), nor then {decay_rate:g} 1/s with a cost bound",
                         decay_rate, "common")
    else:
        cost = synthesize(A_z, B_z, decay_rate=decay_rate, Q=Q, R=R, cost_weight=np.diag(scale**2), **options)
    return BoxDesign(box, best, cost, coupling(np.asarray(A_vertices), _indices(state_names, loop.states)))


def trim_lqr(A: ArrayLike, B: ArrayLike, state_names: Sequence[str], loop: InnerLoop) -> tuple[NDArray, float]:
    """The LQR gain of one linear model (the exact Jacobian at the trim) with the loop's weights, and its cost.

    Returns
    -------
    K : ndarray, shape (n_u, n_z)
        u − u* = K z.
    cost : float
        trace(W P), the optimal cost averaged over initial deviations of the Bryson sizes (W = diag(scale²)):
        the same measure as a box design's cost bound.
    """
    A_z, B_z = augment(A, B, state_names, loop)
    Q, R = loop.weights()
    K, P = lqr(A_z, B_z, Q, R)
    return K, float(np.trace(np.diag(loop.state_scale() ** 2) @ P))


def trim_lqr_at(system: Any, point: Any, loop: InnerLoop) -> tuple[NDArray, float]:
    """`trim_lqr` of the exact model's Jacobians at a trim point (`linearization` at its x*, u*).

    Parameters
    ----------
    system : System
        The nonlinear model f(x, u).
    point : Trim
        The trim (`lpvkit.systems.gprv.trim`): its ``x`` and ``u``.
    loop : InnerLoop
        The controlled states, integrals and Bryson weights.

    Returns
    -------
    tuple
        K (n_u, n_z) and the cost trace(W P), as `trim_lqr`.
    """
    return trim_lqr(*linearization(system, point.x, point.u), system.state_names, loop)


def linearization(system: Any, x: ArrayLike, u: ArrayLike, step: float = 1e-6) -> tuple[NDArray, NDArray]:
    """The exact model's Jacobians at (x, u): ∂f/∂x (`lpvkit.evaluation.jacobian`) and ∂f/∂u by central differences.

    Parameters
    ----------
    system : System
        The nonlinear model f(x, u).
    x : array_like, shape (n_x,)
    u : array_like, shape (n_u,)
    step : float
        The input step of the central differences [input units].

    Returns
    -------
    tuple of ndarray
        A (n_x, n_x) and B (n_x, n_u).
    """
    from lpvkit.evaluation.jacobian import jacobian

    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    A = jacobian(lambda xx, uu: system.f(xx, uu), x[None], u[None]).J[0]
    offsets = step * np.eye(u.size)
    B = (system.f(np.repeat(x[None], u.size, 0), u + offsets) - system.f(np.repeat(x[None], u.size, 0), u - offsets)).T / (2 * step)
    return A, B

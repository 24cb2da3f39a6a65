"""Touchdown error budget: which rows of a reduced model's ẋ error move its touchdown, and by how many metres.

A reduced model f̂ flown with a reference descent's inputs leaves the reference x(t) through its error
e(t) = f̂(x(t), u(t)) − f(x(t), u(t)). To first order in e the state at the reference's touchdown time T moves by

    δx(T) ≈ Σ_k Φ(T, t_{k+1}) [∫₀^{Δ_k} e^{J_k s} ds] e(t_k),      Φ(T, t_k) = Φ(T, t_{k+1}) e^{J_k Δ_k},

with J_k = ∂f/∂x of the exact model on the reference at t_k, every `spacing` seconds (Δ_k = t_{k+1} − t_k,
the last one ending at T), the error held over each interval, and e^{J_k Δ_k} and the integral from one
block exponential exp([[J_k, I], [0, 0]] Δ_k) (Van Loan). At the touchdown a position error δr slides along
the flight path back to the ground, P = I − ṙ n̂ᵀ / (n̂ᵀṙ) (n̂ the local vertical, ṙ the reference's velocity at
T). Both pieces are `lpvkit.reduction.touchdown_weighting`'s, whose touchdown weights are the same integral
held at a trim. Row i's share of the touchdown shift is

    d_i = P Σ_k [Φ(T, t_{k+1}) ∫₀^{Δ_k} e^{J_k s} ds]_{r, i} e_i(t_k)   [m, a 3-vector],

and the predicted shift is Σ_i d_i. It needs no flight of the model, only the reference and the model's ẋ
along it (the GPRV: 2 s for four descents), and it names the rows to work on. It is first order: it holds
while the reduced flight stays near the reference (on the GPRV's validation descents, pca-td-ls/std/n10:
9.7, 10.1, 1.5, 4.7 m predicted for 11.8, 11.4, 0.8, 5.4 m flown; pca-td/minmax/n10, which strays further:
58 m for 105 m), and it cannot see the model's own unstable modes (Φ is the exact model's): a model that
diverges is not predicted to. The tests hold it to flights of the exact model with a constant bias in one
row (within 2 %; tests/test_touchdown_budget.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["TouchdownBudget", "touchdown_budget"]


@dataclass(frozen=True)
class TouchdownBudget:
    """A first-order touchdown budget (`touchdown_budget`) of one model along one reference descent.

    Parameters
    ----------
    rows : tuple of str
        The state rows i (the system's state names).
    shares : ndarray, shape (n_x, 3)
        d_i: the touchdown shift from row i's error [m], in the frame of the position states.
    shift : ndarray, shape (3,)
        Σ_i d_i, the predicted touchdown shift [m].
    error_rms : ndarray, shape (n_x,)
        RMS of e_i along the reference [unit of x_i per s].
    error_mean : ndarray, shape (n_x,)
        Mean of e_i along the reference (its bias) [unit of x_i per s].
    touchdown_s : float
        T, the reference's touchdown time [s].
    spacing_s : float
        The spacing of the checkpoints t_k [s].
    """

    rows: tuple[str, ...]
    shares: NDArray[np.float64]
    shift: NDArray[np.float64]
    error_rms: NDArray[np.float64]
    error_mean: NDArray[np.float64]
    touchdown_s: float
    spacing_s: float

    @property
    def share_m(self) -> NDArray[np.float64]:
        """‖d_i‖ per row [m]."""
        return np.linalg.norm(self.shares, axis=1)

    @property
    def shift_m(self) -> float:
        """‖Σ_i d_i‖, the predicted touchdown distance [m]."""
        return float(np.linalg.norm(self.shift))

    def record(self) -> dict[str, Any]:
        """The budget as JSON-ready data: the prediction, and per row its share and the error's RMS and mean."""
        return {"predicted_touchdown_distance_m": self.shift_m, "predicted_shift_m": self.shift.tolist(),
                "touchdown_s": self.touchdown_s, "spacing_s": self.spacing_s,
                "rows": {name: {"share_m": float(share), "share_vector_m": d.tolist(), "error_rms": float(rms),
                                "error_mean": float(mean)}
                         for name, share, d, rms, mean in zip(self.rows, self.share_m, self.shares, self.error_rms,
                                                              self.error_mean)}}

    def outcome(self) -> dict[str, Any]:
        """What a flown descent keeps of its budget in flight.json: the prediction and every row's share [m]."""
        return {"touchdown_first_order_m": self.shift_m,
                "touchdown_budget_m": {name: float(share) for name, share in zip(self.rows, self.share_m)}}

    def table(self, top: int | None = None) -> str:
        """A plain-text table of the rows by share, largest first (the first `top` of them; None: all)."""
        order = np.argsort(-self.share_m)[:top]
        lines = [f"{'row':>8s}  {'share [m]':>10s}  {'RMS error':>10s}  {'mean error':>11s}"]
        lines += [f"{self.rows[i]:>8s}  {self.share_m[i]:10.4g}  {self.error_rms[i]:10.3e}  {self.error_mean[i]:+11.3e}"
                  for i in order]
        lines.append(f"{'sum':>8s}  {self.shift_m:10.4g}  (the vector sum of the shares; T = {self.touchdown_s:.1f} s)")
        return "\n".join(lines)


def touchdown_budget(model: Any, system: Any, reference: Any, inputs: Any, spacing: float = 1.0) -> TouchdownBudget:
    """Return the first-order touchdown budget of `model` along a reference descent (module docstring).

    Parameters
    ----------
    model : object
        The reduced model: ``model.derivative(x, u)`` its self-scheduled ẋ on rows (`AffineLPV`).
    system : System
        The exact model (f, the Jacobians' vector field) and its flight spec (position states, radius).
    reference : Flight
        The nonlinear reference flight; it must have landed (`lpvkit.evaluation.flight.load_reference`).
    inputs : FlightInputs
        The inputs it replayed.
    spacing : float, default 1.0
        Checkpoint spacing [s], rounded to a whole number of the reference's steps (the GPRV: 1 s, about
        1,330 checkpoints; pca-td-ls/std/n10 on validation descent 0: 9.70 m at 1 s, 9.47 m at 0.25 s).

    Returns
    -------
    TouchdownBudget
        Each row's share of the touchdown shift and the prediction.

    Raises
    ------
    ValueError
        If the reference did not land or the spacing is not positive.
    """
    from lpvkit.evaluation.flight import flight_stops
    from lpvkit.evaluation.jacobian import jacobian
    from lpvkit.reduction.touchdown_weighting import exponential_and_integral, ground_slide

    if not reference.landed:
        raise ValueError(f"the reference flight ended {reference.status!r}, not at touchdown: a touchdown budget needs a landing")
    if not spacing > 0:
        raise ValueError(f"spacing must be > 0 s, got {spacing}")
    position = flight_stops(system).position
    every = max(1, int(round(spacing / inputs.dt)))
    k = np.arange(0, reference.grid_rows, every)
    X, U = reference.x[k], inputs.u[k]
    touchdown = float(reference.t[-1])
    durations = np.diff(np.append(reference.t[k], touchdown))
    error = np.asarray(model.derivative(X, U), dtype=np.float64) - system.f(X, U)
    J = jacobian(lambda a, b: system.f(a, b), X, U).J
    steps, integrals = exponential_and_integral(J, durations)
    n = X.shape[1]
    weights = np.empty((k.size, 3, n))  # [Φ(T, t_{k+1}) ∫ e^{J_k s} ds]_{r, :}, walking back from T
    rows_of_phi = np.eye(n)[position]
    for m in range(k.size - 1, -1, -1):
        weights[m] = rows_of_phi @ integrals[m]
        rows_of_phi = rows_of_phi @ steps[m]
    x_end = reference.x[-1]
    slide = ground_slide(x_end, system.f(x_end[None, :], inputs.u[min(reference.grid_rows - 1, inputs.steps - 1)][None, :])[0],
                         position)
    shares = np.einsum("pq,kqi,ki->ip", slide, weights, error)
    return TouchdownBudget(tuple(system.state_names), shares, shares.sum(axis=0), np.sqrt(np.mean(error**2, axis=0)),
                           error.mean(axis=0), touchdown, every * inputs.dt)

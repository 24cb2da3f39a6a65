"""Touchdown weights of the ẋ rows: how far a constant error in each row moves the touchdown (docs/reduction.md).

Linearized at a trim (x*, u*) with J = ∂f/∂x there, an error c held constant in row i of ẋ from t = 0 moves
the state at t = T by

    δx(T) = ∫₀ᵀ e^{J s} ds · e_i c,

the top-right block of exp([[J, I], [0, 0]]·T) (Van Loan). A descent ends where the altitude reaches 0, so
a position error δr at a fixed time moves the touchdown point by P δr, with

    P = I − ṙ* n̂ᵀ / (n̂ᵀ ṙ*),

the slide along the flight path ṙ* that takes the altitude error n̂ᵀδr back to 0 (n̂ = r*/|r*|, the local
vertical). The sensitivity of row i is then

    s_i = ‖P [∫₀ᵀ e^{J s} ds]_{r, i}‖   [m of touchdown per unit of ẋ_i],

over the trim's time to the ground, T = h* / (−n̂ᵀṙ*) (altitude over sink rate: the GPRV's 5.5 km glide,
1,152 s, the descents 1,320–1,340 s). `lpvkit.reduction.xdot_weighting.xdot_weights` takes 1/s_i as the
size of row i, so the weighted Γ loss of the touchdown-weighted PCA (``pca-td``) counts every entry's error
in metres of touchdown.

A constant error is what s_i prices, and the position rows' errors are not constant: the kinematics ṙ = R(η)v
err with the heading, so their error swings through every turn (on the GPRV's validation descents, pca-td-ls
at n = 10: RMS 0.17 m/s in ṙ_x against a mean of 5·10⁻³ m/s) and the map must resolve R(η) along the whole
circle for the mean that moves the touchdown to vanish. ``pca-tdk-ls`` weights the position rows
`lpvkit.reduction.pca_methods.POSITION_EMPHASIS` times their s_i (`touchdown_row_sizes`); the factor is a
hyperparameter, chosen on training descents (docs/reduction.md, ``scripts/scan_position_emphasis.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm


def _vertical(x: NDArray[np.float64], xdot: NDArray[np.float64], position: NDArray[np.int64]) -> tuple[NDArray[np.float64], float]:
    """n̂ = r/|r| (the local vertical) and the vertical speed n̂ᵀṙ [m/s] of a state and its derivative."""
    up = x[position] / np.linalg.norm(x[position])
    return up, float(up @ xdot[position])


def ground_slide(x: ArrayLike, xdot: ArrayLike, position: ArrayLike) -> NDArray[np.float64]:
    """Return P = I − ṙ n̂ᵀ / (n̂ᵀṙ): a position error δr at a fixed time moves the touchdown point by P δr.

    The slide along the flight path ṙ that takes the altitude error n̂ᵀδr back to 0 (module docstring).

    Parameters
    ----------
    x : array_like, shape (n_x,)
        The state; its ``position`` entries are r [m], from the planet's centre.
    xdot : array_like, shape (n_x,)
        Its derivative; its ``position`` entries are ṙ [m/s].
    position : array_like of int, shape (3,)
        The indices of the position states r.

    Returns
    -------
    ndarray, shape (3, 3)
        P (dimensionless).

    Raises
    ------
    ValueError
        If the state does not descend (n̂ᵀṙ ≥ 0: no touchdown ahead).
    """
    x, xdot = np.asarray(x, dtype=np.float64), np.asarray(xdot, dtype=np.float64)
    position = np.asarray(position, dtype=np.int64)
    up, climb = _vertical(x, xdot, position)
    if not climb < 0:
        raise ValueError(f"the state does not descend (vertical speed {climb:+.3g} m/s): it has no touchdown to slide to")
    return np.eye(3) - np.outer(xdot[position], up) / climb


def exponential_and_integral(J: ArrayLike, duration: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return e^{J T} and ∫₀ᵀ e^{J s} ds from one block exponential exp([[J, I], [0, 0]] T) (Van Loan).

    Parameters
    ----------
    J : array_like, shape (..., n, n)
        Jacobians [1/s], one per leading index.
    duration : array_like, shape (...)
        T [s] of each.

    Returns
    -------
    exponential : ndarray, shape (..., n, n)
        e^{J T}.
    integral : ndarray, shape (..., n, n)
        ∫₀ᵀ e^{J s} ds [s].
    """
    J = np.asarray(J, dtype=np.float64)
    n = J.shape[-1]
    block = np.zeros((*J.shape[:-2], 2 * n, 2 * n))
    block[..., :n, :n], block[..., :n, n:] = J, np.eye(n)
    exponential = expm(block * np.asarray(duration, dtype=np.float64)[..., None, None])
    return exponential[..., :n, :n], exponential[..., :n, n:]


def touchdown_sensitivity(J: ArrayLike, x: ArrayLike, xdot: ArrayLike, position: ArrayLike, horizon: float) -> NDArray[np.float64]:
    """Return s_i, the touchdown shift per unit of a constant error in ẋ_i, for the linearization J.

    Parameters
    ----------
    J : array_like, shape (n_x, n_x)
        ∂f/∂x at the trim [1/s in the states' units].
    x : array_like, shape (n_x,)
        The trim state; its ``position`` entries are r* [m], measured from the planet's centre.
    xdot : array_like, shape (n_x,)
        f(x*, u*); its ``position`` entries are the trim's velocity ṙ* [m/s] (descending: n̂ᵀṙ* < 0).
    position : array_like of int, shape (3,)
        The indices of the position states r.
    horizon : float
        T [s], the time over which the error acts.

    Returns
    -------
    ndarray, shape (n_x,)
        s_i [m per (unit of x_i)/s], all ≥ 0.

    Raises
    ------
    ValueError
        If the shapes disagree, the horizon is not positive, or the trim does not descend.
    """
    J = np.asarray(J, dtype=np.float64)
    x, xdot = np.asarray(x, dtype=np.float64), np.asarray(xdot, dtype=np.float64)
    position = np.asarray(position, dtype=np.int64)
    n = J.shape[0]
    if J.shape != (n, n) or x.shape != (n,) or xdot.shape != (n,) or position.shape != (3,):
        raise ValueError(f"J must be (n_x, n_x) with x and xdot (n_x,) and 3 position indices, got {J.shape}, {x.shape}, "
                         f"{xdot.shape}, {position.shape}")
    if not horizon > 0:
        raise ValueError(f"the horizon must be > 0 s, got {horizon}")
    slide = ground_slide(x, xdot, position)
    _, integral = exponential_and_integral(J, horizon)
    return np.linalg.norm(slide @ integral[position], axis=0)


def trim_touchdown_sensitivity(system: Any) -> NDArray[np.float64]:
    """s_i of `touchdown_sensitivity` at the system's first trim (`System.trim_points`), over its time to the ground.

    J is the central-difference Jacobian of f there (`lpvkit.evaluation.jacobian`, relative error ~1e-10 on the
    GPRV), T = h*/(−n̂ᵀṙ*) with h* = |r*| − R; the position states r and the radius R are those the flights stop
    at (`lpvkit.evaluation.flight.flight_stops`).

    Parameters
    ----------
    system : System
        A descent system: trim points, a flight spec with touchdown and three position states.

    Returns
    -------
    ndarray, shape (n_x,)
        s_i [m per (unit of x_i)/s].

    Raises
    ------
    ValueError
        If the system declares no trim points or no touchdown.
    """
    from lpvkit.evaluation.flight import flight_stops
    from lpvkit.evaluation.jacobian import jacobian

    if system.trim_points is None or not system.flight.touchdown or len(system.flight.position) != 3:
        raise ValueError(f"system {system.name!r} is not a descent with trim points (System.trim_points, flight.touchdown): "
                         "touchdown weights need both; use pca-xdot instead")
    x, u = next(iter(system.trim_points(system).values()))
    xdot = system.f(x[None, :], u[None, :])[0]
    stops = flight_stops(system)
    _, climb = _vertical(x, xdot, stops.position)
    horizon = (np.linalg.norm(x[stops.position]) - stops.radius) / -climb
    J = jacobian(lambda a, b: system.f(a, b), x[None, :], u[None, :]).J[0]
    return touchdown_sensitivity(J, x, xdot, stops.position, horizon)


def touchdown_row_sizes(system: Any, position_emphasis: float = 1.0) -> NDArray[np.float64]:
    """The row sizes d_i = 1/s_i of the touchdown-weighted PCA, the position rows' s_i times ``position_emphasis``.

    s_i from `trim_touchdown_sensitivity`; a row whose s_i is 0 (it moves no touchdown) gets s_i = 10⁻¹² of the
    largest, so every entry keeps a weight > 0.

    Parameters
    ----------
    system : System
        A descent system with trim points (as `trim_touchdown_sensitivity`).
    position_emphasis : float
        The factor on the position rows' s_i (1: the sensitivities as they are; ``pca-tdk-ls``:
        `lpvkit.reduction.pca_methods.POSITION_EMPHASIS`).

    Returns
    -------
    ndarray, shape (n_x,)
        d_i [units of ẋ_i per m of touchdown].

    Raises
    ------
    ValueError
        If the emphasis is not a finite number > 0, or as `trim_touchdown_sensitivity`.
    """
    from lpvkit.evaluation.flight import flight_stops

    if not (np.isfinite(position_emphasis) and position_emphasis > 0):
        raise ValueError(f"position_emphasis must be a finite number > 0, got {position_emphasis}")
    sensitivity = trim_touchdown_sensitivity(system)
    sensitivity = np.maximum(sensitivity, sensitivity.max() * 1e-12)
    sensitivity[flight_stops(system).position] *= position_emphasis
    return 1.0 / sensitivity

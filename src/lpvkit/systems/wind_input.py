"""A system's disturbances as measured inputs: the two views of a windy system that the wind study compares.

`wind_as_input(system)` is the same model with u' = [u; w] and no disturbances: ẋ = f(x, u, w), its
factorization [A  B_u  B_w], so its physical embedding schedules every B_w entry beside those of A and B_u
(the "wind scheduled" formulation, `lpvkit.evaluation.wind_study`). Every reduction, evaluation and
compiled flight of the package then works on it unchanged, and a flight replays the wind as an input.

`wind_as_input(system, at_zero=True)` is the paper's formulation as a system of its own: the factorization
evaluated at w = 0, A(x, u, 0), B_u(x, u, 0), B_w(x, u, 0), and the model it defines,
f₀(x, u') = A(x, u, 0)x + B_u(x, u, 0)u + B_w(x, u, 0)w. Its physical embedding is exact for f₀ by
construction; f₀ itself is the best any model scheduled at w = 0 can reach, and its flights in wind are
that bound's flights. f₀(x, [u; 0]) = f(x, u, 0).

Both keep the base system's signals (so their symbols, and its Π tables' columns, are the same), its
parameters and its flight spec; neither simulates trajectories of its own (the base system's descents
carry the wind the study replays).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from lpvkit.systems.base import (
    Factorization,
    OperatingRegion,
    Parameter,
    SymbolicModel,
    System,
)


def _joined(factorization: Factorization, n_x: int) -> Factorization:
    """The factorization with B_w joined to B_u and no disturbance columns left."""
    return Factorization(A=factorization.A, B_u=factorization.B_u.row_join(factorization.B_w), B_w=sp.zeros(n_x, 0),
                         description=factorization.description + " The disturbances enter as inputs: B_u' = [B_u B_w].",
                         shared=dict(factorization.shared))


@dataclass(frozen=True)
class _WindInputBuild:
    """``build(x, u', (), parameters)`` of the derived system: the base build with u' split into (u, w)."""

    base: Any
    n_u: int
    at_zero: bool

    def __call__(self, x: Sequence[sp.Symbol], inputs: Sequence[sp.Symbol], w: Sequence[sp.Symbol],
                 parameters: Mapping[str, Parameter]) -> SymbolicModel:
        u, wind = tuple(inputs[: self.n_u]), tuple(inputs[self.n_u:])
        model = self.base(x, u, (sp.Integer(0),) * len(wind) if self.at_zero else wind, parameters)
        if model.factorization is None:
            raise ValueError("wind_as_input needs a system with a physical factorization (its B_w)")
        n_x = len(x)
        f = model.f
        if self.at_zero:  # f₀ = A(x, u, 0)x + B_u(x, u, 0)u + B_w(x, u, 0)w
            fz = model.factorization
            f = fz.A * sp.Matrix(x) + fz.B_u * sp.Matrix(u) + fz.B_w * sp.Matrix(wind)
        return SymbolicModel(f=f, auxiliaries=model.auxiliaries, factorization=_joined(model.factorization, n_x),
                             alternatives={name: _joined(alt, n_x) for name, alt in model.alternatives.items()})


def wind_as_input(system: System, *, at_zero: bool = False) -> System:
    """Return ``system`` with its disturbances w moved into its inputs, u' = [u; w].

    Parameters
    ----------
    system : System
        A system with disturbances and a physical factorization (e.g. the GPRV, w the wind in m/s).
    at_zero : bool
        False: the same model, f(x, u, w), factorized [A B_u B_w] (the wind-scheduled view). True: the
        factorization evaluated at w = 0 and the model f₀ = A(x, u, 0)x + B_u(x, u, 0)u + B_w(x, u, 0)w it
        defines (the paper's view, scheduled at w = 0).

    Returns
    -------
    System
        Named ``<name>_wind`` (``<name>_wind0`` with `at_zero`): n_u + n_w inputs, no disturbances. The
        disturbances' bounds in the operating region become input bounds; trim points get w = 0.

    Raises
    ------
    ValueError
        If the system has no disturbances.
    """
    if system.n_w == 0:
        raise ValueError(f"system {system.name!r} has no disturbances to move into its inputs")
    region = system.operating_region
    bounds = system.input_bounds or tuple((-np.inf, np.inf) for _ in range(system.n_u))
    trims = system.trim_points
    zeros = np.zeros(system.n_w)

    def trim_points(derived: System) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {name: (x, np.concatenate([u, zeros])) for name, (x, u) in trims(system).items()}

    family = system.trim_family

    def trim_family(derived: System) -> tuple[np.ndarray, np.ndarray]:
        X, U = family(system)
        return X, np.hstack([U, np.zeros((U.shape[0], system.n_w))])

    view = "scheduled at w = 0 (the factorization's entries at zero disturbance)" if at_zero else "scheduled"
    return System(
        name=f"{system.name}_wind{'0' if at_zero else ''}",
        description=f"{system.description}; disturbances as inputs, {view}",
        states=system.states,
        inputs=(*system.inputs, *system.disturbances),
        disturbances=(),
        parameters=system.parameters,
        build=_WindInputBuild(system.build, system.n_u, at_zero),
        operating_region=OperatingRegion(x=region.x, u=(*region.u, *region.w), w=(), description=region.description),
        input_bounds=(*bounds, *region.w),
        variant=system.variant,
        trim_points=trim_points if trims is not None else None,
        trim_family=trim_family if family is not None else None,
        trajectories=None,
        flight=system.flight,
    )


def load_wind_views(system_name: str) -> None:
    """Build both wind views of a system in this process: their symbolic models and compiled kernels, once.

    Each view's symbolic model (the base build with u' split, ~0.1 s and ~0.3 s at w = 0 for the GPRV) and its
    kernels (f, and Γ of every factorization route) are cached per process, so a wind-study job that follows
    builds none of them. The preload server's "wind" group calls this before it forks a run's wind jobs
    (`lpvkit.preload_server.DEFERRED_GROUPS`).

    Parameters
    ----------
    system_name : str
        A system with disturbances (`lpvkit.systems.REGISTRY`).
    """
    from lpvkit.systems import get_system

    base = get_system(system_name)
    for view in (wind_as_input(base), wind_as_input(base, at_zero=True)):
        view.load_kernels()

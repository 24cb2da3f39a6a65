"""Two-link robot arm, M(q) q̈ + C(q, q̇) + g(q) = n i: the classic small LPV benchmark.

The benchmark of Kwiatkowski, Boll & Werner (2006), with viscous joint friction, as used by Koelewijn &
Tóth (2020) for DNN scheduling reduction. Equations and parameter values follow the public benchmark code
`generalized_2DOF_robotarm.m` and `gen_robot_manual.m` of bogoljubterzin/tensor-based-lpv-model-reduction
(commit ca85c6e; the latter states it uses "the exact same model as used in LPVDNNRED"):

    M(q) = [[a, b cos(q1 − q2)], [b cos(q1 − q2), c]]
    C(q, q̇) = [b sin(q1 − q2) q̇2² + f q̇1, −b sin(q1 − q2) q̇1² + f (q̇2 − q̇1)]
    g(q) = [−d sin q1, −e sin q2]
    q̈ = M⁻¹(q) (n i − C(q, q̇) − g(q))

Physical factorization (the benchmark's n_ρ = 10 scheduling functions): with h = 1/(ac − b² cos²(q1 − q2)),
sinc q = sin(q)/q (removable at 0), gravity g = −diag(d sinc q1, e sinc q2) q and the Coriolis and friction
terms written as a matrix times q̇, the rows of q̈ are
A[2, :] = [c d sinc q1, −b e cos sinc q2, −b² cos sin q̇1 − (c + b cos) f, b (cos f − c sin q̇2)] h,
A[3, :] = [−b d cos sinc q1, a e sinc q2, a b sin q̇1 + (a + b cos) f, b² sin cos q̇2 − a f] h,
and B = n M⁻¹ = n h [[c, −b cos], [−b cos, a]]. B's four entries are two functions: B[3,0] = B[2,1] and
B[3,1] = (a/c) B[2,0] are shared positions (`Factorization.shared`), so Γ has 10 distinct columns.
f(0, 0) = 0, so the FTC route applies too.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import sympy as sp

from lpvkit.systems.auxiliary import Auxiliary
from lpvkit.systems.base import (
    Factorization,
    FlightSpec,
    OperatingRegion,
    Parameter,
    Signal,
    StateLimit,
    SymbolicModel,
    System,
)

_SOURCE = ("gen_robot_manual.m, bogoljubterzin/tensor-based-lpv-model-reduction (ca85c6e): the model of "
           "Koelewijn & Tóth 2020 (LPV-DNN reduction), after Kwiatkowski, Boll & Werner 2006")

PARAMETERS: dict[str, Parameter] = {
    "a": Parameter(5.6794, "kg m^2", _SOURCE),
    "b": Parameter(1.473, "kg m^2", _SOURCE),
    "c": Parameter(1.7985, "kg m^2", _SOURCE),
    "d": Parameter(0.4, "N m", "gravity term of link 1; " + _SOURCE),
    "e": Parameter(0.4, "N m", "gravity term of link 2; " + _SOURCE),
    "f": Parameter(2.0, "N m s/rad", "viscous friction of both joints (terms f q̇1 and f (q̇2 − q̇1)); " + _SOURCE),
    "n": Parameter(1.0, "N m/A", "motor constant; " + _SOURCE),
}

STATES = (
    Signal("q1", "rad", "angle of link 1"),
    Signal("q2", "rad", "angle of link 2"),
    Signal("dq1", "rad/s", "angular rate of link 1"),
    Signal("dq2", "rad/s", "angular rate of link 2"),
)
INPUTS = (Signal("i1", "A", "motor current, joint 1"), Signal("i2", "A", "motor current, joint 2"))


def build(x, u, w, parameters: Mapping[str, Parameter]) -> SymbolicModel:
    """Symbolic f and the physical factorization of the arm (module docstring)."""
    a, b, c, d, e, f, n = (sp.Float(parameters[k].value) for k in "abcdefn")
    q1, q2, dq1, dq2 = x
    i1, i2 = u
    cos, sin = sp.cos(q1 - q2), sp.sin(q1 - q2)
    h = sp.Symbol("h_arm", positive=True)
    auxiliaries = (Auxiliary(h, 1 / (a * c - b**2 * cos**2), (float(1 / (a * c)), float(1 / (a * c - b**2)))),)
    # the right-hand side n i − C − g and q̈ = M⁻¹ (n i − C − g), M⁻¹ = h [[c, −b cos], [−b cos, a]]
    rhs1 = n * i1 - (b * sin * dq2**2 + f * dq1) + d * sp.sin(q1)
    rhs2 = n * i2 - (-b * sin * dq1**2 + f * (dq2 - dq1)) + e * sp.sin(q2)
    f_expr = sp.Matrix([dq1, dq2, h * (c * rhs1 - b * cos * rhs2), h * (-b * cos * rhs1 + a * rhs2)])

    A = sp.zeros(4, 4)
    A[0, 2] = A[1, 3] = 1
    A[2, :] = h * sp.Matrix([[c * d * sp.sinc(q1), -b * e * cos * sp.sinc(q2), -b**2 * cos * sin * dq1 - (c + b * cos) * f,
                              b * (cos * f - c * sin * dq2)]])
    A[3, :] = h * sp.Matrix([[-b * d * cos * sp.sinc(q1), a * e * sp.sinc(q2), a * b * sin * dq1 + (a + b * cos) * f,
                              b**2 * sin * cos * dq2 - a * f]])
    B_u = n * h * sp.Matrix([[0, 0], [0, 0], [c, -b * cos], [-b * cos, a]])
    shared = {("B_u", 3, 0): (("B_u", 2, 1), 1.0), ("B_u", 3, 1): (("B_u", 2, 0), float(a / c))}
    factorization = Factorization(A=A, B_u=B_u, B_w=sp.zeros(4, 0), description=__doc__.split("Physical factorization ")[1].strip(),
                                  shared=shared)
    return SymbolicModel(f=f_expr, auxiliaries=auxiliaries, factorization=factorization)


OPERATING_REGION = OperatingRegion(
    x=((-np.pi, np.pi), (-np.pi, np.pi), (-2 * np.pi, 2 * np.pi), (-2 * np.pi, 2 * np.pi)),
    u=((-1.0, 1.0), (-1.0, 1.0)),
    w=(),
    description="q ∈ [-π, π]², q̇ ∈ [-2π, 2π]² rad/s, i ∈ [-1, 1]² A",
)


RATE_LIMIT = 100.0  # rad/s per joint: a blown-up open-loop flight (the operating region's rates are within 2π)
FLIGHT = FlightSpec(position=("q1", "q2"), limits=(StateLimit(("dq1", "dq2"), RATE_LIMIT),))
"""Open-loop flights of the arm compare the joint angles q [rad] and run to the end of their inputs."""


def trim_points(arm: System) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The arm's equilibrium at rest, q = q̇ = 0 with i = 0 (f = 0 there for any parameters)."""
    return {"trim_rest": (np.zeros(arm.n_x), np.zeros(arm.n_u))}


def system(parameters: Mapping[str, Parameter] | None = None) -> System:
    """The two-link robot arm."""
    merged = dict(PARAMETERS)
    merged.update(parameters or {})
    return System(
        name="robot_arm",
        description="two-link robot arm M(q)q̈ + C(q,q̇) + g(q) = n i with joint friction (Koelewijn & Tóth 2020)",
        states=STATES,
        inputs=INPUTS,
        disturbances=(),
        parameters=merged,
        build=build,
        operating_region=OPERATING_REGION,
        input_bounds=OPERATING_REGION.u,
        reference_point=lambda arm: "equilibrium: q = q̇ = 0, i = 0",
        trim_points=trim_points,
        trajectories="excitation",
        flight=FLIGHT,
    )

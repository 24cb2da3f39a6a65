"""The Generic Parafoil Return Vehicle (GPRV): 12-state rigid-body parafoil model and its physical factorization.

Equations, frames and parameters follow ``shared/design/gprv-model.md`` (paper eq. 1):
    ṙ = R(η) v,   η̇ = J(η) ω,   v̇ = −ω×v + (f_a + f_g)/m,   ω̇ = −I⁻¹(ω×Iω) + I⁻¹ m_a.
Inertial frame: Earth-centred North-West-Up, z through the landing site; body frame FRD.
Inputs δ = (δ_l, δ_r) ∈ [0, 1]², wind w_I (inertial, m/s).

The factorization (paper eqs. 3-5) used for the exact LPV embedding, recorded here once:
  * ṙ = R(η) v                         → A[0:3, 6:9] = R(η)
  * η̇ = J(η) ω                         → A[3:6, 9:12] = J(η)
  * f_g/m = −(μ/|r|³) Rᵀ r             → A[6:9, 0:3] = −(μ/|r|³) Rᵀ
  * −ω×v = −[ω]ₓ v                     → A[6:9, 6:9]
  * f_a = q̄ S R_bw [−C_D, C_Y, −C_L]ᵀ = F(x, u, w) v_a with v_a = v − Rᵀ w_I + C_cp ω and
        F = ½ρSV (−C_D 1 + C_Y S_Y(α) + (C_L / cos β) S_L),
    S_Y = [[0, −cα, 0], [cα, 0, sα], [0, −sα, 0]],  S_L = [[0, 0, 1], [0, 0, 0], [−1, 0, 0]];
    the brake terms (C_·δs δ_s, C_·δa δ_a) go to B_u, the rest to A (v and ω columns), the wind part to B_w.
  * m_a: q̄S b C_lβ β = ½ρS b C_lβ β v_aᵀ v_a (likewise C_nβ, C_m0, C_mα), damping q̄S b C_lp bp/2V =
    ¼ρS b² V C_lp p, and r_cp × f_a = [r_cp]ₓ F v_a.
  * gyroscopic −I⁻¹(ω×Iω) = −I⁻¹[ω]ₓ I ω → A[9:12, 9:12].

The alternative route "gravity-attitude" factorizes gravity through the attitude instead of r (|r| ≈ 6.4·10⁶ m,
so a small error in an entry multiplying r_z is a large acceleration): with Rᵀ r = Rᵀ[:, 0] r_x + Rᵀ[:, 1] r_y
+ R[2, :]ᵀ r_z and R[2, :] = (sin θ, −sin φ cos θ, −cos φ cos θ) (NWU inertial axes, FRD body axes),
  * A[6:9, 0] = −(μ/|r|³) R[0, :]ᵀ and A[6:9, 1] = −(μ/|r|³) R[1, :]ᵀ (r_x, r_y: kilometres, not 6.4·10⁶ m);
  * −g_z sin θ = −g_z sinc(θ)·θ → A[6, 4] = −g_z sinc θ, with g_z = μ r_z/|r|³ ≈ 9.8 m/s²;
  * g_z sin φ cos θ = g_z cos θ sinc(φ)·φ → A[7, 3] = g_z cos θ sinc φ;
  * g_z cos φ cos θ, the part that does not vanish at level attitude → A[8, 2] = (μ/|r|³) cos φ cos θ (on r_z).
So the frozen A keeps the pendulum's restoring terms (∂u̇/∂θ = −g, ∂v̇/∂φ = g at level attitude) in entries
that are nearly constant over the flight, and one entry instead of nine multiplies r_z. Everything else is
the physical factorization's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

import lpvkit.systems.atmosphere as atmosphere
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

EARTH_RADIUS = 6_371_000.0  # m, mean radius (our choice, gprv-model.md §2)
EARTH_GM = 3.986004418e14  # m^3/s^2, WGS-84 (NGA TR8350.2)
# Blow-up limits of descents and open-loop flights: far outside any flyable state of a parafoil.
SPEED_LIMIT = 500.0  # m/s per body axis
RATE_LIMIT = 10.0  # rad/s per body axis
PITCH_LIMIT = 1.4  # rad (|θ| near 90° makes the Euler-rate matrix singular)
FLIGHT = FlightSpec(
    position=("r_x", "r_y", "r_z"),
    limits=(StateLimit(("u", "v", "w"), SPEED_LIMIT), StateLimit(("p", "q", "r"), RATE_LIMIT),
            StateLimit(("theta",), PITCH_LIMIT, "euler-singularity")),
    touchdown=True,
)

STATES = (
    Signal("r_x", "m", "inertial position, north (NWU, Earth-centred)"),
    Signal("r_y", "m", "inertial position, west"),
    Signal("r_z", "m", "inertial position, up (|r| = R_E + h)"),
    Signal("phi", "rad", "roll angle (ZYX Euler)"),
    Signal("theta", "rad", "pitch angle"),
    Signal("psi", "rad", "yaw angle"),
    Signal("u", "m/s", "inertial velocity along body x (forward)"),
    Signal("v", "m/s", "inertial velocity along body y (right)"),
    Signal("w", "m/s", "inertial velocity along body z (down)"),
    Signal("p", "rad/s", "roll rate"),
    Signal("q", "rad/s", "pitch rate"),
    Signal("r", "rad/s", "yaw rate"),
)
INPUTS = (
    Signal("delta_l", "1", "left brake deflection (1 = 30 deg)"),
    Signal("delta_r", "1", "right brake deflection (1 = 30 deg)"),
)
DISTURBANCES = (
    Signal("w_x", "m/s", "wind velocity, inertial x (north)"),
    Signal("w_y", "m/s", "wind velocity, inertial y (west)"),
    Signal("w_z", "m/s", "wind velocity, inertial z (up)"),
)

_YAKIMENKO = "Yakimenko 2015, Table 5.3 (Snowflake)"
_OURS = "our choice, gprv-model.md §5"

PARAMETERS: dict[str, Parameter] = {
    "mass": Parameter(2500.0, "kg", "within the public 2028-2950 kg range; our choice, gprv-model.md §5"),
    "S": Parameter(280.0, "m^2", "Figueroa-González 2021 via Rimani 2022 Table 2"),
    "b": Parameter(27.0, "m", "ESA/Thales full-size drop model"),
    "c": Parameter(280.0 / 27.0, "m", "S / b"),
    "I_xx": Parameter(3.86e4, "kg m^2", "parallel-axis build-up; " + _OURS),
    "I_yy": Parameter(3.63e4, "kg m^2", "parallel-axis build-up; " + _OURS),
    "I_zz": Parameter(1.18e4, "kg m^2", "parallel-axis build-up; " + _OURS),
    "I_xz": Parameter(0.0, "kg m^2", _OURS),
    "r_cp": Parameter((0.0, 0.0, -17.3), "m", "CG to canopy aerodynamic centre, body axes; " + _OURS),
    "C_L0": Parameter(0.072, "1", "tuned for L/D ≈ 4; " + _OURS),
    "C_La": Parameter(2.2, "1/rad", "between published parafoil values and lifting line; " + _OURS),
    "C_Lds": Parameter(0.40, "1", _OURS),
    "C_D0": Parameter(0.094, "1", _OURS),
    "C_Da2": Parameter(0.90, "1/rad^2", _OURS),
    "C_Dds": Parameter(0.20, "1", "full brakes give L/D 3.0; " + _OURS),
    "C_m0": Parameter(0.072, "1", "−C_mα α_trim so that θ_trim ≈ 0; " + _OURS),
    "C_ma": Parameter(-0.30, "1/rad", _OURS),
    "C_mq": Parameter(-1.49, "1", _YAKIMENKO),
    "C_mds": Parameter(0.0, "1", _OURS),
    "C_Yb": Parameter(-0.23, "1/rad", _YAKIMENKO),
    "C_lb": Parameter(-0.036, "1/rad", _YAKIMENKO),
    "C_lp": Parameter(-0.84, "1", _YAKIMENKO),
    "C_lr": Parameter(-0.082, "1", _YAKIMENKO),
    "C_lda": Parameter(-0.0035, "1", _YAKIMENKO),
    "C_nb": Parameter(-0.0015, "1/rad", _YAKIMENKO),
    "C_np": Parameter(-0.082, "1", _YAKIMENKO),
    "C_nr": Parameter(-0.27, "1", _YAKIMENKO),
    "C_nda": Parameter(0.040, "1", "Table 5.3 value 0.0115 × 3.5, scaled to the 10 °/s turn rate; " + _OURS),
    "earth_radius": Parameter(EARTH_RADIUS, "m", "mean Earth radius; our choice, gprv-model.md §2"),
    "mu": Parameter(EARTH_GM, "m^3/s^2", "WGS-84 GM (NGA TR8350.2)"),
}

SNOWFLAKE_OVERRIDES: dict[str, Parameter] = {
    "mass": Parameter(2.4, "kg", _YAKIMENKO),
    "S": Parameter(1.0, "m^2", _YAKIMENKO),
    "b": Parameter(1.35, "m", _YAKIMENKO),
    "c": Parameter(0.75, "m", _YAKIMENKO),
    "I_xx": Parameter(0.42, "kg m^2", _YAKIMENKO),
    "I_yy": Parameter(0.40, "kg m^2", _YAKIMENKO),
    "I_zz": Parameter(0.053, "kg m^2", _YAKIMENKO),
    "I_xz": Parameter(0.03, "kg m^2", _YAKIMENKO + ", used as printed"),
    "r_cp": Parameter((0.0, 0.0, 0.0), "m", "book form without the canopy arm (gprv-model.md §3 unit test)"),
    "C_L0": Parameter(0.091, "1", _YAKIMENKO),
    "C_La": Parameter(0.90, "1/rad", _YAKIMENKO),
    "C_Lds": Parameter(0.0, "1", _YAKIMENKO),
    "C_D0": Parameter(0.25, "1", _YAKIMENKO),
    "C_Da2": Parameter(0.12, "1/rad^2", _YAKIMENKO),
    "C_Dds": Parameter(0.0, "1", _YAKIMENKO),
    "C_m0": Parameter(0.35, "1", _YAKIMENKO),
    "C_ma": Parameter(-0.72, "1/rad", _YAKIMENKO),
    "C_nda": Parameter(0.0115, "1", _YAKIMENKO),
}

PAPER_OPERATING_REGION = OperatingRegion(
    x=((-3e3, 3e3), (-3e3, 3e3), (6.3e6, 6.4e6), *[(-np.pi, np.pi)] * 3, *[(-50.0, 50.0)] * 3, *[(-0.1, 0.1)] * 3),
    u=((0.0, 1.0), (0.0, 1.0)),
    w=((-18.0, 18.0),) * 3,
    description="paper §2.1: r_x, r_y ∈ ±3 km, r_z ∈ [6.3e6, 6.4e6] m, η ∈ [-π, π]³, v ∈ [-50, 50]³ m/s, "
    "ω ∈ [-0.1, 0.1]³ rad/s, δ ∈ [0, 1]², wind gusts bounded by 18 m/s",
)


def rotation_body_to_inertial(phi, theta, psi) -> sp.Matrix:
    """R(η) = T · R_nb(φ, θ, ψ): body FRD to inertial NWU, with T = diag(1, −1, −1) mapping NED to NWU."""
    cf, sf, ct, st, cs, ss = sp.cos(phi), sp.sin(phi), sp.cos(theta), sp.sin(theta), sp.cos(psi), sp.sin(psi)
    r_nb = sp.Matrix(
        [
            [ct * cs, sf * st * cs - cf * ss, cf * st * cs + sf * ss],
            [ct * ss, sf * st * ss + cf * cs, cf * st * ss - sf * cs],
            [-st, sf * ct, cf * ct],
        ]
    )
    return sp.diag(1, -1, -1) * r_nb


_EULER = sp.symbols("phi theta psi", real=True)
_rotation_numeric = sp.lambdify(_EULER, rotation_body_to_inertial(*_EULER), "numpy")


def rotation_body_to_inertial_numeric(phi: float, theta: float, psi: float) -> np.ndarray:
    """R(η) as a (3, 3) float array, from the same symbolic definition."""
    return np.asarray(_rotation_numeric(phi, theta, psi), dtype=float)


def euler_rate_matrix(phi, theta) -> sp.Matrix:
    """J(η): body rates to ZYX Euler-angle rates; singular at θ = ±90°."""
    return sp.Matrix(
        [
            [1, sp.sin(phi) * sp.tan(theta), sp.cos(phi) * sp.tan(theta)],
            [0, sp.cos(phi), -sp.sin(phi)],
            [0, sp.sin(phi) / sp.cos(theta), sp.cos(phi) / sp.cos(theta)],
        ]
    )


def skew(a: Sequence) -> sp.Matrix:
    """[a]ₓ, the cross-product matrix: [a]ₓ b = a × b."""
    return sp.Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _value(parameters: Mapping[str, Parameter], name: str):
    value = parameters[name].value
    return tuple(sp.Float(v) for v in value) if isinstance(value, tuple) else sp.Float(value)


def build(x, u, w, parameters: Mapping[str, Parameter]) -> SymbolicModel:
    """The GPRV's symbolic f and its physical factorization (see the module docstring)."""
    P = {name: _value(parameters, name) for name in parameters}
    r_x, r_y, r_z, phi, theta, psi, vel_u, vel_v, vel_w, p, q, r = x
    delta_l, delta_r = u
    position, velocity, rates, wind = sp.Matrix([r_x, r_y, r_z]), sp.Matrix([vel_u, vel_v, vel_w]), sp.Matrix([p, q, r]), sp.Matrix(w)
    m, S, b, c = P["mass"], P["S"], P["b"], P["c"]
    inertia = sp.Matrix([[P["I_xx"], 0, P["I_xz"]], [0, P["I_yy"], 0], [P["I_xz"], 0, P["I_zz"]]])
    inertia_inv = inertia.inv()
    r_cp = sp.Matrix(P["r_cp"])
    arm = -skew(r_cp)  # ω × r_cp = arm · ω

    R = rotation_body_to_inertial(phi, theta, psi)
    J = euler_rate_matrix(phi, theta)

    # Auxiliary quantities, defined once, shared by f and by the factorization.
    aux = {name: sp.Symbol(name, real=True) for name in ("radius", "rho", "u_a", "v_a", "w_a", "V", "V_xz", "alpha", "beta", "c_alpha", "s_alpha")}
    radius, rho, u_a, v_a, w_a, V, V_xz, alpha, beta, c_alpha, s_alpha = aux.values()
    air_velocity_expr = velocity - R.T * wind + arm * rates
    auxiliaries = (
        Auxiliary(radius, sp.sqrt(r_x**2 + r_y**2 + r_z**2), (0.0, np.inf)),
        Auxiliary(rho, atmosphere.density(radius - P["earth_radius"]), (0.0, np.inf)),
        Auxiliary(u_a, air_velocity_expr[0]),
        Auxiliary(v_a, air_velocity_expr[1]),
        Auxiliary(w_a, air_velocity_expr[2]),
        Auxiliary(V, sp.sqrt(u_a**2 + v_a**2 + w_a**2), (0.0, np.inf)),
        Auxiliary(V_xz, sp.sqrt(u_a**2 + w_a**2), (0.0, np.inf)),
        Auxiliary(alpha, sp.atan2(w_a, u_a), (-np.pi, np.pi)),
        Auxiliary(beta, sp.asin(v_a / V), (-np.pi / 2, np.pi / 2)),
        Auxiliary(c_alpha, sp.cos(alpha), (-1.0, 1.0)),
        Auxiliary(s_alpha, sp.sin(alpha), (-1.0, 1.0)),
    )
    air_velocity = sp.Matrix([u_a, v_a, w_a])
    delta_s = (delta_l + delta_r) / 2
    delta_a = delta_r - delta_l

    # Coefficients split into the state part (→ A) and the brake derivatives (→ B_u).
    C_L_state = P["C_L0"] + P["C_La"] * alpha
    C_D_state = P["C_D0"] + P["C_Da2"] * alpha**2
    C_Y = P["C_Yb"] * beta
    C_m_state = P["C_m0"] + P["C_ma"] * alpha
    q_bar = rho * V**2 / 2

    # --- f, the direct way (standard aerodynamic build-up; independent of the factorization algebra).
    C_L = C_L_state + P["C_Lds"] * delta_s
    C_D = C_D_state + P["C_Dds"] * delta_s
    C_l = P["C_lb"] * beta + P["C_lp"] * b * p / (2 * V) + P["C_lr"] * b * r / (2 * V) + P["C_lda"] * delta_a
    C_m = C_m_state + P["C_mq"] * c * q / (2 * V) + P["C_mds"] * delta_s
    C_n = P["C_nb"] * beta + P["C_np"] * b * p / (2 * V) + P["C_nr"] * b * r / (2 * V) + P["C_nda"] * delta_a
    ca, sa, cb, sb = sp.cos(alpha), sp.sin(alpha), sp.cos(beta), sp.sin(beta)
    wind_to_body = sp.Matrix([[ca * cb, -ca * sb, -sa], [sb, cb, 0], [sa * cb, -sa * sb, ca]])
    force_aero = q_bar * S * wind_to_body * sp.Matrix([-C_D, C_Y, -C_L])
    moment_aero = q_bar * S * sp.Matrix([b * C_l, c * C_m, b * C_n]) + r_cp.cross(force_aero)
    force_gravity = -m * P["mu"] * R.T * position / radius**3
    f = sp.Matrix.vstack(
        R * velocity,
        J * rates,
        -rates.cross(velocity) + (force_aero + force_gravity) / m,
        -inertia_inv * rates.cross(inertia * rates) + inertia_inv * moment_aero,
    )

    # --- The physical factorization f = A x + B_u u + B_w w.
    S_Y = sp.Matrix([[0, -c_alpha, 0], [c_alpha, 0, s_alpha], [0, -s_alpha, 0]])
    S_L = sp.Matrix([[0, 0, 1], [0, 0, 0], [-1, 0, 0]])
    lift_over_cos_beta = V / V_xz  # 1 / cos β

    def force_matrix(C_D_part, C_Y_part, C_L_part):
        """F with f_a = F v_a for the given drag, side-force and lift coefficients."""
        return rho * S * V / 2 * (-C_D_part * sp.eye(3) + C_Y_part * S_Y + C_L_part * lift_over_cos_beta * S_L)

    F_state = force_matrix(C_D_state, C_Y, C_L_state)
    F_brake = force_matrix(P["C_Dds"], 0, P["C_Lds"])  # per unit δ_s
    static_moments = rho * S / 2 * sp.Matrix([b * P["C_lb"] * beta, c * C_m_state, b * P["C_nb"] * beta]) * air_velocity.T
    moment_state = static_moments + skew(r_cp) * F_state  # m_a,state = moment_state · v_a
    damping = rho * S * V / 4 * sp.Matrix(
        [[b**2 * P["C_lp"], 0, b**2 * P["C_lr"]], [0, c**2 * P["C_mq"], 0], [b**2 * P["C_np"], 0, b**2 * P["C_nr"]]]
    )
    brake_force = F_brake * air_velocity / 2  # d f_a / d δ_l (= d / d δ_r): δ_s = (δ_l + δ_r)/2
    brake_moment = {
        side: skew(r_cp) * brake_force
        + q_bar * S * sp.Matrix([b * P["C_lda"] * sign, c * P["C_mds"] / 2, b * P["C_nda"] * sign])
        for side, sign in (("l", -1), ("r", 1))
    }

    A = sp.zeros(12, 12)
    A[0:3, 6:9] = R
    A[3:6, 9:12] = J
    A[6:9, 0:3] = -P["mu"] / radius**3 * R.T
    A[6:9, 6:9] = -skew(rates) + F_state / m
    A[6:9, 9:12] = F_state * arm / m
    A[9:12, 6:9] = inertia_inv * moment_state
    A[9:12, 9:12] = -inertia_inv * skew(rates) * inertia + inertia_inv * (moment_state * arm + damping)
    B_u = sp.zeros(12, 2)
    B_u[6:9, 0] = brake_force / m
    B_u[6:9, 1] = brake_force / m
    B_u[9:12, 0] = inertia_inv * brake_moment["l"]
    B_u[9:12, 1] = inertia_inv * brake_moment["r"]
    B_w = sp.zeros(12, 3)
    B_w[6:9, :] = -F_state * R.T / m
    B_w[9:12, :] = -inertia_inv * moment_state * R.T
    description = __doc__.split("The factorization")[1].split("The alternative route")[0].strip()
    factorization = Factorization(A=A, B_u=B_u, B_w=B_w, description=description)
    return SymbolicModel(f=f, auxiliaries=auxiliaries, factorization=factorization,
                         alternatives={"gravity-attitude": gravity_attitude(factorization, R, position, radius, phi, theta, P["mu"])})


def gravity_attitude(physical: Factorization, R: sp.Matrix, position: sp.Matrix, radius: sp.Symbol, phi, theta, mu) -> Factorization:
    """The physical factorization with gravity factorized through the attitude (route "gravity-attitude", module docstring)."""
    A = physical.A.copy()
    over_r3 = mu / radius**3
    g_z = over_r3 * position[2]
    A[6:9, 0] = -over_r3 * R[0, :].T
    A[6:9, 1] = -over_r3 * R[1, :].T
    A[6:9, 2] = sp.Matrix([0, 0, over_r3 * sp.cos(phi) * sp.cos(theta)])
    A[6, 4] += -g_z * sp.sinc(theta)
    A[7, 3] += g_z * sp.cos(theta) * sp.sinc(phi)
    description = __doc__.split("The alternative route")[1].strip()
    return Factorization(A=A, B_u=physical.B_u, B_w=physical.B_w, description="The alternative route" + description)


def system(parameters: Mapping[str, Parameter] | None = None, *, variant: str | None = None) -> System:
    """The GPRV system; ``variant="snowflake"`` gives the Yakimenko Snowflake set without the canopy arm."""
    if variant not in (None, "default", "snowflake"):
        raise ValueError(f"unknown GPRV variant {variant!r}; allowed: 'default', 'snowflake'")
    merged = dict(PARAMETERS)
    if variant == "snowflake":
        merged.update(SNOWFLAKE_OVERRIDES)
    if parameters:
        unknown = sorted(set(parameters) - set(PARAMETERS))
        if unknown:
            raise ValueError(f"unknown GPRV parameter(s) {unknown}; known: {sorted(PARAMETERS)}")
        merged.update(parameters)
    return System(
        name="gprv",
        description="Generic Parafoil Return Vehicle: 12-state rigid-body parafoil model (gprv-model.md)",
        states=STATES,
        inputs=INPUTS,
        disturbances=DISTURBANCES,
        parameters=merged,
        build=build,
        operating_region=PAPER_OPERATING_REGION,
        input_bounds=((0.0, 1.0), (0.0, 1.0)),
        variant=variant or ("custom" if parameters else "default"),
        reference_point=lambda gprv: "trim at 5.5 km: " + trim(gprv, 5500.0).summary(),
        trim_points=trim_points,
        trim_family=trim_family,
        trajectories="guided-descent",
        flight=FLIGHT,
    )


TRIM_ALTITUDES_M = (5500.0, 500.0)


def trim_points(gprv: System) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The unbraked glides at the start altitude (5.5 km) and near the final approach (500 m): {"trim_5500m": (x, u), ...}."""
    points = (trim(gprv, h) for h in TRIM_ALTITUDES_M)
    return {f"trim_{p.altitude:.0f}m": (p.x, p.u) for p in points}


TRIM_FAMILY_ALTITUDES_M = (250.0, 1000.0, 2000.0, 3000.0, 4000.0, 5500.0)
TRIM_FAMILY_BRAKES = ((0.0, 0.0), (0.3, 0.0), (0.0, 0.3), (0.3, 0.3))
TRIM_FAMILY_HEADINGS_RAD = (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi)


def trim_family(gprv: System) -> tuple[np.ndarray, np.ndarray]:
    """Steady glides and turns over the descent: every altitude × brake setting × heading of the TRIM_FAMILY_* constants.

    96 rows (6 altitudes from 250 m to 5.5 km; unbraked, left, right and symmetric 0.3 brakes; headings 0, 90, 180,
    270°). A heading changes only the kinematic rows ṙ = R(η)v: the trim of each altitude and brake setting is
    solved once (`trim`) and turned. The brake settings are the ones the trim-held re-fit was chosen with (8 training
    descents, docs/reduction.md: adding 0.6 and full brakes made its flights land further off).

    Returns
    -------
    X : ndarray, shape (96, 12)
        The states, in the system's state order.
    U : ndarray, shape (96, 2)
        The brake settings δ_l, δ_r.
    """
    psi = gprv.state_names.index("psi")
    states, inputs = [], []
    for altitude in TRIM_FAMILY_ALTITUDES_M:
        for brakes in TRIM_FAMILY_BRAKES:
            point = trim(gprv, altitude, brakes)
            for heading in TRIM_FAMILY_HEADINGS_RAD:
                x = point.x.copy()
                x[psi] = heading
                states.append(x)
                inputs.append(point.u)
    return np.array(states), np.array(inputs)


@dataclass(frozen=True)
class TrimPoint:
    """A steady (straight or turning) glide at fixed altitude: state, input and the figures pilots quote."""

    x: np.ndarray
    u: np.ndarray
    altitude: float
    airspeed: float
    sink_rate: float
    horizontal_speed: float
    glide_ratio: float
    turn_rate: float
    alpha: float
    beta: float
    bank: float

    def summary(self) -> str:
        """One line per figure, in the units a GNC engineer reads."""
        return (
            f"altitude {self.altitude:.0f} m, δ = ({self.u[0]:.2f}, {self.u[1]:.2f}): airspeed {self.airspeed:.2f} m/s, "
            f"sink {self.sink_rate:.2f} m/s, horizontal {self.horizontal_speed:.2f} m/s, L/D {self.glide_ratio:.2f}, "
            f"α {np.degrees(self.alpha):.1f}°, β {np.degrees(self.beta):.1f}°, bank {np.degrees(self.bank):.1f}°, "
            f"turn rate {np.degrees(self.turn_rate):.2f}°/s"
        )


def trim(gprv: System, altitude: float, delta: Sequence[float] = (0.0, 0.0), wind: Sequence[float] = (0.0, 0.0, 0.0)) -> TrimPoint:
    """Steady flight at ``altitude`` [m] for constant brakes: v̇ = ω̇ = 0, φ̇ = θ̇ = 0 (ψ̇ free: a steady turn).

    Solved by least squares over (φ, θ, u, v, w, p, q, r) at fixed position; brake settings far from
    zero are reached by continuation from the unbraked glide.
    """
    # imported here: every process builds the GPRV, few trim it
    from scipy.optimize import least_squares

    position = np.array([0.0, 0.0, gprv.parameters["earth_radius"].value + altitude])
    wind = np.asarray(wind, dtype=float)
    delta = np.asarray(delta, dtype=float)

    def full_state(z):
        return np.concatenate([position, [z[0], z[1], 0.0], z[2:8]])

    def residual(z, d):
        xdot = gprv.f(full_state(z), d, wind)
        return np.concatenate([xdot[3:5], xdot[6:12]])

    z = np.array([0.0, 0.0, 15.0, 0.0, 4.0, 0.0, 0.0, 0.0])
    for fraction in np.linspace(0.0, 1.0, 6):
        z = least_squares(residual, z, args=(fraction * delta,), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    if np.max(np.abs(residual(z, delta))) > 1e-8:
        raise RuntimeError(f"GPRV trim did not converge at h = {altitude} m, δ = {delta}")
    x = full_state(z)
    xdot = gprv.f(x, delta, wind)
    R = rotation_body_to_inertial_numeric(*x[3:6])
    air = x[6:9] - R.T @ wind + np.cross(x[9:12], np.asarray(gprv.parameters["r_cp"].value))
    airspeed = float(np.linalg.norm(air))
    sink = float(-xdot[2])
    horizontal = float(np.hypot(xdot[0], xdot[1]))
    return TrimPoint(
        x=x,
        u=delta,
        altitude=altitude,
        airspeed=airspeed,
        sink_rate=sink,
        horizontal_speed=horizontal,
        glide_ratio=horizontal / sink,
        turn_rate=float(xdot[5]),
        alpha=float(np.arctan2(air[2], air[0])),
        beta=float(np.arcsin(air[1] / airspeed)),
        bank=float(x[3]),
    )

"""The GPRV model against the figures of gprv-model.md §2-§5 (trim, turns, flare brakes, Snowflake set)."""

from __future__ import annotations

import numpy as np
import pytest

from lpvkit.systems import atmosphere, gprv
from lpvkit.signal_checks import InputBoundsWarning


def test_atmosphere_matches_coesa76_troposphere():
    # gprv-model.md §2: ρ(5.5 km) = 0.6975 kg/m³, ρ(2.5 km) = 0.957 kg/m³ (4 significant digits)
    assert atmosphere.density(5500.0) == pytest.approx(0.6975, abs=5e-4)
    assert atmosphere.density(2500.0) == pytest.approx(0.957, abs=5e-4)
    assert atmosphere.density(0.0) == pytest.approx(1.225, rel=1e-12)
    # the exponential fit quoted there is within about 1 % over 0-5.5 km
    h = np.linspace(0.0, 5500.0, 50)
    assert np.max(np.abs(atmosphere.density(h) / (1.225 * np.exp(-h / 9766.0)) - 1)) < 0.012


def test_gravity_at_the_surface(gprv_system, gprv_embedding):
    x = np.zeros(12)
    x[2] = gprv.EARTH_RADIUS
    x[6] = 15.0
    A = gprv_embedding.A(x, np.zeros(2))
    g = np.linalg.norm(A[6:9, 0:3] @ x[0:3])
    assert g == pytest.approx(9.82, abs=0.01)


def test_trim_at_5500_m_without_brakes(gprv_system):
    # gprv-model.md §5: airspeed 20.2 m/s, sink 4.78 m/s, L/D ≈ 4.1, within 2 %
    trim = gprv.trim(gprv_system, 5500.0)
    assert trim.airspeed == pytest.approx(20.2, rel=0.02)
    assert trim.sink_rate == pytest.approx(4.78, rel=0.02)
    assert trim.glide_ratio == pytest.approx(4.1, rel=0.02)
    assert abs(np.degrees(trim.x[4])) < 1.0  # θ_trim ≈ 0 by the choice of C_m0
    assert np.allclose(trim.x[[3, 7, 9, 10, 11]], 0.0, atol=1e-9)


def test_full_symmetric_brakes_at_sea_level(gprv_system):
    # gprv-model.md §5: α = 17.7°, V = 10.9 m/s, sink 3.41 m/s, L/D 3.03 (2 %)
    trim = gprv.trim(gprv_system, 0.0, (1.0, 1.0))
    assert np.degrees(trim.alpha) == pytest.approx(17.7, rel=0.02)
    assert trim.airspeed == pytest.approx(10.9, rel=0.02)
    assert trim.sink_rate == pytest.approx(3.41, rel=0.02)
    assert trim.glide_ratio == pytest.approx(3.03, rel=0.02)


@pytest.mark.parametrize(("delta_a", "turn_rate", "bank"), [(0.25, 2.9, 4.8), (0.5, 5.5, 8.7), (1.0, 10.6, 14.9)])
def test_single_side_turns_at_5_km(gprv_system, delta_a, turn_rate, bank):
    # gprv-model.md §5 table; the issue asks full single-side brake ≈ 10 °/s within 10 %
    trim = gprv.trim(gprv_system, 5000.0, (0.0, delta_a))
    assert np.degrees(trim.turn_rate) == pytest.approx(turn_rate, rel=0.10)
    assert np.degrees(trim.bank) == pytest.approx(bank, rel=0.10)
    if delta_a == 1.0:
        assert np.degrees(trim.turn_rate) == pytest.approx(10.0, rel=0.10)


def test_snowflake_set_without_canopy_arm():
    # gprv-model.md §3 (verified implementation test), within 5 %
    snowflake = gprv.system(variant="snowflake")
    glide = gprv.trim(snowflake, 0.0)
    assert np.degrees(glide.alpha) == pytest.approx(27.9, rel=0.05)
    assert glide.airspeed == pytest.approx(8.0, rel=0.05)
    assert glide.sink_rate == pytest.approx(3.74, rel=0.05)
    assert glide.horizontal_speed == pytest.approx(7.1, rel=0.05)
    assert glide.glide_ratio == pytest.approx(1.90, rel=0.05)
    turn = gprv.trim(snowflake, 0.0, (0.0, 1.0))
    assert np.degrees(turn.turn_rate) == pytest.approx(30.5, rel=0.05)
    assert turn.horizontal_speed / turn.turn_rate == pytest.approx(13.5, rel=0.05)
    assert np.degrees(turn.bank) == pytest.approx(5.0, abs=1.0)


def test_every_parameter_has_unit_and_source():
    for name, parameter in gprv.PARAMETERS.items():
        assert parameter.unit and parameter.source, name


def test_unknown_parameter_and_variant_are_rejected():
    with pytest.raises(ValueError, match="unknown GPRV parameter"):
        gprv.system({"mas": gprv.PARAMETERS["mass"]})
    with pytest.raises(ValueError, match="allowed: 'default', 'snowflake'"):
        gprv.system(variant="x38")


def test_bad_input_gives_clear_errors(gprv_system):
    x = np.zeros((3, 12))
    x[:, 2] = gprv.EARTH_RADIUS + 1000.0
    x[:, 6] = 15.0
    u = np.zeros((3, 2))
    with pytest.raises(ValueError, match=r"x must have shape \(N, 12\)"):
        gprv_system.f(np.zeros((3, 11)), u)
    with pytest.raises(ValueError, match="same number of rows"):
        gprv_system.f(x, np.zeros((2, 2)))
    bad = x.copy()
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match=r"row 1, column 4 \(theta\)"):
        gprv_system.f(bad, u)
    with pytest.warns(InputBoundsWarning, match="delta_r = 1.5"):
        gprv_system.f(x, np.array([[0.0, 1.5]] * 3))


def test_single_point_in_single_point_out(gprv_system):
    trim = gprv.trim(gprv_system, 3000.0)
    xdot = gprv_system.f(trim.x, trim.u)
    assert xdot.shape == (12,)
    assert np.max(np.abs(xdot[6:12])) < 1e-8


def test_systems_with_one_parameter_set_share_one_symbolic_build():
    """A job makes several system objects (each get_system call): they share the ~0.45 s SymPy build, and only
    systems with the same build function, parameter values and signals do."""
    from dataclasses import replace

    from lpvkit.systems import get_system

    first, second = get_system("gprv"), get_system("gprv")
    assert first is not second and first.symbolic is second.symbolic
    heavier = gprv.system({"mass": replace(gprv.PARAMETERS["mass"], value=2600.0)})
    assert heavier.parameter_hash != first.parameter_hash and heavier.symbolic is not first.symbolic
    assert gprv.system(variant="snowflake").symbolic is not first.symbolic
    # the shared model is the one this system's own build gives
    x, u, w = first.symbols
    assert first.build(x, u, w, first.parameters).f == first.symbolic.f

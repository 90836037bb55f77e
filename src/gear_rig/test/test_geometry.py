"""Tests of gear_rig.geometry against model.md section 1 and section 8 checks 1-4 and 7."""

import math

import numpy as np
import pytest

from gear_rig.geometry import (
    Geometry,
    contact_zone,
    contact_zones,
    in_contact,
    line_of_action_position,
    wrap_angle,
)
from gear_rig.rig import load_rig

MM = 1e-3
DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def geom() -> Geometry:
    return Geometry.from_rig(load_rig())


@pytest.mark.parametrize(
    ("name", "value", "tol"),
    [
        # model.md section 1 table (printed to the last digit shown).
        ("m_t", 3.105829 * MM, 1e-9),
        ("alpha_t", 20.64690 * DEG, 1e-5 * DEG),
        ("beta_b", 14.07610 * DEG, 1e-5 * DEG),
        ("r1", 68.3282 * MM, 1e-7),
        ("r2", 91.6219 * MM, 1e-7),
        ("rb1", 63.9396 * MM, 1e-7),
        ("rb2", 85.7372 * MM, 1e-7),
        ("ra1", 71.3282 * MM, 1e-7),
        ("ra2", 94.6219 * MM, 1e-7),
        ("rf1", 64.5782 * MM, 1e-7),
        ("rf2", 87.8719 * MM, 1e-7),
        ("alpha2_p", 0.052153, 1e-6),
        ("alpha2_g", 0.043077, 1e-6),
        ("a", 159.9502 * MM, 1e-7),
        ("p_bt", 9.1306 * MM, 1e-7),
        ("T1T2", 56.3997 * MM, 1e-7),
        ("s_A", 16.3691 * MM, 1e-7),
        ("s_E", 31.6140 * MM, 1e-7),
        ("s_P", 24.0931 * MM, 1e-7),
        ("g_alpha", 15.2449 * MM, 1e-7),
        ("alpha1f_p", 0.089537, 1e-6),
        ("alpha1f_g", 0.181462, 1e-6),
        ("theta_f_p", 0.051216, 1e-6),
        ("theta_f_g", 0.039414, 1e-6),
        ("h_fi_p", 2.5831, 1e-4),
        ("h_fi_g", 2.9291, 1e-4),
        ("omega_m", 4607.7, 0.05),
        ("T_m", 1.3636e-3, 1e-7),
        ("T_rev", 60e-3, 1e-12),
        ("T_p", 25.783, 1e-3),
        ("T_g", 34.573, 1e-3),
        ("F_y", 403.24, 1e-2),
        ("F_n", 417.47, 1e-2),
        ("n_g_rpm", 745.76, 1e-2),
        ("G", 26.5e9, 0.05e9),
    ],
)
def test_section1_table(geom, name, value, tol):
    assert getattr(geom, name) == pytest.approx(value, abs=tol)


def test_check1_contact_ratios_and_mesh_frequency(geom):
    """model.md section 8 check 1."""
    assert geom.eps_alpha == pytest.approx(1.6697, abs=1e-4)
    assert geom.eps_beta == pytest.approx(0.5492, abs=1e-4)
    assert geom.eps_gamma == pytest.approx(2.2189, abs=1e-4)
    assert geom.eps_gamma == pytest.approx(geom.eps_alpha + geom.eps_beta, rel=1e-15)
    assert geom.f_m == pytest.approx(733.33, abs=0.005)
    assert math.degrees(geom.w / 2) == pytest.approx(4.0909, abs=1e-4)
    # eps_beta has two equivalent forms: b tan(beta)/(pi m_t) = b sin(beta)/(pi m_n).
    assert geom.b * math.tan(geom.beta) / (math.pi * geom.m_t) == pytest.approx(geom.eps_beta)


def test_derived_identities(geom):
    assert geom.rf1 > geom.rb1 and geom.rf2 > geom.rb2  # model.md: r_f > r_b on both gears
    # Base pitch is the same on both base circles.
    assert 2 * math.pi * geom.rb2 / geom.N2 == pytest.approx(geom.p_bt, rel=1e-12)
    # Torque balance: the gear load torque is exactly T_p R_g/R_p.
    assert geom.T_g / geom.rb2 == pytest.approx(geom.T_p / geom.rb1, rel=1e-14)
    assert geom.T_p * geom.omega_p == pytest.approx(2700.0, rel=1e-14)
    assert geom.centre_distance == geom.a
    # Load-angle ranges of section 2.
    assert geom.alpha1_range_p == pytest.approx((0.20386, 0.44228), abs=1e-5)
    assert geom.alpha1_range_g == pytest.approx((0.24601, 0.42382), abs=1e-5)


def test_check7_face_stagger(geom):
    """Section 3 / check 7: stagger b tan(beta_b)/rb1 = b tan(beta)/r1 = eps_beta w = 4.494 deg."""
    assert math.degrees(geom.face_stagger) == pytest.approx(4.494, abs=5e-4)
    assert geom.face_stagger == pytest.approx(geom.b * math.tan(geom.beta) / geom.r1, rel=1e-12)
    assert geom.face_stagger == pytest.approx(geom.eps_beta * geom.w, rel=1e-12)
    wrong = geom.b * math.tan(geom.beta) / geom.rb1  # the 4.802 deg trap of section 3
    assert math.degrees(wrong) == pytest.approx(4.802, abs=1e-3)


def test_check2_tooth15_zone(geom):
    """Check 2: Z15 = [114.545, 132.700] deg with theta_off = 0; the paper reads 114.5..132."""
    start, end = contact_zone(geom, 15)
    assert math.degrees(start) == pytest.approx(114.545, abs=1e-3)
    assert math.degrees(end) == pytest.approx(132.700, abs=1e-3)
    assert abs(math.degrees(start) - 114.5) < 0.05
    # Documented deviation from the paper's end of 132.0 deg (a span of 17.5 deg).
    assert math.degrees(end) - 132.0 == pytest.approx(0.70, abs=0.005)
    # Transverse and face-stagger parts of the span.
    assert math.degrees(geom.eps_alpha * geom.w) == pytest.approx(13.661, abs=1e-3)
    assert math.degrees(geom.eps_beta * geom.w) == pytest.approx(4.494, abs=1e-3)


def test_contact_zones_table(geom):
    zones = contact_zones(geom)
    assert zones.shape == (44, 2)
    np.testing.assert_allclose(zones[:, 0], np.arange(44) * geom.w)
    np.testing.assert_allclose(np.diff(zones, axis=1)[:, 0], geom.eps_gamma * geom.w)
    np.testing.assert_allclose(zones[13], contact_zone(geom, 14))
    assert math.degrees(zones[13, 0]) == pytest.approx(106.36, abs=5e-3)
    assert math.degrees(zones[13, 1]) == pytest.approx(124.52, abs=5e-3)
    assert math.degrees(zones[15, 0]) == pytest.approx(122.73, abs=5e-3)
    assert math.degrees(zones[15, 1]) == pytest.approx(140.88, abs=5e-3)
    with pytest.raises(ValueError):
        contact_zone(geom, 0)
    with pytest.raises(ValueError):
        contact_zone(geom, 45)


def test_contact_span_override():
    rig = load_rig().with_values({"model.contact_span_deg": 17.5})
    g = Geometry.from_rig(rig)
    start, end = contact_zone(g, 15)
    assert math.degrees(end - start) == pytest.approx(17.5, abs=1e-12)
    assert math.degrees(start) == pytest.approx(114.545, abs=1e-3)


def test_wrap_angle():
    x = np.array([-3 * math.pi, -math.pi, 0.0, math.pi, 1.5 * math.pi, 7.0])
    y = wrap_angle(x)
    assert np.all(y > -math.pi) and np.all(y <= math.pi)
    np.testing.assert_allclose(np.cos(y), np.cos(x), atol=1e-12)
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert isinstance(wrap_angle(0.5), float)


def test_line_of_action_position(geom):
    # Tooth 1, leading section, at theta = 0 is at A; the trailing section lags by the
    # face stagger and reaches A at theta = face_stagger.
    assert line_of_action_position(geom, 0.0, 1) == pytest.approx(geom.s_A)
    assert line_of_action_position(geom, geom.face_stagger, 1, geom.b) == pytest.approx(geom.s_A)
    # Tooth k leaves at (k-1) w + eps_gamma w (trailing section at E).
    k = 15
    t_end = contact_zone(geom, k)[1]
    assert line_of_action_position(geom, t_end, k, geom.b) == pytest.approx(geom.s_E, abs=1e-12)
    # The leading end reaches the tip at (k-1) w + eps_alpha w.
    t_tip = (k - 1) * geom.w + geom.eps_alpha * geom.w
    assert line_of_action_position(geom, t_tip, k) == pytest.approx(geom.s_E, abs=1e-12)
    # Broadcasting over theta and z.
    theta = np.linspace(0, 0.3, 7)[:, None]
    z = np.linspace(0, geom.b, 5)[None, :]
    s = line_of_action_position(geom, theta, 1, z)
    assert s.shape == (7, 5)
    mask = in_contact(geom, s)
    assert mask.dtype == bool and mask[0, 0] and not mask[0, -1]


def test_two_or_three_pairs_in_contact(geom):
    """Section 1: two or three teeth carry load; three for eps_gamma - 2 of the time."""
    theta = np.linspace(0.0, 2 * math.pi, 44 * 2000, endpoint=False)
    count = np.zeros_like(theta, dtype=int)
    for k in range(1, 45):
        s0 = line_of_action_position(geom, theta, k, 0.0)
        sb = line_of_action_position(geom, theta, k, geom.b)
        count += ((s0 >= geom.s_A) & (sb <= geom.s_E)).astype(int)
    assert set(np.unique(count)) == {2, 3}
    assert np.mean(count == 3) == pytest.approx(geom.eps_gamma - 2.0, abs=1e-3)

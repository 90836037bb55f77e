"""Tests of gear_sim.stiffness: model.md section 2-3 [ref] tables and section 8 checks 5-10."""

import math

import numpy as np
import pytest
from scipy import integrate

from gear_rig.geometry import Geometry, contact_zone
from gear_rig.rig import load_rig
from gear_sim.stiffness import (
    CrackSpec,
    bending_shear_axial_compliances,
    crack_length,
    crack_tip_half_thickness,
    gear_flank,
    hertz_compliance,
    involute_dy,
    involute_h,
    involute_y,
    mesh_stiffness,
    pinion_flank,
    sainsot_coefficients,
    slice_compliances,
    slice_stiffness,
    stiffness_table,
    tooth_mesh_stiffness,
)

DEG = math.pi / 180.0
N_REV = 14400  # angles per revolution used by the estimator (0.025 deg)


@pytest.fixture(scope="module")
def rig():
    return load_rig()


@pytest.fixture(scope="module")
def geom(rig):
    return Geometry.from_rig(rig)


@pytest.fixture(scope="module")
def theta():
    return np.linspace(0.0, 2 * math.pi, N_REV, endpoint=False)


@pytest.fixture(scope="module")
def k_healthy(rig, theta):
    return mesh_stiffness(rig, theta)


# ---------------------------------------------------------------- profile and crack geometry


def test_profile_derivative_and_root_values(geom):
    fp = pinion_flank(geom)
    a = np.linspace(fp.alpha1f, fp.alpha1_tip, 50)
    eps = 1e-7
    num = (involute_y(a + eps, fp.rb, fp.alpha2)
           - involute_y(a - eps, fp.rb, fp.alpha2)) / (2 * eps)
    np.testing.assert_allclose(involute_dy(a, fp.rb, fp.alpha2), num, rtol=1e-7)
    # The profile point lies on the involute: its radius is rb/cos(pressure angle), where
    # tan(pressure angle) = alpha + alpha2.
    r = np.hypot(involute_y(a, fp.rb, fp.alpha2), involute_h(a, fp.rb, fp.alpha2))
    np.testing.assert_allclose(r, fp.rb * np.sqrt(1 + (a + fp.alpha2) ** 2), rtol=1e-12)
    assert np.hypot(fp.y_f, fp.h_f) == pytest.approx(geom.rf1, rel=1e-12)
    assert np.hypot(fp.y_a, fp.h_a) == pytest.approx(geom.ra1, rel=1e-12)
    # Section 2: h_f = 3.3060 mm (root thickness 6.612 mm); tip half-thickness 1.206 mm.
    assert fp.h_f == pytest.approx(3.3060e-3, abs=5e-8)
    assert 2 * fp.h_f == pytest.approx(6.612e-3, abs=1e-7)
    assert fp.h_a == pytest.approx(1.206e-3, abs=5e-7)
    fg = gear_flank(geom)
    assert np.hypot(fg.y_a, fg.h_a) == pytest.approx(geom.ra2, rel=1e-12)


def test_crack_depth_convention(geom):
    """Section 2: rho = 0.8 -> q = 3.740 mm (upsilon = 45 deg), h_q = 0.661 mm."""
    assert crack_length(geom, 0.8) == pytest.approx(3.740e-3, abs=5e-7)
    assert crack_tip_half_thickness(geom, 0.8) == pytest.approx(0.661e-3, abs=5e-7)
    assert crack_tip_half_thickness(geom, 1.0) == 0.0
    assert crack_tip_half_thickness(geom, 0.0) == pytest.approx(pinion_flank(geom).h_f)
    # rho = 0.8 removes 40 % of the full root thickness.
    assert crack_length(geom, 0.8) * math.sin(math.pi / 4) / (2 * pinion_flank(geom).h_f) == (
        pytest.approx(0.40))
    with pytest.raises(ValueError):
        crack_tip_half_thickness(geom, 1.2)


def test_crack_spec_validation():
    assert CrackSpec(15, 0.8).depths == (0.8,)
    assert CrackSpec(15, [0.2, 0.4]).depth == (0.2, 0.4)
    assert CrackSpec(3, (0.0, 0.0)).is_healthy
    for bad in (dict(tooth=0, depth=0.5), dict(tooth=1, depth=1.5), dict(tooth=1, depth=-0.1),
                dict(tooth=1, depth=()), dict(tooth=1.0, depth=0.5),
                dict(tooth=1, depth=(0.2, 2.0))):
        with pytest.raises(ValueError):
            CrackSpec(**bad)


# ------------------------------------------------------------- compliances (check 5, tables)


def test_check5_tian_closed_form(geom):
    """Check 5: general bending integral = Tian closed form when alpha1f = -alpha2."""
    fp = pinion_flank(geom)
    e, a2 = geom.E, fp.alpha2
    alpha1 = np.linspace(0.21, 0.44, 7)
    cb, _, _ = bending_shear_axial_compliances(alpha1, fp, e, geom.G, alpha1f=-a2)

    def tian(a, a1):
        num = 3 * (1 + math.cos(a1) * ((a2 - a) * math.sin(a) - math.cos(a))) ** 2
        den = 2 * e * (math.sin(a) + (a2 - a) * math.cos(a)) ** 3
        return num * (a2 - a) * math.cos(a) / den

    ref = [integrate.quad(tian, -a1, a2, args=(a1,), epsabs=0, epsrel=1e-13)[0] for a1 in alpha1]
    np.testing.assert_allclose(cb, ref, rtol=1e-9)


def test_check5_sainsot_coefficients(geom):
    """Check 5 and section 2: (L*, M*, P*, Q*) of pinion and gear to 1e-4."""
    assert sainsot_coefficients(geom.h_fi_p, geom.theta_f_p) == pytest.approx(
        (6.9214, 1.1302, 3.7559, 0.4794), abs=1e-4)
    assert sainsot_coefficients(geom.h_fi_g, geom.theta_f_g) == pytest.approx(
        (6.9348, 1.1405, 4.3878, 0.4655), abs=1e-4)
    assert 2 * geom.rf1 * geom.theta_f_p == pytest.approx(6.615e-3, abs=5e-7)  # S_f


def test_compliance_table_at_mid_path(geom):
    """[ref] compliances per unit width at s_mid (section 2), within 1 %."""
    c = slice_compliances(geom, 0.5 * (geom.s_A + geom.s_E))
    ref = {
        "pinion_bending": 5.28e-12, "pinion_shear": 2.61e-11, "pinion_axial": 9.4e-13,
        "pinion_fillet": 7.48e-11, "gear_bending": 5.04e-12, "gear_shear": 2.60e-11,
        "gear_axial": 1.01e-12, "gear_fillet": 8.20e-11, "hertz": 1.68e-11,
    }
    for key, value in ref.items():
        assert float(c[key]) == pytest.approx(value, rel=1e-2), key
    assert float(c["total"]) == pytest.approx(sum(float(c[k]) for k in ref), rel=1e-14)
    assert hertz_compliance(geom.E, geom.nu) == pytest.approx(1.68e-11, rel=1e-2)


def test_quadrature_converges(geom):
    """Gauss-Legendre 48 with the split at alpha_g agrees with adaptive quad to 1e-8."""
    fp = pinion_flank(geom)
    h_q = crack_tip_half_thickness(geom, 0.5)
    e, g_mod = geom.E, geom.G
    for alpha1 in (0.21, 0.30, 0.40, 0.44):
        cb, cs, ca = bending_shear_axial_compliances(alpha1, fp, e, g_mod, h_q, "parallel")
        y_c = involute_y(alpha1, fp.rb, fp.alpha2)
        h_c = involute_h(alpha1, fp.rb, fp.alpha2)

        def thick(a):
            h = involute_h(a, fp.rb, fp.alpha2)
            return h + min(h, h_q)

        def f_b(a, alpha1=alpha1, y_c=y_c, h_c=h_c):
            arm = math.cos(alpha1) * (y_c - involute_y(a, fp.rb, fp.alpha2)) - h_c * math.sin(
                alpha1)
            return 12 * arm**2 / (e * thick(a) ** 3) * involute_dy(a, fp.rb, fp.alpha2)

        def f_s(a, alpha1=alpha1):
            return 1.2 * math.cos(alpha1) ** 2 / (g_mod * thick(a)) * involute_dy(
                a, fp.rb, fp.alpha2)

        def f_a(a, alpha1=alpha1):
            return math.sin(alpha1) ** 2 / (e * thick(a)) * involute_dy(a, fp.rb, fp.alpha2)

        # alpha_g: h(alpha_g) = h_q (the kink of min(h, h_q)).
        from scipy.optimize import brentq
        a_g = brentq(lambda a: involute_h(a, fp.rb, fp.alpha2) - h_q, 0.0, 0.6, xtol=1e-15)
        pts = [a_g] if a_g < alpha1 else None
        for got, f in ((cb, f_b), (cs, f_s), (ca, f_a)):
            ref = integrate.quad(f, fp.alpha1f, alpha1, points=pts, epsabs=0, epsrel=1e-12,
                                 limit=200)[0]
            assert float(got) == pytest.approx(ref, rel=1e-8)


# ------------------------------------------------------------------ k'(s) (check 6, table)

S_TABLE_MM = (16.369, 20.18, 23.99, 27.80, 31.614)
K_HEALTHY = (2.981e9, 3.854e9, 4.201e9, 3.847e9, 2.941e9)
K_CRACK08 = (2.920e9, 3.639e9, 3.654e9, 2.876e9, 1.785e9)
DROP08 = (2.1, 5.6, 13.0, 25.2, 39.3)


def _table_positions(geom):
    s = np.array(S_TABLE_MM) * 1e-3
    s[0], s[-1] = geom.s_A, geom.s_E  # the table's ends are A and E
    return s


def test_kprime_table(geom):
    """[ref] k'(s) healthy and rho = 0.8, and the drop, within 1 % (section 2)."""
    s = _table_positions(geom)
    kh = slice_stiffness(geom, s)
    kc = slice_stiffness(geom, s, 0.8)
    np.testing.assert_allclose(kh, K_HEALTHY, rtol=1e-2)
    np.testing.assert_allclose(kc, K_CRACK08, rtol=1e-2)
    np.testing.assert_allclose(100 * (1 - kc / kh), DROP08, atol=0.1)
    assert stiffness_table(geom).mean == pytest.approx(3.760e9, rel=1e-3)


def test_check6_kprime_positive_unimodal(geom):
    s = np.linspace(geom.s_A, geom.s_E, 2001)
    for depth in (0.0, 0.4, 0.8, 1.0):
        k = slice_stiffness(geom, s, depth)
        assert np.all(k > 0)
        i = int(np.argmax(k))
        d = np.diff(k)
        assert np.all(d[:i] > 0) and np.all(d[i:] < 0), depth
    k = slice_stiffness(geom, s)
    i = int(np.argmax(k))
    assert k[i] == pytest.approx(4.20e9, rel=5e-3)
    s_mid = 0.5 * (geom.s_A + geom.s_E)
    assert abs(s[i] - s_mid) < 0.1 * geom.g_alpha


def test_crack_changes_only_pinion_bending_shear_axial(geom):
    s = np.linspace(geom.s_A, geom.s_E, 11)
    h = slice_compliances(geom, s)
    c = slice_compliances(geom, s, 0.6)
    for key in ("hertz", "pinion_fillet", "gear_bending", "gear_shear", "gear_axial",
                "gear_fillet"):
        np.testing.assert_array_equal(c[key], h[key])
    for key in ("pinion_bending", "pinion_shear", "pinion_axial"):
        assert np.all(c[key] > h[key])


def test_slice_stiffness_is_vectorised(geom):
    s = np.linspace(geom.s_A, geom.s_E, 12).reshape(3, 4)
    k = slice_stiffness(geom, s, 0.3)
    assert k.shape == (3, 4)
    assert k[1, 2] == pytest.approx(float(slice_stiffness(geom, s[1, 2], 0.3)), rel=1e-14)


# ------------------------------------------------------------- healthy K_m (checks 7 and 8)


def test_check8_healthy_mesh_stiffness(rig, geom, theta, k_healthy):
    k = k_healthy
    # Periodic with the mesh period to 1e-9.
    k_shift = mesh_stiffness(rig, theta + geom.w)
    assert np.max(np.abs(k_shift / k - 1)) < 1e-9
    # mean K_m = b eps_alpha mean(k') to 1e-6 (fine theta grid).
    fine = np.linspace(0.0, geom.w, 200001)[:-1]
    mean_fine = float(np.mean(mesh_stiffness(rig, fine)))
    assert mean_fine == pytest.approx(geom.b * geom.eps_alpha * stiffness_table(geom).mean,
                                      rel=1e-6)
    ripple = (k.max() - k.min()) / k.mean()
    assert 1.20e8 <= k.mean() <= 1.31e8
    assert 0.25 <= ripple <= 0.37


def test_healthy_mesh_stiffness_ref_values(rig, geom, theta, k_healthy):
    """[ref] section 3: mean, extremes and their phase, values at 0..8 deg, tooth peak."""
    k = k_healthy
    assert k.mean() == pytest.approx(1.2556e8, rel=1e-3)
    assert k.min() == pytest.approx(1.0766e8, rel=2e-3)
    assert k.max() == pytest.approx(1.4691e8, rel=2e-3)
    assert math.degrees(theta[np.argmin(k)] % geom.w) == pytest.approx(0.82, abs=0.03)
    assert math.degrees(theta[np.argmax(k)] % geom.w) == pytest.approx(4.90, abs=0.03)
    got = mesh_stiffness(rig, np.radians([0.0, 2.0, 4.0, 6.0, 8.0]))
    np.testing.assert_allclose(got, [1.0810e8, 1.1132e8, 1.3986e8, 1.3929e8, 1.1071e8],
                               rtol=2e-3)
    assert tooth_mesh_stiffness(rig, theta, 1).max() == pytest.approx(8.30e7, rel=2e-3)


def test_mesh_stiffness_is_sum_of_tooth_stiffnesses(rig, geom, theta, k_healthy):
    total = sum(tooth_mesh_stiffness(rig, theta, k) for k in range(1, geom.N1 + 1))
    np.testing.assert_allclose(total, k_healthy, rtol=1e-12)
    # A tooth carries load exactly on its contact zone Z_k (section 1).
    kt = tooth_mesh_stiffness(rig, theta, 15)
    lo, hi = contact_zone(geom, 15)
    assert np.all(kt[(theta < lo) | (theta > hi)] == 0.0)
    inside = (theta > lo + 1e-9) & (theta < hi - 1e-9)
    assert np.all(kt[inside] > 0.0)


def test_check7_slices_agree_with_exact(rig, theta, k_healthy):
    ks = mesh_stiffness(rig, theta, method="slices", n_slices=200)
    err200 = np.max(np.abs(ks / k_healthy - 1))
    assert err200 < 5e-3
    err800 = np.max(np.abs(mesh_stiffness(rig, theta, method="slices", n_slices=800)
                           / k_healthy - 1))
    assert err800 < 0.5 * err200  # discrete slices converge to the exact integral
    crack = CrackSpec(15, 0.8)
    kc = mesh_stiffness(rig, theta, crack)
    kcs = mesh_stiffness(rig, theta, crack, method="slices", n_slices=200)
    assert np.max(np.abs(kcs / kc - 1)) < 5e-3


def test_kinematic_helper_shapes(rig):
    assert isinstance(mesh_stiffness(rig, 0.1), float)
    assert mesh_stiffness(rig, np.zeros((2, 3))).shape == (2, 3)
    with pytest.raises(ValueError):
        mesh_stiffness(rig, 0.1, method="fem")
    with pytest.raises(ValueError):
        mesh_stiffness(rig, 0.1, CrackSpec(45, 0.5))
    with pytest.raises(TypeError):
        mesh_stiffness("table1.yaml", 0.1)


# --------------------------------------------------------------- cracked K_m (checks 9, 10)

REF_DROPS = {0.2: 1.26, 0.4: 4.13, 0.6: 8.47, 0.8: 14.34, 1.0: 21.93}


def test_check9_crack_acts_only_inside_its_zone(rig, geom, theta, k_healthy):
    kc = mesh_stiffness(rig, theta, CrackSpec(15, 0.8))
    lo, hi = contact_zone(geom, 15)
    tol = 1e-3 * DEG
    outside = (theta < lo - tol) | (theta > hi + tol)
    np.testing.assert_array_equal(kc[outside], k_healthy[outside])
    # One revolution later (or earlier) the same tooth is cracked again.
    for turns in (-1, 1, 3):
        np.testing.assert_allclose(
            mesh_stiffness(rig, theta + turns * 2 * math.pi, CrackSpec(15, 0.8)), kc, rtol=1e-9)
    changed = theta[kc != k_healthy]
    assert changed.min() >= lo - tol and changed.max() <= hi + tol
    assert changed.min() < lo + 0.1 * DEG and changed.max() > hi - 0.1 * DEG
    # Largest drop where the leading end reaches the pinion tip: (k_c - 1) w + eps_alpha w.
    fine = np.linspace(lo, hi, 200001)
    drop = 1 - mesh_stiffness(rig, fine, CrackSpec(15, 0.8)) / mesh_stiffness(rig, fine)
    at = fine[np.argmax(drop)]
    assert math.degrees(at) == pytest.approx(128.21, abs=0.05)
    assert at == pytest.approx(14 * geom.w + geom.eps_alpha * geom.w, abs=1e-5)


def test_check10_monotone_in_depth_and_drop_at_08(rig, theta, k_healthy):
    prev = k_healthy
    for depth in np.linspace(0.05, 1.0, 20):
        k = mesh_stiffness(rig, theta, CrackSpec(15, float(depth)))
        assert np.all(k <= prev * (1 + 1e-14))
        prev = k
    drop = 100 * np.max(1 - mesh_stiffness(rig, theta, CrackSpec(15, 0.8)) / k_healthy)
    assert drop == pytest.approx(14.3, abs=1.5)


def test_largest_drops_ref(rig, theta, k_healthy):
    """[ref] largest K_m drops for rho = 0.2 .. 1.0, within 1 %; mean drop 0.36 %."""
    for depth, ref in REF_DROPS.items():
        kc = mesh_stiffness(rig, theta, CrackSpec(15, depth))
        assert 100 * np.max(1 - kc / k_healthy) == pytest.approx(ref, rel=1e-2), depth
    kc = mesh_stiffness(rig, theta, CrackSpec(15, 0.8))
    assert 100 * (1 - kc.mean() / k_healthy.mean()) == pytest.approx(0.36, abs=0.01)


def test_cracked_tooth_own_stiffness(rig, theta):
    """[ref] rho = 0.8: the tooth's own stiffness drops by up to 39.2 %, 15.6 % on average.

    The supremum of the drop is the k'(s_E) drop, 39.31 %, reached when only a sliver of the
    face near the tip is loaded; the [ref] 39.2 % is within 0.3 % of it.
    """
    kh = tooth_mesh_stiffness(rig, theta, 15)
    kc = tooth_mesh_stiffness(rig, theta, 15, CrackSpec(15, 0.8))
    on = kh > 0
    assert 100 * np.max(1 - kc[on] / kh[on]) == pytest.approx(39.2, rel=1e-2)
    assert 100 * (1 - kc[on].mean() / kh[on].mean()) == pytest.approx(15.6, rel=1e-2)


def test_crack_on_another_tooth_moves_with_it(rig, geom, theta, k_healthy):
    kc3 = mesh_stiffness(rig, theta, CrackSpec(3, 0.6))
    kc15 = mesh_stiffness(rig, theta, CrackSpec(15, 0.6))
    shift = 12 * geom.w
    np.testing.assert_allclose(mesh_stiffness(rig, theta + shift, CrackSpec(15, 0.6)),
                               kc3, rtol=1e-9)
    assert np.argmin(kc3 / k_healthy) != np.argmin(kc15 / k_healthy)


def test_non_uniform_depth(rig, theta, k_healthy):
    k08 = mesh_stiffness(rig, theta, CrackSpec(15, 0.8))
    np.testing.assert_allclose(mesh_stiffness(rig, theta, CrackSpec(15, (0.8,) * 4)), k08,
                               rtol=1e-12)
    k_lead = mesh_stiffness(rig, theta, CrackSpec(15, (0.8, 0.0)))
    k_trail = mesh_stiffness(rig, theta, CrackSpec(15, (0.0, 0.8)))
    # Segments add: K(rho, 0) + K(0, rho) = K(rho, rho) + K(0, 0).
    np.testing.assert_allclose(k_lead + k_trail, k08 + k_healthy, rtol=1e-12)
    assert np.all(k_lead >= k08 * (1 - 1e-14)) and np.all(k_lead <= k_healthy * (1 + 1e-14))
    assert np.any(k_lead < k_healthy) and np.any(k_trail < k_healthy)
    # The leading half meets the tip first: its largest drop comes earlier.
    assert np.argmax(1 - k_lead / k_healthy) < np.argmax(1 - k_trail / k_healthy)
    # Discrete slices with a depth profile agree with the exact segment integration.
    crack = CrackSpec(15, (0.2, 0.5, 0.9, 0.4))
    ke = mesh_stiffness(rig, theta, crack)
    ks = mesh_stiffness(rig, theta, crack, method="slices", n_slices=400)
    assert np.max(np.abs(ks / ke - 1)) < 5e-3


def test_to_tip_limit_line_removes_less(rig, theta, k_healthy):
    rig_tip = rig.with_values({"model.limit_line": "to_tip"})
    kp = mesh_stiffness(rig, theta, CrackSpec(15, 0.8))
    kt = mesh_stiffness(rig_tip, theta, CrackSpec(15, 0.8))
    assert np.all(kt >= kp * (1 - 1e-14)) and np.all(kt <= k_healthy * (1 + 1e-14))
    assert np.max(1 - kt / k_healthy) < np.max(1 - kp / k_healthy)
    assert np.max(1 - kt / k_healthy) > 0.01


def test_spur_pair_reduces_to_slice_stiffness():
    rig = load_rig().with_values({"tooth.helix_angle_deg": 0.0})
    g = Geometry.from_rig(rig)
    assert g.eps_beta == 0.0 and g.beta_b == 0.0
    th = np.linspace(0.0, g.w, 101)[:-1] + 1e-6
    s1 = g.s_A + g.rb1 * th  # tooth 1
    s2 = s1 + g.p_bt  # tooth 44, one base pitch ahead
    expected = g.b * (stiffness_table(g).kprime_at(s1) + stiffness_table(g).kprime_at(s2))
    np.testing.assert_allclose(mesh_stiffness(rig, th), expected, rtol=1e-12)
    np.testing.assert_allclose(expected, g.b * (slice_stiffness(g, s1) + np.where(
        s2 <= g.s_E, slice_stiffness(g, np.minimum(s2, g.s_E)), 0.0)), rtol=1e-4)


def test_table_cache(rig, geom):
    t1 = stiffness_table(rig, 0.3)
    assert stiffness_table(geom, 0.3) is t1
    assert stiffness_table(rig, 0.3, n_grid=401) is not t1
    other = stiffness_table(rig.with_values({"material.youngs_modulus": 206e9}), 0.3)
    assert other.mean == pytest.approx(t1.mean * 206e9 / 68.9e9, rel=1e-12)
    # The grid size barely matters (model.md: 301 to 401 points).
    k301 = mesh_stiffness(rig, np.linspace(0, 1, 999))
    k401 = mesh_stiffness(rig, np.linspace(0, 1, 999), n_grid=401)
    assert np.max(np.abs(k401 / k301 - 1)) < 1e-6


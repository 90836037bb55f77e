"""Tests of the moving-average localiser (paper eqs. 21-23, model.md section 6).

Covers the sanity checks 3, 4, 13 and 14 of model.md section 8.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gear_te_monitor.localiser import (
    MAD_TO_SIGMA,
    correct_zone,
    find_crack_zone,
    identify_tooth,
    localise,
    mesh_window,
    moving_average,
)

N1 = 44
EPS_GAMMA = 2.21889  # total contact ratio, model.md section 1
W = 2.0 * math.pi / N1
M = 3600
D = 2.0 * math.pi / M  # sample spacing of the paper's 0.1 degree grid
THETA = np.arange(M) * D


def contact_zones(theta_off: float = 0.0) -> np.ndarray:
    """Tooth contact zones of section 1: start (k-1) w + theta_off, span eps_gamma w."""
    starts = np.arange(N1) * W + theta_off
    return np.column_stack((starts, starts + EPS_GAMMA * W))


def deg(x: float) -> float:
    return math.degrees(x)


# --------------------------------------------------------------------------- moving average


def test_mesh_window_is_one_mesh_period() -> None:
    assert mesh_window(N1) == pytest.approx(math.radians(360.0 / 44.0), rel=1e-15)
    assert deg(mesh_window(N1)) / 2 == pytest.approx(4.0909, abs=5e-5)  # check 1
    with pytest.raises(ValueError):
        mesh_window(0)


def test_pure_mesh_harmonics_give_constant_moving_average() -> None:
    """Check 14: H(k) = sinc(k/N1) vanishes at every mesh order, so m is the mean."""
    rng = np.random.default_rng(1)
    x = 0.7 + sum(
        rng.uniform(0.1, 1.0) * np.cos(N1 * k * THETA + rng.uniform(0, 2 * np.pi))
        for k in range(1, 41)
    )
    m = moving_average(x, N1)
    assert np.max(np.abs(m - np.mean(x))) < 1e-12


def test_mesh_sine_gives_constant_moving_average() -> None:
    m = moving_average(np.sin(N1 * THETA + 0.4), N1)
    assert np.max(np.abs(m)) < 1e-12


def test_rectified_mesh_sine_constant_on_commensurate_grid() -> None:
    """A rectified mesh sine has a constant moving average on a grid with N1 | M.

    |sin(N1 theta)| has only mesh harmonics; with M a multiple of N1 their aliases are mesh
    orders too, so the moving average equals the sample mean to rounding.
    """
    n = N1 * 82
    theta = np.arange(n) * 2 * np.pi / n
    x = np.abs(np.sin(N1 * theta + 0.1))
    m = moving_average(x, N1)
    assert np.max(np.abs(m - np.mean(x))) < 1e-12


@pytest.mark.parametrize("order", [1, 7, 100, 1799])
def test_shaft_order_sine_is_scaled_by_boxcar_transfer(order: int) -> None:
    """The centred boxcar of sin(k theta) is sin(k theta) sin(k w/2)/(k w/2) exactly."""
    x = np.sin(order * THETA + 0.3)
    gain = math.sin(order * W / 2) / (order * W / 2)
    assert np.max(np.abs(moving_average(x, N1) - gain * x)) < 1e-12


def test_moving_average_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        moving_average(np.zeros((3, 3)), N1)
    with pytest.raises(ValueError):
        moving_average(np.array([1.0, np.nan, 2.0]), N1)


# --------------------------------------------------------------------------- zone rule


def bump(first: int, count: int, n: int = M) -> np.ndarray:
    """Unit rectangle on samples first .. first+count-1 (circular)."""
    x = np.zeros(n)
    x[np.arange(first, first + count) % n] = 1.0
    return x


@pytest.mark.parametrize("thresh_rel", [0.05, 0.2])
def test_rectangular_bump_edges_after_correction(thresh_rel: float) -> None:
    """A rectangular bump's corrected zone edges sit f w inside the bump edges.

    A unit bump on samples 600..999 has the integral of [59.95, 99.95] degrees. Its moving
    average is a trapezoid with ramps of slope 1/w from edge -/+ w/2 to edge +/- w/2, so the
    threshold tau = f P (baseline 0) is crossed f w inside the outer ramp ends, and after the
    +-w/2 correction the edges are a + f w and b - f w. The crossing is quantised to the grid
    (one sample spacing) and the ringing of the band-limited interpolant is far smaller.
    """
    a, b = 599.5 * D, 999.5 * D
    m = moving_average(bump(600, 400), N1)
    z = find_crack_zone(m, THETA, N1, thresh_rel=thresh_rel)
    assert z.detected and not z.narrow
    assert z.baseline == pytest.approx(0.0, abs=1e-6)
    assert z.peak == pytest.approx(1.0, abs=2e-3)
    assert abs(z.start - (a + thresh_rel * W)) <= D
    assert abs(z.end - (b - thresh_rel * W)) <= D
    assert abs(z.alpha1 - (a - W / 2 + thresh_rel * W)) <= D
    assert z.start == pytest.approx(z.alpha1 + W / 2, abs=1e-15)
    assert z.end == pytest.approx(z.alpha2 - W / 2, abs=1e-15)


def test_bump_across_zero_wraps() -> None:
    """A bump on samples 3400..3799 (mod 3600) spans 339.95 to 379.95 degrees."""
    a, b = 3399.5 * D, 3799.5 * D
    m = moving_average(bump(3400, 400), N1)
    z = find_crack_zone(m, THETA, N1)
    assert z.detected
    assert 0.0 <= z.start < 2 * math.pi
    assert z.end > 2 * math.pi
    assert abs(z.start - (a + 0.05 * W)) <= D
    assert abs(z.end - (b - 0.05 * W)) <= D


def test_grid_start_offset_is_respected() -> None:
    """Samples at (i + 1/2) 0.1 degrees shift every edge by half a sample."""
    m = moving_average(bump(600, 400), N1)
    z0 = find_crack_zone(m, THETA, N1)
    z1 = find_crack_zone(m, THETA + D / 2, N1)
    assert z1.start - z0.start == pytest.approx(D / 2, abs=1e-12)
    assert z1.end - z0.end == pytest.approx(D / 2, abs=1e-12)


def plateau_signal(n: int = M) -> np.ndarray:
    return np.ones(n)


@pytest.mark.parametrize(("gap", "merged"), [(15, True), (20, True), (21, False), (30, False)])
def test_runs_closer_than_quarter_window_are_merged(gap: int, merged: bool) -> None:
    """w/4 is 20.45 samples on the 0.1 degree grid: gaps of <= 20 samples are bridged."""
    m = plateau_signal()
    m[1000:1100] = 2.1  # holds the peak
    m[1100 + gap : 1200 + gap] = 2.0
    z = find_crack_zone(m, THETA, N1)
    assert z.detected
    assert z.alpha1 == pytest.approx(1000 * D, abs=1e-12)
    last = 1199 + gap if merged else 1099
    assert z.alpha2 == pytest.approx(last * D, abs=1e-12)


def test_merge_also_extends_backwards() -> None:
    m = plateau_signal()
    m[1000:1100] = 2.0
    m[1110:1200] = 2.1  # holds the peak; gap of 10 samples before it
    z = find_crack_zone(m, THETA, N1)
    assert z.alpha1 == pytest.approx(1000 * D, abs=1e-12)
    assert z.alpha2 == pytest.approx(1199 * D, abs=1e-12)


def test_narrow_zone_collapses_to_midpoint() -> None:
    """A run of 50 samples is narrower than w (81.8 samples): alpha2 - w/2 < alpha1 + w/2."""
    m = plateau_signal()
    m[1000:1050] = 3.0
    z = find_crack_zone(m, THETA, N1)
    assert z.detected and z.narrow
    mid = 0.5 * (1000 + 1049) * D
    assert z.start == pytest.approx(mid, abs=1e-12)
    assert z.end == pytest.approx(mid, abs=1e-12)


def spread_signal(delta: float, peak: float, n: int = 400) -> np.ndarray:
    """Moving average with a known baseline and spread.

    200 samples at 10 - delta, 199 at 10 + delta, one at 10 + peak: mu0 = 10 exactly and
    median|m - mu0| = delta, so sigma0 = 1.4826 delta.
    """
    m = np.full(n, 10.0 - delta)
    m[1::2] = 10.0 + delta
    m[101] = 10.0 + peak
    return m


def test_detection_threshold_six_sigma() -> None:
    theta = np.arange(400) * 2 * np.pi / 400
    limit = 6 * MAD_TO_SIGMA * 0.01  # 0.088956 > 0.002 mu0 = 0.02
    hit = find_crack_zone(spread_signal(0.01, limit * 1.001), theta, N1)
    miss = find_crack_zone(spread_signal(0.01, limit * 0.999), theta, N1)
    assert hit.baseline == 10.0 and miss.baseline == 10.0
    assert hit.spread == pytest.approx(MAD_TO_SIGMA * 0.01, rel=1e-12)
    assert hit.detected and not miss.detected
    assert math.isnan(miss.start) and math.isnan(miss.alpha1)


def test_detection_threshold_relative_to_baseline() -> None:
    """With sigma0 = 0 the 0.002 mu0 floor (0.02 for mu0 = 10) decides."""
    theta = np.arange(400) * 2 * np.pi / 400
    assert find_crack_zone(spread_signal(0.0, 0.0201), theta, N1).detected
    assert not find_crack_zone(spread_signal(0.0, 0.0199), theta, N1).detected
    assert not find_crack_zone(np.zeros(400), theta, N1).detected


def test_threshold_uses_three_sigma_when_larger_than_five_percent() -> None:
    theta = np.arange(400) * 2 * np.pi / 400
    z = find_crack_zone(spread_signal(0.01, 0.2), theta, N1)
    assert z.threshold == pytest.approx(10.0 + 3 * MAD_TO_SIGMA * 0.01, rel=1e-14)
    z = find_crack_zone(spread_signal(0.01, 2.0), theta, N1)
    assert z.threshold == pytest.approx(10.0 + 0.05 * 2.0, rel=1e-14)


def test_find_crack_zone_rejects_nonuniform_grid() -> None:
    theta = THETA.copy()
    theta[5] += 0.3 * D
    with pytest.raises(ValueError):
        find_crack_zone(np.ones(M), theta, N1)
    with pytest.raises(ValueError):
        find_crack_zone(np.ones(M), THETA[:-1], N1)


# --------------------------------------------------------------------------- tooth id


def test_correction_arithmetic_check_3() -> None:
    a1c, a2c, narrow = correct_zone(math.radians(110.70), math.radians(135.45), N1)
    assert not narrow
    assert deg(a1c) == pytest.approx(114.79, abs=5e-3)
    assert deg(a2c) == pytest.approx(131.36, abs=5e-3)


def test_paper_zone_maps_to_tooth_15_check_4() -> None:
    a1c, a2c, _ = correct_zone(math.radians(110.70), math.radians(135.45), N1)
    match = identify_tooth((a1c, a2c), contact_zones())
    assert match.tooth == 15
    assert match.score == pytest.approx(1.0, abs=1e-12)
    assert match.runner_up == 14
    # Published values are rounded to three decimals.
    assert match.runner_up_score == pytest.approx(0.587, abs=5e-4)
    assert match.scores[15] == pytest.approx(0.521, abs=5e-4)  # tooth 16
    # Z13 = [98.18, 116.34] and Z17 = [130.91, 149.06] just reach into C.
    zones, width = contact_zones(), a2c - a1c
    assert match.scores[12] == pytest.approx((zones[12, 1] - a1c) / width, abs=1e-12)
    assert match.scores[16] == pytest.approx((a2c - zones[16, 0]) / width, abs=1e-12)
    assert np.all(match.scores[:12] == 0.0) and np.all(match.scores[17:] == 0.0)


def test_section_1_tooth_15_contact_zone() -> None:
    """Check 2 on the test's own contact zones: Z15 = [114.545, 132.700] degrees."""
    z15 = contact_zones()[14]
    assert deg(z15[0]) == pytest.approx(114.545, abs=5e-4)
    assert deg(z15[1]) == pytest.approx(132.700, abs=5e-4)


def test_zone_across_zero_maps_to_tooth_44() -> None:
    """A zone through 0 degrees is scored on the circle.

    C = [356, 364] degrees. Z44 = [351.82, 369.97] holds it; Z43 = [343.64, 361.80] covers
    361.80 - 356; Z1 = [0, 18.15] covers 364 - 360.
    """
    zones = contact_zones()
    c0, c1 = math.radians(356.0), math.radians(364.0)
    match = identify_tooth((c0, c1), zones)
    assert match.tooth == 44 and match.score == pytest.approx(1.0, abs=1e-12)
    assert match.runner_up == 43
    assert match.runner_up_score == pytest.approx((zones[42, 1] - c0) / (c1 - c0), abs=1e-12)
    assert match.scores[0] == pytest.approx(4.0 / 8.0, abs=1e-12)
    # The same zone given with its start below zero is the same circular interval.
    shifted = identify_tooth((c0 - 2 * math.pi, c1 - 2 * math.pi), zones)
    np.testing.assert_allclose(shifted.scores, match.scores, atol=1e-12)


def test_point_zone_tie_broken_by_centre_distance() -> None:
    """A point zone in two contact zones: the closer centre wins.

    120 degrees lies in Z14 (centre 115.44) and Z15 (centre 123.62): both score 1.
    """
    p = math.radians(120.0)
    match = identify_tooth((p, p), contact_zones())
    assert (match.tooth, match.score) == (15, 1.0)
    assert (match.runner_up, match.runner_up_score) == (14, 1.0)
    assert np.count_nonzero(match.scores) == 2


@pytest.mark.parametrize(("start2_deg", "winner"), [(0.1, 2), (0.19, 2), (0.21, 1), (0.3, 1)])
def test_near_tie_within_tolerance_uses_centre_distance(start2_deg: float, winner: int) -> None:
    """Scores within 0.02 are a tie broken by the centre distance.

    C = [0, 10] degrees; Z1 = [-20, 10] covers all of it, Z2 = [s, 12] covers 1 - s/10.
    Within 0.02 of the best (s < 0.2) the nearer centre (Z2, 6 vs -5) wins; beyond it the
    higher score does.
    """
    zones = np.radians([[-20.0, 10.0], [start2_deg, 12.0]])
    match = identify_tooth((0.0, math.radians(10.0)), zones)
    assert match.scores[1] == pytest.approx(1.0 - start2_deg / 10.0, abs=1e-12)
    assert match.tooth == winner
    assert match.runner_up == 3 - winner


def test_identify_tooth_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        identify_tooth((1.0, 0.5), contact_zones())
    with pytest.raises(ValueError):
        identify_tooth((0.1, 0.2), np.zeros((44, 3)))


# --------------------------------------------------------------------------- localise


def test_healthy_periodic_signal_reports_no_zone() -> None:
    """Check 13 on a synthetic healthy TSA: mesh harmonics plus 1 % white noise."""
    for seed in range(5):
        rng = np.random.default_rng(seed)
        x = np.sin(N1 * THETA) + 0.3 * np.sin(2 * N1 * THETA + 1.0) + 0.01 * rng.standard_normal(M)
        res = localise(x, N1, contact_zones())
        assert not res.detected
        assert res.peak < 6 * res.spread
        assert res.tooth_id == 0 and np.all(np.isnan(res.zone))


def test_localised_burst_in_tooth_15_window() -> None:
    """A mesh sine amplified by 50 % over [118, 128] degrees gives tooth 15.

    The detected zone lies within Z15 +- w/2 (check 13) and the corrected zone within Z15.
    """
    zones = contact_zones()
    env = 1.0 + 0.5 * ((THETA >= math.radians(118.0)) & (THETA < math.radians(128.0)))
    x = np.sin(N1 * THETA + 0.2) * env
    res = localise(x, N1, zones)
    assert res.detected and not res.narrow
    assert res.tooth_id == 15
    assert res.score == pytest.approx(1.0, abs=1e-12)
    assert zones[14, 0] - W / 2 <= res.alpha1 < res.alpha2 <= zones[14, 1] + W / 2
    assert zones[14, 0] <= res.zone[0] < res.zone[1] <= zones[14, 1]
    assert res.zone_start_deg == pytest.approx(deg(res.zone[0]))
    np.testing.assert_allclose(res.moving_average, moving_average(np.abs(x), N1), atol=0)


def test_localise_checks_contact_zone_count() -> None:
    with pytest.raises(ValueError):
        localise(np.ones(M), N1, contact_zones()[:40])


def test_paper_zone_with_gear_sim_contact_zones() -> None:
    """Checks 3-4 through gear_sim's contact zones of the default (Table 1) rig."""
    from gear_rig.geometry import Geometry
    from gear_rig.geometry import contact_zones as sim_contact_zones
    from gear_rig.rig import load_rig

    zones = sim_contact_zones(Geometry.from_rig(load_rig()))
    assert zones.shape == (N1, 2)
    np.testing.assert_allclose(zones, contact_zones(), atol=math.radians(1e-4))
    a1c, a2c, _ = correct_zone(math.radians(110.70), math.radians(135.45), N1)
    match = identify_tooth((a1c, a2c), zones)
    assert (match.tooth, match.runner_up) == (15, 14)
    assert match.runner_up_score == pytest.approx(0.587, abs=5e-4)

"""Tests of gear_te_monitor.te_core: eq. 20 and the alignment, on synthetic edge times.

Through the public face (gear_te_monitor.te) on the synthetic rig of te_synth, plus the pure
core on hand-made arrays.
"""

from __future__ import annotations

import math
from pathlib import Path
import sys

import numpy as np
import pytest

from gear_te_monitor import te as TE
from gear_te_monitor.te_common import BAD, GAP, NO_GEAR, OK
from gear_te_monitor.te_core import te_core
from gear_te_monitor.te_gear import GearKnots

sys.path.insert(0, str(Path(__file__).parent))
from te_synth import (  # noqa: E402
    DTH,
    EPS,
    OMEGA,
    R_G,
    R_P,
    RHO,
    W_MESH,
    L,
    alignment_bound,
    arrival_order,
    as_arrays,
    batches,
    make_synth,
    mk,
    rounding_bound,
    run_stream,
)

# --- the physics: eq. 20 and the alignment ---------------------------------------------------


def test_constant_speed_rigid_transmission_gives_zero_to_machine_precision() -> None:
    hp, hg = DTH / OMEGA, DTH / (RHO * OMEGA)
    n_p = 8 * L
    n_g = int(n_p * RHO) + 400
    k0 = 5 * L + 17  # start between index pulses: revolution 5 is partial
    pb = [
        mk(k0 + s, s * hp, np.full(min(L, n_p - s), hp))
        for s in range(0, n_p, L)
    ]
    g0 = 987
    gb = [
        mk(g0 + s, -2e-3 + s * hg, np.full(min(L, n_g - s), hg))
        for s in range(0, n_g, L)
    ]
    revs, c = run_stream(arrival_order(pb, gb))
    nums, te = as_arrays(revs)
    np.testing.assert_array_equal(nums, np.arange(6, 13))
    assert c.revolutions_partial == 1
    assert c.revolutions_emitted == 7
    # R_p dth/hp and R_g dth/hg are the same number to 1-2 ulp: |TE| <= 4 eps R_p omega.
    assert np.max(np.abs(te)) <= 4 * EPS * R_P * OMEGA
    for r in revs:
        assert r.mean_speed_rad_s == pytest.approx(OMEGA, rel=1e-12)
        # index pulse of revolution r is edge r*L, n = r*L - k0 intervals after the first
        # edge; a sequential cumsum of n terms is exact to n/2 ulp of the result.
        n = r.revolution * L - k0
        assert abs(r.start_time_s - n * hp) <= n * math.ulp(n * hp)


@pytest.mark.parametrize("ramp", [False, True])
def test_recovers_analytic_te_of_angle_modulation(ramp: bool) -> None:
    s = make_synth(gear_mod=2.5e-5, pinion_mod=4e-6, ramp=ramp)
    res = TE.te_speed_revolutions(batches(s.kp, s.tp), batches(s.kg, s.tg), R_P, R_G)
    np.testing.assert_array_equal(res.revolution, np.arange(1, 10))
    tm = s.pinion_midpoints()
    # sample i of revolution r is pinion interval k = r*L + i (angle (i + 1/2) * DTH)
    k = (res.revolution[:, None] * L + np.arange(L)[None, :]) - s.kp[0]
    expected = s.te_at(tm[k])
    err = np.max(np.abs(res.te_speed - expected))
    bound = alignment_bound(s)
    amplitude = R_G * 2.5e-5 * W_MESH
    assert bound < 0.01 * amplitude  # the bound is tight enough to mean something
    assert err <= bound
    # The test discriminates a half-interval timing error, or a one-sample angle shift.
    h_p = np.diff(s.tp)
    assert np.max(np.abs(res.te_speed - s.te_at(tm[k] + 0.5 * h_p[k]))) > 10 * bound
    assert np.max(np.abs(res.te_speed - expected[:, np.r_[1:L, 0]])) > 10 * bound


def test_speed_ramp_rigid_transmission_gives_no_false_signal() -> None:
    s = make_synth(ramp=True)
    res = TE.te_speed_revolutions(batches(s.kp, s.tp), batches(s.kg, s.tg), R_P, R_G)
    assert res.te_speed.shape == (9, L)  # angle domain: L samples whatever the speed
    # Linear speed: interval means are midpoint values and linear interpolation is exact,
    # so only rounding remains.
    assert np.max(np.abs(res.te_speed)) <= rounding_bound(s)
    # Mean speeds follow the ramp: 2*pi over the synthetic revolution duration.
    t_idx = s.tp[res.revolution * L - s.kp[0]]
    t_end = s.tp[(res.revolution + 1) * L - s.kp[0]]
    np.testing.assert_allclose(res.mean_speed_rad_s, 2 * math.pi / (t_end - t_idx), rtol=1e-12)
    assert np.all(np.diff(res.mean_speed_rad_s) > 0)
    assert 0.95 * OMEGA < res.mean_speed_rad_s[0] < res.mean_speed_rad_s[-1] < 1.05 * OMEGA
    np.testing.assert_allclose(res.start_time_s, t_idx, rtol=0, atol=1e-15)


def test_sample_angles() -> None:
    a = TE.sample_angles(L)
    assert a[0] == pytest.approx(0.5 * DTH) and a[-1] == pytest.approx(2 * math.pi - 0.5 * DTH)


# --- the pure core on hand-made arrays --------------------------------------------------------


def test_core_is_a_pure_function_of_its_arrays() -> None:
    # Gear speed linear in time (knots at integer seconds): the interpolation is exact.
    tau = np.arange(10.0)
    knots = GearKnots.build(tau, 2.0 + 0.5 * tau, np.ones(10, bool), np.zeros(10, np.int64))
    t0 = np.array([-0.5, 1.0, 3.0, 4.5, 9.5])
    dt = np.full(5, 0.5)
    pcode = np.array([OK, OK, GAP, BAD, OK], dtype=np.int8)
    inputs = (t0.copy(), dt.copy(), pcode.copy(), knots.code.copy())
    te, code = te_core(t0, dt, pcode, knots, v_scale=1.0, gear_radius=2.0)
    tm = t0 + 0.5 * dt
    # before the first / after the last knot: no gear; a missing pinion code wins
    np.testing.assert_array_equal(code, [NO_GEAR, OK, GAP, BAD, NO_GEAR])
    assert te[1] == 1.0 / 0.5 - 2.0 * (2.0 + 0.5 * tm[1])
    assert np.isnan(te[[0, 2, 3, 4]]).all()
    for before, after in zip(inputs, (t0, dt, pcode, knots.code), strict=True):
        np.testing.assert_array_equal(before, after)  # nothing written into the inputs
    # Without gear knots every sample is NaN: NO_GEAR, or its own pinion code.
    te0, code0 = te_core(t0, dt, pcode, GearKnots.empty(), 1.0, 2.0)
    assert np.isnan(te0).all()
    np.testing.assert_array_equal(code0, [NO_GEAR, NO_GEAR, GAP, BAD, NO_GEAR])

"""Tests of gear_te_monitor.te on synthetic encoder edge times with known TE speed.

Edge times are generated inline: edge k of an encoder is the time t_k at which its shaft
angle phi(t) reaches k * 2*pi/lines (Newton iterations on an analytic phi). Tolerances are
derived in each test from the alignment error bound of the module (interval mean: h^2/24,
linear interpolation: h^2/8, times max|d^3 phi/dt^3|) or from float64 rounding.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
import heapq
import math

import numpy as np
import pytest

from gear_msgs_py.batch import EncoderBatch
from gear_te_monitor import te as TE
from gear_te_monitor import tsa as TSA

L = 3600
N1, N2 = 44, 59
RHO = N1 / N2
R_P = 63.9396e-3
R_G = R_P * N2 / N1  # exact base-radius ratio: rigid transmission gives R_p w_p = R_g w_g
OMEGA = 1000.0 * 2.0 * math.pi / 60.0
DTH = 2.0 * math.pi / L
EPS = np.finfo(float).eps
W_MESH = N1 * OMEGA

Phi = Callable[[np.ndarray], np.ndarray]


def edge_times(phi: Phi, dphi: Phi, k: np.ndarray, speed: float) -> np.ndarray:
    """Times t_k with phi(t_k) = k * DTH (Newton from the constant-speed guess)."""
    t = k * DTH / speed
    for _ in range(8):
        t = t - (phi(t) - k * DTH) / dphi(t)
    return t


@dataclass
class Synth:
    """Synthetic rig: edge indices and times of both encoders and the analytic speeds."""

    kp: np.ndarray
    tp: np.ndarray
    kg: np.ndarray
    tg: np.ndarray
    dphi_p: Phi
    dphi_g: Phi
    d3_g: float  # max |d^3 phi_g / dt^3| [rad/s^3]
    d3_p: float
    d2_g: float  # max |d^2 phi_g / dt^2| [rad/s^2]

    def te_at(self, t: np.ndarray) -> np.ndarray:
        """Analytic TE speed R_p dphi_p/dt - R_g dphi_g/dt at times t [m/s] (eq. 18)."""
        return R_P * self.dphi_p(t) - R_G * self.dphi_g(t)

    def pinion_midpoints(self) -> np.ndarray:
        return 0.5 * (self.tp[:-1] + self.tp[1:])


def make_synth(
    n_rev: int = 10,
    k_first: int = 1234,
    gear_mod: float = 0.0,
    pinion_mod: float = 0.0,
    ramp: bool = False,
) -> Synth:
    """Pinion edges k_first .. n_rev*L; gear edges covering them with 1 ms to spare.

    gear_mod: amplitude A [rad] of a mesh-frequency angle modulation of the gear.
    pinion_mod: amplitude B [rad] of a 2x mesh-frequency angle modulation of the pinion.
    ramp: pinion speed ramps linearly from 0.95 to 1.05 of nominal over 10 revolutions.
    """
    t_ramp = 20.0 * math.pi / OMEGA  # phi_p(t_ramp) = 10 revolutions
    acc = 0.1 * OMEGA / t_ramp if ramp else 0.0
    w0 = 0.95 * OMEGA if ramp else OMEGA
    wb = 2.0 * W_MESH

    def rigid(t: np.ndarray) -> np.ndarray:
        return w0 * t + 0.5 * acc * t * t

    def drigid(t: np.ndarray) -> np.ndarray:
        return w0 + acc * t

    def phi_p(t: np.ndarray) -> np.ndarray:
        return rigid(t) + pinion_mod * np.sin(wb * t + 0.4)

    def dphi_p(t: np.ndarray) -> np.ndarray:
        return drigid(t) + pinion_mod * wb * np.cos(wb * t + 0.4)

    def phi_g(t: np.ndarray) -> np.ndarray:
        return RHO * rigid(t) + gear_mod * np.sin(W_MESH * t + 0.3)

    def dphi_g(t: np.ndarray) -> np.ndarray:
        return RHO * drigid(t) + gear_mod * W_MESH * np.cos(W_MESH * t + 0.3)

    kp = np.arange(k_first, n_rev * L + 1, dtype=np.int64)
    tp = edge_times(phi_p, dphi_p, kp.astype(float), OMEGA)
    t_lo, t_hi = tp[0] - 1e-3, tp[-1] + 1e-3
    kg_lo = int(math.floor(phi_g(np.array([t_lo]))[0] / DTH)) + 1
    kg_hi = int(math.ceil(phi_g(np.array([t_hi]))[0] / DTH))
    kg = np.arange(max(kg_lo, 0), kg_hi + 1, dtype=np.int64)
    tg = edge_times(phi_g, dphi_g, kg.astype(float), RHO * OMEGA)
    return Synth(
        kp,
        tp,
        kg,
        tg,
        dphi_p,
        dphi_g,
        d3_g=gear_mod * W_MESH**3,
        d3_p=pinion_mod * wb**3,
        d2_g=RHO * acc + gear_mod * W_MESH**2,
    )


def mk(k0: int, stamp: float, intervals: np.ndarray) -> EncoderBatch:
    """A contract batch (gear_msgs_py.batch.EncoderBatch) of this rig's encoder lines."""
    return EncoderBatch("", L, int(k0), float(stamp), np.asarray(intervals, dtype=float))


def batches(k: np.ndarray, t: np.ndarray, size: int = 3600) -> list[EncoderBatch]:
    """Cut edges into EncoderIntervals-like batches of `size` intervals (stamp = first edge)."""
    out = []
    for s in range(0, k.size - 1, size):
        e = min(s + size, k.size - 1)
        out.append(mk(k[s], t[s], np.diff(t[s : e + 1])))
    return out


def arrival_order(
    pb: list[EncoderBatch], gb: list[EncoderBatch]
) -> list[tuple[str, EncoderBatch]]:
    """Interleave the two streams as they would arrive, each batch after its last edge.

    A merge: each stream keeps its own order (so a test can reorder one stream's batches).
    """

    def end(b: EncoderBatch) -> float:
        x = np.asarray(b.intervals)
        return b.stamp_s + float(np.sum(x[np.isfinite(x) & (x > 0)]))

    merged = heapq.merge(
        [(end(b), "pinion", b) for b in pb], [(end(b), "gear", b) for b in gb], key=lambda x: x[0]
    )
    return [(eid, b) for _, eid, b in merged]


def run_stream(
    feed: list[tuple[str, EncoderBatch]], **kwargs: float
) -> tuple[list[TE.TeRevolution], TE.TeCounters]:
    stream = TE.TeSpeedStream(R_P, R_G, L, L, **kwargs)
    out: list[TE.TeRevolution] = []
    for eid, b in feed:
        out.extend(stream.feed(eid, b.first_pulse_index, b.stamp_s, b.intervals, L))
    out.extend(stream.finish())
    return out, stream.counters


def as_arrays(revs: list[TE.TeRevolution]) -> tuple[np.ndarray, np.ndarray]:
    return np.array([r.revolution for r in revs]), np.array([r.te_speed for r in revs])


def rounding_bound(s: Synth) -> float:
    """TE error from float64 rounding of synthetic edge times (2 ulp each, Newton-limited).

    Intervals are differences of times up to t_max: relative error <= 4 ulp(t_max)/h; both
    speeds are ~R_p*omega_max, so |dTE| <= R_p omega_max 4 ulp(t_max) (1/h_p + 1/h_g).
    """
    t_max = max(abs(s.tp[-1]), abs(s.tg[-1]))
    ulp = math.ulp(t_max)
    h_p, h_g = np.diff(s.tp).min(), np.diff(s.tg).min()
    w_max = np.max(s.dphi_p(s.tp))
    return float(R_P * w_max * 4.0 * ulp * (1.0 / h_p + 1.0 / h_g))


def alignment_bound(s: Synth) -> float:
    """Bound of the eq.-20 alignment error (module docstring), plus rounding.

    Gear: interval mean h_g^2/24 + linear interpolation h_g^2/8 = h_g^2/6 times
    max|phi_g'''|; pinion: interval mean h_p^2/24 times max|phi_p'''|. Neglected terms are
    O((omega_mesh h)^2) ~ 1 % relative, allowed for by the factor 1.02.
    """
    h_g = np.diff(s.tg).max()
    h_p = np.diff(s.tp).max()
    interp = R_G * s.d3_g * h_g**2 / 6.0 + R_P * s.d3_p * h_p**2 / 24.0
    return 1.02 * interp + rounding_bound(s)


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


# --- streaming vs offline ---------------------------------------------------------------------


def test_streaming_and_offline_are_bit_identical_for_any_batching() -> None:
    s = make_synth(gear_mod=2.5e-5, pinion_mod=4e-6)
    pb, gb = batches(s.kp, s.tp), batches(s.kg, s.tg)
    off = TE.te_speed_revolutions(pb, gb, R_P, R_G)
    revs, c = run_stream(arrival_order(pb, gb))
    nums, te = as_arrays(revs)
    np.testing.assert_array_equal(nums, off.revolution)
    np.testing.assert_array_equal(te, off.te_speed)
    np.testing.assert_array_equal([r.start_time_s for r in revs], off.start_time_s)
    np.testing.assert_array_equal([r.mean_speed_rad_s for r in revs], off.mean_speed_rad_s)
    assert c == off.counters
    # Other batch sizes: edge times are one sequential cumsum, so the bits do not change.
    revs2, _ = run_stream(arrival_order(batches(s.kp, s.tp, 1000), batches(s.kg, s.tg, 777)))
    np.testing.assert_array_equal(as_arrays(revs2)[1], off.te_speed)
    # The single-array entry point is the same computation.
    one = TE.te_speed_from_intervals(
        np.diff(s.tp), np.diff(s.tg), R_P, R_G, int(s.kp[0]), int(s.kg[0]), s.tp[0], s.tg[0]
    )
    np.testing.assert_array_equal(one.te_speed, off.te_speed)


def test_streaming_and_offline_identical_on_messy_input(clean) -> None:
    s, pb, gb, ref = clean
    p_bad = pb[7].intervals.copy()
    p_bad[123] = np.nan
    g_bad = gb[2].intervals.copy()
    g_bad[5:9] = -1.0
    # pinion: 2 and 3 swapped, 5 repeated, 6 lost, a NaN in 7, 8 lost
    p7 = mk(pb[7].first_pulse_index, pb[7].stamp_s, p_bad)
    pin = pb[:2] + [pb[3], pb[2]] + pb[4:6] + [pb[5], p7] + pb[9:]
    # gear: 4 negative intervals in 2, 5 lost
    gear = gb[:2] + [mk(gb[2].first_pulse_index, gb[2].stamp_s, g_bad)] + gb[3:5] + gb[6:]
    revs, c = run_stream(arrival_order(pin, gear))
    off = TE.te_speed_revolutions(pin, gear, R_P, R_G)
    nums, te = as_arrays(revs)
    np.testing.assert_array_equal(nums, off.revolution)
    np.testing.assert_array_equal(te, off.te_speed)
    assert c == off.counters
    assert c.pinion.reordered_batches == 1 and c.pinion.duplicate_batches == 1
    assert c.pinion.gaps == 2 and c.gear.gaps == 1
    assert c.pinion.bad_intervals == 1 and c.gear.bad_intervals == 4
    # The lost pinion batches 6 and 8 each leave 2366 and 1234 of 3600 samples missing in
    # the two revolutions they touch (6-7 and 8-9; the NaN in 7 is inside the first): all
    # four are dropped. The 4 bad gear intervals cost a few samples (NaN) of an emitted one.
    assert c.revolutions_dropped_gap >= 4
    assert c.revolutions_with_missing >= 1 and c.samples_missing >= 4
    assert np.count_nonzero(np.isnan(te)) == c.samples_missing
    # every revolution is accounted for exactly once
    n_rev_total = (int(s.kp[-1]) - 1) // L + 1
    assert c.revolutions_emitted + c.revolutions_dropped + c.revolutions_partial == n_rev_total


def test_gear_starting_late_drops_uncovered_revolutions() -> None:
    s = make_synth(k_first=0, gear_mod=2.5e-5)
    t_start = s.tp[0] + 0.15  # gear data only from 150 ms (2.5 revolutions) on
    keep = s.tg >= t_start
    res = TE.te_speed_revolutions(
        batches(s.kp, s.tp), batches(s.kg[keep], s.tg[keep]), R_P, R_G
    )
    assert res.counters.revolutions_dropped_no_gear == 3  # revolutions 0, 1, 2
    np.testing.assert_array_equal(res.revolution, np.arange(3, 10))


def test_pinion_is_held_until_gear_data_cover_it() -> None:
    s = make_synth(gear_mod=2.5e-5)
    pb, gb = batches(s.kp, s.tp), batches(s.kg, s.tg)
    stream = TE.TeSpeedStream(R_P, R_G)
    for b in pb:
        assert stream.feed("pinion", b.first_pulse_index, b.stamp_s, b.intervals) == []
    out = []
    for b in gb:
        gear_batch = EncoderBatch("gear", L, b.first_pulse_index, b.stamp_s, b.intervals)
        got = stream.feed_batch(gear_batch)
        # everything emitted is covered by the gear data received so far
        for r in got:
            assert r.start_time_s + 2 * math.pi / r.mean_speed_rad_s < b.stamp_s + np.sum(
                b.intervals
            )
        out.extend(got)
    out.extend(stream.finish())
    off = TE.te_speed_revolutions(pb, gb, R_P, R_G)
    np.testing.assert_array_equal(as_arrays(out)[1], off.te_speed)
    assert stream.counters.revolutions_dropped == 0


def test_pending_limit_drops_oldest_when_gear_stalls() -> None:
    s = make_synth(k_first=0, gear_mod=2.5e-5)
    pb, gb = batches(s.kp, s.tp), batches(s.kg, s.tg)
    stream = TE.TeSpeedStream(R_P, R_G, max_pending_revolutions=2)
    for b in pb:  # 10 revolutions, no gear data yet: all but the newest 2 must go
        assert stream.feed("pinion", b.first_pulse_index, b.stamp_s, b.intervals) == []
    c = stream.counters
    assert c.revolutions_dropped_no_gear == 8 and c.revolutions_emitted == 0
    out = []
    for b in gb:
        out.extend(stream.feed("gear", b.first_pulse_index, b.stamp_s, b.intervals))
    out.extend(stream.finish())
    assert [r.revolution for r in out] == [8, 9]
    off = TE.te_speed_revolutions(pb, gb, R_P, R_G)
    np.testing.assert_array_equal(as_arrays(out)[1], off.te_speed[-2:])


# --- bad input -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def clean() -> tuple[Synth, list, list, dict[int, np.ndarray]]:
    s = make_synth(n_rev=12, gear_mod=2.5e-5, pinion_mod=4e-6)
    pb, gb = batches(s.kp, s.tp), batches(s.kg, s.tg)
    revs, c = run_stream(arrival_order(pb, gb))
    assert c.revolutions_dropped == 0 and c.revolutions_partial == 1
    return s, pb, gb, {r.revolution: r.te_speed for r in revs}


def _by_rev(revs: list[TE.TeRevolution]) -> dict[int, np.ndarray]:
    return {r.revolution: r.te_speed for r in revs}


def _reanchor_bound(s: Synth) -> float:
    """After a gap, edge times come from the stamp instead of the interval cumsum.

    The two differ by the cumsum rounding, at most n_edges * ulp(t_max); a time shift dt
    changes TE by at most R_g max|phi_g''| dt (the pinion speeds use the same intervals).
    """
    n = s.kp.size + s.kg.size
    return R_G * s.d2_g * n * math.ulp(float(s.tp[-1])) + rounding_bound(s)


def test_dropped_pinion_batch_drops_touched_revolutions_only(clean) -> None:
    s, pb, gb, ref = clean
    lost = pb[4]  # intervals k0..k0+3599 straddle two revolutions
    revs, c = run_stream(arrival_order(pb[:4] + pb[5:], gb))
    got = _by_rev(revs)
    touched = set(range(lost.first_pulse_index // L, (lost.first_pulse_index + L - 1) // L + 1))
    assert len(touched) == 2
    assert set(got) == set(ref) - touched
    assert c.pinion.gaps == 1 and c.pinion.pulses_lost == L
    assert c.revolutions_dropped_gap == 2
    assert c.pulse_loss_fraction == pytest.approx(L / (s.kp.size - 1 + s.kg.size - 1))
    assert c.pinion.pulse_loss_fraction == pytest.approx(L / (s.kp.size - 1))
    bound = _reanchor_bound(s)
    for r, x in got.items():
        np.testing.assert_allclose(x, ref[r], rtol=0, atol=bound)


def test_dropped_gear_batch_drops_overlapping_revolutions(clean) -> None:
    s, pb, gb, ref = clean
    lost = gb[3]
    revs, c = run_stream(arrival_order(pb, gb[:3] + gb[4:]))
    got = _by_rev(revs)
    assert c.gear.gaps == 1 and c.gear.pulses_lost == L
    # Pinion revolutions overlapping the lost gear time span (plus half an interval).
    t_a, t_b = lost.stamp_s, lost.stamp_s + float(np.sum(lost.intervals))
    t_rev = {r: (s.tp[r * L - s.kp[0]], s.tp[(r + 1) * L - s.kp[0]]) for r in ref}
    hit = {r for r, (a, b) in t_rev.items() if a < t_b and t_a < b}
    assert hit and set(got) == set(ref) - hit
    assert c.revolutions_dropped_gap == len(hit)
    bound = _reanchor_bound(s)
    for r, x in got.items():
        np.testing.assert_allclose(x, ref[r], rtol=0, atol=bound)


def test_gap_bridging_uses_the_stamp_clock_rate() -> None:
    # Intervals on a counter 37 ppm fast of the (true-time) stamps: a gap after > 1 s must be
    # bridged in interval-clock units, or the pinion shifts by 37e-6 * (batch + gap) ~ 4 us.
    s = make_synth(n_rev=24, gear_mod=2.5e-5)
    scale = 1.0 + 37e-6

    def scaled(bs: list[EncoderBatch]) -> list[EncoderBatch]:
        return [mk(b.first_pulse_index, b.stamp_s, b.intervals * scale) for b in bs]

    pb, gb = scaled(batches(s.kp, s.tp)), scaled(batches(s.kg, s.tg))
    stream = TE.TeSpeedStream(R_P, R_G)
    ref = {}
    for eid, b in arrival_order(pb, gb):
        ref.update(_by_rev(stream.feed(eid, b.first_pulse_index, b.stamp_s, b.intervals)))
    assert stream.stamp_clock_ppm("pinion") == pytest.approx(-37.0 / scale, abs=1e-3)
    i_lost = 20  # 20 batches = 1.2 s after the start
    revs, c = run_stream(arrival_order(pb[:i_lost] + pb[i_lost + 1 :], gb))
    got = _by_rev(revs)
    assert c.pinion.gaps == 1 and len(got) == len(ref) - 2
    uncorrected = R_G * s.d2_g * 37e-6 * 2 * L * DTH / OMEGA  # TE error without the rate
    bound = _reanchor_bound(s) + R_G * s.d2_g * 2e-12  # + 1e-12 relative rate error * span
    assert bound < 0.01 * uncorrected
    for r, x in got.items():
        np.testing.assert_allclose(x, ref[r], rtol=0, atol=bound)


def test_duplicate_and_overlapping_batches_are_ignored(clean) -> None:
    s, pb, gb, ref = clean
    feed = arrival_order(pb, gb)
    feed.insert(9, feed[7])  # an exact repeat
    b = pb[6]  # a resend of the last 100 intervals of batch 5 plus batch 6
    prev = pb[5]
    resend = mk(
        b.first_pulse_index - 100,
        b.stamp_s - float(np.sum(prev.intervals[-100:])),
        np.concatenate((prev.intervals[-100:], b.intervals)),
    )
    feed = [(e, resend if x is b else x) for e, x in feed]
    revs, c = run_stream(feed)
    assert c.pinion.duplicate_batches + c.gear.duplicate_batches == 1
    assert c.pinion.overlapping_batches == 1
    got = _by_rev(revs)
    assert set(got) == set(ref)
    for r in ref:
        np.testing.assert_array_equal(got[r], ref[r])


def test_out_of_order_inside_window_is_reordered_transparently(clean) -> None:
    s, pb, gb, ref = clean
    swapped = pb[:3] + [pb[4], pb[3]] + pb[5:]
    feed = [("pinion", b) for b in swapped] + [("gear", b) for b in gb]
    revs, c = run_stream(feed)
    assert c.pinion.reordered_batches == 1
    assert c.pinion.gaps == 0 and c.revolutions_dropped == 0
    got = _by_rev(revs)
    assert set(got) == set(ref)
    for r in ref:
        np.testing.assert_array_equal(got[r], ref[r])


def test_late_batch_beyond_window_is_dropped_and_counted(clean) -> None:
    s, pb, gb, ref = clean
    late = pb[3]
    order = pb[:3] + pb[4:10] + [late] + pb[10:]  # 6 batches late > window of 2
    feed = [("pinion", b) for b in order] + [("gear", b) for b in gb]
    revs, c = run_stream(feed, reorder_window=2)
    assert c.pinion.out_of_order_batches == 1
    assert c.pinion.gaps == 1 and c.pinion.pulses_lost == L
    touched = set(range(late.first_pulse_index // L, (late.first_pulse_index + L - 1) // L + 1))
    got = _by_rev(revs)
    assert set(got) == set(ref) - touched
    for r, x in got.items():
        np.testing.assert_allclose(x, ref[r], rtol=0, atol=_reanchor_bound(s))


@pytest.mark.parametrize("bad_value", [np.nan, np.inf, 0.0, -1e-5])
def test_bad_pinion_interval_is_a_missing_sample(clean, bad_value: float) -> None:
    s, pb, gb, ref = clean
    target_rev = 5
    k_bad = target_rev * L + 1000
    i_batch = next(i for i, b in enumerate(pb) if 0 <= k_bad - b.first_pulse_index < L)
    b = pb[i_batch]
    dt = b.intervals.copy()
    true_dt = dt[k_bad - b.first_pulse_index]
    dt[k_bad - b.first_pulse_index] = bad_value
    pb_bad = list(pb)
    pb_bad[i_batch] = mk(b.first_pulse_index, b.stamp_s, dt)
    revs, c = run_stream(arrival_order(pb_bad, gb))
    got = _by_rev(revs)
    assert set(got) == set(ref)
    assert c.pinion.bad_intervals == 1 and c.revolutions_dropped == 0
    assert c.revolutions_with_missing == 1 and c.samples_missing == 1
    # Exactly the bad interval's own sample is missing, at its pulse-index angle.
    assert np.flatnonzero(np.isnan(got[target_rev])).tolist() == [k_bad - target_rev * L]
    assert next(r.n_missing for r in revs if r.revolution == target_rev) == 1
    # For timing the bad interval is replaced by the mean of its neighbours; later edge
    # times shift by that error, which moves TE by at most R_g max|phi_g''| * shift.
    j = k_bad - b.first_pulse_index
    shift = abs(0.5 * (dt[j - 1] + dt[j + 1]) - true_dt)
    bound = R_G * s.d2_g * shift + _reanchor_bound(s)
    for r, x in got.items():
        finite = np.isfinite(x)
        np.testing.assert_allclose(x[finite], ref[r][finite], rtol=0, atol=bound)
    # With no missing sample allowed the revolution is dropped, counted as a bad interval.
    revs0, c0 = run_stream(arrival_order(pb_bad, gb), max_missing_fraction=0.0)
    assert set(_by_rev(revs0)) == set(ref) - {target_rev}
    assert c0.revolutions_dropped_bad_interval == 1 and c0.revolutions_with_missing == 0


def test_bad_gear_interval_makes_the_samples_using_it_missing(clean) -> None:
    s, pb, gb, ref = clean
    target_rev = 6
    # gear edge whose neighbouring midpoints lie well inside pinion revolution 6
    t_mid = 0.5 * (s.tp[target_rev * L - s.kp[0]] + s.tp[(target_rev + 1) * L - s.kp[0]])
    j = int(np.searchsorted(s.tg, t_mid))
    i_batch = next(i for i, b in enumerate(gb) if 0 <= s.kg[j] - b.first_pulse_index < L)
    b = gb[i_batch]
    dt = b.intervals.copy()
    dt[s.kg[j] - b.first_pulse_index] = np.nan
    gb_bad = list(gb)
    gb_bad[i_batch] = mk(b.first_pulse_index, b.stamp_s, dt)
    revs, c = run_stream(arrival_order(pb, gb_bad))
    got = _by_rev(revs)
    assert set(got) == set(ref) and c.gear.bad_intervals == 1
    # The bad gear speed knot j (midpoint of gear interval j) is used by the pinion samples
    # whose midpoint lies in the brackets [tau_{j-1}, tau_j) and [tau_j, tau_{j+1}).
    tau = 0.5 * (s.tg[:-1] + s.tg[1:])
    tm = s.pinion_midpoints()[target_rev * L - s.kp[0] + np.arange(L)]
    expected = np.flatnonzero((tm >= tau[j - 1]) & (tm < tau[j + 1]))
    assert 2 <= expected.size <= 4  # 2 gear intervals = 2.68 pinion intervals
    np.testing.assert_array_equal(np.flatnonzero(np.isnan(got[target_rev])), expected)
    assert c.samples_missing == expected.size and c.revolutions_with_missing == 1
    # Every other sample is computed as before, except that for timing the bad interval is
    # replaced by the mean of its neighbours: later gear edges shift by that error, which
    # moves TE by at most R_g max|phi_g''| * shift (as for a bad pinion interval).
    i = s.kg[j] - b.first_pulse_index
    shift = abs(0.5 * (dt[i - 1] + dt[i + 1]) - b.intervals[i])
    bound = R_G * s.d2_g * shift + _reanchor_bound(s)
    for r in ref:
        finite = np.isfinite(got[r])
        np.testing.assert_allclose(got[r][finite], ref[r][finite], rtol=0, atol=bound)
    _, c0 = run_stream(arrival_order(pb, gb_bad), max_missing_fraction=0.0)
    assert c0.revolutions_dropped_bad_interval == 1


def test_batch_without_any_valid_interval_is_bridged(clean) -> None:
    s, pb, gb, ref = clean
    b = pb[5]
    pb_bad = list(pb)
    pb_bad[5] = mk(b.first_pulse_index, b.stamp_s, np.full(L, np.nan))
    revs, c = run_stream(arrival_order(pb_bad, gb))
    touched = set(range(b.first_pulse_index // L, (b.first_pulse_index + L - 1) // L + 1))
    got = _by_rev(revs)
    assert set(got) == set(ref) - touched
    assert c.pinion.bad_intervals == L and c.revolutions_dropped_bad_interval == len(touched)
    for r, x in got.items():
        np.testing.assert_allclose(x, ref[r], rtol=0, atol=_reanchor_bound(s))


def test_pulses_per_rev_mismatch_and_unknown_encoder_are_faults(clean) -> None:
    s, pb, gb, ref = clean
    stream = TE.TeSpeedStream(R_P, R_G)
    out = []
    for eid, b in arrival_order(pb, gb):
        ppr = 1024 if b is pb[2] else L
        out.extend(stream.feed(eid, b.first_pulse_index, b.stamp_s, b.intervals, ppr))
    out.extend(stream.feed("motor", 0, 0.0, np.ones(10)))
    out.extend(stream.finish())
    c = stream.counters
    assert c.pinion.ppr_mismatch == 1 and c.unknown_encoder == 1 and c.faults == 2
    # The dropped batch then shows up as lost pulses; nothing raised.
    assert c.pinion.gaps == 1
    touched = set(range(pb[2].first_pulse_index // L, (pb[2].first_pulse_index + L - 1) // L + 1))
    assert set(_by_rev(out)) == set(ref) - touched


def test_malformed_and_empty_batches_do_not_raise() -> None:
    stream = TE.TeSpeedStream(R_P, R_G)
    assert stream.feed("pinion", -5, 0.0, np.ones(3)) == []
    assert stream.feed("pinion", 0, float("nan"), np.ones(3)) == []
    assert stream.feed("gear", 0, 0.0, np.empty(0)) == []
    assert stream.feed("gear", 0, 0.0, ["a", "b"]) == []
    c = stream.counters
    assert c.pinion.malformed_batches == 2 and c.gear.malformed_batches == 1 and c.faults == 3
    assert stream.finish() == []
    assert stream.pulse_loss_fraction == 0.0


def test_invalid_configuration_raises() -> None:
    with pytest.raises(ValueError):
        TE.TeSpeedStream(0.0, R_G)
    with pytest.raises(ValueError):
        TE.TeSpeedStream(R_P, R_G, lines_pinion=0)
    for fraction in (-0.01, 1.0, float("nan")):
        with pytest.raises(ValueError):
            TE.TeSpeedStream(R_P, R_G, max_missing_fraction=fraction)


# --- lost pulses: missing samples instead of dropped revolutions ------------------------------

Q = 2.0**-40  # time quantum [s] (0.9 ps): a counter clock of 2^40 Hz


def quantised(s: Synth) -> Synth:
    """The rig with edge times rounded to multiples of Q.

    Then every time the module forms is exact in float64 (multiples of Q/2 below 2 s need
    42 bits): interval sums equal the stamps, so re-anchoring after a gap gives the very
    edge times of the contiguous stream, and the finite samples of a lossy run can be
    compared bit for bit with the clean run.
    """
    return replace(s, tp=np.round(s.tp / Q) * Q, tg=np.round(s.tg / Q) * Q)


def lossy_batches(
    k: np.ndarray, t: np.ndarray, lost: np.ndarray, size: int = 3600
) -> list[EncoderBatch]:
    """Batches of ``size`` intervals without the intervals where ``lost`` is True.

    Like gear_io.bag_writer.drop_pulses: a batch with lost intervals becomes pieces that
    keep their true first_pulse_index and stamp (a gap in the index = lost pulses).
    """
    dt = np.diff(t)
    out = []
    for s0 in range(0, dt.size, size):
        keep = np.flatnonzero(~lost[s0 : s0 + size]) + s0
        if keep.size:
            for run in np.split(keep, np.flatnonzero(np.diff(keep) > 1) + 1):
                out.append(mk(k[run[0]], t[run[0]], dt[run]))
    return out


def expected_missing(s: Synth, lost_p: np.ndarray, lost_g: np.ndarray, rev: int) -> np.ndarray:
    """Samples of revolution ``rev`` that must be NaN (bool mask of L).

    Those whose own pinion interval was lost, or whose gear interpolation bracket
    [tau_j, tau_j+1) (clean knots) has a lost end knot j or j+1, i.e. lost gear pulses
    between the surviving knots around the sample.
    """
    ip = rev * L - s.kp[0] + np.arange(L)
    tau = 0.5 * (s.tg[:-1] + s.tg[1:])
    j = np.searchsorted(tau, 0.5 * (s.tp[ip] + s.tp[ip + 1]), side="right") - 1
    return lost_p[ip] | lost_g[j] | lost_g[j + 1]


@pytest.fixture(scope="module")
def exact() -> tuple[Synth, dict[int, np.ndarray], TE.TeResult]:
    """20 revolutions (19 complete) on the exact time grid, and their clean TE speed."""
    s = quantised(make_synth(n_rev=20, gear_mod=2.5e-5, pinion_mod=4e-6))
    res = TE.te_speed_revolutions(batches(s.kp, s.tp), batches(s.kg, s.tg), R_P, R_G)
    assert res.revolution.tolist() == list(range(1, 20)) and not np.isnan(res.te_speed).any()
    return s, dict(zip(res.revolution.tolist(), res.te_speed, strict=True)), res


def random_loss(s: Synth, p: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.random(s.kp.size - 1) < p, rng.random(s.kg.size - 1) < p


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_random_pulse_loss_gives_nan_at_the_lost_samples_only(exact, seed: int) -> None:
    s, ref, _ = exact
    lost_p, lost_g = random_loss(s, 1e-3, seed)
    assert lost_p.sum() >= 30 and lost_g.sum() >= 20  # ~72 and ~54 expected
    pb, gb = lossy_batches(s.kp, s.tp, lost_p), lossy_batches(s.kg, s.tg, lost_g)
    revs, c = run_stream(arrival_order(pb, gb))
    got = _by_rev(revs)
    # 0.1 % loss costs 3.6 + ~2.7 * 2.68 ~ 11 samples per revolution on average, far below
    # the 72 allowed: revolutions survive (before: (0.999)^6285 ~ 0.2 % of them).
    assert len(got) >= 15
    assert c.pinion.pulses_lost == lost_p.sum() and c.gear.pulses_lost == lost_g.sum()
    n_nan = 0
    for r, x in got.items():
        miss = expected_missing(s, lost_p, lost_g, r)
        np.testing.assert_array_equal(np.isnan(x), miss)
        # Every finite sample is bit-identical to the clean run: angle registration exact.
        np.testing.assert_array_equal(x[~miss], ref[r][~miss])
        n_nan += int(miss.sum())
    assert n_nan > 0
    assert c.samples_missing == n_nan == sum(r.n_missing for r in revs)
    assert c.revolutions_with_missing == sum(1 for r in revs if r.n_missing)
    assert c.revolutions_emitted == len(got)
    assert c.revolutions_emitted + c.revolutions_dropped + c.revolutions_partial == 20


def test_streaming_and_offline_identical_on_lossy_data(exact) -> None:
    s, ref, _ = exact
    lost_p, lost_g = random_loss(s, 3e-3, 11)  # heavier loss: some holes span an index
    lost_p[5 * L - s.kp[0] - 7 : 5 * L - s.kp[0] + 5] = True
    pb, gb = lossy_batches(s.kp, s.tp, lost_p), lossy_batches(s.kg, s.tg, lost_g)
    off = TE.te_speed_revolutions(pb, gb, R_P, R_G)
    revs, c = run_stream(arrival_order(pb, gb))
    nums, te = as_arrays(revs)
    assert np.isnan(te).any() and c.revolutions_with_missing >= 10
    np.testing.assert_array_equal(nums, off.revolution)
    np.testing.assert_array_equal(np.isnan(te), np.isnan(off.te_speed))
    np.testing.assert_array_equal(te, off.te_speed)  # NaN positions compare equal
    np.testing.assert_array_equal([r.start_time_s for r in revs], off.start_time_s)
    np.testing.assert_array_equal([r.mean_speed_rad_s for r in revs], off.mean_speed_rad_s)
    np.testing.assert_array_equal([r.n_missing for r in revs], off.n_missing)
    assert c == off.counters
    # The sim node's batches of 360: same bits (exact grid, so re-anchoring is exact too).
    pb2, gb2 = lossy_batches(s.kp, s.tp, lost_p, 360), lossy_batches(s.kg, s.tg, lost_g, 360)
    revs2, c2 = run_stream(arrival_order(pb2, gb2))
    np.testing.assert_array_equal(as_arrays(revs2)[1], off.te_speed)
    assert c2.samples_missing == c.samples_missing
    # and the TeResult -> TeRevolution conversion keeps the missing counts
    assert [r.n_missing for r in off.revolutions()] == off.n_missing.tolist()


def _lose_in_revolution(s: Synth, rev: int, n: int) -> np.ndarray:
    """Pinion loss mask with n isolated intervals lost, spread over revolution rev."""
    lost = np.zeros(s.kp.size - 1, dtype=bool)
    lost[rev * L - s.kp[0] + np.linspace(10, L - 10, n).astype(int)] = True
    return lost


@pytest.mark.parametrize(
    ("n_lost", "fraction", "emitted"),
    [
        (72, 0.02, True),  # at the limit: 72 = 0.02 * 3600 missing samples are allowed
        (73, 0.02, False),
        (180, 0.02, False),  # 5 % missing: dropped at the default limit
        (180, 0.05, True),
    ],
)
def test_missing_fraction_limit(exact, n_lost: int, fraction: float, emitted: bool) -> None:
    s, ref, _ = exact
    rev = 7
    lost = _lose_in_revolution(s, rev, n_lost)
    pb, gb = lossy_batches(s.kp, s.tp, lost), batches(s.kg, s.tg)
    res = TE.te_speed_revolutions(pb, gb, R_P, R_G, max_missing_fraction=fraction)
    c = res.counters
    assert c.pinion.gaps == n_lost
    assert (rev in res.revolution) == emitted
    assert set(res.revolution.tolist()) | {rev} == set(ref)
    if emitted:
        x = res.te_speed[res.revolution.tolist().index(rev)]
        miss = lost[rev * L - s.kp[0] + np.arange(L)]
        np.testing.assert_array_equal(np.isnan(x), miss)
        np.testing.assert_array_equal(x[~miss], ref[rev][~miss])
        assert c.revolutions_with_missing == 1 and c.samples_missing == n_lost
    else:
        assert c.revolutions_dropped_gap == 1 and c.revolutions_dropped == 1
        assert c.revolutions_with_missing == 0 and c.samples_missing == 0
    # Default argument is 0.02 on both entry points.
    if fraction == 0.02:
        revs, c_stream = run_stream(arrival_order(pb, gb))
        assert (rev in _by_rev(revs)) == emitted and c_stream == c


def _edge_time_interp_bound() -> float:
    """Error of edge times interpolated linearly across a pinion gap, on this rig [s].

    phi_p = Omega t + B sin(w_b t + c) gives t(phi) = phi / Omega + g(phi) with
    |g| <= B / Omega (B = 4e-6 rad). The linear part is interpolated exactly, so the error is
    at most 2 B / Omega, plus Q for the quantised end points and the reference.
    """
    return 2.0 * 4e-6 / OMEGA + Q


@pytest.mark.parametrize(
    ("lo", "hi", "kept"),
    [
        (5 * L - 30, 5 * L + 30, {4, 5}),  # across an index pulse: 30 + 30 missing
        (5 * L, 5 * L + 40, {5}),  # the index interval itself; its edge is known
        (5 * L - 10, 7 * L + 10, {4, 7}),  # 5 and 6 wholly lost; 10 + 10 missing
        (5 * L - 100, 6 * L + 10, {6}),  # 100 missing in 4: dropped; 10 in 6: kept
        (5 * L - 10, 6 * L + 100, {4}),  # 10 missing in 4: kept; 100 in 6: dropped
    ],
)
def test_pinion_hole_keeps_registration_and_timing(exact, lo: int, hi: int, kept: set) -> None:
    s, ref, res_clean = exact
    lost = np.zeros(s.kp.size - 1, dtype=bool)
    lost[lo - s.kp[0] : hi - s.kp[0]] = True
    touched = set(range(lo // L, (hi - 1) // L + 1))
    res = TE.te_speed_revolutions(lossy_batches(s.kp, s.tp, lost), batches(s.kg, s.tg), R_P, R_G)
    assert set(res.revolution.tolist()) == set(ref) - (touched - kept)
    assert res.counters.revolutions_dropped_gap == len(touched - kept)
    clean_start = dict(zip(res_clean.revolution.tolist(), res_clean.start_time_s, strict=True))
    clean_speed = dict(zip(res_clean.revolution.tolist(), res_clean.mean_speed_rad_s, strict=True))
    bound_t = _edge_time_interp_bound()
    for i, r in enumerate(res.revolution.tolist()):
        x = res.te_speed[i]
        miss = lost[r * L - s.kp[0] + np.arange(L)]
        np.testing.assert_array_equal(np.isnan(x), miss)
        np.testing.assert_array_equal(x[~miss], ref[r][~miss])
        # Start time and mean speed: exact unless the revolution's first or last edge was
        # lost; then its time is interpolated across the gap.
        first_lost = lo < r * L < hi
        last_lost = lo < (r + 1) * L < hi
        if not first_lost:
            assert res.start_time_s[i] == clean_start[r]
        else:
            assert abs(res.start_time_s[i] - s.tp[r * L - s.kp[0]]) <= bound_t
            assert res.start_time_s[i] != clean_start[r]  # really interpolated
        if not (first_lost or last_lost):
            assert res.mean_speed_rad_s[i] == clean_speed[r]
        else:
            period = 2 * math.pi / clean_speed[r]
            tol = clean_speed[r] * 2 * bound_t / period  # d omega / omega = dT / T
            assert abs(res.mean_speed_rad_s[i] - clean_speed[r]) <= tol
    assert bound_t < 0.01 * DTH / OMEGA  # under 1 % of a pinion interval


def test_short_all_bad_batch_is_missing_samples(exact) -> None:
    s, ref, _ = exact
    pb = batches(s.kp, s.tp, 300)
    i = next(i for i, b in enumerate(pb) if b.first_pulse_index // L == 6) + 3
    b = pb[i]
    # Replace one 300-interval batch by: 280 good, then 20 all-NaN (own batch), as sent.
    head = mk(b.first_pulse_index, b.stamp_s, b.intervals[:280])
    tail = mk(b.first_pulse_index + 280, b.stamp_s + float(np.sum(b.intervals[:280])),
              np.full(20, np.nan))
    pin = pb[:i] + [head, tail] + pb[i + 1 :]
    res = TE.te_speed_revolutions(pin, batches(s.kg, s.tg), R_P, R_G)
    c = res.counters
    assert res.revolution.tolist() == list(ref)
    assert c.pinion.bad_intervals == 20 and c.samples_missing == 20
    x = res.te_speed[res.revolution.tolist().index(6)]
    k_bad = b.first_pulse_index + 280 - 6 * L + np.arange(20)
    np.testing.assert_array_equal(np.flatnonzero(np.isnan(x)), k_bad)
    finite = np.isfinite(x)
    np.testing.assert_array_equal(x[finite], ref[6][finite])
    # Over the limit a bad interval decides the reason.
    res0 = TE.te_speed_revolutions(pin, batches(s.kg, s.tg), R_P, R_G, max_missing_fraction=0.0)
    assert res0.counters.revolutions_dropped_bad_interval == 1


def test_lost_gear_pulses_make_straddling_samples_missing(exact) -> None:
    s, ref, _ = exact
    lost_g = np.zeros(s.kg.size - 1, dtype=bool)
    t_mid = s.tp[8 * L - s.kp[0] + 1800]
    j = int(np.searchsorted(s.tg, t_mid))
    lost_g[j : j + 3] = True  # three consecutive gear intervals inside revolution 8
    lost_p = np.zeros(s.kp.size - 1, dtype=bool)
    res = TE.te_speed_revolutions(
        batches(s.kp, s.tp), lossy_batches(s.kg, s.tg, lost_g), R_P, R_G
    )
    assert res.revolution.tolist() == list(ref)
    x = res.te_speed[res.revolution.tolist().index(8)]
    miss = expected_missing(s, lost_p, lost_g, 8)
    # the bracket from knot j-1 to knot j+3 spans 4 gear = 5.4 pinion intervals
    assert 4 <= miss.sum() <= 6
    np.testing.assert_array_equal(np.isnan(x), miss)
    np.testing.assert_array_equal(x[~miss], ref[8][~miss])
    for r in ref:
        if r != 8:
            np.testing.assert_array_equal(res.te_speed[res.revolution.tolist().index(r)], ref[r])


def test_tsa_of_lossy_run_equals_tsa_of_clean_run(exact) -> None:
    s, ref, _ = exact
    lost_p, lost_g = random_loss(s, 1e-3, 3)
    pb, gb = lossy_batches(s.kp, s.tp, lost_p), lossy_batches(s.kg, s.tg, lost_g)
    revs, _ = run_stream(arrival_order(pb, gb))
    acc = TSA.TsaAccumulator(10, L)
    for r in revs:  # what the monitor does
        acc.add(r.te_speed)
    held = np.array([r.te_speed for r in revs[-10:]])
    nums = [r.revolution for r in revs[-10:]]
    assert np.isnan(held).any() and acc.finite_counts.min() >= 1
    clean = np.array([ref[r] for r in nums])
    x, x_ref = acc.mean, TSA.tsa(clean)
    # Finite lossy samples are the clean ones (bit for bit, tested above), so sample i of
    # the lossy TSA is the mean of a subset of the clean column i and lies, like the clean
    # mean, within [min, max] of that column: |x - x_ref| <= max - min, plus the rounding
    # of two 10-term sums (10 eps max|x| each).
    spread = clean.max(axis=0) - clean.min(axis=0)
    bound = spread + 20 * EPS * np.max(np.abs(clean))
    assert np.all(np.abs(x - x_ref) <= bound)
    full = np.isfinite(held).all(axis=0)
    assert np.all(np.abs(x - x_ref)[full] <= 20 * EPS * np.max(np.abs(clean)))
    # The analytic TE repeats every revolution here and each sample lies within the
    # alignment bound of it plus the time-quantum error (each interval off by <= Q, both
    # speeds ~ R_p Omega: R_p Omega_max Q (1/h_p + 1/h_g)), so the column spread is at most
    # twice that; the lossy TSA is the clean one to 2 % of the TE amplitude R_g A w_mesh.
    h_p, h_g = np.diff(s.tp).min(), np.diff(s.tg).min()
    quantum = R_P * np.max(s.dphi_p(s.tp)) * Q * (1.0 / h_p + 1.0 / h_g)
    amplitude = R_G * 2.5e-5 * W_MESH
    assert np.max(spread) <= 2 * (alignment_bound(s) + quantum) < 0.02 * amplitude


def test_outage_of_many_revolutions_keeps_head_and_tail() -> None:
    # Rigid transmission at constant speed (TE = 0 to 4 eps R_p Omega, as in the first
    # test); the pinion misses pulses 5L-10 .. 1000L+9 (an outage of ~60 s), the gear
    # misses the same time span. Revolution 4 loses its last 10 samples, 1000 its first
    # 10: both are emitted; 5..999 lie wholly in the outage and are dropped.
    hp, hg = DTH / OMEGA, DTH / (RHO * OMEGA)
    kb = 1000 * L + 10
    pin = [mk(0, 0.0, np.full(5 * L - 10, hp)), mk(kb, kb * hp, np.full(3 * L, hp))]

    def gear_batch(t_from: float, t_to: float) -> EncoderBatch:
        j0, j1 = math.floor((t_from + 2e-3) / hg), math.ceil((t_to + 2e-3) / hg)
        return mk(j0, j0 * hg - 2e-3, np.full(j1 - j0, hg))

    gear = [gear_batch(-1e-3, (5 * L) * hp), gear_batch(kb * hp - 1e-3, (kb + 3 * L) * hp)]
    for res in (
        TE.te_speed_revolutions(pin, gear, R_P, R_G),
        TE.TeResult(*_stream_arrays(arrival_order(pin, gear))),
    ):
        assert res.revolution.tolist() == [0, 1, 2, 3, 4, 1000, 1001, 1002]
        c = res.counters
        assert c.revolutions_dropped_gap == 995 and c.revolutions_with_missing == 2
        np.testing.assert_array_equal(res.n_missing, [0, 0, 0, 0, 10, 10, 0, 0])
        assert np.flatnonzero(np.isnan(res.te_speed[4])).tolist() == list(range(L - 10, L))
        assert np.flatnonzero(np.isnan(res.te_speed[5])).tolist() == list(range(10))
        assert np.nanmax(np.abs(res.te_speed)) <= 4 * EPS * R_P * OMEGA
        # Edge times interpolated across the outage are exact at constant speed up to a
        # few ulp; after an anchor, a sequential cumsum of n intervals is exact to n ulp.
        t_true = res.revolution * L * hp
        n_sum = np.where(res.revolution < 5, res.revolution * L, res.revolution * L - kb)
        atol = (np.maximum(n_sum, 0) + 8) * np.array([math.ulp(t) for t in t_true])
        assert np.all(np.abs(res.start_time_s - t_true) <= atol)
        np.testing.assert_allclose(res.mean_speed_rad_s, OMEGA, rtol=1e-9)


def _stream_arrays(feed: list[tuple[str, EncoderBatch]]) -> tuple:
    """The streaming path's revolutions as TeResult fields."""
    revs, c = run_stream(feed)
    return (
        np.array([r.te_speed for r in revs]),
        np.array([r.revolution for r in revs]),
        np.array([r.start_time_s for r in revs]),
        np.array([r.mean_speed_rad_s for r in revs]),
        c,
        np.array([r.n_missing for r in revs]),
    )

"""Tests of gear_te_monitor.te_revolutions: revolution assembly and missing samples.

Through the public face (gear_te_monitor.te) on the synthetic rig of te_synth.
"""

from __future__ import annotations

import math
from pathlib import Path
import sys

import numpy as np
import pytest

from gear_msgs_py.batch import EncoderBatch
from gear_te_monitor import te as TE
from gear_te_monitor import tsa as TSA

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
    Q,
    alignment_bound,
    arrival_order,
    as_arrays,
    batches,
    by_rev,
    edge_time_interp_bound,
    expected_missing,
    lose_in_revolution,
    lossy_batches,
    make_synth,
    mk,
    random_loss,
    reanchor_bound,
    run_stream,
    stream_arrays,
)

# --- pending revolutions --------------------------------------------------------------------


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
    got = by_rev(revs)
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
    bound = R_G * s.d2_g * shift + reanchor_bound(s)
    for r, x in got.items():
        finite = np.isfinite(x)
        np.testing.assert_allclose(x[finite], ref[r][finite], rtol=0, atol=bound)
    # With no missing sample allowed the revolution is dropped, counted as a bad interval.
    revs0, c0 = run_stream(arrival_order(pb_bad, gb), max_missing_fraction=0.0)
    assert set(by_rev(revs0)) == set(ref) - {target_rev}
    assert c0.revolutions_dropped_bad_interval == 1 and c0.revolutions_with_missing == 0


# --- lost pulses: missing samples instead of dropped revolutions ------------------------------


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_random_pulse_loss_gives_nan_at_the_lost_samples_only(exact, seed: int) -> None:
    s, ref, _ = exact
    lost_p, lost_g = random_loss(s, 1e-3, seed)
    assert lost_p.sum() >= 30 and lost_g.sum() >= 20  # ~72 and ~54 expected
    pb, gb = lossy_batches(s.kp, s.tp, lost_p), lossy_batches(s.kg, s.tg, lost_g)
    revs, c = run_stream(arrival_order(pb, gb))
    got = by_rev(revs)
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
    lost = lose_in_revolution(s, rev, n_lost)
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
        assert (rev in by_rev(revs)) == emitted and c_stream == c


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
    bound_t = edge_time_interp_bound()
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
        TE.TeResult(*stream_arrays(arrival_order(pin, gear))),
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

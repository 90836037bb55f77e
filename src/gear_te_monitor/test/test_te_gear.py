"""Tests of gear_te_monitor.te_gear: gear knots, their coverage, lost and bad gear pulses.

Through the public face (gear_te_monitor.te) on the synthetic rig of te_synth.
"""

from __future__ import annotations

from pathlib import Path
import sys

import numpy as np

from gear_te_monitor import te as TE
from gear_te_monitor.te_common import BAD, GAP, NO_GEAR, OK
from gear_te_monitor.te_gear import GearKnots

sys.path.insert(0, str(Path(__file__).parent))
from te_synth import (  # noqa: E402
    R_G,
    R_P,
    L,
    arrival_order,
    batches,
    by_rev,
    expected_missing,
    lossy_batches,
    make_synth,
    mk,
    reanchor_bound,
    run_stream,
)

# --- gear coverage ------------------------------------------------------------------------


def test_gear_starting_late_drops_uncovered_revolutions() -> None:
    s = make_synth(k_first=0, gear_mod=2.5e-5)
    t_start = s.tp[0] + 0.15  # gear data only from 150 ms (2.5 revolutions) on
    keep = s.tg >= t_start
    res = TE.te_speed_revolutions(
        batches(s.kp, s.tp), batches(s.kg[keep], s.tg[keep]), R_P, R_G
    )
    assert res.counters.revolutions_dropped_no_gear == 3  # revolutions 0, 1, 2
    np.testing.assert_array_equal(res.revolution, np.arange(3, 10))


# --- bad input -----------------------------------------------------------------------------


def test_dropped_gear_batch_drops_overlapping_revolutions(clean) -> None:
    s, pb, gb, ref = clean
    lost = gb[3]
    revs, c = run_stream(arrival_order(pb, gb[:3] + gb[4:]))
    got = by_rev(revs)
    assert c.gear.gaps == 1 and c.gear.pulses_lost == L
    # Pinion revolutions overlapping the lost gear time span (plus half an interval).
    t_a, t_b = lost.stamp_s, lost.stamp_s + float(np.sum(lost.intervals))
    t_rev = {r: (s.tp[r * L - s.kp[0]], s.tp[(r + 1) * L - s.kp[0]]) for r in ref}
    hit = {r for r, (a, b) in t_rev.items() if a < t_b and t_a < b}
    assert hit and set(got) == set(ref) - hit
    assert c.revolutions_dropped_gap == len(hit)
    bound = reanchor_bound(s)
    for r, x in got.items():
        np.testing.assert_allclose(x, ref[r], rtol=0, atol=bound)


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
    got = by_rev(revs)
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
    bound = R_G * s.d2_g * shift + reanchor_bound(s)
    for r in ref:
        finite = np.isfinite(got[r])
        np.testing.assert_allclose(got[r][finite], ref[r][finite], rtol=0, atol=bound)
    _, c0 = run_stream(arrival_order(pb, gb_bad), max_missing_fraction=0.0)
    assert c0.revolutions_dropped_bad_interval == 1


# --- lost pulses: missing samples instead of dropped revolutions ------------------------------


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


# --- the knots on hand-made arrays ------------------------------------------------------------


def test_bracket_codes_mark_lost_and_bad_gear_pulses() -> None:
    tau = np.arange(6.0)
    ok = np.array([True, True, False, True, True, True])
    run = np.array([0, 0, 0, 0, 1, 1])  # re-anchored (lost pulses) between knots 3 and 4
    knots = GearKnots.build(tau, 3.0 + tau, ok, run)
    np.testing.assert_array_equal(knots.code, [OK, BAD, BAD, GAP, OK])
    speed = knots.speed_at(np.array([0.25, 4.5, 5.5]))
    assert speed is not None
    wg, code = speed
    np.testing.assert_array_equal(code, [OK, OK, NO_GEAR])  # never extrapolated
    np.testing.assert_array_equal(wg[:2], [3.25, 7.5])
    assert GearKnots.empty().speed_at(np.array([1.0])) is None

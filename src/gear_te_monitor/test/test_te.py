"""Tests of gear_te_monitor.te, the public face: streaming and offline give the same bits.

TeSpeedStream and te_speed_revolutions compose the same parts; on the synthetic rig of
te_synth they must agree bit for bit (NaN positions included) on clean, messy and lossy
input, and both check their configuration.
"""

from __future__ import annotations

import math
from pathlib import Path
import sys

import numpy as np
import pytest

from gear_msgs_py.batch import EncoderBatch
from gear_te_monitor import te as TE

sys.path.insert(0, str(Path(__file__).parent))
from te_synth import (  # noqa: E402
    R_G,
    R_P,
    L,
    arrival_order,
    as_arrays,
    batches,
    lossy_batches,
    make_synth,
    mk,
    random_loss,
    run_stream,
)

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


# --- configuration ------------------------------------------------------------------------


def test_invalid_configuration_raises() -> None:
    with pytest.raises(ValueError):
        TE.TeSpeedStream(0.0, R_G)
    with pytest.raises(ValueError):
        TE.TeSpeedStream(R_P, R_G, lines_pinion=0)
    for fraction in (-0.01, 1.0, float("nan")):
        with pytest.raises(ValueError):
            TE.TeSpeedStream(R_P, R_G, max_missing_fraction=fraction)

"""Tests of gear_te_monitor.te_edges: validation, reordering, lost pulses, stamp anchoring.

Through the public face (gear_te_monitor.te) on the synthetic rig of te_synth.
"""

from __future__ import annotations

from pathlib import Path
import sys

import numpy as np
import pytest

from gear_msgs_py.batch import EncoderBatch
from gear_te_monitor import te as TE
from gear_te_monitor.te_common import GAP
from gear_te_monitor.te_edges import EdgeTrack, EncoderCounters

sys.path.insert(0, str(Path(__file__).parent))
from te_synth import (  # noqa: E402
    DTH,
    OMEGA,
    R_G,
    R_P,
    L,
    arrival_order,
    batches,
    by_rev,
    make_synth,
    mk,
    reanchor_bound,
    run_stream,
)

# --- bad input -----------------------------------------------------------------------------


def test_dropped_pinion_batch_drops_touched_revolutions_only(clean) -> None:
    s, pb, gb, ref = clean
    lost = pb[4]  # intervals k0..k0+3599 straddle two revolutions
    revs, c = run_stream(arrival_order(pb[:4] + pb[5:], gb))
    got = by_rev(revs)
    touched = set(range(lost.first_pulse_index // L, (lost.first_pulse_index + L - 1) // L + 1))
    assert len(touched) == 2
    assert set(got) == set(ref) - touched
    assert c.pinion.gaps == 1 and c.pinion.pulses_lost == L
    assert c.revolutions_dropped_gap == 2
    assert c.pulse_loss_fraction == pytest.approx(L / (s.kp.size - 1 + s.kg.size - 1))
    assert c.pinion.pulse_loss_fraction == pytest.approx(L / (s.kp.size - 1))
    bound = reanchor_bound(s)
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
        ref.update(by_rev(stream.feed(eid, b.first_pulse_index, b.stamp_s, b.intervals)))
    assert stream.stamp_clock_ppm("pinion") == pytest.approx(-37.0 / scale, abs=1e-3)
    i_lost = 20  # 20 batches = 1.2 s after the start
    revs, c = run_stream(arrival_order(pb[:i_lost] + pb[i_lost + 1 :], gb))
    got = by_rev(revs)
    assert c.pinion.gaps == 1 and len(got) == len(ref) - 2
    uncorrected = R_G * s.d2_g * 37e-6 * 2 * L * DTH / OMEGA  # TE error without the rate
    bound = reanchor_bound(s) + R_G * s.d2_g * 2e-12  # + 1e-12 relative rate error * span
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
    got = by_rev(revs)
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
    got = by_rev(revs)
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
    got = by_rev(revs)
    assert set(got) == set(ref) - touched
    for r, x in got.items():
        np.testing.assert_allclose(x, ref[r], rtol=0, atol=reanchor_bound(s))


def test_batch_without_any_valid_interval_is_bridged(clean) -> None:
    s, pb, gb, ref = clean
    b = pb[5]
    pb_bad = list(pb)
    pb_bad[5] = mk(b.first_pulse_index, b.stamp_s, np.full(L, np.nan))
    revs, c = run_stream(arrival_order(pb_bad, gb))
    touched = set(range(b.first_pulse_index // L, (b.first_pulse_index + L - 1) // L + 1))
    got = by_rev(revs)
    assert set(got) == set(ref) - touched
    assert c.pinion.bad_intervals == L and c.revolutions_dropped_bad_interval == len(touched)
    for r, x in got.items():
        np.testing.assert_allclose(x, ref[r], rtol=0, atol=reanchor_bound(s))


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
    assert set(by_rev(out)) == set(ref) - touched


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


# --- the edge track on its own ----------------------------------------------------------------


def _track_edges(cuts: list[int], dt: np.ndarray, t: np.ndarray) -> np.ndarray:
    track = EdgeTrack(L, EncoderCounters(), 4)
    parts = []
    for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
        for ev in track.push(lo, float(t[lo]), dt[lo:hi], L):
            assert ev.broken is None and ev.chunk is not None and ev.chunk.k0 == lo
            parts.append(ev.chunk.t_edges[:-1])
    return np.concatenate(parts)


def test_edge_times_do_not_depend_on_the_batching() -> None:
    rng = np.random.default_rng(0)
    dt = DTH / OMEGA + rng.normal(0.0, 1e-9, 5000)
    t = np.concatenate(([0.0], np.cumsum(dt)))
    one = _track_edges([0, 5000], dt, t)
    np.testing.assert_array_equal(_track_edges([0, 1, 360, 777, 4000, 5000], dt, t), one)


def test_edge_track_declares_a_gap_and_reanchors_on_the_stamp() -> None:
    c = EncoderCounters()
    track = EdgeTrack(L, c, 0)
    dt = np.full(300, DTH / OMEGA)
    t = np.arange(301) * (DTH / OMEGA)
    assert track.push(0, 0.0, dt[:100], L)[0].broken is None
    (ev,) = track.push(150, float(t[150]), dt[150:], L)
    assert ev.broken == (100, 150, GAP) and ev.chunk is not None
    assert ev.chunk.k0 == 150 and ev.chunk.run == 1
    assert ev.chunk.t_edges[0] == t[150]  # under 1 s of stamps: clock rate 1
    assert c.gaps == 1 and c.pulses_lost == 50 and c.batches == 2
    assert track.stamp0 == 0.0 and track.stamp_clock_ppm() is None

"""Replay timeline: offsets, seamless loops (whole revolutions, continuous indices), pacing."""
from itertools import islice
from pathlib import Path
import sys

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[2] / 'gear_io' / 'test'))
from recordings import GEAR_S, PINION_S, synthetic_streams  # noqa: E402

from gear_encoder_bridge.playback import Pacer, plan_loop, playback  # noqa: E402
from gear_io.sources import RecordingError, open_recording  # noqa: E402


@pytest.fixture
def npz(tmp_path):
    # 3.4 pinion revolutions; batches of 1000 do not divide a revolution (3600)
    streams = synthetic_streams(12_345, seed=5)
    path = tmp_path / 'r.npz'
    np.savez(path, **streams)
    return path, streams


def test_plain_playback_is_the_recording(npz):
    path, _ = npz
    rec = open_recording(path, batch_size=1000)
    items = list(playback(rec))
    assert [(i.encoder_id, i.batch.first_pulse_index) for i in items] == [
        (e, b.first_pulse_index) for e, b in rec]
    assert items[0].play_time_s == 0.0
    assert all(i.play_time_s == i.batch.stamp_s for i in items)
    assert {i.loop for i in items} == {0}


def test_offsets_window(npz):
    path, _ = npz
    rec = open_recording(path, batch_size=1000)
    items = list(playback(rec, start_offset_s=0.05, end_offset_s=0.12))
    assert items and all(0.05 <= i.batch.stamp_s < 0.12 for i in items)
    assert items[0].play_time_s == 0.0


def test_loop_is_seamless_and_keeps_angles(npz):
    path, streams = npz
    rec = open_recording(path, batch_size=1000)
    plan = plan_loop(rec)
    assert plan.reference == 'pinion' and plan.revolutions == 3
    assert plan.span['pinion'] == 3 * 3600 and plan.dropped['pinion'] == 12_345 - 10_800
    assert plan.period_s == pytest.approx(streams['pinion'][:10_800].sum(), abs=1e-12)
    # the gear keeps the edges within the same period
    gear_times = np.concatenate(([0.0], np.cumsum(streams['gear'])))
    assert plan.span['gear'] == int(np.count_nonzero(gear_times[:-1] < plan.period_s))
    items = list(islice(playback(rec, loop=True, plan=plan), 200))
    assert max(i.loop for i in items) >= 3
    for eid in ('pinion', 'gear'):
        mine = [i for i in items if i.encoder_id == eid]
        for prev, cur in zip(mine, mine[1:]):
            end_t = prev.batch.stamp_s + prev.batch.intervals.sum()
            if eid == 'gear' and cur.loop != prev.loop:
                # The gear's seam interval is skipped: a one-pulse gap, timed by the stamp.
                assert cur.batch.first_pulse_index == prev.batch.end_pulse_index + 1
                assert 0 < cur.batch.stamp_s - end_t <= 1.1 * GEAR_S * 1.05
                assert cur.batch.stamp_s == pytest.approx(
                    plan.first_stamp_s['gear'] + cur.loop * plan.period_s, abs=1e-12)
            else:
                assert cur.batch.first_pulse_index == prev.batch.end_pulse_index, (eid, cur.loop)
                assert abs(cur.batch.stamp_s - end_t) <= 1e-9, (eid, cur.loop)
        # each loop replays the same intervals, at indices shifted by the span
        loop1 = [i for i in mine if i.loop == 1]
        base = plan.first_index[eid] + plan.span[eid]
        assert loop1[0].batch.first_pulse_index == base
        played = np.concatenate([i.batch.intervals for i in mine if i.loop == 0])
        # The recorded intervals (the gear's without its seam interval).
        n_played = plan.span[eid] - (0 if eid == 'pinion' else 1)
        np.testing.assert_array_equal(played, streams[eid][:n_played])
        np.testing.assert_array_equal(
            np.concatenate([i.batch.intervals for i in loop1]), played)
    # pinion edge k keeps its angle: loop offsets are whole revolutions
    assert plan.span['pinion'] % 3600 == 0
    for eid in ('pinion', 'gear'):
        play = [i.play_time_s for i in items if i.encoder_id == eid]
        assert (np.diff(play) > 0).all()
    assert items[-1].play_time_s > 3 * plan.period_s


def test_loop_stops_when_asked(npz):
    path, _ = npz
    rec = open_recording(path, batch_size=1000)
    loops = iter([True, False])
    items = list(playback(rec, loop=True, keep_looping=lambda: next(loops)))
    assert {i.loop for i in items} == {0, 1}


def test_loop_needs_a_whole_revolution(tmp_path):
    path = tmp_path / 's.npz'
    np.savez(path, pinion=np.full(3000, PINION_S))
    with pytest.raises(RecordingError, match='at least one whole pinion revolution'):
        plan_loop(open_recording(path))


def test_pacer_rates_and_rate_change():
    now = [100.0]
    pacer = Pacer(2.0, clock=lambda: now[0])
    assert pacer.delay_s(0.0) == 0.0          # first item anchors the schedule
    assert pacer.delay_s(1.0) == pytest.approx(0.5)
    now[0] += 0.5
    assert pacer.delay_s(1.0) == pytest.approx(0.0)
    pacer.set_rate(10.0)                       # re-anchor at play time 1.0, wall 100.5
    assert pacer.delay_s(2.0) == pytest.approx(0.1)
    pacer.set_rate(0.0)
    assert pacer.delay_s(50.0) == 0.0
    pacer.set_rate(1.0)
    assert pacer.delay_s(50.0) == 0.0 and pacer.delay_s(51.0) == pytest.approx(1.0)


def test_consumer_window_bounds_batches_in_flight():
    from gear_encoder_bridge.playback import ConsumerWindow

    now = [0.0]
    w = ConsumerWindow(3, timeout_s=5.0, clock=lambda: now[0])
    assert w.may_publish('pinion')                    # no consumer announced: no limit
    w.expected = 1                                    # one consumer, not reported yet
    for k in range(3):
        assert w.may_publish('pinion')
        w.published('pinion', (k + 1) * 100)
    assert not w.may_publish('pinion')                # 3 in flight towards it
    assert w.may_publish('gear')                      # per encoder
    w.report('/mon', {'pinion': 100})
    assert w.in_flight('pinion') == 2 and w.may_publish('pinion')
    w.report('/other', {'pinion': 300})
    w.expected = 2
    w.published('pinion', 400)
    assert not w.may_publish('pinion')                # the slowest (/mon) decides
    w.report('/mon', {'pinion': 50})                  # never goes backwards
    assert w.consumers['/mon'].taken['pinion'] == 100
    now[0] = 6.0
    w.report('/other', {'pinion': 400})
    assert w.drop_stale() == ['/mon'] and w.may_publish('pinion')
    w.expected = 3                                    # an announced consumer never reports
    assert not w.may_publish('pinion') or w.in_flight('pinion') < 3
    w.published('pinion', 500)
    w.published('pinion', 600)
    w.published('pinion', 700)
    assert not w.may_publish('pinion')
    assert w.forget_silent() == 2 and w.expected == 1
    assert not w.may_publish('pinion')               # /other still has 3 in flight
    w.report('/other', {'pinion': 600})
    assert w.in_flight('pinion') == 1 and w.may_publish('pinion')

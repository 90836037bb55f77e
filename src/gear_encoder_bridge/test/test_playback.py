"""Replay timeline (offsets, seamless loops, pacing) and the Player's policy on a fake clock."""
from itertools import islice
from pathlib import Path
import sys

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[2] / 'gear_io' / 'test'))
from recordings import GEAR_S, PINION_S, synthetic_streams  # noqa: E402

from gear_encoder_bridge.playback import (  # noqa: E402
    CONSUMER_POLL_S,
    PACE_SLICE_S,
    Pacer,
    Player,
    PlayItem,
    plan_loop,
    playback,
)
from gear_io.sources import RecordingError, open_recording  # noqa: E402
from gear_msgs_py.batch import EncoderBatch  # noqa: E402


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


# ------------------------------------------------------------------------------ Player


class FakeTime:
    """A clock that only moves when the player sleeps; actions fire at set times."""

    def __init__(self):
        self.now = 0.0
        self.sleeps = []
        self.at = []              # (time, action), fired once the clock reaches the time

    def clock(self):
        return self.now

    def sleep(self, dt):
        assert dt > 0
        self.sleeps.append(dt)
        self.now += dt
        due = [a for a in self.at if a[0] <= self.now + 1e-12]
        self.at = [a for a in self.at if a[0] > self.now + 1e-12]
        for _, action in due:
            action()


def items_of(n, encoder='pinion', pulses=100, interval=1e-3):
    """``n`` consecutive batches of one encoder, each ``pulses * interval`` s long."""
    out = []
    for k in range(n):
        t = k * pulses * interval
        b = EncoderBatch(encoder, 3600, k * pulses, t, np.full(pulses, interval),
                         f'{encoder}_encoder')
        out.append(PlayItem(encoder, b, t, 0))
    return out


def make_player(fake, sent, **kw):
    kw.setdefault('topics', {'pinion': '/gear/encoder/pinion'})
    return Player(publish=lambda item: sent.append((fake.now, item)), clock=fake.clock,
                  sleep=fake.sleep, **kw)


@pytest.mark.parametrize('rate', [1.0, 2.0])
def test_player_paces_at_rate(rate):
    fake, sent = FakeTime(), []
    items = items_of(12)                       # one batch every 0.1 s of rig time
    player = make_player(fake, sent, rate=rate)
    assert player.run(items) is True
    assert [i for _, i in sent] == items
    np.testing.assert_allclose([t for t, _ in sent],
                               [i.play_time_s / rate for i in items], atol=1e-9)
    assert max(fake.sleeps) <= PACE_SLICE_S + 1e-12   # waits in slices: stop and rate seen
    st = player.stats
    assert st.published == {'pinion': 12} and st.pulses == 1200
    assert st.play_time_s == pytest.approx(1.2) and player.elapsed_s() == pytest.approx(
        1.1 / rate)


def test_player_rate_change_applies_while_waiting():
    fake, sent = FakeTime(), []
    items = items_of(3, pulses=1000)           # 1 s apart
    player = make_player(fake, sent, rate=1.0)
    fake.at.append((0.5, lambda: player.set_rate(10.0)))
    player.run(items)
    # Item 1 (due at 1.0 s) is being waited for: the change re-anchors at it (Pacer), so it
    # goes out at once, at 0.5 s, and the next one 1 s of rig time later at 10x.
    np.testing.assert_allclose([t for t, _ in sent], [0.0, 0.5, 0.6], atol=1e-9)


def test_player_rate_0_is_held_by_the_consumer_window_until_progress():
    fake, sent = FakeTime(), []
    items = items_of(10)
    log = []
    player = make_player(fake, sent, rate=0.0, consumer_window=3, consumers=lambda: 1,
                         log=lambda level, text: log.append((level, text)))
    fake.at.append((1.0, lambda: player.report('/mon', {'pinion': 200})))   # took 2 batches
    fake.at.append((2.0, lambda: player.report('/mon', {'pinion': 1000})))  # took them all
    assert player.run(items) is True
    times = [t for t, _ in sent]
    assert times[:3] == [0.0] * 3                              # the window: 3 in flight
    np.testing.assert_allclose(times[3:5], [1.0, 1.0], atol=1e-9)   # 2 taken: 2 more
    np.testing.assert_allclose(times[5:], [2.0] * 5, atol=1e-9)
    assert max(fake.sleeps) <= CONSUMER_POLL_S + 1e-12
    assert log == []                                           # no timeout: it reported


def test_player_without_consumers_is_not_held():
    fake, sent = FakeTime(), []
    player = make_player(fake, sent, rate=0.0, consumer_window=3)
    assert player.run(items_of(10)) is True
    assert [t for t, _ in sent] == [0.0] * 10 and fake.sleeps == []


def test_player_gives_up_on_a_consumer_that_never_reports():
    fake, sent = FakeTime(), []
    log = []
    player = make_player(fake, sent, rate=0.0, consumer_window=2, consumer_timeout_s=5.0,
                         consumers=lambda: 1, log=lambda level, text: log.append((level, text)))
    assert player.run(items_of(4)) is True
    times = [t for t, _ in sent]
    assert times[:2] == [0.0, 0.0] and 5.0 < times[2] < 5.2 and times[3] == times[2]
    assert log and log[0][0] == 'warning' and '1 that never reported' in log[0][1]


def test_player_stop_ends_it_promptly():
    fake, sent = FakeTime(), []
    items = items_of(1000)                     # 100 s at rate 1
    player = make_player(fake, sent, rate=1.0)
    fake.at.append((3.05, player.stop))
    assert player.run(items) is False
    assert player.stopped and len(sent) == 31   # 0.0 .. 3.0 s
    assert fake.now <= 3.05 + PACE_SLICE_S


def test_player_stop_from_another_thread_wakes_a_held_player():
    import threading
    import time

    sent = []
    player = Player({'pinion': 'p'}, sent.append, rate=0.0, consumer_window=2,
                    consumer_timeout_s=60.0, consumers=lambda: 1)
    result = []
    worker = threading.Thread(target=lambda: result.append(player.run(items_of(10))))
    worker.start()
    deadline = time.monotonic() + 5.0
    while len(sent) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.1)
    assert len(sent) == 2 and worker.is_alive()          # held by the window
    t0 = time.monotonic()
    player.stop()
    worker.join(2.0)
    assert not worker.is_alive() and time.monotonic() - t0 < 0.5
    assert result == [False] and len(sent) == 2


def test_player_waits_for_subscribers_then_for_acknowledgements():
    fake, sent = FakeTime(), []
    acks = []
    ready = iter(['1 subscriber(s) on p'] * 3)
    log = []

    def acked(eid, timeout_s):
        acks.append((len(sent), eid))
        return True

    player = make_player(fake, sent, rate=0.0, acked=acked, max_outstanding=4,
                         ready=lambda: next(ready, ''),
                         log=lambda level, text: log.append((level, text)))
    assert player.run(items_of(10)) is True
    assert player.started and sent[0][0] == pytest.approx(0.06)   # 3 polls of 20 ms
    assert log == [('info', 'waiting for 1 subscriber(s) on p')]
    assert acks == [(4, 'pinion'), (8, 'pinion'), (10, 'pinion')]   # and the last 2 at the end


def test_player_stopped_before_subscribers_never_starts():
    fake, sent = FakeTime(), []
    player = make_player(fake, sent, ready=lambda: 'a subscriber')
    fake.at.append((0.1, player.stop))
    assert player.run(items_of(3)) is False
    assert not player.started and sent == []

"""Frames -> batches: content, loss counting, rejections; the emulator's frames (ROS-free)."""
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[2] / 'gear_io' / 'test'))
from recordings import synthetic_streams  # noqa: E402

from gear_encoder_bridge.live import FrameTracker  # noqa: E402
from gear_io.emulator import (  # noqa: E402
    EmulatorError,
    check_loopback,
    frames_from_streams,
    garbage_datagrams,
    ticks_from_intervals,
)
from gear_io.frame import MAX_FRAME_BYTES, Frame, pack_frame  # noqa: E402

CLOCK = 80_000_000


@pytest.fixture(scope='module')
def streams():
    return synthetic_streams(3600 * 4 + 100, seed=9)


@pytest.fixture(scope='module')
def frames(streams):
    return frames_from_streams(streams, CLOCK, 1000)


def quantised(iv):
    return np.diff(ticks_from_intervals(iv, CLOCK)).astype(np.float64) / CLOCK


def test_frames_to_batches_intact(streams, frames):
    tr = FrameTracker(3600)
    got = [b for tf in frames for b in tr.datagram(pack_frame(tf.frame))]
    assert len(got) == len(frames)
    due = [tf.due_s for tf in frames]
    assert due == sorted(due)
    for eid in ('pinion', 'gear'):
        mine = [b for b in got if b.encoder_id == eid]
        iv = np.concatenate([b.intervals for b in mine])
        np.testing.assert_array_equal(iv, quantised(streams[eid]))
        np.testing.assert_allclose(iv, streams[eid], atol=1.0 / CLOCK)   # within one tick
        assert [b.first_pulse_index for b in mine] == list(range(0, streams[eid].size, 1000))
        t = np.concatenate(([0.0], np.cumsum(streams[eid])))
        np.testing.assert_allclose([b.stamp_s for b in mine],
                                   t[[b.first_pulse_index for b in mine]], atol=1.0 / CLOCK)
        assert all(b.pulses_per_rev == 3600 and b.frame_id == f'{eid}_encoder' for b in mine)
    c = tr.counters
    assert (c.frames, c.lost_frames, c.lost_pulses, sum(c.rejected.values())) == (
        len(frames), 0, 0, 0)
    assert c.pulses == streams['pinion'].size + streams['gear'].size


def test_lost_frame_counted_and_index_gap_kept(frames):
    tr = FrameTracker()
    pinion = [tf.frame for tf in frames if tf.frame.encoder_id == 'pinion']
    out = [b for f in pinion[:2] + pinion[3:] for b in tr.datagram(pack_frame(f))]
    assert [b.first_pulse_index for b in out] == [0, 1000, 3000] + [
        f.first_pulse_index for f in pinion[4:]]
    assert tr.counters.lost_frames == 1 and tr.counters.lost_pulses == 1000
    events = tr.pop_events()
    assert any('1 frame(s) lost (sequence 2 -> 3), 1000 pulses lost (index 2000 -> 3000)' in e
               for e in events), events


def test_pulse_gap_without_sequence_gap(frames):
    tr = FrameTracker()
    f0 = frames[0].frame
    f1 = Frame('pinion', 1, CLOCK, f0.end_pulse_index + 50, 10**9, f0.counts)
    tr.datagram(pack_frame(f0))
    (b,) = tr.datagram(pack_frame(f1))
    assert b.first_pulse_index == f0.end_pulse_index + 50
    assert tr.counters.lost_pulses == 50 and tr.counters.lost_frames == 0


def test_repeated_overlapping_and_restart(frames):
    tr = FrameTracker()
    f0 = frames[0].frame
    raw = pack_frame(f0)
    assert len(tr.datagram(raw)) == 1
    assert tr.datagram(raw) == []                          # same sequence again: stale
    overlap = Frame('pinion', 1, CLOCK, f0.end_pulse_index - 10, 0, f0.counts)
    assert tr.datagram(pack_frame(overlap)) == []
    assert tr.counters.rejected == {'stale': 1, 'overlap': 1}
    wrapped = FrameTracker()
    a = Frame('gear', 2**32 - 1, CLOCK, 0, 0, f0.counts)
    b = Frame('gear', 0, CLOCK, f0.counts.size, 0, f0.counts)
    assert len(wrapped.datagram(pack_frame(a)) + wrapped.datagram(pack_frame(b))) == 2
    assert wrapped.counters.lost_frames == 0                # sequence wrap is no loss
    f1 = next(tf.frame for tf in frames if tf.frame.encoder_id == 'pinion'
              and tf.frame.sequence == 1)
    assert len(tr.datagram(pack_frame(f1))) == 1
    assert len(tr.datagram(pack_frame(f0))) == 1            # seq 0, index 0 again: restart
    assert tr.counters.restarts == 1 and tr.counters.rejected['stale'] == 1


def test_garbage_rejected_by_reason_valid_frames_still_pass(frames):
    tr = FrameTracker()
    bad = garbage_datagrams(seed=1)
    out = []
    for tf in frames:
        out += tr.datagram(next(bad))
        out += tr.datagram(pack_frame(tf.frame))
    assert len(out) == len(frames)
    assert sum(tr.counters.rejected.values()) == len(frames)
    assert {'crc', 'oversize', 'encoder', 'version'} <= set(tr.counters.rejected)
    assert tr.datagram(b'x' * (MAX_FRAME_BYTES + 1)) == []
    assert tr.counters.rejected['oversize'] >= 2


def test_max_counts_limits_frames(frames):
    tr = FrameTracker(max_counts=500)
    assert tr.datagram(pack_frame(frames[0].frame)) == []
    assert tr.counters.rejected == {'oversize': 1}


def test_serial_stream_with_garbage(frames):
    tr = FrameTracker()
    blob = b''.join(b'\x00junk' + pack_frame(tf.frame) for tf in frames[:6])
    out = []
    for i in range(0, len(blob), 333):
        out += tr.stream(blob[i:i + 333])
    assert [b.first_pulse_index for b in out] == [tf.frame.first_pulse_index
                                                   for tf in frames[:6]]
    assert tr.counters.garbage_bytes == 6 * 5


def test_emulator_refuses_non_loopback():
    assert check_loopback('127.0.0.1') == '127.0.0.1'
    for host in ('10.1.2.3', '192.168.0.1', 'example.com'):
        with pytest.raises(EmulatorError):
            check_loopback(host)


def test_emulator_cli_bad_input_is_one_line(tmp_path):
    for args in (['--port', '9', '--from-npz', str(tmp_path / 'none.npz')],
                 ['--port', '9', '--host', '8.8.8.8', '--from-npz', 'x.npz']):
        r = subprocess.run([sys.executable, '-m', 'gear_io.emulator', *args],
                           capture_output=True, text=True, timeout=60,
                           env={**__import__('os').environ,
                                'PYTHONPATH': str(Path(__file__).parents[2] / 'gear_io') + ':'
                                + __import__('os').environ.get('PYTHONPATH', '')})
        assert r.returncode == 2
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('emulator: '), r.stderr


def test_link_health_levels():
    from collections import Counter

    from gear_encoder_bridge.live import ERROR, OK, STALE, WARN, LiveCounters, link_health

    before = LiveCounters(frames=10, pulses=10_000)
    ok = LiveCounters(frames=20, pulses=20_000)
    assert link_health(ok, before, 1.0)[:2] == (OK, '10 frames served in the last 1.0 s')
    assert link_health(before, before, 1.0)[0] == STALE
    lossy = LiveCounters(frames=20, pulses=20_000, lost_frames=1, lost_pulses=1000)
    assert link_health(lossy, before, 1.0)[0] == WARN
    bad = LiveCounters(frames=20, pulses=20_000, rejected=Counter(crc=3, magic=1))
    level, msg, values = link_health(bad, before, 1.0)
    assert level == ERROR and msg.startswith('4 bad frames rejected (crc 3, magic 1)')
    assert values['rejected_frames'] == 4 and values['rejected_crc'] == 3


@pytest.mark.parametrize('absurd', ['sequence', 'pulse_index', 'first_frame'])
def test_absurd_frame_resynchronises_after_a_few_consistent_frames(frames, absurd):
    from gear_encoder_bridge.live import RESYNC_FRAMES

    pinion = [tf.frame for tf in frames if tf.frame.encoder_id == 'pinion']
    f = pinion[1]
    if absurd == 'sequence':
        bad = Frame('pinion', f.sequence + 2**31 - 1, CLOCK, f.first_pulse_index,
                    f.first_edge_ticks, f.counts)
    else:
        bad = Frame('pinion', f.sequence, CLOCK, 2**62, f.first_edge_ticks, f.counts)
    good = pinion[:1] + [bad] + pinion[2:] if absurd != 'first_frame' else [bad] + pinion[1:]
    tr = FrameTracker()
    out = [[b.first_pulse_index for b in tr.datagram(pack_frame(x))] for x in good]
    k = 2 if absurd != 'first_frame' else 1      # frames before the run of consistent ones
    # the run of RESYNC_FRAMES rejected frames ends in a published one, and every later
    # frame is published again
    assert out[k:k + RESYNC_FRAMES - 1] == [[]] * (RESYNC_FRAMES - 1)
    assert [x[0] for x in out[k + RESYNC_FRAMES - 1:]] == [
        x.first_pulse_index for x in good[k + RESYNC_FRAMES - 1:]]
    c = tr.counters
    assert c.resyncs == 1 and c.restarts == 0
    assert c.lost_frames == 0 and c.lost_pulses == 0      # the absurd jump is no loss
    assert sum(c.rejected.values()) == RESYNC_FRAMES - 1
    assert 'resynchronisations' in c.line() and '2147483647' not in c.line()
    events = tr.pop_events()
    assert sum('resynchronised on 3 consistent frames' in e for e in events) == 1, events
    # after the resync, a real loss is counted as ever
    nxt = good[-1]
    later = Frame('pinion', nxt.sequence + 2, CLOCK, nxt.end_pulse_index + 7, 0, nxt.counts)
    assert len(tr.datagram(pack_frame(later))) == 1
    assert (c.lost_frames, c.lost_pulses, c.resyncs) == (1, 7, 1)


def test_resync_needs_consistent_frames_repeats_do_not_resync(frames):
    pinion = [tf.frame for tf in frames if tf.frame.encoder_id == 'pinion']
    tr = FrameTracker()
    for x in pinion[:3]:
        tr.datagram(pack_frame(x))
    for _ in range(5):                                # the same old frame again and again
        assert tr.datagram(pack_frame(pinion[1])) == []
    assert tr.counters.resyncs == 0 and tr.counters.rejected['stale'] == 5
    assert len(tr.datagram(pack_frame(pinion[3]))) == 1

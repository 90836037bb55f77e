"""The emulator's ``--loop`` is seamless: live's FrameTracker and the monitor see no jump.

Before the fix a loop seam jumped the timer ticks while the pulse index ran on, and the
monitor named the wrong tooth after every seam (issue 11, item 14). Here a cracked
recording of 7 pinion revolutions minus a partial one (so the loop must be cut to whole
revolutions) is looped by the emulator CLI over UDP on loopback, decoded by the live node's
FrameTracker and fed to MonitorPipeline (ROS-free).
"""
import socket

import numpy as np
import pytest

from gear_encoder_bridge.live import FrameTracker
from gear_io.emulator import EmulatorError, looped_frames
from gear_io.emulator import main as emulator
from gear_io.frame import pack_frame
from gear_msgs_py.estimate import COLLECTING, CRACK
from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.tooth_stiffness import CrackSpec
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

CLOCK = 80_000_000
LINES = 3600
TOOTH = 15
LOOP_REVS = 6           # whole pinion revolutions of the recording: the loop period


@pytest.fixture(scope='module')
def rig():
    return load_rig()


@pytest.fixture(scope='module')
def streams(rig):
    st = EncoderStream(rig, CrackSpec(TOOTH, 0.8), batch_size=3600, revolutions=7,
                       seed=5).collect()
    return {'pinion': st['pinion'][:-1500], 'gear': st['gear'][:-700]}


def looped_via_cli(streams, tmp_path, max_frames):
    """Datagrams the emulator CLI sends with --loop, as the live node receives them."""
    npz = tmp_path / 'rec.npz'
    np.savez(npz, **streams)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rx:
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
        rx.bind(('127.0.0.1', 0))
        port = rx.getsockname()[1]
        assert emulator(['--port', str(port), '--from-npz', str(npz), '--loop',
                         '--rate', '0', '--frame-counts', '1800',
                         '--max-frames', str(max_frames)]) == 0
        rx.setblocking(False)
        got = []
        while True:
            try:
                got.append(rx.recv(65536))
            except BlockingIOError:
                break
    assert len(got) == max_frames, 'datagrams lost on loopback'
    return got


def test_looped_recording_names_the_right_tooth_after_every_seam(rig, streams, tmp_path):
    datagrams = looped_via_cli(streams, tmp_path, 100)
    tracker = FrameTracker(LINES)
    pipe = MonitorPipeline(rig, MonitorSettings(revolutions=5))
    batches = {'pinion': [], 'gear': []}
    seen = []
    for data in datagrams:
        for b in tracker.datagram(data):
            batches[b.encoder_id].append(b)
            revs = pipe.feed(b)
            if revs:
                a = pipe.evaluate()
                seen.append((revs[-1].revolution, a.estimate.state, a.estimate.tooth_id,
                             a.message))
    # The pinion runs on seamlessly: contiguous indices, whole revolutions per loop, and
    # each batch's stamp is where the previous batch's intervals end (within one tick).
    pin = batches['pinion']
    for prev, cur in zip(pin, pin[1:]):
        assert cur.first_pulse_index == prev.end_pulse_index
        assert cur.stamp_s == pytest.approx(prev.stamp_s + prev.intervals.sum(),
                                            abs=2.0 / CLOCK)
    loops = pin[-1].end_pulse_index // (LOOP_REVS * LINES)
    assert loops >= 3
    # The gear marks each seam by a one-pulse gap, its stamps on the same time base.
    gear = batches['gear']
    gaps = [cur.first_pulse_index - prev.end_pulse_index for prev, cur in zip(gear, gear[1:])]
    assert set(gaps) <= {0, 1} and sum(gaps) >= loops - 1
    for prev, cur in zip(gear, gear[1:]):
        if cur.first_pulse_index == prev.end_pulse_index:
            assert cur.stamp_s == pytest.approx(prev.stamp_s + prev.intervals.sum(),
                                                abs=2.0 / CLOCK)
    c = tracker.counters
    assert c.lost_frames == 0 and c.lost_pulses == sum(gaps) and not c.rejected
    # Every diagnosis with a full average, before and after the seams, names the tooth.
    full = [s for s in seen if s[1] != COLLECTING]
    after = [s for s in full if s[0] >= LOOP_REVS]
    assert len(after) >= 10 and after[-1][0] >= 3 * LOOP_REVS
    wrong = [s for s in full if s[1] != CRACK or s[2] != TOOTH]
    assert not wrong, wrong[:5]


def test_loop_needs_one_whole_revolution(streams, tmp_path, capsys):
    short = {'pinion': streams['pinion'][:LINES - 1], 'gear': streams['gear'][:2000]}
    with pytest.raises(EmulatorError, match='at least one pinion revolution'):
        next(looped_frames(short, CLOCK, 1800, LINES))
    npz = tmp_path / 'short.npz'
    np.savez(npz, **short)
    assert emulator(['--port', '9', '--from-npz', str(npz), '--loop', '--rate', '0']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'at least one pinion revolution' in err[0], err


def test_loop_gap_when_the_gear_recording_ends_early(streams):
    # the gear recording stops about 100 intervals before the pinion's last whole
    # revolution: its seam gap holds about that many pulses, not one
    from gear_io.emulator import ticks_from_intervals

    p = ticks_from_intervals(streams['pinion'], CLOCK)
    g = ticks_from_intervals(streams['gear'], CLOCK)
    seam = int(p[LOOP_REVS * LINES])
    n_in = int(np.searchsorted(g, seam))
    short = {'pinion': streams['pinion'], 'gear': streams['gear'][:n_in - 100]}
    tracker = FrameTracker(LINES)
    gear = []
    frames = looped_frames(short, CLOCK, 1800, LINES)
    for _ in range(60):
        gear += [b for b in tracker.datagram(pack_frame(next(frames).frame))
                 if b.encoder_id == 'gear']
    gaps = [cur.first_pulse_index - prev.end_pulse_index for prev, cur in zip(gear, gear[1:])]
    big = [x for x in gaps if x]
    assert big and all(99 <= x <= 102 for x in big), big

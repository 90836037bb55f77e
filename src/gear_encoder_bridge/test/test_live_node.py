"""The live node as a real process, fed over UDP on 127.0.0.1 and over a pseudo-terminal."""
import os
from pathlib import Path
import socket
import sys
import time

import numpy as np
import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

sys.path.insert(0, str(Path(__file__).parents[2] / 'gear_io' / 'test'))
from recordings import synthetic_streams  # noqa: E402

from conftest import installed_executable  # noqa: E402
from gear_io.emulator import frames_from_streams, stream_udp  # noqa: E402
from gear_io.frame import pack_frame  # noqa: E402

pytestmark = pytest.mark.skipif(
    not installed_executable('gear_encoder_bridge', 'live').exists(),
    reason='live is not installed (run make build)')

CLOCK = 80_000_000


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.fixture(scope='module')
def frames():
    return frames_from_streams(synthetic_streams(3600 * 12, seed=4), CLOCK, 3600)


class Receiver:
    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray
        from gear_msgs.msg import EncoderIntervals

        from gear_msgs_py.codecs import encoder_batch_from_msg
        from gear_msgs_py.topics import (
            DIAGNOSIS_QOS,
            DIAGNOSTICS_TOPIC,
            ENCODER_QOS,
            ENCODER_TOPICS,
        )

        self.node = node
        self.topic = ENCODER_TOPICS['pinion']
        self.got = []
        self.health = []
        for topic in ENCODER_TOPICS.values():
            node.create_subscription(EncoderIntervals, topic,
                                     lambda m: self.got.append(encoder_batch_from_msg(m)),
                                     ENCODER_QOS)
        node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self.health.append,
                                 DIAGNOSIS_QOS)

    def wait_for_publisher(self, proc, timeout=30.0):
        # Seeing the node's publisher is one side of discovery; its first 1 Hz health message
        # here shows the node has matched this participant's readers too (a frame streamed
        # before that is published to no one: a loaded machine lost all 17 once).
        assert self.node.spin_until(
            lambda: (self.node.count_publishers(self.topic) > 0 and self.health)
            or proc.poll() is not None, timeout) and proc.poll() is None, 'live did not come up'
        self.node.spin_until(lambda: False, 0.3)

    def wait(self, n, timeout=30.0):
        self.node.spin_until(lambda: len(self.got) >= n, timeout)
        self.node.spin_until(lambda: False, 0.5)


def check_content(got, frames):
    by_key = {(tf.frame.encoder_id, tf.frame.first_pulse_index): tf.frame for tf in frames}
    for b in got:
        f = by_key[(b.encoder_id, b.first_pulse_index)]
        np.testing.assert_array_equal(b.intervals, f.counts / CLOCK)
        assert b.stamp_s == pytest.approx(f.first_edge_ticks / CLOCK, abs=1e-9)
        assert b.pulses_per_rev == 3600


def test_udp_batches_intact_with_garbage_interleaved(processes, ros_node, frames):
    from diagnostic_msgs.msg import DiagnosticArray

    from gear_msgs_py.diagnosis import ERROR, parse_status
    from gear_msgs_py.topics import DIAGNOSIS_QOS, DIAGNOSTICS_TOPIC

    health = []
    ros_node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                 lambda m: health.extend(parse_status(x) for x in m.status),
                                 DIAGNOSIS_QOS)
    port = free_udp_port()
    rx = Receiver(ros_node)
    proc = processes.node('gear_encoder_bridge', 'live', '--ros-args', '-p', f'port:={port}',
                          '-p', 'report_period_s:=0.5')
    rx.wait_for_publisher(proc)
    stats = stream_udp(frames, port, rate=50.0, garbage_every=1)
    assert stats['garbage'] == len(frames)
    rx.wait(len(frames))
    # The garbage shows on /diagnostics as an ERROR of the link, with its reasons.
    assert ros_node.spin_until(lambda: any(h['level'] == ERROR for h in health), timeout=5)
    bad = [h for h in health if h['level'] == ERROR][0]
    assert bad['name'] == 'gear_encoder_bridge: live' and 'bad frames rejected' in bad['message']
    rc, _, err = processes.stop(proc)
    assert rc == 0, err
    assert len(rx.got) == len(frames)
    check_content(rx.got, frames)
    final = [x for x in err.splitlines() if 'final:' in x]
    assert final, err
    # every garbage datagram was rejected and counted (6 kinds cycle)
    rejected = final[0].split('rejected: ')[1].split(' (')[0].split(';')[0]
    counts = dict((k, int(v)) for k, v in (p.rsplit(' ', 1) for p in rejected.split(', ')))
    assert sum(counts.values()) == len(frames), final[0]
    assert {'crc', 'oversize', 'encoder', 'version'} <= set(counts)
    assert f'{len(frames)} frames' in final[0] and 'lost 0 frames, 0 pulses' in final[0]


def test_udp_skipped_sequence_shows_as_pulse_gap(processes, ros_node, frames):
    port = free_udp_port()
    rx = Receiver(ros_node)
    proc = processes.node('gear_encoder_bridge', 'live', '--ros-args', '-p', f'port:={port}')
    rx.wait_for_publisher(proc)
    stats = stream_udp(frames, port, rate=50.0, drop_every=5)
    rx.wait(stats['sent'])
    rc, _, err = processes.stop(proc)
    assert rc == 0, err
    assert len(rx.got) == stats['sent'] and stats['dropped'] == len(frames) // 5
    check_content(rx.got, frames)
    last = {tf.frame.encoder_id: tf.frame.first_pulse_index for tf in frames}
    dropped = [tf.frame for n, tf in enumerate(frames, 1) if n % 5 == 0]
    # a lost frame is seen when a later frame of its encoder arrives (not after the last)
    seen = [f for f in dropped if f.first_pulse_index != last[f.encoder_id]]
    gaps = set()
    for eid in ('pinion', 'gear'):
        mine = [b for b in rx.got if b.encoder_id == eid]
        for prev, cur in zip(mine, mine[1:]):
            if cur.first_pulse_index != prev.end_pulse_index:
                gaps.add((eid, prev.end_pulse_index, cur.first_pulse_index))
    assert seen and gaps == {(f.encoder_id, f.first_pulse_index, f.end_pulse_index)
                             for f in seen}
    lost = sum(len(f.counts) for f in seen)
    assert f'lost {len(seen)} frames, {lost} pulses' in err
    assert 'frame(s) lost' in err


def test_serial_port_that_disappears_is_retried(processes, ros_node, frames, tmp_path):
    link = tmp_path / 'ttyDEVICE'
    rx = Receiver(ros_node)
    proc = processes.node('gear_encoder_bridge', 'live', '--ros-args',
                          '-p', 'transport:=serial', '-p', f'device:={link}',
                          '-p', 'reconnect_max_s:=0.3')
    rx.wait_for_publisher(proc)
    half = len(frames) // 2
    for part in (frames[:half], frames[half:]):
        master, slave = os.openpty()
        link.unlink(missing_ok=True)
        link.symlink_to(os.ttyname(slave))
        n0 = len(rx.got)
        deadline = time.monotonic() + 20
        sent = False
        while time.monotonic() < deadline and len(rx.got) < n0 + len(part):
            if not sent:
                time.sleep(1.0)     # the node reopens within reconnect_max_s
                os.write(master, b'\x00garbage' + b''.join(
                    pack_frame(tf.frame) for tf in part))
                sent = True
            rx.node.spin_until(lambda: False, 0.2)
        assert len(rx.got) == n0 + len(part)
        os.close(master)           # the device goes away
        os.close(slave)
        link.unlink()
        rx.node.spin_until(lambda: False, 1.0)
    rc, _, err = processes.stop(proc)
    assert rc == 0, err
    check_content(rx.got, frames)
    assert err.count(' open at ') == 2, err
    assert 'port lost' in err and 'cannot open' in err
    assert 'garbage bytes' in err


def test_port_in_use_is_one_line_exit_2(processes):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
        proc = processes.node('gear_encoder_bridge', 'live', '--ros-args',
                              '-p', f'port:={port}')
        proc.wait(timeout=30)
        rc, out, err = processes.stop(proc)
    assert rc == 2
    lines = [x for x in (out + err).splitlines() if x.strip()]
    assert len(lines) == 1 and 'cannot listen on udp 127.0.0.1' in lines[0], lines


def test_bad_transport_is_one_line_exit_2(processes):
    proc = processes.node('gear_encoder_bridge', 'live', '--ros-args', '-p', 'transport:=can')
    proc.wait(timeout=30)
    rc, out, err = processes.stop(proc)
    assert rc == 2
    lines = [x for x in (out + err).splitlines() if x.strip()]
    assert len(lines) == 1 and 'bad parameter transport' in lines[0], lines


def test_emulator_cli_from_npz_into_live(processes, ros_node, tmp_path):
    streams = synthetic_streams(3600 * 3, seed=8)
    npz = tmp_path / 'dev.npz'
    np.savez(npz, **streams)
    port = free_udp_port()
    rx = Receiver(ros_node)
    proc = processes.node('gear_encoder_bridge', 'live', '--ros-args', '-p', f'port:={port}')
    rx.wait_for_publisher(proc)
    emu = processes.python('-m', 'gear_io.emulator', '--port', port,
                           '--from-npz', npz, '--rate', '20', '--frame-counts', '1800')
    emu.wait(timeout=60)
    rc, out, err = processes.stop(emu)
    assert rc == 0 and 'emulator: sent' in out, err
    expected = frames_from_streams(streams, CLOCK, 1800)
    rx.wait(len(expected))
    assert processes.stop(proc)[0] == 0
    assert len(rx.got) == len(expected)
    check_content(rx.got, expected)


def test_udp_absurd_frame_does_not_lock_the_encoder_out(processes, ros_node, frames):
    from gear_encoder_bridge.live import RESYNC_FRAMES
    from gear_io.emulator import TimedFrame
    from gear_io.frame import Frame

    # the third pinion frame carries sequence +2^31-1 (CRC-valid): before the fix every later
    # pinion frame was rejected as stale until the device restarted
    pinion = [i for i, tf in enumerate(frames) if tf.frame.encoder_id == 'pinion']
    k = pinion[2]
    f = frames[k].frame
    bad = Frame('pinion', f.sequence + 2**31 - 1, CLOCK, f.first_pulse_index,
                f.first_edge_ticks, f.counts)
    sent = frames[:k] + [TimedFrame(frames[k].due_s, bad)] + frames[k + 1:]
    port = free_udp_port()
    rx = Receiver(ros_node)
    proc = processes.node('gear_encoder_bridge', 'live', '--ros-args', '-p', f'port:={port}')
    rx.wait_for_publisher(proc)
    stream_udp(sent, port, rate=50.0)
    expected = len(sent) - (RESYNC_FRAMES - 1)
    rx.wait(expected)
    rc, _, err = processes.stop(proc)
    assert rc == 0, err
    assert len(rx.got) == expected
    got = [b.first_pulse_index for b in rx.got if b.encoder_id == 'pinion']
    later = [frames[i].frame.first_pulse_index for i in pinion[2 + RESYNC_FRAMES:]]
    assert later and got[-len(later):] == later          # pinion batches flow again
    check_content([b for b in rx.got if b.first_pulse_index in later], frames)
    final = [x for x in err.splitlines() if 'final:' in x]
    assert final and 'lost 0 frames, 0 pulses' in final[0], err
    assert '1 resynchronisations' in final[0] and '2147483647' not in final[0]
    assert err.count('resynchronised on') == 1, err

"""The replay node as a real process on the test's own ROS domain."""
from pathlib import Path
import sys
import time

import numpy as np
import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

sys.path.insert(0, str(Path(__file__).parents[2] / 'gear_io' / 'test'))
from recordings import batches_of, log_time_ns, synthetic_streams, write_mcap_ros2, write_rosbag2  # noqa: E402

from conftest import installed_executable  # noqa: E402

pytestmark = pytest.mark.skipif(
    not installed_executable('gear_encoder_bridge', 'replay').exists(),
    reason='replay is not installed (run make build)')

N_PINION_BATCHES = 130     # more batches than the topic depth (100): loss would show


@pytest.fixture(scope='module')
def streams():
    return synthetic_streams(3600 * N_PINION_BATCHES, seed=11)


@pytest.fixture(scope='module')
def expected(streams):
    return batches_of(streams)


@pytest.fixture(scope='module')
def bag(tmp_path_factory, expected):
    return write_rosbag2(tmp_path_factory.mktemp('bags') / 'bag', expected, 'mcap')


class Receiver:
    """Subscribes both encoder topics (optionally remapped names) of a test node."""

    def __init__(self, node, topics=None):
        from gear_msgs.msg import EncoderIntervals

        from gear_msgs_py.codecs import encoder_batch_from_msg
        from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS

        self.node = node
        self.got = []
        for topic in (topics or ENCODER_TOPICS).values():
            node.create_subscription(
                EncoderIntervals, topic,
                lambda m: self.got.append(encoder_batch_from_msg(m)), ENCODER_QOS)

    def wait(self, n, proc, timeout=60.0):
        ok = self.node.spin_until(lambda: len(self.got) >= n or proc.poll() is not None,
                                  timeout)
        self.node.spin_until(lambda: False, 0.5)     # anything still in flight
        return ok


def check_identical(got, expected):
    key = lambda b: (b.encoder_id, b.first_pulse_index)  # noqa: E731
    assert len(got) == len(expected), f'received {len(got)} of {len(expected)} batches'
    assert len({key(b) for b in got}) == len(got), 'duplicates received'
    by_key = {key(b): b for b in expected}
    for b in got:
        e = by_key[key(b)]
        assert b.pulses_per_rev == e.pulses_per_rev and b.frame_id == e.frame_id
        assert abs(b.stamp_s - e.stamp_s) < 1e-9
        np.testing.assert_array_equal(b.intervals, e.intervals)


def replay(processes, *args):
    return processes.node('gear_encoder_bridge', 'replay', '--ros-args', *args)


@pytest.mark.parametrize('rate', ['0.0', '10.0'])
def test_replay_delivers_every_batch_intact(processes, ros_node, bag, expected, rate):
    rx = Receiver(ros_node)
    proc = replay(processes, '-p', f'bag:={bag}', '-p', f'rate:={rate}')
    rx.wait(len(expected), proc)
    proc.wait(timeout=60)
    rc, out, err = processes.stop(proc)
    assert rc == 0, err
    check_identical(rx.got, expected)
    # per topic, in recorded order
    for eid in ('pinion', 'gear'):
        idx = [b.first_pulse_index for b in rx.got if b.encoder_id == eid]
        assert idx == [b.first_pulse_index for b in expected if b.encoder_id == eid]
    assert 'done:' in err and f'{len(expected)} batches' in err
    if rate == '10.0':   # paced: 1/10 of the recording's span, give or take start-up
        span = max(b.stamp_s + b.intervals.sum() for b in expected)
        times = [float(x.split('in ')[1].split(' s')[0]) for x in err.splitlines()
                 if 'done:' in x]
        assert times[0] >= 0.9 * span / 10


def test_mcap_from_independent_writer_and_remap(processes, ros_node, tmp_path, expected):
    path = write_mcap_ros2(tmp_path / 'rec.mcap', expected[:40])
    rx = Receiver(ros_node, {'pinion': '/rig2/pinion', 'gear': '/gear/encoder/gear'})
    proc = replay(processes, '-p', f'bag:={path}', '-p', 'rate:=0.0',
                  '-r', '/gear/encoder/pinion:=/rig2/pinion')
    rx.wait(40, proc)
    proc.wait(timeout=60)
    rc, _, err = processes.stop(proc)
    assert rc == 0, err
    check_identical(rx.got, expected[:40])
    assert 'pinion -> /rig2/pinion' in err


def test_offsets_play_the_window(processes, ros_node, bag, expected):
    want = [b for b in sorted(expected, key=log_time_ns) if 1.0 <= b.stamp_s < 2.0]
    rx = Receiver(ros_node)
    proc = replay(processes, '-p', f'bag:={bag}', '-p', 'rate:=0',
                  '-p', 'start_offset_s:=1.0', '-p', 'end_offset_s:=2')
    rx.wait(len(want), proc)
    proc.wait(timeout=60)
    assert processes.stop(proc)[0] == 0
    check_identical(rx.got, want)


def test_loop_continues_pulse_index(processes, ros_node, tmp_path):
    streams = synthetic_streams(3600 * 3 + 500, seed=2)
    path = tmp_path / 'short.npz'
    np.savez(path, **streams)
    rx = Receiver(ros_node)
    # rate 2 (not 0, as fast as possible): with no consumer acknowledging, a flood at rate 0
    # outruns this test's subscriber on a loaded machine and keep-last history drops batches,
    # which is not what this test is about (the pulse index across the loop seam).
    proc = replay(processes, '-p', f'bag:={path}', '-p', 'rate:=2.0', '-p', 'loop:=true',
                  '-p', 'batch_size:=1000')
    rx.wait(60, proc)
    rc, _, err = processes.stop(proc)
    assert rc == 0, err
    assert 'loop: period' in err and 'stopped:' in err
    for eid in ('pinion', 'gear'):
        mine = [b for b in rx.got if b.encoder_id == eid]
        assert len(mine) > 20
        gaps = [cur.first_pulse_index - prev.end_pulse_index
                for prev, cur in zip(mine, mine[1:])]
        assert all(cur.stamp_s > prev.stamp_s for prev, cur in zip(mine, mine[1:]))
        if eid == 'pinion':
            assert set(gaps) == {0}
        else:  # the seam interval of the gear is skipped: one pulse per loop (playback.py)
            assert set(gaps) <= {0, 1} and gaps.count(1) >= 1
    pinion = [b for b in rx.got if b.encoder_id == 'pinion']
    assert pinion[-1].end_pulse_index > 2 * 10_800        # played at least two loops
    # loop 1 starts at 3 whole revolutions and repeats loop 0's intervals
    second = next(b for b in pinion if b.first_pulse_index == 10_800)
    np.testing.assert_array_equal(second.intervals, pinion[0].intervals)


def test_bad_path_is_one_error_line_exit_2(processes, tmp_path):
    proc = replay(processes, '-p', f'bag:={tmp_path / "missing_bag"}')
    proc.wait(timeout=30)
    rc, out, err = processes.stop(proc)
    assert rc == 2
    lines = [x for x in (out + err).splitlines() if x.strip()]
    assert len(lines) == 1, lines
    assert '[ERROR]' in lines[0] and 'missing_bag: no such file or directory' in lines[0]


@pytest.mark.parametrize('row,needle', [
    ('# pulses_per_rev: nan\nencoder,interval_s\npinion,1e-5\n', 'pulses_per_rev nan'),
    ('# pulses_per_rev: inf\nencoder,interval_s\npinion,1e-5\n', 'pulses_per_rev inf'),
    ('encoder,interval_s\npinion,' + '5' * 1_000_000 + 'x\n', '1000001 characters'),
], ids=['nan-lines', 'inf-lines', 'huge-value'])
def test_bad_csv_is_one_short_error_line_exit_2(processes, tmp_path, row, needle):
    path = tmp_path / 'daq.csv'
    path.write_text(row)
    proc = replay(processes, '-p', f'bag:={path}')
    proc.wait(timeout=30)
    rc, out, err = processes.stop(proc)
    assert rc == 2
    lines = [x for x in (out + err).splitlines() if x.strip()]
    assert len(lines) == 1 and needle in lines[0] and len(lines[0]) < 400, lines


def test_corrupt_bag_publishes_nothing(processes, ros_node, tmp_path, expected):
    path = write_mcap_ros2(tmp_path / 'rec.mcap', expected[:60])
    data = bytearray(path.read_bytes())
    data[len(data) * 3 // 4: len(data) * 3 // 4 + 32] = bytes(32)   # a late chunk
    path.write_bytes(bytes(data))
    rx = Receiver(ros_node)
    proc = replay(processes, '-p', f'bag:={path}', '-p', 'rate:=0.0',
                  '-p', 'wait_for_subscribers:=0')
    proc.wait(timeout=30)
    ros_node.spin_until(lambda: False, 1.0)
    rc, out, err = processes.stop(proc)
    assert rc == 2, err
    lines = [x for x in (out + err).splitlines() if x.strip()]
    assert len(lines) == 1 and 'corrupt mcap file' in lines[0], lines
    assert rx.got == []


def test_bad_parameter_is_one_line_exit_2(processes, bag):
    proc = replay(processes, '-p', f'bag:={bag}', '-p', 'start_offset_s:=3.0',
                  '-p', 'end_offset_s:=1.0')
    proc.wait(timeout=30)
    rc, out, err = processes.stop(proc)
    assert rc == 2
    lines = [x for x in (out + err).splitlines() if x.strip()]
    assert len(lines) == 1 and 'bad parameter end_offset_s' in lines[0], lines


def test_ctrl_c_ends_cleanly(processes, bag):
    proc = replay(processes, '-p', f'bag:={bag}', '-p', 'rate:=1.0', '-p', 'loop:=true',
                  '-p', 'wait_for_subscribers:=0')
    time.sleep(2.0)
    assert proc.poll() is None
    rc, out, err = processes.stop(proc)
    assert rc == 0, err
    assert 'stopped:' in err and 'Traceback' not in err and 'invalid' not in err


def test_csv_counts_with_clock_parameter(processes, ros_node, tmp_path):
    rng = np.random.default_rng(1)
    counts = {'pinion': rng.integers(1300, 1370, 2500), 'gear': rng.integers(1760, 1830, 1900)}
    path = tmp_path / 'daq.csv'
    path.write_text('encoder,counts\n' + ''.join(
        f'{e},{c}\n' for e in ('pinion', 'gear') for c in counts[e]))
    rx = Receiver(ros_node)
    proc = replay(processes, '-p', f'bag:={path}', '-p', 'rate:=0.0', '-p', 'clock_hz:=80e6',
                  '-p', 'batch_size:=1000', '-p', 'pulses_per_rev:=1024')
    rx.wait(5, proc)
    proc.wait(timeout=60)
    rc, _, err = processes.stop(proc)
    assert rc == 0, err
    assert len(rx.got) == 5      # 3 pinion + 2 gear batches of <= 1000
    for eid in ('pinion', 'gear'):
        mine = sorted((b for b in rx.got if b.encoder_id == eid), key=lambda b: b.stamp_s)
        np.testing.assert_array_equal(np.concatenate([b.intervals for b in mine]),
                                      counts[eid] / 80e6)
        assert [b.first_pulse_index for b in mine] == list(range(0, len(counts[eid]), 1000))
        assert all(b.pulses_per_rev == 1024 for b in mine)


def test_slow_consumer_with_feedback_loses_nothing(processes, ros_node, bag, expected):
    from gear_runtime.feedback import ConsumerFeedback

    feedback = ConsumerFeedback(ros_node)
    rx = Receiver(ros_node)

    class Slow(list):
        def append(self, b):
            time.sleep(0.003)              # 3 ms per batch: far slower than the transport
            super().append(b)
            feedback.taken(b.encoder_id, b.end_pulse_index)

    rx.got = Slow()
    proc = replay(processes, '-p', f'bag:={bag}', '-p', 'rate:=0.0')
    rx.wait(len(expected), proc)
    proc.wait(timeout=60)
    rc, _, err = processes.stop(proc)
    assert rc == 0, err
    check_identical(list(rx.got), expected)

"""The monitor's stages as separate processes over DDS (issue 14): te_tsa -> diagnoser.

The same recorded encoder stream (a replay at rate 0, held back by both consumers, so both
get every pulse) goes to a ``monitor`` in ``/one`` and to a ``te_tsa`` + ``diagnoser`` pair
in ``/two`` (encoder topics remapped to the replay's): both must give the same state
sequence, tooth and depth (within 0.01).
"""
from pathlib import Path

import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

from gear_msgs_py.diagnosis import OK, STALE, WARN  # noqa: E402

ENCODERS = ['-r', 'gear/encoder/pinion:=/gear/encoder/pinion',
            '-r', 'gear/encoder/gear:=/gear/encoder/gear',
            '-r', 'gear/encoder/consumed:=/gear/encoder/consumed']
BAGS = Path(__file__).resolve().parents[1] / 'bags'


def log_of(ros_node, topic):
    from diagnostic_msgs.msg import DiagnosticArray

    from gear_msgs_py.diagnosis import parse_status
    from gear_msgs_py.topics import DIAGNOSIS_QOS

    got = []
    ros_node.create_subscription(DiagnosticArray, topic,
                                 lambda m: got.extend(parse_status(s) for s in m.status),
                                 DIAGNOSIS_QOS)
    return got


def states(log):
    """The sequence of (level, state) with repeats (heartbeats) collapsed."""
    seq = []
    for d in log:
        key = (d['level'], d['values'].get('state'))
        if not seq or seq[-1] != key:
            seq.append(key)
    return seq


def last_crack(log):
    cracks = [d for d in log if d['level'] == WARN and d['values'].get('curves_ready') == 1
              and d['values']['depth_ratio'] == d['values']['depth_ratio']]
    return cracks[-1] if cracks else None


def test_two_processes_give_the_monitors_diagnosis(processes, ros_node, curves_cache_dir):
    one = log_of(ros_node, '/one/gear/diagnosis')
    two = log_of(ros_node, '/two/gear/diagnosis')
    common = ['-p', f'curves_cache:={curves_cache_dir}', '-p', 'max_update_hz:=0.0']
    processes.node('gear_te_monitor', 'monitor', '--ros-args', '-r', '__ns:=/one',
                   *ENCODERS, *common)
    processes.node('gear_te_monitor', 'diagnoser', '--ros-args', '-r', '__ns:=/two',
                   '-p', f'curves_cache:={curves_cache_dir}')
    assert ros_node.spin_until(lambda: two, timeout=30)
    assert two[0]['message'] == 'waiting for gear/tsa' and two[0]['level'] == OK
    processes.node('gear_te_monitor', 'te_tsa', '--ros-args', '-r', '__ns:=/two', *ENCODERS,
                   '-p', 'max_update_hz:=0.0')
    assert ros_node.spin_until(  # both up: the te_tsa's STALE has reached the diagnoser
        lambda: one and two[-1]['message'] == 'no encoder data yet', timeout=30)
    # A replay waits for its slowest consumer (both report): both get every pulse.
    rep = processes.node('gear_encoder_bridge', 'replay', '--ros-args',
                         '-p', f'bag:={BAGS / "tooth15_d08"}', '-p', 'rate:=0.0',
                         '-p', 'wait_for_subscribers:=2')
    assert rep.wait(timeout=120) == 0
    assert ros_node.spin_until(lambda: one[-1]['level'] == STALE and two[-1]['level'] == STALE,
                               timeout=20)
    a, b = last_crack(one), last_crack(two)
    assert a is not None and b is not None, ([d['message'] for d in one[-3:]],
                                             [d['message'] for d in two[-3:]])
    assert a['values']['tooth_id'] == b['values']['tooth_id'] == 15
    assert abs(a['values']['depth_ratio'] - b['values']['depth_ratio']) <= 0.01, \
        (a['message'], b['message'])
    assert abs(a['values']['depth_ratio'] - 0.8) <= 0.07
    assert a['message'] == b['message']
    # The same states in the same order; the diagnoser's "waiting" line comes first.
    sa, sb = states(one), states(two)
    assert sb[0] == (OK, 0)
    assert sb[1:] == sa, (sa, sb)

"""The monitor's stages as separate processes over DDS (issue 14): te_tsa -> diagnoser.

The same recorded encoder stream (a replay held back by both consumers, so both get every
pulse) goes to a ``monitor`` in ``/one`` and to a ``te_tsa`` + ``diagnoser`` pair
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


def messages(log):
    """The diagnosis lines in order, repeats collapsed (what a failed comparison shows)."""
    seq = []
    for d in log:
        if not seq or seq[-1] != d['message']:
            seq.append(d['message'])
    return seq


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


def record_raw(ros_node, topic):
    """Every message on ``topic`` as the serialized bytes a ``ros2 bag record`` stores."""
    import time

    from gear_msgs.msg import AngleSignal

    from gear_msgs_py.topics import TSA_QOS

    got = []
    ros_node.create_subscription(AngleSignal, topic, lambda m: got.append((time.time_ns(), m)),
                                 TSA_QOS, raw=True)
    return got


def write_tsa_bag(path, topic, messages):
    """A rosbag2 (mcap) of ``gear/tsa`` alone from raw CDR messages."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from gear_msgs_py.typestore import ANGLE_SIGNAL, gear_typestore

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection(topic, ANGLE_SIGNAL, typestore=gear_typestore())
        for t, raw in messages:
            w.write(conn, t, raw)


def test_two_processes_give_the_monitors_diagnosis(processes, ros_node, curves_cache_dir,
                                                   tmp_path):
    import json

    one = log_of(ros_node, '/one/gear/diagnosis')
    two = log_of(ros_node, '/two/gear/diagnosis')
    tsas = record_raw(ros_node, '/two/gear/tsa')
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
    # A replay waits for its slowest consumer (both report): both get every pulse. Real
    # time, so that this test's subscriber (keep last 10) sees every diagnosis too.
    rep = processes.node('gear_encoder_bridge', 'replay', '--ros-args',
                         '-p', f'bag:={BAGS / "tooth15_d08"}', '-p', 'rate:=1.0',
                         '-p', 'wait_for_subscribers:=2')
    assert ros_node.spin_until(lambda: rep.poll() is not None, timeout=120)  # spinning:
    assert rep.returncode == 0  # this test's subscriber keeps up with the diagnoses
    rep_log = rep.stderr.read()
    assert ros_node.spin_until(lambda: one[-1]['level'] == STALE and two[-1]['level'] == STALE,
                               timeout=20)
    a, b = last_crack(one), last_crack(two)
    assert a is not None and b is not None, ([d['message'] for d in one[-3:]],
                                             [d['message'] for d in two[-3:]], rep_log)
    assert a['values']['tooth_id'] == b['values']['tooth_id'] == 15
    assert abs(a['values']['depth_ratio'] - b['values']['depth_ratio']) <= 0.01, \
        (a['message'], b['message'])
    assert abs(a['values']['depth_ratio'] - 0.8) <= 0.07
    assert a['message'] == b['message']
    # The same states in the same order; the diagnoser's "waiting" line comes first.
    sa, sb = states(one), states(two)
    assert sb[0] == (OK, 0)
    assert sb[1:] == sa, (sa, sb, messages(one)[-6:], messages(two)[-6:])
    # The recording of gear/tsa alone diagnoses offline to the same answer.
    bag = tmp_path / 'tsa_bag'
    write_tsa_bag(bag, '/two/gear/tsa', tsas)
    out = tmp_path / 'tsa.json'
    proc = processes.node('gear_te_monitor', 'diagnose', bag, '--json', out,
                          '--curves-cache', curves_cache_dir, '--no-progress')
    assert proc.wait(timeout=120) == 0, proc.stderr.read()
    got = json.loads(out.read_text())
    assert got['recording']['kind'] == 'tsa' and got['tooth_id'] == 15
    assert abs(got['depth_ratio'] - b['values']['depth_ratio']) <= 0.01, got['message']
    # ... and played by replay into a fresh diagnoser gives the same last diagnosis.
    three = log_of(ros_node, '/three/gear/diagnosis')
    processes.node('gear_te_monitor', 'diagnoser', '--ros-args', '-r', '__ns:=/three',
                   '-p', f'curves_cache:={curves_cache_dir}', '-p', "history_db:=''")
    assert ros_node.spin_until(lambda: three, timeout=30)
    rep = processes.node('gear_encoder_bridge', 'replay', '--ros-args', '-r', '__ns:=/three',
                         '-p', f'bag:={bag}', '-p', 'rate:=5.0')
    assert ros_node.spin_until(lambda: rep.poll() is not None, timeout=60)
    assert rep.returncode == 0
    ros_node.spin_until(lambda: False, timeout=1.0)
    c = last_crack(three)
    assert c is not None and c['values']['tooth_id'] == 15, [d['message'] for d in three[-3:]]
    assert c['message'] == b['message']


def test_diagnoser_restart_resumes_at_once_with_its_history(processes, ros_node, tmp_path,
                                                           curves_cache_dir):
    """Kill -9 of the diagnoser while te_tsa runs: it resumes and keeps its history.

    The restarted diagnoser diagnoses the latched TSA (transient local) within a few
    updates and reloads the onset from its history file.
    """
    import math
    import os
    import signal

    from gear_msgs.msg import CrackEstimate

    from gear_msgs_py.estimate import CRACK, crack_estimate_from_msg
    from gear_msgs_py.topics import CRACK_QOS, CRACK_TOPIC

    got = []
    ros_node.create_subscription(CrackEstimate, CRACK_TOPIC,
                                 lambda m: got.append(crack_estimate_from_msg(m)), CRACK_QOS)
    one = log_of(ros_node, '/gear/diagnosis')
    db = tmp_path / 'history.sqlite'
    diag_args = ['--ros-args', '-p', f'curves_cache:={curves_cache_dir}',
                 '-p', f'history_db:={db}']
    processes.node('gear_sim', 'sim', '--ros-args', '-p', 'crack_tooth:=15',
                   '-p', 'crack_depth:=0.5', '-p', 'crack_growth_per_hour:=1.2',
                   '-p', 'rate:=2.0')
    processes.node('gear_te_monitor', 'te_tsa', '--ros-args', '-p', 'update_every:=10')
    dg = processes.node('gear_te_monitor', 'diagnoser', *diag_args)
    assert ros_node.spin_until(lambda: any(math.isfinite(e.onset_time) for e in got),
                               timeout=90), [e.state for e in got[-5:]]
    onset = next(e for e in got if math.isfinite(e.onset_time)).onset_time
    ros_node.spin_until(lambda: False, timeout=1.0)
    os.killpg(dg.pid, signal.SIGKILL)
    dg.wait(10)
    n0 = len(one)
    got.clear()
    dg2 = processes.node('gear_te_monitor', 'diagnoser', *diag_args)
    # "waiting for gear/tsa" at most until the latched TSA is discovered, then the crack
    # again within a few of the te_tsa's updates (3 a second here).
    def diagnosed():
        return [d for d in one[n0:] if d['message'] != 'waiting for gear/tsa']

    assert ros_node.spin_until(lambda: any(e.state == CRACK for e in got) and diagnosed(),
                               timeout=60)
    diagnosed = diagnosed()
    assert diagnosed[0]['level'] == 1, [d['message'] for d in diagnosed[:3]]  # the crack
    assert got[0].onset_time == onset
    assert all(e.onset_time == onset for e in got if e.state == CRACK)
    rc, _, err = processes.stop(dg2)
    assert 'rows reloaded, onset' in err, err


def test_diagnoser_of_another_rig_is_a_fault_without_depth(processes, ros_node, tmp_path,
                                                           curves_cache_dir):
    """A TSA whose rig id does not match: FAULT with that reason, no depth."""
    import yaml

    from gear_rig.rig import default_rig_path

    other = tmp_path / 'other_rig.yaml'
    doc = yaml.safe_load(default_rig_path().read_text())
    doc['rig_id'] = 'another-rig'
    other.write_text(yaml.safe_dump(doc))
    two = log_of(ros_node, '/gear/diagnosis')
    processes.node('gear_te_monitor', 'diagnoser', '--ros-args', '-p', f'rig:={other}',
                   '-p', f'curves_cache:={curves_cache_dir}', '-p', "history_db:=''")
    processes.node('gear_te_monitor', 'te_tsa')
    processes.node('gear_sim', 'sim', '--ros-args', '-p', 'rate:=2.0')

    def refused():
        return any(d['level'] == 2 and "this diagnoser's rig is another-rig" in d['message']
                   for d in two)

    assert ros_node.spin_until(refused, timeout=60), [d['message'] for d in two[-3:]]
    d = next(d for d in two if "this diagnoser's rig is another-rig" in d['message'])
    assert d['message'].startswith('TSA from rig ')
    assert d['values']['depth_ratio'] != d['values']['depth_ratio']  # NaN: no depth

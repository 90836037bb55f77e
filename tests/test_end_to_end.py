"""The whole suite with real processes and real DDS (issue 5).

Each test runs on its own ROS domain with localhost discovery; every process it starts is
stopped with SIGINT/SIGTERM and waited for. Each chain must end with a /gear/diagnosis that
names the right tooth and a depth within 0.07 of the truth.
"""
from pathlib import Path
import socket

import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')


from gear_msgs_py.diagnosis import STALE, WARN  # noqa: E402

BAGS = Path(__file__).resolve().parents[1] / 'bags'






def cracked_with_depth(diag, tooth=15, start=0):
    def pred():
        for d in diag[start:]:
            v = d['values']
            if d['level'] == WARN and v.get('curves_ready') == 1 and v['tooth_id'] == tooth \
                    and v['depth_ratio'] == v['depth_ratio']:
                return d
        return None
    return pred


def assert_diagnosis(d, tooth, depth):
    assert d is not None
    assert d['values']['tooth_id'] == tooth, d['message']
    assert abs(d['values']['depth_ratio'] - depth) <= 0.07, d['message']


def test_sim_to_monitor(processes, ros_node, diagnosis_log, start_monitor):
    diag = diagnosis_log
    mon = start_monitor()
    processes.node('gear_sim', 'sim', '--ros-args', '-p', 'crack_tooth:=44',
                   '-p', 'crack_depth:=0.6', '-p', 'rate:=2.0')
    pred = cracked_with_depth(diag, tooth=44)
    assert ros_node.spin_until(pred, timeout=60), [d['message'] for d in diag[-3:]]
    assert_diagnosis(pred(), 44, 0.6)
    assert mon.poll() is None


def test_replay_of_a_bag_to_monitor(processes, ros_node, diagnosis_log, start_monitor):
    diag = diagnosis_log
    start_monitor()
    assert ros_node.spin_until(lambda: diag, timeout=30)  # monitor up and discovered
    rep = processes.node('gear_encoder_bridge', 'replay', '--ros-args',
                         '-p', f'bag:={BAGS / "tooth15_d08"}', '-p', 'rate:=2.0')
    pred = cracked_with_depth(diag)
    assert ros_node.spin_until(pred, timeout=60), [d['message'] for d in diag[-3:]]
    assert_diagnosis(pred(), 15, 0.8)
    rep.wait(timeout=30)
    assert rep.returncode == 0  # the replay ends cleanly at the end of the recording


def free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_live_udp_from_the_emulator_to_monitor(processes, ros_node, diagnosis_log,
                                                start_monitor, py_env):
    diag = diagnosis_log
    port = free_udp_port()
    start_monitor()
    processes.node('gear_encoder_bridge', 'live', '--ros-args', '-p', 'transport:=udp',
                   '-p', 'bind:=127.0.0.1', '-p', f'port:={port}')
    assert ros_node.spin_until(lambda: diag, timeout=30)
    env = dict(py_env, ROS_DOMAIN_ID=processes.env['ROS_DOMAIN_ID'])
    processes.python('-m', 'gear_sim.emulator', '--port', port, '--synthetic',
                     '--crack-tooth', 15, '--crack-depth', 0.8, '--revolutions', 60,
                     '--rate', 2, env=env)
    pred = cracked_with_depth(diag)
    assert ros_node.spin_until(pred, timeout=90), [d['message'] for d in diag[-3:]]
    assert_diagnosis(pred(), 15, 0.8)


def test_bridge_killed_and_restarted_goes_stale_then_recovers(processes, ros_node, diagnosis_log,
                                                              start_monitor):
    diag = diagnosis_log
    start_monitor('stale_timeout_s:=1.0')
    assert ros_node.spin_until(lambda: diag, timeout=30)
    args = ['--ros-args', '-p', f'bag:={BAGS / "tooth15_d08"}', '-p', 'loop:=true']
    rep = processes.node('gear_encoder_bridge', 'replay', *args)
    assert ros_node.spin_until(cracked_with_depth(diag), timeout=60)
    processes.stop(rep)  # the bridge dies mid-stream
    n0 = len(diag)
    assert ros_node.spin_until(lambda: any(d['level'] == STALE for d in diag[n0:]),
                               timeout=10), 'no STALE after the bridge stopped'
    n1 = len(diag)
    processes.node('gear_encoder_bridge', 'replay', *args)  # back, counting from 0 again
    pred = cracked_with_depth(diag, start=n1)
    assert ros_node.spin_until(pred, timeout=60), [d['message'] for d in diag[-3:]]
    assert_diagnosis(pred(), 15, 0.8)
    assert pred()['values']['source_restarts'] >= 1


def test_replay_at_rate_10_loses_no_pulse(processes, ros_node, diagnosis_log, start_monitor):
    diag = diagnosis_log
    start_monitor()
    assert ros_node.spin_until(lambda: diag, timeout=30)
    rep = processes.node('gear_encoder_bridge', 'replay', '--ros-args',
                         '-p', f'bag:={BAGS / "tooth15_d08"}', '-p', 'rate:=10.0')
    rep.wait(timeout=60)
    assert rep.returncode == 0
    # 30 recorded revolutions: all but the first and the last (whose gear data do not
    # cover them entirely) are complete; no pulse is lost.
    assert ros_node.spin_until(
        lambda: diag and diag[-1]['values'].get('revolutions_emitted', 0) >= 28, timeout=20), \
        diag[-1]['values'] if diag else None
    v = diag[-1]['values']
    assert v['lost_pulses'] == 0 and v['duplicate_batches'] == 0, v
    assert v['bad_messages'] == 0 and v['out_of_order_batches'] == 0, v

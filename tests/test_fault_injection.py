"""Scripted fault sequences into the live monitor, real processes and real DDS (issue 11).

``tests/tools/fault_player.py`` publishes model encoder data (a cracked pinion, 1000 rpm,
the default 80 MHz counter chain) at twice real time and injects, one after the other with
clean data after each: one encoder silent, a 3 % speed-ratio error, a speed step 1000 ->
1500 -> 1000 rpm, absurd CRC-valid frames (1-tick counts, a 1 Hz clock, counts of 2^32-1), and gear
intervals 3 % long with true stamps (misaligned time bases). The installed ``monitor``
diagnoses it; the test asserts, in the order of the script, the state each fault must give
and, in the clean data after it, the right tooth and a depth within 0.07 (as
tests/test_end_to_end.py) again before the next fault; that no diagnosis ever names another
tooth (the monitor never reports a confident wrong answer); and that the run ends correct.
Phases are a few rig seconds (a full average is 10 revolutions, 0.6 s at 1000 rpm); at
rate 2 the sequence takes about 16 s of wall time.
"""
from pathlib import Path
import re
import sys
import time

import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

from gear_msgs_py.diagnosis import ERROR, OK, WARN  # noqa: E402

PLAYER = Path(__file__).resolve().parent / 'tools' / 'fault_player.py'
RATE = 2.0
DEPTH_TOL = 0.07
STALE_TIMEOUT_S = 0.5


@pytest.fixture
def timed_diagnoses(ros_node):
    """Every /gear/diagnosis status, parsed, with its arrival time (CLOCK_MONOTONIC)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from gear_msgs_py.diagnosis import parse_status
    from gear_msgs_py.topics import DIAGNOSIS_QOS, DIAGNOSIS_TOPIC

    got = []
    ros_node.create_subscription(
        DiagnosticArray, DIAGNOSIS_TOPIC,
        lambda m: got.extend((time.monotonic(), parse_status(s)) for s in m.status),
        DIAGNOSIS_QOS)
    return got


def play(processes, ros_node, diags, py_env, tooth, depth, seed, phases):
    """Run the player to its end; returns [(name, arg, start, end)] in monotonic seconds."""
    env = dict(py_env, ROS_DOMAIN_ID=processes.env['ROS_DOMAIN_ID'],
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    proc = processes.start([sys.executable, PLAYER, '--tooth', tooth, '--depth', depth,
                            '--seed', seed, '--rate', RATE, *phases], env=env)
    rig_s = sum(float(p.split(':')[-1]) for p in phases)
    deadline = time.monotonic() + rig_s / RATE + 60
    while proc.poll() is None and time.monotonic() < deadline:
        ros_node.spin_until(lambda: False, timeout=0.2)
    ros_node.spin_until(lambda: False, timeout=1.0)  # the last diagnoses
    rc, out, err = processes.stop(proc)
    assert rc == 0, err[-2000:]
    starts = [ln.split() for ln in out.splitlines() if ln.startswith('PHASE ')]
    done = next(float(ln.split()[1]) for ln in out.splitlines() if ln.startswith('DONE '))
    assert len(starts) == len(phases), out
    result = []
    for i, (_, idx, _name, t) in enumerate(starts):
        spec = phases[int(idx)].split(':')
        end = float(starts[i + 1][3]) if i + 1 < len(starts) else done
        result.append((spec[0], spec[1] if len(spec) == 3 else '', float(t), end))
    return result


SIGNATURES = {  # phase -> (level, text in the message) of the state it must give
    'silent': (ERROR, 'gear encoder silent'),
    'ratio': (ERROR, 'speed ratio'),
    'speed': (OK, 'speed changed'),  # COLLECTING is level OK (STALE is silence only)
    'absurd': (ERROR, 'plausible'),
    'misalign': (ERROR, 'stamp disagrees'),
}


def shows(name, arg, d):
    """Whether diagnosis ``d`` is the state phase ``name`` (argument ``arg``) must give."""
    level, text = SIGNATURES[name]
    if d['level'] != level or text not in d['message']:
        return False
    if name == 'speed':  # "speed changed (A -> B rpm)": up to 1500, down to 1000
        m = re.match(r'speed changed \(([0-9.]+) -> ([0-9.]+) rpm\)', d['message'])
        return bool(m) and (float(m.group(2)) > float(m.group(1))) == (float(arg) > 1000.0)
    return True


def correct(d, tooth, depth):
    """The right tooth and a depth within DEPTH_TOL from the 1000 rpm curves."""
    v = d['values']
    return (d['level'] == WARN and v['tooth_id'] == tooth and v.get('curves_ready') == 1
            and abs(v['depth_ratio'] - depth) <= DEPTH_TOL)


def test_fault_sequence_gives_the_right_states_and_recovers_after_each(
        processes, ros_node, timed_diagnoses, start_monitor, py_env):
    tooth, depth, seed = 27, 0.8, 31
    diags = timed_diagnoses
    mon = start_monitor(f'stale_timeout_s:={STALE_TIMEOUT_S}')
    assert ros_node.spin_until(lambda: diags, timeout=30), 'monitor never published'
    phases = ['clean:4', 'silent:gear:3', 'clean:5.5', 'ratio:1.03:2', 'clean:3',
              'speed:1500:2', 'speed:1000:3', 'absurd:tick:0.3', 'clean:3',
              'absurd:hz1:0.3', 'clean:3', 'absurd:maxc:0.3', 'clean:3', 'misalign:1.03:2',
              'clean:3']
    timeline = play(processes, ros_node, diags, py_env, tooth, depth, seed, phases)
    assert mon.poll() is None, 'the monitor died'

    # Never a confident wrong answer: every crack diagnosis names the right tooth.
    wrong = [d['message'] for _, d in diags if d['level'] == WARN
             and d['values']['tooth_id'] != tooth]
    assert not wrong, wrong[:5]

    # The monitor handles the data in order, so its diagnoses follow the script in order
    # (arrival times carry its processing lag, which a loaded machine makes seconds long:
    # the timing targets are asserted on explicit rig times in test_restarts.py). Each
    # fault must show its state, and clean data after it must give the right tooth and
    # depth again before the next fault's state.
    seq = [d for _, d in diags]
    pos = next(j for j, d in enumerate(seq) if correct(d, tooth, depth))  # before any fault
    for name, arg, _, _ in timeline[1:]:
        if name in SIGNATURES:
            hit = next((j for j in range(pos, len(seq)) if shows(name, arg, seq[j])), None)
            assert hit is not None, (name, arg, [d['message'] for d in seq[pos:pos + 5]])
            pos = hit + 1
        if name == 'clean' or (name == 'speed' and arg == '1000'):
            hit = next((j for j in range(pos, len(seq)) if correct(seq[j], tooth, depth)), None)
            assert hit is not None, (name, [d['message'] for d in seq[pos:pos + 5]])
            pos = hit
    ended = [d for d in seq if not d['message'].startswith('no encoder data')]
    assert all(correct(d, tooth, depth) for d in ended[-3:]), [d['message'] for d in ended[-3:]]


def test_encoder_faults_reach_the_diagnosis_through_te_tsa_and_diagnoser(
        processes, ros_node, timed_diagnoses, curves_cache_dir, py_env):
    """The two-process layout (issue 14): te_tsa -> gear/tsa -> diagnoser.

    One encoder silent and a speed-ratio error at the encoders reach /gear/diagnosis as
    FAULT with their reason (the te_tsa's, carried in the TSA's context), and clean data
    after each gives the right tooth and depth again.
    """
    tooth, depth, seed = 27, 0.8, 31
    diags = timed_diagnoses
    processes.node('gear_te_monitor', 'diagnoser', '--ros-args',
                   '-p', f'curves_cache:={curves_cache_dir}', '-p', "history_db:=''")
    processes.node('gear_te_monitor', 'te_tsa', '--ros-args',
                   '-p', f'stale_timeout_s:={STALE_TIMEOUT_S}')
    assert ros_node.spin_until(lambda: any('no encoder data' in d['message']
                                           for _, d in diags), timeout=30)
    phases = ['clean:4', 'silent:gear:3', 'clean:5.5', 'ratio:1.03:2', 'clean:3']
    timeline = play(processes, ros_node, diags, py_env, tooth, depth, seed, phases)
    seq = [d for _, d in diags]
    pos = next(j for j, d in enumerate(seq) if correct(d, tooth, depth))
    for name, arg, _, _ in timeline[1:]:
        if name in SIGNATURES:
            hit = next((j for j in range(pos, len(seq)) if shows(name, arg, seq[j])), None)
            assert hit is not None, (name, arg, [d['message'] for d in seq[pos:pos + 5]])
            assert seq[hit]['message'].startswith('input fault: ')
            pos = hit + 1
        else:
            hit = next((j for j in range(pos, len(seq)) if correct(seq[j], tooth, depth)), None)
            assert hit is not None, (name, [d['message'] for d in seq[pos:pos + 5]])
            pos = hit
    # Then both encoders silent: STALE with the te_tsa's reason.
    assert ros_node.spin_until(lambda: diags[-1][1]['level'] == 3
                               and 'no encoder data' in diags[-1][1]['message'], timeout=10)

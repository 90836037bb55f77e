"""The `monitor` node with real processes and real DDS."""
import math
import time

import numpy as np
import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')


from gear_msgs_py.diagnosis import ERROR, OK, STALE, WARN  # noqa: E402


def test_diagnosis_numbers_agree_with_crack_topic(processes, ros_node, diagnosis_log,
                                                  start_monitor):
    from gear_msgs.msg import AngleSignal, CrackEstimate

    from gear_msgs_py.estimate import CRACK, NUMBER_KEYS, crack_estimate_from_msg
    from gear_msgs_py.topics import CRACK_QOS, CRACK_TOPIC, TSA_QOS, TSA_TOPIC

    diag = diagnosis_log
    cracks, tsas = [], []
    ros_node.create_subscription(CrackEstimate, CRACK_TOPIC,
                                 lambda m: cracks.append(crack_estimate_from_msg(m)), CRACK_QOS)
    ros_node.create_subscription(AngleSignal, TSA_TOPIC, tsas.append, TSA_QOS)
    mon = start_monitor()
    # Before any data the monitor says so, at >= 1 Hz, with level STALE.
    assert ros_node.spin_until(lambda: diag, timeout=30)
    assert diag[0]['level'] == STALE and 'no encoder data' in diag[0]['message']
    sim = processes.node('gear_sim', 'sim', '--ros-args', '-p', 'crack_tooth:=15',
                         '-p', 'crack_depth:=0.8', '-p', 'rate:=2.0')

    def cracked():
        return any(d['level'] == WARN and d['values']['curves_ready'] == 1 for d in diag)

    assert ros_node.spin_until(cracked, timeout=60), [d['message'] for d in diag[-5:]]
    collecting = [d for d in diag if d['message'].startswith('collecting')]
    assert any('/10 revolutions' in d['message'] for d in collecting), \
        'no COLLECTING k/N state before the first estimate'
    assert all(d['level'] == OK for d in collecting)  # working, not STALE (silence only)
    processes.stop(sim)
    # Silent encoders: the monitor keeps publishing its last estimate (level STALE) and
    # /gear/crack holds the same estimate (latched).
    ros_node.spin_until(lambda: False, timeout=2.5)
    last = [d for d in diag if d['level'] == WARN][-1]
    v = last['values']
    assert v['tooth_id'] == 15
    # The matched tooth decision (model.md 6.1): a runner-up and a usable margin (runner-up
    # score <= 80 % of the winner's), on /diagnosis and on /gear/crack alike.
    assert v['runner_up_tooth'] not in (0, 15), last['message']
    assert 0.2 <= v['tooth_confidence'] <= 1.0, last['message']
    crack = [c for c in cracks if c.state == CRACK][-1]
    assert (crack.tooth_id, crack.runner_up_tooth) == (15, v['runner_up_tooth'])
    assert crack.tooth_confidence >= 0.2
    assert abs(v['depth_ratio'] - 0.8) <= 0.07, last['message']
    assert last['name'] == 'gear_te_monitor: rezaei2021_table1'
    assert 'crack on pinion tooth 15, depth ratio' in last['message']
    final = diag[-1]
    assert final['level'] == STALE and 'no encoder data' in final['message']
    for key, value in final['values'].items():
        assert isinstance(value, (int, float)), key
    c = cracks[-1].numbers()
    for key in NUMBER_KEYS:
        a, b = c[key], final['values'][key]
        assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-12), key
    assert tsas and tsas[-1].unit == 'mm/s' and len(tsas[-1].values) == 3600
    assert mon.poll() is None


def test_stale_when_silent_and_reset_service(processes, ros_node, diagnosis_log, start_monitor):
    from std_srvs.srv import Trigger

    diag = diagnosis_log
    start_monitor('stale_timeout_s:=0.5')
    sim = processes.node('gear_sim', 'sim', '--ros-args', '-p', 'rate:=3.0')
    assert ros_node.spin_until(lambda: any(d['values'].get('revolutions', 0) >= 3
                                           for d in diag), timeout=60)
    processes.stop(sim)
    n0 = len(diag)
    assert ros_node.spin_until(lambda: any(d['level'] == STALE and 'no encoder data' in
                                           d['message'] for d in diag[n0:]), timeout=10)
    client = ros_node.create_client(Trigger, '/monitor/reset')
    assert ros_node.spin_until(client.service_is_ready, timeout=10)
    fut = client.call_async(Trigger.Request())
    assert ros_node.spin_until(fut.done, timeout=10) and fut.result().success


def test_fault_on_mismatched_lines_and_bad_messages_keep_it_running(
        processes, ros_node, diagnosis_log, start_monitor):
    from gear_msgs.msg import EncoderIntervals

    from gear_msgs_py.batch import EncoderBatch
    from gear_msgs_py.codecs import encoder_intervals_msg
    from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS

    diag = diagnosis_log
    mon = start_monitor()
    pubs = {e: ros_node.create_publisher(EncoderIntervals, t, ENCODER_QOS)
            for e, t in ENCODER_TOPICS.items()}
    assert ros_node.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()),
                               timeout=30)
    # A gear batch published on the pinion topic is a wiring error: counted, not used.
    pubs['pinion'].publish(encoder_intervals_msg(
        EncoderBatch('gear', 3600, 0, 0.0, np.full(100, 2e-5))))
    # A pinion encoder with 1000 lines on a 3600-line rig: FAULT with the reason.
    t = 0.0
    for i in range(20):
        iv = np.full(500, 6e-5)
        pubs['pinion'].publish(encoder_intervals_msg(EncoderBatch('pinion', 1000, i * 500, t, iv)))
        pubs['gear'].publish(encoder_intervals_msg(EncoderBatch('gear', 1000, i * 500, t,
                                                                iv * 59 / 44)))
        t += iv.sum()
        ros_node.spin_until(lambda: False, timeout=0.02)

    def faulted():
        return any(d['level'] == ERROR and '1000 lines' in d['message'] for d in diag)

    assert ros_node.spin_until(faulted, timeout=20), [d['message'] for d in diag[-3:]]
    assert ros_node.spin_until(lambda: diag[-1]['values']['bad_messages'] >= 1, timeout=5)
    time.sleep(0.2)
    assert mon.poll() is None, 'the monitor died on bad input'


def test_lost_pulses_give_nan_samples_and_the_node_keeps_running(processes, ros_node,
                                                                 diagnosis_log, start_monitor):
    from gear_msgs.msg import AngleSignal, EncoderIntervals

    from gear_msgs_py.batch import EncoderBatch
    from gear_msgs_py.codecs import encoder_intervals_msg
    from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS, TE_SPEED_QOS, TE_SPEED_TOPIC
    from gear_rig.rig import load_rig
    from gear_sim.encoder import EncoderStream

    te = []
    ros_node.create_subscription(AngleSignal, TE_SPEED_TOPIC,
                                 lambda m: te.append(np.frombuffer(m.values).copy()),
                                 TE_SPEED_QOS)
    mon = start_monitor()
    pubs = {e: ros_node.create_publisher(EncoderIntervals, t, ENCODER_QOS)
            for e, t in ENCODER_TOPICS.items()}
    assert ros_node.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values())
                               and diagnosis_log, timeout=30)
    cut = False
    for b in EncoderStream(load_rig(), batch_size=1800, revolutions=8, seed=1):
        if b.encoder_id == 'gear' and b.first_pulse_index >= 7200 and not cut:
            cut = True  # lose 3 gear pulses in the middle of the run
            head = EncoderBatch('gear', 3600, b.first_pulse_index, b.stamp_s,
                                b.intervals[:900])
            k = 903
            tail = EncoderBatch('gear', 3600, b.first_pulse_index + k,
                                b.stamp_s + float(b.intervals[:k].sum()), b.intervals[k:])
            batches = (head, tail)
        else:
            batches = (b,)
        for part in batches:
            pubs[part.encoder_id].publish(encoder_intervals_msg(part))
        ros_node.spin_until(lambda: False, timeout=0.01)
    assert ros_node.spin_until(lambda: len(te) >= 6, timeout=20), len(te)
    ros_node.spin_until(lambda: False, timeout=0.5)
    with_nan = [x for x in te if np.isnan(x).any()]
    assert len(with_nan) == 1 and np.isnan(with_nan[0]).sum() < 72
    assert mon.poll() is None, 'the monitor died on a revolution with missing samples'
    assert diagnosis_log[-1]['values']['lost_pulses'] == 3


def test_curves_follow_the_measured_speed(processes, ros_node, diagnosis_log, tmp_path):
    """Rig file at 1000 rpm, encoders at 1500: the monitor waits for 1500 rpm curves, uses them.

    Meanwhile the diagnosis says so and has no depth (never one from the 1000 rpm curves).
    """
    diag = diagnosis_log
    processes.node('gear_te_monitor', 'monitor', '--ros-args',
                   '-p', f'curves_cache:={tmp_path / "cache"}')
    processes.node('gear_sim', 'sim', '--ros-args', '-p', 'crack_tooth:=15',
                   '-p', 'crack_depth:=0.8', '-p', 'speed_rpm:=1500.0', '-p', 'rate:=2.0')

    def switched():
        return any(d['level'] == WARN and d['values']['curves_ready'] == 1
                   and d['values']['curves_speed_rpm'] == 1500.0 for d in diag)

    assert ros_node.spin_until(switched, timeout=90), [d['message'] for d in diag[-5:]]
    waiting = [d for d in diag if 'depth: curves for 1500 rpm not ready yet' in d['message']]
    assert waiting, [d['message'] for d in diag]
    assert all(math.isnan(d['values']['depth_ratio']) for d in waiting)
    for d in diag:  # a depth only ever from the curves of the measured speed
        if d['level'] == WARN and math.isfinite(d['values']['depth_ratio']):
            assert d['values']['curves_speed_rpm'] == 1500.0
            assert abs(d['values']['pinion_speed_rpm'] - 1500.0) < 1.0
    last = [d for d in diag if d['level'] == WARN][-1]
    assert last['values']['tooth_id'] == 15 and last['values']['power_w'] == 2700.0


def test_one_encoder_silent_is_a_fault_not_the_old_diagnosis(processes, ros_node,
                                                             diagnosis_log, start_monitor):
    # Issue 11 item 3: the gear encoder stops while the pinion runs on -> FAULT "gear
    # encoder silent" within stale_timeout_s; both silent -> STALE.
    from gear_msgs.msg import EncoderIntervals

    from gear_msgs_py.batch import EncoderBatch
    from gear_msgs_py.codecs import encoder_intervals_msg
    from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS

    diag = diagnosis_log
    mon = start_monitor('stale_timeout_s:=0.5')
    pubs = {e: ros_node.create_publisher(EncoderIntervals, t, ENCODER_QOS)
            for e, t in ENCODER_TOPICS.items()}
    assert ros_node.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()),
                               timeout=30)
    iv_p = np.full(360, 60.0 / 1000 / 3600)  # 1000 rpm, 3600 lines: 0.1 revolution a batch
    # The gear's batch spans the same rig time (268 of its slower lines, 44/59 of 360): the
    # monitor tells a silent encoder by the other's rig time running on beyond its last edge.
    iv_g = np.full(268, iv_p[0] * 59 / 44)
    k_p = k_g = n = 0
    t0 = time.monotonic()

    def send(encoders, seconds):
        nonlocal k_p, k_g, n
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            while n * 0.006 < time.monotonic() - t0:  # in real time, as encoders deliver
                if 'pinion' in encoders:
                    pubs['pinion'].publish(encoder_intervals_msg(
                        EncoderBatch('pinion', 3600, k_p, n * 0.006, iv_p)))
                    k_p += iv_p.size
                if 'gear' in encoders:
                    pubs['gear'].publish(encoder_intervals_msg(
                        EncoderBatch('gear', 3600, k_g, n * 0.006, iv_g)))
                    k_g += iv_g.size
                n += 1
            ros_node.spin_until(lambda: False, timeout=0.006)

    send(('pinion', 'gear'), 1.0)
    n0 = len(diag)
    assert not any('encoder silent' in d['message'] for d in diag[:n0])
    send(('pinion',), 2.0)
    silent = [d for d in diag[n0:] if 'gear encoder silent' in d['message']]
    assert silent, [d['message'] for d in diag[-3:]]
    assert silent[0]['level'] == ERROR and silent[0]['message'].startswith('input fault: ')
    n1 = len(diag)
    assert ros_node.spin_until(lambda: any(d['level'] == STALE for d in diag[n1:]), timeout=10)
    assert mon.poll() is None



def test_an_exception_in_the_update_path_is_a_fault_and_the_node_keeps_running(
        ros_domain, ros_node, diagnosis_log):
    # Issue 11: an exception in the timer / update callback killed the node. In process, so
    # the node's pipeline can be replaced by one that raises.
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from gear_msgs_py.estimate import FAULT
    from gear_te_monitor.monitor_node import MonitorNode
    from gear_te_monitor.pipeline import MonitorPipeline

    class Broken(MonitorPipeline):
        @property
        def update_due(self):
            raise ZeroDivisionError('float division by zero')

        def snapshot(self, stamp_s=0.0, final=True):  # the TSA stage's update (issue 14)
            raise ValueError('operands could not be broadcast\nsecond line')

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        node = MonitorNode(context=ctx, parameter_overrides=[
            Parameter('build_curves', value=False)])
        node.pipeline = Broken(node.rig, node.settings)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        for _ in range(10):  # the 50 ms timer fires: each tick raises inside the node
            ex.spin_once(timeout_sec=0.06)
        assert node.errors.errors >= 2 and node.errors.reason.startswith('ZeroDivisionError')
        assert node._analysis.estimate.state == FAULT
        node._update(0.0)  # the update path (after a batch or a heartbeat) too
        assert node._analysis.estimate.state == FAULT
        assert node._message == 'internal error: ValueError: operands could not be broadcast'
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not any(
                d['message'].startswith('internal error: ') for d in diagnosis_log):
            ex.spin_once(timeout_sec=0.05)  # the node publishes its FAULT each heartbeat
            ros_node.spin_until(lambda: False, timeout=0.05)
        faults = [d for d in diagnosis_log if d['message'].startswith('internal error: ')]
        assert faults and all(d['level'] == ERROR and '\n' not in d['message'] for d in faults)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_the_composed_monitor_routes_parameters_to_the_node_that_owns_them(ros_domain):
    # Issue 14: monitor = te_tsa "monitor" + diagnoser "monitor_diagnoser" in one process;
    # today's parameter names on /monitor reach the diagnoser at start and when set.
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from gear_te_monitor.monitor_node import MonitorNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        node = MonitorNode(context=ctx, parameter_overrides=[
            Parameter('build_curves', value=False), Parameter('detect_sigma', value=7.5),
            Parameter('history_db', value=''), Parameter('revolutions', value=12)])
        dg = node.diagnoser
        assert dg.get_name() == 'monitor_diagnoser'
        assert dg.get_parameter('detect_sigma').value == 7.5 == dg.stage.settings.detect_sigma
        assert node.stage.settings.revolutions == dg.stage.settings.revolutions == 12
        assert not node.has_parameter('nonexistent')
        r = node.set_parameters([Parameter('detect_sigma', value=8.0),
                                 Parameter('max_pulse_loss', value=0.02)])
        assert all(x.successful for x in r)
        assert dg.get_parameter('detect_sigma').value == 8.0 == dg.stage.settings.detect_sigma
        assert node.stage.settings.max_pulse_loss == 0.02
        # An out-of-range value is refused on /monitor and does not reach the diagnoser.
        bad = node.set_parameters([Parameter('power_w', value=-5.0)])
        assert not bad[0].successful
        assert dg.get_parameter('power_w').value == node.get_parameter('power_w').value
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def _children(pid):
    """(pid, command line) of the processes whose parent is ``pid`` (Linux /proc)."""
    from pathlib import Path
    found = []
    for d in Path('/proc').iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / 'stat').read_text().rsplit(')', 1)[1].split()[1])
            cmd = (d / 'cmdline').read_bytes().replace(b'\0', b' ').decode(errors='replace')
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid:
            found.append((int(d.name), cmd))
    return found


def test_the_curves_build_runs_in_a_child_that_ctrl_c_ends(processes, tmp_path):
    """Issue 10: the build is a child process of the monitor (not a thread holding its GIL).

    A 1000-revolution average's curves build for minutes; Ctrl-C on the monitor ends it and
    leaves no process of its own behind.
    """
    import os
    import signal

    mon = processes.node('gear_te_monitor', 'monitor', '--ros-args',
                         '-p', f'curves_cache:={tmp_path / "cache"}', '-p', 'revolutions:=1000')
    deadline = time.monotonic() + 60.0
    builders = []
    while not builders and time.monotonic() < deadline and mon.poll() is None:
        builders = [pid for pid, cmd in _children(mon.pid) if 'spawn_main' in cmd]
        time.sleep(0.05)
    assert builders, f'no build process under the monitor: {_children(mon.pid)}'
    others = [pid for pid, _ in _children(mon.pid)]  # the builder, multiprocessing's tracker
    time.sleep(1.0)
    assert mon.poll() is None and os.path.exists(f'/proc/{builders[0]}'), 'build ended early'
    mon.send_signal(signal.SIGINT)
    assert mon.wait(20.0) == 0
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and any(os.path.exists(f'/proc/{p}') for p in others):
        time.sleep(0.05)
    assert not [p for p in others if os.path.exists(f'/proc/{p}')], 'a child outlived the monitor'
    assert not list((tmp_path / 'cache').glob('*.npz'))  # the build did not finish

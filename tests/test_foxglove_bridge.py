"""The foxglove node as a real process: sim -> monitor -> foxglove node -> a protocol client.

Real processes and real DDS on the test's own domain (conftest); the client is
``tests/tools/foxglove_client.py`` (the Foxglove WebSocket protocol over ``websockets``) and
decodes the CDR payloads from the advertised ``ros2msg`` schemas alone.
"""
from pathlib import Path
import re
import socket
import threading
import time

import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

from foxglove_client import FoxgloveClient, bridge_url  # noqa: E402 (tests/tools)

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(
    not (REPO / 'install' / 'gear_dashboard' / 'lib' / 'gear_dashboard' / 'foxglove').exists(),
    reason='foxglove is not installed (run make build)')

WARN_LEVEL = 1  # diagnostic_msgs/DiagnosticStatus.WARN: crack found (contract)


def test_client_decodes_a_crack_on_tooth_15_through_the_bridge_and_a_stalled_client_costs_nothing(
        processes, ros_node, curves_cache_dir):
    from gear_msgs.msg import CrackEstimate

    from gear_msgs_py.topics import CRACK_QOS, CRACK_TOPIC

    bridge = processes.node('gear_dashboard', 'foxglove', '--ros-args', '-p', 'port:=0')
    url = bridge_url(bridge)
    processes.node('gear_te_monitor', 'monitor', '--ros-args',
                   '-p', f'curves_cache:={curves_cache_dir}')
    processes.node('gear_sim', 'sim', '--ros-args', '-p', 'crack_tooth:=15',
                   '-p', 'crack_depth:=0.8', '-p', 'seed:=7')

    # A client that subscribes to everything, the encoders too (about 1 MB/s), and never reads.
    stalled = FoxgloveClient(url, max_queue=1)
    client = FoxgloveClient(url)
    try:
        assert set(client.channels) == {
            '/gear/crack', '/gear/tsa', '/gear/moving_average', '/gear/te_speed',
            '/gear/diagnosis', '/diagnostics', '/gear/encoder/pinion', '/gear/encoder/gear'}
        stalled.subscribe(*stalled.channels)
        client.subscribe('/gear/crack', '/diagnostics')

        crack, status = None, None
        deadline = time.monotonic() + 150.0  # curves load, 10 revolutions, then settle
        while time.monotonic() < deadline and (crack is None or status is None):
            msg = client.receive(timeout=1.0)
            if msg is None:
                continue
            decoded = client.decode(msg)
            if msg.topic == '/gear/crack' and decoded.state == CrackEstimate.CRACK:
                crack = decoded
            elif msg.topic == '/diagnostics':
                for s in decoded.status:
                    if s.name.startswith('gear_te_monitor') and s.level == WARN_LEVEL:
                        status = s
        assert crack is not None, 'no CRACK on /gear/crack through the bridge'
        assert crack.tooth_id == 15, crack
        assert abs(crack.depth_ratio - 0.8) <= 0.07, crack.depth_ratio  # as test_ros_habits
        assert status is not None, 'no WARN status on /diagnostics through the bridge'
        assert 'tooth 15' in status.message, status.message
        values = {kv.key: kv.value for kv in status.values}
        assert values['tooth_id'] == '15'

        # The stalled client slows neither the monitor nor the other client: over the same
        # window, the healthy client gets the crack estimates a direct ROS subscriber gets.
        direct = []
        ros_node.create_subscription(CrackEstimate, CRACK_TOPIC,
                                     lambda m: direct.append(time.monotonic()), CRACK_QOS)
        ros_node.spin_until(lambda: len(direct) >= 3, timeout=10.0)
        window, stop = 5.0, threading.Event()
        via_bridge = []

        def read() -> None:
            while not stop.is_set():
                m = client.receive(timeout=0.2)
                if m is not None and m.topic == '/gear/crack':
                    via_bridge.append(m.received)

        reader = threading.Thread(target=read)
        reader.start()
        t0 = time.monotonic()
        ros_node.spin_until(lambda: False, timeout=window)
        t1 = time.monotonic()
        ros_node.spin_until(lambda: False, timeout=0.5)  # what was under way at t1 arrives
        stop.set()
        reader.join()
        n_direct = sum(t0 <= t < t1 for t in direct)
        n_bridge = sum(t0 <= t < t1 + 0.5 for t in via_bridge)
        assert n_direct >= 0.5 * window, n_direct  # the monitor updates several times a second
        assert n_bridge >= n_direct - 2, (n_bridge, n_direct)
    finally:
        stalled.close()
        client.close()
    rc, _, err = processes.stop(bridge)
    assert rc == 0, err[-2000:]
    forwarded = re.search(r'messages forwarded: (.*)', err)
    assert forwarded and '/gear/crack' in forwarded.group(1), err[-2000:]


def test_bridge_in_a_namespace_serves_that_rigs_topics_and_the_root_diagnostics(processes):
    bridge = processes.node('gear_dashboard', 'foxglove', '--ros-args', '-r', '__ns:=/rig_a',
                            '-p', 'port:=0')
    client = FoxgloveClient(bridge_url(bridge))
    try:
        topics = set(client.channels)
        schemas = {t: ch['schemaName'] for t, ch in client.channels.items()}
    finally:
        client.close()
    assert '/diagnostics' in topics and '/rig_a/gear/crack' in topics
    assert all(t == '/diagnostics' or t.startswith('/rig_a/gear/') for t in topics), topics
    assert schemas['/rig_a/gear/crack'] == 'gear_msgs/msg/CrackEstimate'
    assert schemas['/diagnostics'] == 'diagnostic_msgs/msg/DiagnosticArray'


def test_port_in_use_is_one_line_naming_it_and_exit_2(processes):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = processes.node('gear_dashboard', 'foxglove', '--ros-args', '-p', f'port:={port}')
        proc.wait(30)
        _, err = proc.communicate()
    assert proc.returncode == 2, err
    errors = [ln for ln in err.splitlines() if '[ERROR]' in ln]
    assert len(errors) == 1 and f'port {port} on 127.0.0.1 is in use' in errors[0], err
    assert 'Traceback' not in err


def test_non_loopback_host_is_logged_before_anything_is_opened(processes):
    """192.0.2.1 (TEST-NET-1, never a local address): the warning, then one error, exit 2."""
    proc = processes.node('gear_dashboard', 'foxglove', '--ros-args', '-p', 'host:=192.0.2.1',
                          '-p', 'port:=0')
    proc.wait(30)
    _, err = proc.communicate()
    assert proc.returncode == 2, err
    assert re.search(r'\[WARN\].*host 192\.0\.2\.1 is not loopback', err), err
    errors = [ln for ln in err.splitlines() if '[ERROR]' in ln]
    assert len(errors) == 1 and 'cannot listen on 192.0.2.1:0' in errors[0], err


def test_a_host_that_is_not_an_address_is_refused(processes):
    proc = processes.node('gear_dashboard', 'foxglove', '--ros-args', '-p', 'host:=rig-pc')
    proc.wait(30)
    _, err = proc.communicate()
    assert proc.returncode == 2 and "host 'rig-pc' is not an IP address" in err, err


def test_every_client_that_opens_a_latched_topic_gets_its_latest_message(processes, ros_node):
    """A newcomer on a latched topic gets its latest message at once, each newcomer.

    One CrackEstimate published once (transient local, as the monitor's): a client that
    subscribes afterwards gets it, and so does a second one later (the bridge resubscribes
    for each newcomer), while the unlatched /diagnostics gives a newcomer nothing old.
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from gear_msgs.msg import CrackEstimate

    from gear_msgs_py.topics import CRACK_QOS, CRACK_TOPIC, DIAGNOSIS_QOS, DIAGNOSTICS_TOPIC

    crack_pub = ros_node.create_publisher(CrackEstimate, CRACK_TOPIC, CRACK_QOS)
    diag_pub = ros_node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSIS_QOS)
    crack_pub.publish(CrackEstimate(state=CrackEstimate.CRACK, tooth_id=15, depth_ratio=0.8))
    diag_pub.publish(DiagnosticArray(status=[DiagnosticStatus(name='once', level=b'\x01')]))
    url = bridge_url(processes.node('gear_dashboard', 'foxglove', '--ros-args', '-p', 'port:=0'))
    for _ in range(2):
        client = FoxgloveClient(url)
        try:
            client.subscribe('/gear/crack', '/diagnostics')
            got = []
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline and not got:
                if (m := client.receive(timeout=0.5)) is not None:
                    got.append((m.topic, client.decode(m)))
            assert got and got[0][0] == '/gear/crack', got
            assert (got[0][1].state, got[0][1].tooth_id) == (CrackEstimate.CRACK, 15)
            assert client.receive(timeout=1.0) is None  # nothing else, /diagnostics too
        finally:
            client.close()


def test_tsas_without_values_pass_the_bridge_and_decode_as_their_state(processes, ros_node):
    """gear/tsa has no values while COLLECTING or FAULT (issue 14); the bridge forwards it.

    The bridge forwards the CDR untouched (nothing of ours decodes it); the client decodes
    an empty ``values`` with its context's state and reason, and a TSA with values after
    them, in order, and the bridge keeps running.
    """
    from dataclasses import replace

    from gear_msgs.msg import AngleSignal
    import numpy as np

    from gear_msgs_py.topics import TSA_QOS, TSA_TOPIC
    from gear_msgs_py.tsa_snapshot import (
        STATUS_COLLECTING,
        STATUS_FAULT,
        STATUS_OK,
        tsa_signal_msg,
    )
    from gear_rig.rig import load_rig
    from gear_te_monitor.pipeline import MonitorSettings
    from gear_te_monitor.te_tsa_stage import TeTsaStage

    stage = TeTsaStage(load_rig(), MonitorSettings())
    collecting = stage.snapshot(1.0, final=False)  # before any revolution
    fault = stage.fault_snapshot('gear encoder silent', 2.0)
    full = replace(collecting, status=STATUS_OK, reason='', stamp_s=3.0,
                   tsa=np.linspace(-1e-3, 1e-3, stage.lines))
    assert collecting.status == STATUS_COLLECTING and collecting.tsa.size == 0
    pub = ros_node.create_publisher(AngleSignal, TSA_TOPIC, TSA_QOS)
    pub.publish(tsa_signal_msg(collecting))  # latched: a newcomer gets it first
    proc = processes.node('gear_dashboard', 'foxglove', '--ros-args', '-p', 'port:=0')
    client = FoxgloveClient(bridge_url(proc))
    try:
        client.subscribe('/gear/tsa')
        got = []

        def take(n: int) -> None:
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline and len(got) < n:
                ros_node.spin_until(lambda: False, timeout=0.01)
                if (m := client.receive(timeout=0.2)) is not None:
                    got.append(client.decode(m))

        take(1)
        assert pub.get_subscription_count() == 1  # the bridge, for this client
        pub.publish(tsa_signal_msg(fault))
        take(2)  # gear/tsa keeps the last one only: the next waits until this one is through
        pub.publish(tsa_signal_msg(full))
        take(3)
    finally:
        client.close()
    assert [(m.context.status, len(m.values)) for m in got] == [
        (STATUS_COLLECTING, 0), (STATUS_FAULT, 0), (STATUS_OK, stage.lines)]
    assert got[0].context.reason == collecting.reason.strip() != ''
    assert got[1].context.reason == 'input fault: gear encoder silent'
    np.testing.assert_allclose(got[2].values, full.tsa * 1e3)  # values in mm/s
    assert proc.poll() is None
    rc, _, err = processes.stop(proc)
    assert rc == 0 and '[ERROR]' not in err, err

"""The composed monitor's TSA hand-off and its signals for subscribers only (issue 10's p95).

``monitor`` hands each update's :class:`~gear_msgs_py.tsa_snapshot.TsaSnapshot` straight to
its diagnoser; the two-process layout sends the same snapshot as a ``gear/tsa`` message.
Both must give the same diagnosis, every field, at every update; and the diagnosis must not
change the snapshot the te_tsa keeps (it republishes the last usable one while STALE).
``/gear/te_speed``, ``/gear/tsa`` and ``/gear/moving_average`` are built only while someone
subscribes (``publish_unsubscribed``: always). In process, with the node classes and their
own rclpy context on this test's domain.
"""
from __future__ import annotations

import copy
import math
import time

import numpy as np
import pytest

TIMING_KEYS = ('diagnosis_ms_median', 'diagnosis_ms_p95')
"""The diagnoser's own time per diagnosis: the only KeyValues allowed to differ."""


@pytest.fixture
def monitor(ros_domain, curves_cache_dir, default_curves):
    """(node, reference diagnoser, executor), both diagnosers with the default curves.

    The composed monitor, and a diagnoser that gets every update as the gear/tsa message.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from gear_te_monitor.diagnoser_node import DiagnoserNode
    from gear_te_monitor.monitor_node import MonitorNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    common = [Parameter('curves_cache', value=str(curves_cache_dir)),
              Parameter('history_db', value='')]
    node = MonitorNode(context=ctx, parameter_overrides=[
        *common, Parameter('max_update_hz', value=0.0)])  # one update per revolution
    ref = DiagnoserNode('reference_diagnoser', subscribe=False, context=ctx,
                        parameter_overrides=common)
    ex = SingleThreadedExecutor(context=ctx)
    for n in (node, node.diagnoser, ref):
        ex.add_node(n)
    deadline = time.monotonic() + 120.0  # the curves from the cache, in the loader thread
    while time.monotonic() < deadline and any(
            d.stage.depth_curves(1000.0)[0] is None for d in (node.diagnoser, ref)):
        ex.spin_once(timeout_sec=0.05)
    try:
        yield node, ref, ex
    finally:
        ex.shutdown()
        ref.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def feed(node, stream, revolutions: int) -> None:
    """Hand ``revolutions`` revolutions of batches to the node's batch callback."""
    from gear_msgs_py.codecs import encoder_intervals_msg

    start = node.stage.te.counters.revolutions_emitted
    while node.stage.te.counters.revolutions_emitted - start < revolutions:
        batch = next(stream)
        node._on_batch(encoder_intervals_msg(batch, stamp_s=node._now_s()), batch.encoder_id)


def snapshot_arrays(snap) -> dict[str, np.ndarray]:
    out = {'tsa': snap.tsa, 'noise_power': snap.noise_power, 'depth_window': snap.depth_window}
    if snap.detection is not None:
        d = snap.detection
        out.update(window_mean=d.window_mean, mean=d.mean, variance=d.variance)
    return {k: np.array(v, copy=True) for k, v in out.items()}


def test_the_handed_snapshot_gives_the_diagnosis_of_the_gear_tsa_message(monitor):
    from gear_msgs_py.estimate import CRACK
    from gear_msgs_py.tsa_snapshot import tsa_signal_msg
    from gear_rig.rig import load_rig
    from gear_sim.encoder import EncoderStream
    from gear_sim.stiffness import CrackSpec

    node, ref, _ = monitor
    assert node.diagnoser.stage.depth_curves(1000.0)[0] is not None, 'no curves in the cache'
    diagnose = node.sink
    compared = []

    def both(snap):
        before = snapshot_arrays(snap)
        counters = copy.deepcopy(snap.counters)
        msg = tsa_signal_msg(snap)  # what the two-process te_tsa publishes
        diagnose(snap)
        ref.on_tsa(msg)
        for k, v in before.items():  # the te_tsa keeps this snapshot: left as it was
            np.testing.assert_array_equal(getattr(snap, k, None) if k in (
                'tsa', 'noise_power', 'depth_window') else getattr(snap.detection, k), v)
        assert snap.counters == counters
        a, b = node.diagnoser, ref
        assert a._message == b._message
        x, y = a._analysis.estimate.numbers(), b._analysis.estimate.numbers()
        assert x.keys() == y.keys()
        for k in x:
            assert x[k] == y[k] or (math.isnan(x[k]) and math.isnan(y[k])), (k, x[k], y[k])
        kv = {v.key: v.value for v in a._last_status.values if v.key not in TIMING_KEYS}
        kv_ref = {v.key: v.value for v in b._last_status.values if v.key not in TIMING_KEYS}
        assert kv == kv_ref
        assert (a._last_status.level, a._last_status.message) == (b._last_status.level,
                                                                   b._last_status.message)
        compared.append(a._analysis.estimate)

    node.sink = both
    stream = iter(EncoderStream(load_rig(), CrackSpec(15, 0.8), batch_size=1800, seed=11))
    feed(node, stream, 75)  # collecting, then the 59-revolution long average fills
    cracks = [e for e in compared if e.state == CRACK]
    assert len(compared) >= 70 and len(cracks) >= 5, [e.state for e in compared]
    assert all(e.tooth_id == 15 for e in cracks[-5:])
    assert math.isfinite(cracks[-1].depth_ratio)


def test_big_signals_are_built_for_a_subscriber_only(monitor):
    from gear_msgs.msg import AngleSignal
    import rclpy

    from gear_msgs_py.topics import (
        MOVING_AVERAGE_QOS,
        MOVING_AVERAGE_TOPIC,
        TE_SPEED_QOS,
        TE_SPEED_TOPIC,
        TSA_QOS,
        TSA_TOPIC,
    )
    from gear_rig.rig import load_rig
    from gear_sim.encoder import EncoderStream
    from gear_sim.stiffness import CrackSpec

    node, _, ex = monitor
    pubs = {'te_speed': node.pub_te, 'tsa': node.pub_tsa, 'moving_average': node.diagnoser.pub_ma}
    published = dict.fromkeys(pubs, 0)
    for name, pub in pubs.items():
        def counted(msg, _publish=pub.publish, _name=name):
            published[_name] += 1
            _publish(msg)
        pub.publish = counted
    stream = iter(EncoderStream(load_rig(), CrackSpec(15, 0.8), batch_size=1800, seed=12))
    feed(node, stream, 15)  # no subscriber: none built
    assert published == dict.fromkeys(pubs, 0)
    assert node.diagnoser._analysis is not None  # the diagnosis went on all the same
    sub = rclpy.create_node('signals_subscriber', context=node.context)
    got = dict.fromkeys(pubs, 0)
    for name, topic, qos in (('te_speed', TE_SPEED_TOPIC, TE_SPEED_QOS),
                             ('tsa', TSA_TOPIC, TSA_QOS),
                             ('moving_average', MOVING_AVERAGE_TOPIC, MOVING_AVERAGE_QOS)):
        sub.create_subscription(AngleSignal, topic,
                                lambda _m, n=name: got.__setitem__(n, got[n] + 1), qos)
    ex.add_node(sub)
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and not all(p.get_subscription_count()
                                                  for p in pubs.values()):
        ex.spin_once(timeout_sec=0.05)
    feed(node, stream, 5)  # each revolution / update for the subscriber
    assert published['te_speed'] >= 5 and published['tsa'] >= 5, published
    assert published['moving_average'] == published['tsa']  # the TSA is usable here
    # Delivered: every TE speed (keep last 10); the latest of the latched (keep last 1).
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and not (
            got['te_speed'] == published['te_speed'] and got['tsa'] and got['moving_average']):
        ex.spin_once(timeout_sec=0.05)
    assert got['te_speed'] == published['te_speed'] and got['tsa'] and got['moving_average']
    # publish_unsubscribed: built without a subscriber too (on both nodes: routed).
    ex.remove_node(sub)
    sub.destroy_node()
    from rclpy.parameter import Parameter

    assert node.set_parameters([Parameter('publish_unsubscribed', value=True)])[0].successful
    assert node.publish_unsubscribed and node.diagnoser.publish_unsubscribed
    before = dict(published)
    feed(node, stream, 3)
    assert all(published[k] >= before[k] + 3 for k in published), (before, published)

"""Where the composed ``monitor`` node's time per revolution goes (issue 10's p95 item).

The node classes run in this process with their own rclpy context (a locked domain,
LOCALHOST): :class:`gear_te_monitor.monitor_node.MonitorNode` is built as ``monitor`` builds
it (curves from the bench cache, a history file in a temporary directory), and the
``gear_sim`` encoder stream (1000 rpm, crack 15 / 0.8, batches of 1800 as the sim node
publishes) is handed to its batch callback as ``EncoderIntervals`` messages, back to back
or at the rig's pace (``--pace``); its timers are spun between batches. Once the long
detection average is full, every function on the revolution path is timed by wrapping it
where the node looks it up (same code, same order; times inclusive, a section's parts are
indented below it), and the node's own figures (``processing_time.RevolutionCost``) are
printed beside them. ``--subscribe`` adds a subscription in this process to each of the
node's topics, as a dashboard would (the node builds and publishes the big signals only
for a subscriber).

Not in the node's figure and not timed here: rclpy's take and deserialisation of the
encoder message before the callback; the line "deserialise one batch" times that apart.

Run: ``source scripts/env.sh && python bench/bench_node_profile.py [--pace] [--subscribe]``.
"""
from __future__ import annotations

import argparse
from collections import defaultdict
import cProfile
import functools
import gc
import importlib
import os
from pathlib import Path
import pstats
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests' / 'tools'))

# (module, attribute, label, depth): what the revolution path calls, in order.
SECTIONS = (
    ('gear_te_monitor.te_tsa_node', 'TeTsaNode._process', 'batch callback (all)', 0),
    ('gear_te_monitor.te_tsa_node', 'encoder_batch_from_msg', 'decode batch (frombuffer)', 1),
    ('gear_te_monitor.te_tsa_stage', 'TeTsaStage.feed', 'TE / TSA feed', 1),
    ('gear_te_monitor.te_tsa_node', 'TeTsaNode._publish_te_speed', 'te_speed msg + publish', 1),
    ('gear_te_monitor.te_tsa_node', 'angle_signal_msg', 'te_speed msg build', 1),
    (None, 'pub_te', 'te_speed publish', 1),
    ('gear_te_monitor.te_tsa_node', 'TeTsaNode._update', 'update (all)', 1),
    ('gear_te_monitor.te_tsa_stage', 'TeTsaStage.snapshot', 'snapshot (TSA, noise, long stats)', 2),
    ('gear_te_monitor.processing_time', 'RevolutionCost.figures', 'processing figures', 2),
    ('gear_te_monitor.processing_time', 'GcPauses.figures', 'gc figures', 2),
    ('gear_te_monitor.te_tsa_node', 'tsa_signal_msg', 'gear/tsa msg build (TsaContext)', 2),
    (None, 'pub_tsa', 'gear/tsa publish', 2),
    ('gear_te_monitor.diagnoser_node', 'DiagnoserNode.on_tsa', 'diagnoser (all)', 2),
    ('gear_te_monitor.diagnoser_node', 'DiagnoserNode.on_snapshot', 'diagnoser (all)', 2),
    ('gear_te_monitor.diagnoser_node', 'tsa_snapshot_from_msg', 'gear/tsa decode', 3),
    ('gear_te_monitor.diagnoser_stage', 'DiagnoserStage.diagnose', 'diagnosis science', 3),
    ('gear_te_monitor.diagnoser_node', 'DiagnoserNode._follow', 'curves follower', 3),
    ('gear_te_monitor.history', 'HistoryRecorder.record_snapshot_analysis',
     'history row (SQLite)', 3),
    ('gear_te_monitor.timeline', 'TimelineRow.from_analysis', 'row from the analysis', 4),
    ('gear_te_monitor.history', 'LiveTrend.add', 'trend (onset, growth rate)', 4),
    ('gear_te_monitor.history', 'HistoryStore.append', 'INSERT + commit', 4),
    ('gear_te_monitor.diagnoser_node', 'angle_signal_msg', 'moving_average msg build', 3),
    (None, 'pub_ma', 'moving_average publish', 3),
    ('gear_te_monitor.diagnoser_node', 'crack_estimate_msg', 'gear/crack msg build', 3),
    (None, 'pub_crack', 'gear/crack publish', 3),
    ('gear_te_monitor.diagnoser_node', 'DiagnoserNode._publish_diagnosis',
     'gear/diagnosis (all)', 3),
    ('gear_te_monitor.diagnoser_node', 'moving_average_levels', 'moving-average levels', 4),
    ('gear_te_monitor.diagnoser_node', 'diagnosis_status', 'KeyValues (DiagnosticStatus)', 4),
    (None, 'pub_diag', 'gear/diagnosis publish', 4),
)
"""Module None: a publisher of the node (or of its diagnoser), wrapped once it exists."""


class Sections:
    """Wall and CPU time (of the calling thread) per label [s] while :attr:`active`."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = defaultdict(float)
        self.cpu: dict[str, float] = defaultdict(float)
        self.counts: dict[str, int] = defaultdict(int)
        self.calls_cpu: dict[str, list[float]] = defaultdict(list)
        self.active = False

    def wrap(self, fn, label: str):
        """``fn`` timed under ``label``."""
        @functools.wraps(fn)
        def timed(*args, **kwargs):
            if not self.active:
                return fn(*args, **kwargs)
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                self.sums[label] += time.perf_counter() - t0
                self.cpu[label] += time.thread_time() - c0
                self.calls_cpu[label].append(time.thread_time() - c0)
                self.counts[label] += 1
        return timed


def install(sections: Sections, node: object = None) -> list[tuple[str, int]]:
    """Wrap the functions (``node`` None) or the node's publishers; (label, depth) in order."""
    order = []
    for module, attr, label, depth in SECTIONS:
        if (module is None) != (node is not None):
            continue
        if module is None:
            owner = node if hasattr(node, attr) else node.diagnoser
            pub = getattr(owner, attr)
            pub.publish = sections.wrap(pub.publish, label)
            continue
        owner, name = importlib.import_module(module), attr
        if '.' in attr:
            cls, name = attr.split('.')
            owner = getattr(owner, cls)
        if hasattr(owner, name):
            setattr(owner, name, sections.wrap(getattr(owner, name), label))
            if (label, depth) not in order:
                order.append((label, depth))
    return order


def tail_report(sections: Sections, order: list[tuple[str, int]]) -> None:
    """Where the slowest 5 % of updates (CPU) spend more than a median update does.

    Sections called once per update are lined up with the updates; the excess is the mean
    over the slowest updates of (CPU of the section - its median CPU) [ms].
    """
    total = np.asarray(sections.calls_cpu.get('update (all)', []))
    if total.size < 20:
        return
    slow = total >= np.percentile(total, 95)
    print(f'slowest 5 % of updates ({int(slow.sum())}): CPU {total[slow].mean() * 1e3:.2f} ms '
          f'vs median {np.median(total) * 1e3:.2f} ms; excess by section [ms]:')
    for label, depth in order:
        calls = np.asarray(sections.calls_cpu.get(label, []))
        if label == 'update (all)' or calls.size != total.size:
            continue
        excess = (calls[slow] - np.median(calls)).mean() * 1e3
        if abs(excess) >= 0.05:
            print(f'  {"  " * depth + label:44s} {excess:+.2f}')


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--revolutions', type=int, default=150, help='revolutions timed')
    p.add_argument('--pace', action='store_true', help='batches at the rig pace (real time)')
    p.add_argument('--subscribe', action='store_true',
                   help='subscribe every output topic in this process (a dashboard)')
    p.add_argument('--cprofile', type=int, default=0, metavar='N',
                   help='also profile the timed revolutions (cProfile) and print the top N')
    p.add_argument('--gc-freeze', action='store_true',
                   help='gc.freeze() once warmed up (start-up objects out of the collections)')
    args = p.parse_args()

    from diagnostic_msgs.msg import DiagnosticArray
    from gear_msgs.msg import AngleSignal, CrackEstimate, EncoderIntervals
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message, serialize_message
    from ros_domains import process_domain

    from gear_msgs_py import topics
    from gear_msgs_py.codecs import encoder_intervals_msg
    from gear_rig.rig import load_rig
    from gear_sim.encoder import EncoderStream
    from gear_sim.stiffness import CrackSpec
    from gear_te_monitor.monitor_node import MonitorNode
    from gear_te_monitor.processing_time import GcPauses

    sections = Sections()
    install(sections)
    rig = load_rig()
    warm = 75  # the 59-revolution long average and the 10-revolution TSA full
    stream = iter(EncoderStream(rig, CrackSpec(15, 0.8), batch_size=1800, seed=3))
    tmp = tempfile.mkdtemp(prefix='gear_node_profile_')
    ctx = Context()
    rclpy.init(context=ctx, domain_id=process_domain())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    node = MonitorNode(context=ctx, parameter_overrides=[
        Parameter('curves_cache', value=tempfile.gettempdir() + '/gear_bench_curves'),
        Parameter('history_db', value=os.path.join(tmp, 'history.sqlite'))])
    install(sections, node)
    order = list(dict.fromkeys((lab, d) for _, _, lab, d in SECTIONS))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(node.diagnoser)
    got: dict[str, int] = defaultdict(int)
    if args.subscribe:
        sub = rclpy.create_node('bench_node_profile_sub', context=ctx)
        for topic, typ, qos in ((topics.TE_SPEED_TOPIC, AngleSignal, topics.TE_SPEED_QOS),
                                (topics.TSA_TOPIC, AngleSignal, topics.TSA_QOS),
                                (topics.MOVING_AVERAGE_TOPIC, AngleSignal,
                                 topics.MOVING_AVERAGE_QOS),
                                (topics.CRACK_TOPIC, CrackEstimate, topics.CRACK_QOS),
                                (topics.DIAGNOSIS_TOPIC, DiagnosticArray, topics.DIAGNOSIS_QOS)):
            sub.create_subscription(typ, topic,
                                    lambda _m, t=topic: got.__setitem__(t, got[t] + 1), qos)
        ex.add_node(sub)
        t_end = time.monotonic() + 3.0  # discovery
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
    t_end = time.monotonic() + 120.0
    while node.diagnoser.stage.depth_curves(1000.0)[0] is None and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.05)  # the curves come from the cache (built once)
    gc_pauses = GcPauses()
    revs = 0
    t_rig0 = t_wall0 = None
    one = None
    while revs < warm + args.revolutions:
        batch = next(stream)
        msg = encoder_intervals_msg(batch, stamp_s=node._now_s())
        one = one or msg
        if args.pace:
            if t_rig0 is None:
                t_rig0, t_wall0 = batch.stamp_s, time.monotonic()
            lag = (batch.stamp_s + float(np.sum(batch.intervals)) - t_rig0) \
                - (time.monotonic() - t_wall0)
            while lag > 0:
                ex.spin_once(timeout_sec=min(lag, 0.05))
                lag = (batch.stamp_s + float(np.sum(batch.intervals)) - t_rig0) \
                    - (time.monotonic() - t_wall0)
        before = node.stage.te.counters.revolutions_emitted
        if revs == warm and not sections.active:
            if args.gc_freeze:
                gc.collect()
                gc.freeze()
            sections.active = True
            gc_pauses = GcPauses()
            if args.cprofile:
                prof = cProfile.Profile()
                prof.enable()
        node._on_batch(msg, batch.encoder_id)
        ex.spin_once(timeout_sec=0.0)
        revs += node.stage.te.counters.revolutions_emitted - before
    sections.active = False
    if args.cprofile:
        prof.disable()
    figures = node._cost.figures()
    gcf = gc_pauses.figures()
    timed = revs - warm
    print(f'composed monitor in process, {timed} revolutions at 1000 rpm '
          f'({"real-time pace" if args.pace else "back to back"}; '
          f'{"a subscriber on every output" if args.subscribe else "no subscriber"}), '
          f'state: {node.diagnoser._message}')
    print(f'{"section":44s} {"ms/revolution":>13s} {"CPU ms/rev":>10s} {"calls":>6s} '
          f'{"ms/call":>8s} {"CPU p50/p95 per call":>20s}')
    for label, depth in order:
        if label not in sections.sums:
            continue
        s, c = sections.sums[label], sections.counts[label]
        p50, p95 = np.percentile(sections.calls_cpu[label], [50, 95]) * 1e3
        print(f'{"  " * depth + label:44s} {s / timed * 1e3:13.3f} '
              f'{sections.cpu[label] / timed * 1e3:10.3f} {c:6d} {s / c * 1e3:8.3f} '
              f'{p50:11.3f} /{p95:7.3f}')
    tail_report(sections, order)
    data = serialize_message(one)
    t0 = time.perf_counter()
    for _ in range(200):
        deserialize_message(data, EncoderIntervals)
    print(f'{"deserialise one batch (rclpy, outside)":44s} {"":13s} {"":10s} {"":6s} '
          f'{(time.perf_counter() - t0) / 200 * 1e3:8.3f}')
    print('node figures (RevolutionCost, last 200): ' + ', '.join(
        f'{k.replace("processing_", "")} {v:.2f}' for k, v in figures.items()))
    print('garbage collector while timed: ' + ', '.join(f'{k} {v:.2f}' for k, v in gcf.items()))
    if args.subscribe:
        print('delivered: ' + ', '.join(f'{k} {v}' for k, v in sorted(got.items())))
    print(f'load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    if args.cprofile:
        pstats.Stats(prof).sort_stats('tottime').print_stats(
            r'gear_|numpy|scipy|sqlite|_msgs', args.cprofile)
    node.stop()
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Monitor throughput and latency (issue 4 targets).

1. Pipeline throughput in pulses/s (both encoders), excluding process start and bag
   decoding: a 100-revolution recording's batches, already in memory, through
   MonitorPipeline, (a) TE + TSA only, (b) with a full diagnosis every revolution.
   Target >= 5 M pulses/s (about 50x the Table 1 rig's 104,760 pulses/s).
2. The live node's processing time per revolution, median and p95, as the node itself
   reports it in /gear/diagnosis while the sim node feeds it at real time: the revolution's
   batches *and* the diagnosis it triggered, wherever that ran (batch callback or timer;
   gear_te_monitor.processing_time). Printed beside it: the feed alone, one diagnosis with
   its publishing alone, and the p95 in CPU time of the node's thread (a wall-time tail far
   above it is waiting for a core, not work). Target p95 <= 5 ms (the revolution period
   is 60 ms). The nodes run at the bench's own priority: under ``nice`` they wait for the
   other processes' time slices and the tail measures the machine, not the node. The
   monitor builds ``/gear/te_speed``, ``/gear/tsa`` and ``/gear/moving_average`` only for a
   subscriber; by default only ``/gear/diagnosis`` is subscribed here, ``--dashboard`` also
   subscribes those three as a dashboard would (0.9-1.9 ms CPU more per revolution in two
   runs).

Figures of the p95 round (shared 2-core machine, load average 3.1-6.1, never quiet; the
lead's quiet run is the reference): CPU time per revolution median 5.3-7.9 ms, p95
7.5-9.5 ms (the version before, alternating with it: 5.9-9.5 / 9.4-11.1 ms); wall median
8.3-17.6, p95 17.1-35.0 ms. Target p95 5 ms: not met here. Where the time goes:
``bench/bench_node_profile.py --pace``.

``--cold-curves``: the monitor starts with an empty curves cache, so it builds its curves
(the TSA's, then the whole-period ones) while it runs; the figures are then those of the
revolutions during builds, against a warm cache's (issue 10). ``--seconds``: how long the
node runs (the processing figures are of its last 200 revolutions, 12 s). With builds of
1-8 s inside that window the node's figures hardly tell a build's cost from the machine's
noise (``--cold-curves --seconds 16``, two runs each, load average 2.0-3.1: builds in a
thread p95 wall 14.5 / 19.9 ms, CPU 8.0 / 7.6 ms; in a child process 12.2 / 33.4 ms, CPU
7.6 / 7.8 ms); ``bench/bench_loader_gil.py`` measures the revolutions during a build alone.

Run: ``source scripts/env.sh && python bench/bench_monitor.py [--dashboard] [--node-only]
[--cold-curves] [--seconds S]`` (or ``make bench``).
"""
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests' / 'tools'))
from ros_domains import process_domain  # noqa: E402  (a domain locked per machine)

RIG_RATE = 104_760.0
TARGET_RATE = 5e6
TARGET_P95_MS = 5.0


def pipeline_throughput():
    from gear_rig.rig import load_rig
    from gear_sim.encoder import EncoderStream
    from gear_sim.stiffness import CrackSpec
    from gear_te_monitor.curves import load_or_build_curves
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

    rig = load_rig()
    batches = list(EncoderStream(rig, CrackSpec(15, 0.8), batch_size=1800, revolutions=100,
                                 seed=3))
    pulses = sum(len(b.intervals) for b in batches)
    curves = load_or_build_curves(rig, MonitorSettings().max_order(44),
                                  tempfile.gettempdir() + '/gear_bench_curves')
    for label, diagnose in (('TE + TSA only', False), ('diagnosis every revolution', True)):
        best = 0.0
        for _ in range(3):
            pipe = MonitorPipeline(rig, MonitorSettings(), curves)
            t0 = time.perf_counter()
            for b in batches:
                if pipe.feed(b) and diagnose:
                    pipe.evaluate()
            dt = time.perf_counter() - t0
            best = max(best, pulses / dt)
        print(f'pipeline, {label:28s}: {best / 1e6:6.2f} M pulses/s = '
              f'{best / RIG_RATE:5.0f}x real time, {best / TARGET_RATE:4.1f}x the 5 M target')
    a = pipe.evaluate()
    print(f'  (last diagnosis: {a.message})')


def node_latency(seconds=20.0, dashboard=False, cold_curves=False):
    from diagnostic_msgs.msg import DiagnosticArray
    from gear_msgs.msg import AngleSignal
    import rclpy

    from gear_msgs_py import topics
    from gear_msgs_py.diagnosis import parse_status
    from gear_msgs_py.topics import DIAGNOSIS_QOS, DIAGNOSIS_TOPIC

    env = dict(os.environ, ROS_DOMAIN_ID=str(process_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    run = os.path.join(root, 'scripts', 'ros2run')
    cache = tempfile.gettempdir() + '/gear_bench_curves'
    log = subprocess.DEVNULL
    if cold_curves:
        cache = tempfile.mkdtemp(prefix='gear_bench_cold_curves_')
        log = open(os.path.join(cache, 'monitor.log'), 'w')  # noqa: SIM115 - closed below
    t_start = time.monotonic()
    procs = [subprocess.Popen([run, 'gear_te_monitor', 'monitor', '--ros-args', '-p',
                               f'curves_cache:={cache}'], env=env, stdout=log, stderr=log),
             subprocess.Popen([run, 'gear_sim', 'sim', '--ros-args', '-p', 'crack_depth:=0.8'],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    rclpy.init()
    node = rclpy.create_node('bench_monitor')
    last = {}
    node.create_subscription(DiagnosticArray, DIAGNOSIS_TOPIC,
                             lambda m: last.update(parse_status(m.status[0])), DIAGNOSIS_QOS)
    signals = {}
    if dashboard:  # as a dashboard: the big signals are then built and published too
        for topic, qos in ((topics.TE_SPEED_TOPIC, topics.TE_SPEED_QOS),
                           (topics.TSA_TOPIC, topics.TSA_QOS),
                           (topics.MOVING_AVERAGE_TOPIC, topics.MOVING_AVERAGE_QOS)):
            signals[topic] = 0
            node.create_subscription(
                AngleSignal, topic, lambda _m, t=topic: signals.__setitem__(t, signals[t] + 1),
                qos)
    t_end = time.monotonic() + seconds
    try:
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        for p in procs:
            p.send_signal(2)
        for p in procs:
            p.wait(10)
        node.destroy_node()
        rclpy.try_shutdown()
    v = last.get('values', {})
    med, p95 = v.get('processing_ms_median'), v.get('processing_ms_p95')
    if med is None:
        print('node: no processing figures received', file=sys.stderr)
        return
    print(f'node, per revolution incl. its diagnosis (last 200, real-time sim feed): median '
          f'{med:.2f} ms, p95 {p95:.2f} ms; target p95 <= {TARGET_P95_MS} ms '
          f'({TARGET_P95_MS / p95:.1f}x margin); diagnosis: {last.get("message")}')
    if 'processing_feed_ms_p95' in v:
        print(f'  feed only: median {v["processing_feed_ms_median"]:.2f} ms, p95 '
              f'{v["processing_feed_ms_p95"]:.2f} ms; one diagnosis with its publishing: '
              f'median {v.get("diagnosis_ms_median", float("nan")):.2f} ms, p95 '
              f'{v.get("diagnosis_ms_p95", float("nan")):.2f} ms; per revolution in CPU time '
              f'of the node thread: median '
              f'{v.get("processing_cpu_ms_median", float("nan")):.2f} ms, '
              f'p95 {v["processing_cpu_ms_p95"]:.2f} ms')
    if 'gc_pauses' in v:
        print(f'  garbage collector in the monitor: {v["gc_pauses"]:.0f} pauses since start; '
              f'of the last 200: max {v.get("gc_ms_max", float("nan")):.2f} ms, p95 '
              f'{v.get("gc_ms_p95", float("nan")):.2f} ms, '
              f'{v.get("gc_gen2_pauses", 0):.0f} full (gen 2)')
    if dashboard:
        print('  subscribed as a dashboard, received: '
              + ', '.join(f'{t} {n}' for t, n in signals.items()))
    else:
        print('  no subscriber on /gear/te_speed, /gear/tsa, /gear/moving_average (not built)')
    print(f'  load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    if cold_curves:
        log.close()
        built = sorted(p.name for p in Path(cache).glob('*.npz'))
        print(f'  cold curves cache {cache}: {len(built)} curve set(s) built during the '
              f'{time.monotonic() - t_start:.0f} s run; the monitor logged:')
        for line in Path(cache, 'monitor.log').read_text().splitlines():
            if 'depth curves' in line:
                print('   ', line.split(']: ')[-1])


if __name__ == '__main__':
    import argparse

    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--dashboard', action='store_true',
                   help='also subscribe /gear/te_speed, /gear/tsa, /gear/moving_average')
    p.add_argument('--node-only', action='store_true', help='skip the pipeline throughput')
    p.add_argument('--cold-curves', action='store_true',
                   help='start the monitor with an empty curves cache (it builds while measured)')
    p.add_argument('--seconds', type=float, default=20.0, help='how long the node runs [s]')
    args = p.parse_args()
    if not args.node_only:
        pipeline_throughput()
    node_latency(args.seconds, dashboard=args.dashboard, cold_curves=args.cold_curves)

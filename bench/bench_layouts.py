"""The two layouts' latency and CPU (issue 14): one ``monitor`` vs ``te_tsa`` + ``diagnoser``.

For each layout, model encoder data (Table 1 rig, tooth 15 at depth 0.8, the default
counter chain: gear_sim.encoder.EncoderStream) is published from this process at real time
and at 20x (by the rig stamps), the nodes run as real processes on a locked ROS domain, and
this process measures:

1. **Latency** from the publication of the batch that completes a revolution (both encoders
   past its last pulse) to the arrival of the ``/gear/crack`` of the diagnosis that includes
   it (matched through ``revolutions_emitted`` on ``/gear/diagnosis``, whose stamp equals the
   crack's), median and p95 [ms]. At 20x the te_tsa's rate limit (``max_update_hz`` 20)
   diagnoses one revolution in several: only diagnosed revolutions count.
2. **CPU** of each node process over the run (user + system from /proc, % of one core).

The feed never runs more than 40 batches per encoder ahead of the slowest node that reports
its progress (``/gear/encoder/consumed``, as ``replay`` does), so a rate the machine cannot
follow is slowed, not lossy; the rate achieved is printed.

Run: ``source scripts/env.sh && nice -n 10 .venv/bin/python bench/bench_layouts.py``
(``--seconds S`` per run, default 12).
"""
import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests' / 'tools'))
from ros_domains import process_domain  # noqa: E402  (a domain locked per machine)

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / 'scripts' / 'ros2run'
CLK_TCK = os.sysconf('SC_CLK_TCK')
WINDOW = 40
"""Batches per encoder the feed may run ahead of the slowest consumer (replay's default)."""


def cpu_s(pid):
    """User + system CPU seconds of process ``pid`` and its children so far."""
    total = 0.0
    for p in [pid, *children(pid)]:
        try:
            fields = Path(f'/proc/{p}/stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / CLK_TCK
    return total


def children(pid):
    """Direct children of ``pid`` (ros2run execs the node, so usually none)."""
    try:
        return [int(c) for c in Path(f'/proc/{pid}/task/{pid}/children').read_text().split()]
    except OSError:
        return []


def start(layout, env, cache):
    """The layout's node processes: name -> Popen."""
    common = ['-p', f'curves_cache:={cache}', '-p', "history_db:=''"]
    if layout == 'monitor':
        cmds = {'monitor': ['gear_te_monitor', 'monitor', '--ros-args', *common]}
    else:
        cmds = {'te_tsa': ['gear_te_monitor', 'te_tsa'],
                'diagnoser': ['gear_te_monitor', 'diagnoser', '--ros-args', *common]}
    return {n: subprocess.Popen([str(RUN), *c], env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL) for n, c in cmds.items()}


def run(layout, rate, seconds, env, cache, batches, rig):
    """One layout at one rate: (latencies [s], cpu % per node, last message)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from gear_msgs.msg import ConsumerProgress, CrackEstimate, EncoderIntervals
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from gear_msgs_py.codecs import encoder_intervals_msg
    from gear_msgs_py.diagnosis import parse_status
    from gear_msgs_py.topics import (
        CRACK_QOS,
        CRACK_TOPIC,
        DIAGNOSIS_QOS,
        DIAGNOSIS_TOPIC,
        ENCODER_CONSUMED_QOS,
        ENCODER_CONSUMED_TOPIC,
        ENCODER_QOS,
        ENCODER_TOPICS,
    )
    from gear_runtime.feedback import parse_feedback

    procs = start(layout, env, cache)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_layouts', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    pubs = {e: node.create_publisher(EncoderIntervals, t, ENCODER_QOS)
            for e, t in ENCODER_TOPICS.items()}
    crack_at, emitted, last = {}, {}, {}
    taken = {}  # consumer -> {encoder: end pulse index it has processed}
    node.create_subscription(ConsumerProgress, ENCODER_CONSUMED_TOPIC,
                             lambda m: taken.__setitem__(*parse_feedback(m)),
                             ENCODER_CONSUMED_QOS)
    node.create_subscription(CrackEstimate, CRACK_TOPIC, lambda m: crack_at.setdefault(
        (m.header.stamp.sec, m.header.stamp.nanosec), time.monotonic()), CRACK_QOS)

    def on_diag(m):
        s = parse_status(m.status[0])
        last.update(s)
        n = s['values'].get('revolutions_emitted')
        if n is not None and s['values'].get('state') == 2:  # CRACK
            emitted.setdefault((m.header.stamp.sec, m.header.stamp.nanosec), int(n))
    node.create_subscription(DiagnosticArray, DIAGNOSIS_TOPIC, on_diag, DIAGNOSIS_QOS)
    lines, ratio = rig.encoder.lines, rig.geometry.N2 / rig.geometry.N1  # gear -> pinion revs
    covered = {}  # revolution k -> monotonic time both encoders passed its last pulse
    done = threading.Event()
    achieved = []  # rig time published so far [s]
    started = []  # when the feed started, and the nodes' CPU seconds then

    def publish():
        while not all(p.get_subscription_count() for p in pubs.values()):
            time.sleep(0.05)
        time.sleep(1.0)  # the subscribers discover this publisher
        ends = {'pinion': 0, 'gear': 0}
        started[:] = [time.monotonic(), {n: cpu_s(p.pid) for n, p in procs.items()},
                      time.process_time()]
        t0 = started[0]
        for b in batches:
            if done.is_set() or time.monotonic() - t0 > seconds:
                break
            due = t0 + b.stamp_s / rate
            time.sleep(max(0.0, due - time.monotonic()))
            # Never more than WINDOW batches ahead of the slowest consumer (as replay):
            # an offered rate the nodes cannot follow slows the feed, it loses nothing.
            while not done.is_set() and taken and min(
                    t.get(b.encoder_id, 0) for t in taken.values()) \
                    < b.first_pulse_index - WINDOW * len(b.intervals):
                time.sleep(0.001)
            pubs[b.encoder_id].publish(encoder_intervals_msg(b))
            ends[b.encoder_id] = b.first_pulse_index + len(b.intervals)
            k_done = min(ends['pinion'] // lines, int(ends['gear'] * ratio) // lines)
            now = time.monotonic()
            for k in range(len(covered), k_done):
                covered[k] = now
            achieved[:] = [b.stamp_s]
        done.set()

    feeder = threading.Thread(target=publish, daemon=True)
    try:
        deadline = time.monotonic() + 60
        while not last and time.monotonic() < deadline:  # the nodes are up
            ex.spin_once(timeout_sec=0.1)
        feeder.start()
        while not done.is_set():
            ex.spin_once(timeout_sec=0.05)
        t_wall, cpu0, own0 = started
        wall = time.monotonic() - t_wall
        cpu = {n: 100.0 * (cpu_s(p.pid) - cpu0[n]) / wall for n, p in procs.items()}
        cpu['this feed'] = 100.0 * (time.process_time() - own0) / wall
        cpu['achieved rate'] = achieved[0] / wall if achieved else float('nan')
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        done.set()
        for p in procs.values():
            p.send_signal(2)
        for p in procs.values():
            p.wait(20)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    lat = sorted(crack_at[s] - covered[n - 1] for s, n in emitted.items()
                 if s in crack_at and n - 1 in covered)
    return lat, cpu, last.get('message', '')


def main():
    import numpy as np

    from gear_rig.rig import load_rig
    from gear_sim.encoder import EncoderStream
    from gear_sim.tooth_stiffness import CrackSpec

    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=12.0)
    ap.add_argument('--batch-size', type=int, default=1800, help='pulses per batch')
    args = ap.parse_args()
    env = dict(os.environ, ROS_DOMAIN_ID=str(process_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    cache = tempfile.gettempdir() + '/gear_bench_curves'
    rig = load_rig()
    rev_s = 60.0 / rig.operation.pinion_speed_rpm
    for rate in (1.0, 20.0):
        revs = int(args.seconds * rate / rev_s) + 20
        batches = list(EncoderStream(rig, CrackSpec(15, 0.8), batch_size=args.batch_size,
                                     revolutions=revs, seed=3))
        for layout in ('monitor', 'te_tsa + diagnoser'):
            lat, cpu, msg = run(layout, rate, args.seconds, env, cache, batches, rig)
            if not lat:
                print(f'{layout:20s} {rate:4.0f}x: no crack diagnosis matched ({msg})')
                continue
            ms = 1e3 * np.asarray(lat)
            got = cpu.pop('achieved rate')
            cpus = ', '.join(f'{n} {c:5.1f} %' for n, c in cpu.items())
            cpus += f'; rate achieved {got:.1f}x'
            print(f'{layout:20s} {rate:4.0f}x: latency last pulse -> /gear/crack median '
                  f'{np.median(ms):6.1f} ms, p95 {np.percentile(ms, 95):6.1f} ms '
                  f'({len(ms)} diagnoses); CPU of one core: {cpus}')
        print(f'  (last diagnosis: {msg})')


if __name__ == '__main__':
    main()

"""Replay as fast as possible (rate 0) into a subscriber process: speed and pulse loss.

Writes a rosbag2 (mcap) recording of the Table 1 rig's two encoders (104,760 pulses/s
together: pinion 1000 rpm, gear 1000 * 44/59 rpm, 3600 lines; batches of 3600), replays it
with the installed ``replay`` node at ``rate`` 0 into a separate subscriber process, and
prints the replay speed as a multiple of real time and the pulses lost (gaps in
``first_pulse_index`` plus batches never received). Target: >= 20x real time, 0 lost.

Baseline: the same batches published by a plain rclpy publisher with no acknowledgement
window (what a replayer without flow control, e.g. ``ros2 bag play`` at a high ``--rate``,
does) into the same subscriber.

Two subscribers are measured: rclpy's default SingleThreadedExecutor and the
EventsExecutor (ros-env.md). Each decodes every message to an EncoderBatch and sums its
intervals, the least a real consumer does. The last two rows use a consumer that needs
1 ms per batch, slower than the transport: without feedback it loses batches in its own
keep-last queue at rate 0 (DDS acknowledges on receipt, not on take); reporting its progress
(gear_runtime.feedback.ConsumerFeedback) it loses none, at its own speed.

Run: ``make bench`` or ``source scripts/env.sh && python bench/bench_replay.py
[--seconds 60]``. Everything stays on this machine (localhost discovery, own domain).
"""
import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'src' / 'gear_io' / 'test'))
sys.path.insert(0, str(ROOT / 'tests' / 'tools'))
from ros_domains import process_domain  # noqa: E402

RIG_PULSES_PER_S = 104_760
TARGET_X = 20.0


def env(domain: int) -> dict:
    e = dict(os.environ)
    e.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
             PYTHONUNBUFFERED='1')
    e.pop('ROS_LOCALHOST_ONLY', None)
    return e


# ------------------------------------------------------------------------- subscriber
def subscriber(expected: int, executor: str, idle_s: float, work_s: float = 0.0,
               feedback: bool = False) -> None:
    """Receive both encoder topics; print a JSON line of what arrived."""
    from gear_msgs.msg import EncoderIntervals
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from gear_msgs_py.codecs import encoder_batch_from_msg
    from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS

    rclpy.init()
    node = rclpy.create_node('bench_subscriber')
    report = None
    if feedback:
        from gear_runtime.feedback import ConsumerFeedback
        report = ConsumerFeedback(node)
    seen = {e: [] for e in ENCODER_TOPICS}
    first = [None]
    last = [0.0]
    total = [0.0]

    def cb(msg):
        now = time.perf_counter()
        if first[0] is None:
            first[0] = now
        last[0] = now
        b = encoder_batch_from_msg(msg)
        total[0] += float(b.intervals.sum())
        seen[b.encoder_id].append((b.first_pulse_index, len(b.intervals)))
        if work_s:
            time.sleep(work_s)
        if report is not None:
            report.taken(b.encoder_id, b.end_pulse_index)

    for topic in ENCODER_TOPICS.values():
        node.create_subscription(EncoderIntervals, topic, cb, ENCODER_QOS)
    if executor == 'events':
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor()
    else:
        ex = SingleThreadedExecutor()
    ex.add_node(node)
    print('ready', flush=True)
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
        n = sum(map(len, seen.values()))
        if n >= expected or (first[0] is not None and time.perf_counter() - last[0] > idle_s):
            break
    lost = 0
    for items in seen.values():
        items.sort()
        for (a, na), (b, _) in zip(items, items[1:]):
            lost += max(0, b - (a + na))
    print(json.dumps({'batches': sum(map(len, seen.values())),
                      'pulses': sum(n for v in seen.values() for _, n in v),
                      'gap_pulses': lost,
                      'first_index': {e: v[0][0] if v else None for e, v in seen.items()},
                      'end_index': {e: v[-1][0] + v[-1][1] if v else None
                                    for e, v in seen.items()},
                      'wall_s': (last[0] - first[0]) if first[0] else 0.0,
                      'rig_s': total[0]}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


# ------------------------------------------------------------------------- baseline
def naive_publisher(bag: str) -> None:
    """Publish every batch of the recording with no flow control (the baseline)."""
    from gear_msgs.msg import EncoderIntervals
    import rclpy

    from gear_io.sources import open_recording
    from gear_msgs_py.codecs import encoder_intervals_msg
    from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS

    batches = list(open_recording(bag))
    rclpy.init()
    node = rclpy.create_node('naive_publisher')
    pubs = {e: node.create_publisher(EncoderIntervals, t, ENCODER_QOS)
            for e, t in ENCODER_TOPICS.items()}
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        time.sleep(0.01)
    t0 = time.perf_counter()
    for eid, b in batches:
        pubs[eid].publish(encoder_intervals_msg(b))
    print(json.dumps({'publish_s': time.perf_counter() - t0}), flush=True)
    time.sleep(2.0)
    node.destroy_node()
    rclpy.try_shutdown()


# ------------------------------------------------------------------------- driver
def run(cmd_pub, n_expected, executor, domain, expected_pulses, span_s, work_ms=0.0,
        feedback=False):
    e = env(domain)
    sub = subprocess.Popen([sys.executable, __file__, '--subscribe', str(n_expected),
                            '--executor', executor, '--work-ms', str(work_ms)]
                           + (['--feedback'] if feedback else []), env=e,
                           stdout=subprocess.PIPE, text=True)
    assert sub.stdout.readline().strip() == 'ready'
    t0 = time.perf_counter()
    pub = subprocess.run(cmd_pub, env=e, capture_output=True, text=True, timeout=600)
    pub_wall = time.perf_counter() - t0
    out, _ = sub.communicate(timeout=600)
    res = json.loads(out.strip().splitlines()[-1])
    res['lost'] = expected_pulses - res['pulses']      # gap_pulses: the part seen as gaps
    res['x_real_time'] = span_s / res['wall_s'] if res['wall_s'] else 0.0
    res['publisher_wall_s'] = pub_wall
    res['publisher_rc'] = pub.returncode
    if pub.returncode != 0:
        print(pub.stderr[-2000:], file=sys.stderr)
    return res, pub.stderr


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=60.0, help='rig time to record [s]')
    ap.add_argument('--subscribe', type=int, help=argparse.SUPPRESS)
    ap.add_argument('--executor', default='single', help=argparse.SUPPRESS)
    ap.add_argument('--naive', help=argparse.SUPPRESS)
    ap.add_argument('--work-ms', type=float, default=0.0, help=argparse.SUPPRESS)
    ap.add_argument('--feedback', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.subscribe is not None:
        subscriber(args.subscribe, args.executor, idle_s=3.0, work_s=args.work_ms * 1e-3,
                   feedback=args.feedback)
        return 0
    if args.naive:
        naive_publisher(args.naive)
        return 0

    from recordings import batches_of, synthetic_streams, write_rosbag2

    replay = ROOT / 'install' / 'gear_encoder_bridge' / 'lib' / 'gear_encoder_bridge' / 'replay'
    if not replay.exists():
        print('replay is not installed: run make build', file=sys.stderr)
        return 2
    pinion = int(args.seconds * 60_000)
    streams = synthetic_streams(pinion, seed=1)
    batches = batches_of(streams)
    expected_pulses = sum(len(b.intervals) for b in batches)
    span = max(b.stamp_s + float(b.intervals.sum()) for b in batches)
    domain = process_domain()  # locked per machine (tests/tools/ros_domains.py)
    print(f'recording: {span:.1f} s of rig time, {len(batches)} batches of 3600, '
          f'{expected_pulses} pulses ({expected_pulses / span:,.0f} pulses/s; Table 1 rig '
          f'{RIG_PULSES_PER_S:,} pulses/s); ROS domain {domain}, localhost only')
    with tempfile.TemporaryDirectory(prefix='bench_replay_') as tmp:
        t0 = time.perf_counter()
        bag = write_rosbag2(Path(tmp) / 'bag', batches, 'mcap')
        print(f'bag written in {time.perf_counter() - t0:.1f} s '
              f'({sum(f.stat().st_size for f in bag.iterdir()) / 1e6:.0f} MB)')
        from gear_io.sources import open_recording, scan

        t0 = time.perf_counter()
        scan(open_recording(bag))
        read_s = time.perf_counter() - t0
        print(f'sources.scan (read + decode everything): {read_s:.2f} s = '
              f'{span / read_s:.0f}x real time, {len(batches) / read_s:.0f} batches/s')
        print()
        print(f'{"publisher":<34} {"subscriber":<10} {"batches":>8} {"wall s":>7} '
              f'{"x real time":>11} {"vs 20x":>6} {"lost pulses":>11}')
        ok = True
        rows = [('replay rate 0 (ack window 25)',
                 [str(replay), '--ros-args', '-p', f'bag:={bag}', '-p', 'rate:=0.0']),
                ('baseline: publish, no flow ctrl', [sys.executable, __file__, '--naive',
                                                     str(bag)])]
        for name, cmd in rows:
            for executor in ('single', 'events'):
                res, log = run(cmd, len(batches), executor, domain, expected_pulses, span)
                x = res['x_real_time']
                print(f'{name:<34} {executor:<10} {res["batches"]:>8} {res["wall_s"]:>7.2f} '
                      f'{x:>10.1f}x {x / TARGET_X:>5.1f}x {res["lost"]:>11}')
                if name.startswith('replay'):
                    ok &= res['lost'] == 0 and x >= TARGET_X and res['publisher_rc'] == 0
                    done = [ln for ln in log.splitlines() if 'done:' in ln]
                    if done:
                        print(f'{"":<34}   replay log: {done[0].split("done: ", 1)[1]}')
        # DDS acknowledges on receipt, not on take: a consumer slower than the transport
        # overflows its own keep-last queue unless it reports its progress (feedback.py).
        for name, fb in (('replay rate 0, slow consumer', False),
                         ('replay rate 0, slow + feedback', True)):
            res, _ = run(rows[0][1], len(batches), 'single', domain, expected_pulses, span,
                         1.0, feedback=fb)
            print(f'{name:<34} {"1 ms/msg":<10} {res["batches"]:>8} {res["wall_s"]:>7.2f} '
                  f'{res["x_real_time"]:>10.1f}x {res["x_real_time"] / TARGET_X:>5.1f}x '
                  f'{res["lost"]:>11}')
            if fb:
                ok &= res['lost'] == 0
        print()
        print('replay meets the target (>= 20x real time, 0 pulses lost)' if ok else
              'replay MISSES the target (>= 20x real time, 0 pulses lost)')
    return 0


if __name__ == '__main__':
    sys.exit(main())

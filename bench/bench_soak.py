"""Soak: sim -> monitor for a while; memory slope, diagnosis rate, fraction correct (issue 11).

Starts the installed ``monitor`` and ``sim`` (tooth 15, depth 0.8 by default, at ``--rate``
times real time) on a ROS domain of its own, listens to /gear/diagnosis for ``--seconds`` of
wall time and samples the monitor's resident memory (VmRSS of its process) once a second.
After the first correct diagnosis (the curves are loaded and the TSA is full) it counts

* diagnoses per second (wall),
* the fraction correct: level WARN, the right tooth, curves ready and the depth within
  0.07 of the truth (the end-to-end tolerance of tests/test_end_to_end.py),
* the RSS slope [MB/min], a least-squares line through the samples after the first correct
  diagnosis (flat memory: a slope near 0; the issue's soak measured flat at 7x for 5 min).

Usage: ``bench/bench_soak.py [--seconds 60] [--rate 7] [--tooth 15] [--depth 0.8]
[--cache-dir DIR]`` (cache: the monitor's default, ~/.cache/gear_te_monitor).
"""
import argparse
from collections import Counter
import os
from pathlib import Path
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests' / 'tools'))
from ros_domains import process_domain  # noqa: E402  (a domain locked per machine)

DEPTH_TOL = 0.07


def rss_mb(pid: int) -> float:
    """Resident memory of process ``pid`` [MB] (NaN once it is gone)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float('nan')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=60.0, help='wall time to run [s]')
    ap.add_argument('--rate', type=float, default=7.0, help='sim rate (x real time)')
    ap.add_argument('--tooth', type=int, default=15)
    ap.add_argument('--depth', type=float, default=0.8)
    ap.add_argument('--cache-dir', default='', help="curves cache; '' = the monitor's")
    args = ap.parse_args()
    if not (args.seconds > 0 and args.rate > 0):
        print('bench_soak: --seconds and --rate must be > 0', file=sys.stderr)
        return 2

    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy

    from gear_msgs_py.diagnosis import WARN, parse_status
    from gear_msgs_py.topics import DIAGNOSIS_QOS, DIAGNOSIS_TOPIC

    run = str(Path(__file__).resolve().parents[1] / 'scripts' / 'ros2run')
    env = dict(os.environ, ROS_DOMAIN_ID=str(process_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    quiet = {'env': env, 'stdout': subprocess.DEVNULL, 'stderr': subprocess.DEVNULL}
    cache = ['--ros-args', '-p', f'curves_cache:={args.cache_dir}'] if args.cache_dir else []
    mon = subprocess.Popen([run, 'gear_te_monitor', 'monitor', *cache], **quiet)
    sim = None
    rclpy.init()
    node = rclpy.create_node('bench_soak')
    diags: list[tuple[float, bool, str]] = []  # (wall time, correct, message)

    def on_diag(msg: DiagnosticArray) -> None:
        for s in msg.status:
            d = parse_status(s)
            v = d['values']
            ok = (d['level'] == WARN and v.get('tooth_id') == args.tooth
                  and v.get('curves_ready') == 1
                  and abs(v.get('depth_ratio', np.nan) - args.depth) <= DEPTH_TOL)
            diags.append((time.monotonic(), bool(ok), d['message']))

    node.create_subscription(DiagnosticArray, DIAGNOSIS_TOPIC, on_diag, DIAGNOSIS_QOS)
    rss: list[tuple[float, float]] = []
    try:
        while not diags and mon.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        sim = subprocess.Popen([run, 'gear_sim', 'sim', '--ros-args', '-p',
                                f'crack_tooth:={args.tooth}', '-p',
                                f'crack_depth:={args.depth}', '-p', f'rate:={args.rate}'],
                               **quiet)
        t0 = time.monotonic()
        next_sample = t0
        while time.monotonic() - t0 < args.seconds and mon.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.05)
            if time.monotonic() >= next_sample:
                rss.append((time.monotonic(), rss_mb(mon.pid)))
                next_sample += 1.0
    finally:
        for proc in (sim, mon):
            if proc is not None and proc.poll() is None:
                proc.send_signal(2)
                proc.wait(10)
        node.destroy_node()
        rclpy.try_shutdown()
    first = next((t for t, ok, _ in diags if ok), None)
    print(f'soak: {args.seconds:g} s wall, sim at {args.rate:g}x real time, tooth '
          f'{args.tooth}, depth {args.depth:g}; monitor exit code {mon.returncode}')
    if first is None:
        print('  no correct diagnosis at all (curves missing or a fault): '
              f'{len(diags)} diagnoses received')
        return 1
    after = [ok for t, ok, _ in diags if t >= first]
    wrong = Counter(' '.join(m.split()[:8]) for t, ok, m in diags if t >= first and not ok)
    span = max(diags[-1][0] - first, 1e-9)
    samples = np.array([(t, m) for t, m in rss if t >= first and np.isfinite(m)])
    slope = (np.polyfit(samples[:, 0] / 60.0, samples[:, 1], 1)[0]
             if len(samples) >= 3 else float('nan'))
    print(f'  first correct diagnosis after {first - t0:.1f} s')
    print(f'  diagnoses: {len(after)} in {span:.1f} s = {len(after) / span:.1f} per second')
    print(f'  correct: {sum(after)}/{len(after)} = {100.0 * sum(after) / len(after):.2f} %')
    for text, n in wrong.most_common(5):
        print(f'  not correct: {n} x "{text} ..."')
    if len(samples):
        print(f'  monitor RSS: {samples[0, 1]:.1f} -> {samples[-1, 1]:.1f} MB, slope '
              f'{slope:+.2f} MB/min over {len(samples)} samples')
    return 0


if __name__ == '__main__':
    sys.exit(main())

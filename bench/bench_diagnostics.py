"""What the monitor puts on /diagnostics and /gear/diagnosis (issue 12 item 5).

Runs the sim (tooth 15, depth 0.8, real time) and the monitor, each in a namespace per rig
(``--rigs N``, default 2: /rig_1, /rig_2, ... on one domain), and prints per rig over
``--seconds`` (default 20, after the first CRACK): messages per second, KeyValues per status
and serialized bytes per second on the shared /diagnostics and on the rig's own
``gear/diagnosis``. The diagnostic_updater convention is about 1 Hz on /diagnostics.

Run: ``source scripts/env.sh && python bench/bench_diagnostics.py [--seconds 20] [--rigs 2]``.
"""
import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests' / 'tools'))
from ros_domains import process_domain  # noqa: E402  (a domain locked per machine)


def main() -> int:
    """Start the rigs, count what arrives, print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=20.0)
    ap.add_argument('--rigs', type=int, default=2)
    args = ap.parse_args()
    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy
    from rclpy.serialization import serialize_message

    from gear_msgs_py.diagnosis import WARN, parse_status
    from gear_msgs_py.topics import DIAGNOSIS_QOS, DIAGNOSIS_TOPIC, DIAGNOSTICS_TOPIC, resolved

    env = dict(os.environ, ROS_DOMAIN_ID=str(process_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    run = str(Path(__file__).resolve().parents[1] / 'scripts' / 'ros2run')
    cache = tempfile.gettempdir() + '/gear_bench_curves'
    rigs = [f'/rig_{k + 1}' for k in range(args.rigs)]
    procs = []
    for ns in rigs:
        for argv in (['gear_te_monitor', 'monitor', '--ros-args', '-r', f'__ns:={ns}', '-p',
                      f'curves_cache:={cache}'],
                     ['gear_sim', 'sim', '--ros-args', '-r', f'__ns:={ns}', '-p',
                      'crack_depth:=0.8']):
            procs.append(subprocess.Popen([run, *argv], env=env, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
    rclpy.init()
    node = rclpy.create_node('bench_diagnostics')
    seen = {(topic, ns): [] for ns in rigs for topic in ('/diagnostics', 'gear/diagnosis')}
    counting = {'on': False}

    def on_array(msg: DiagnosticArray, topic: str, ns: str | None) -> None:
        size = len(serialize_message(msg))
        for st in msg.status:
            s = parse_status(st)
            rig = ns or s['namespace']
            if s['level'] == WARN and s['values'].get('curves_ready') == 1:
                counting['ready'] = counting.get('ready', set()) | {rig}
            if counting['on'] and (topic, rig) in seen:
                seen[topic, rig].append((len(s['values']), size))

    node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC,
                             lambda m: on_array(m, '/diagnostics', None), DIAGNOSIS_QOS)
    for ns in rigs:
        node.create_subscription(DiagnosticArray, resolved(DIAGNOSIS_TOPIC, ns),
                                 lambda m, ns=ns: on_array(m, 'gear/diagnosis', ns),
                                 DIAGNOSIS_QOS)
    try:
        deadline = time.monotonic() + 120
        while len(counting.get('ready', ())) < len(rigs) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if len(counting.get('ready', ())) < len(rigs):
            print('bench_diagnostics: not every rig reached CRACK with depth curves in 120 s',
                  file=sys.stderr)
            return 1
        counting['on'] = True
        t0 = time.monotonic()
        while time.monotonic() - t0 < args.seconds:
            rclpy.spin_once(node, timeout_sec=0.1)
        dt = time.monotonic() - t0
    finally:
        for p in procs:
            p.send_signal(2)
        for p in procs:
            p.wait(15)
        node.destroy_node()
        rclpy.try_shutdown()
    for ns in rigs:
        for topic in ('/diagnostics', 'gear/diagnosis'):
            got = seen[topic, ns]
            name = topic if topic.startswith('/') else resolved(topic, ns)
            if not got:
                print(f'{ns}: {name}: nothing received')
                continue
            kvs = sum(k for k, _ in got) / len(got)
            print(f'{ns}: {name:22s} {len(got) / dt:5.2f} msg/s, {kvs:4.1f} KeyValues per '
                  f'status, {sum(b for _, b in got) / dt / 1e3:6.1f} kB/s')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Curve builders under parameter churn: memory and CPU of the monitor (issue 11 item 6).

Starts the installed ``monitor`` with an empty curves cache (so every request really
simulates), then sets ``revolutions`` to 1000, 10, 11, ..., 18 one after the other (the
attack that left 9 builders running: RSS 136 -> 827 MB, 1.3 cores). It samples the
monitor's resident memory, thread count and CPU time for ``--seconds`` and prints the peak
and final RSS, the peak thread count and the cores used over the last 10 s (all builds
cancelled or done: about 0). tests: src/gear_te_monitor/test/test_curves_loader.py counts
the builds.

Usage: ``bench/bench_curves_churn.py [--seconds 40]``.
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

TICKS = os.sysconf('SC_CLK_TCK')


def sample(pid: int) -> tuple[float, int, float]:
    """(RSS [MB], threads, CPU seconds) of process ``pid``."""
    status = Path(f'/proc/{pid}/status').read_text().splitlines()
    rss = next(int(ln.split()[1]) for ln in status if ln.startswith('VmRSS:')) / 1024.0
    threads = next(int(ln.split()[1]) for ln in status if ln.startswith('Threads:'))
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / TICKS
    return rss, threads, cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=40.0)
    ap.add_argument('--log', default=os.devnull, help="the monitor's log goes here")
    args = ap.parse_args()
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    import rclpy

    from gear_msgs_py.topics import DIAGNOSIS_QOS, DIAGNOSIS_TOPIC

    run = str(Path(__file__).resolve().parents[1] / 'scripts' / 'ros2run')
    env = dict(os.environ, ROS_DOMAIN_ID=str(process_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    cache = tempfile.mkdtemp(prefix='bench_curves_churn_')
    log = open(args.log, 'w')  # noqa: SIM115 - the monitor's whole life
    mon = subprocess.Popen([run, 'gear_te_monitor', 'monitor', '--ros-args', '-p',
                            f'curves_cache:={cache}'], env=env, stdout=log,
                           stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node('bench_curves_churn')
    seen = []
    node.create_subscription(DiagnosticArray, DIAGNOSIS_TOPIC, seen.append, DIAGNOSIS_QOS)
    client = node.create_client(SetParameters, '/monitor/set_parameters')
    samples = []
    try:
        while not seen and mon.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert client.wait_for_service(timeout_sec=10), 'no /monitor/set_parameters'
        rss0 = sample(mon.pid)[0]
        for n in (1000, 10, 11, 12, 13, 14, 15, 16, 17, 18):
            req = SetParameters.Request(parameters=[Parameter(
                name='revolutions', value=ParameterValue(type=ParameterType.PARAMETER_INTEGER,
                                                         integer_value=n))])
            fut = client.call_async(req)
            rclpy.spin_until_future_complete(node, fut, timeout_sec=10)
            time.sleep(0.3)
        t0 = time.monotonic()
        while time.monotonic() - t0 < args.seconds and mon.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.2)
            samples.append((time.monotonic(), *sample(mon.pid)))
    finally:
        if mon.poll() is None:
            mon.send_signal(2)
            mon.wait(15)
        node.destroy_node()
        rclpy.try_shutdown()
    t, rss, threads, cpu = (list(x) for x in zip(*samples))
    last = [i for i, ti in enumerate(t) if ti >= t[-1] - 10.0]
    cores = (cpu[last[-1]] - cpu[last[0]]) / max(t[last[-1]] - t[last[0]], 1e-9)
    print(f'curves churn: revolutions 1000, 10, 11..18 with an empty cache; {args.seconds:g} s')
    print(f'  monitor RSS {rss0:.0f} MB before, peak {max(rss):.0f} MB, end {rss[-1]:.0f} MB '
          f'(the issue: 136 -> 827 MB)')
    print(f'  threads: peak {max(threads)}, end {threads[-1]}')
    print(f'  CPU over the last 10 s: {cores:.2f} cores (the issue: 1.3)')
    return 0


if __name__ == '__main__':
    sys.exit(main())

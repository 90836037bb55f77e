"""Replay -> monitor as fast as possible (issue 5 target: >= 20x real time, zero loss).

Writes a 300-revolution recording (18 s of the Table 1 rig, tooth 15 at depth 0.8) with
make_bag, starts the installed monitor, then the installed replay at rate 0 (as fast as the
subscribers keep up without loss: the monitor reports its progress on
/gear/encoder/consumed). Wall time runs from the replay's first message to its exit;
the pulse-loss count is the monitor's own (lost_pulses in /gear/diagnosis), and its
revolution count is compared with the recording's.
"""
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests' / 'tools'))
from ros_domains import process_domain  # noqa: E402  (a domain locked per machine)

REVOLUTIONS = 300
TARGET = 20.0


def main():
    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy

    from gear_msgs_py.diagnosis import parse_status
    from gear_msgs_py.topics import DIAGNOSIS_QOS, DIAGNOSIS_TOPIC

    root = Path(__file__).resolve().parents[1]
    run = str(root / 'scripts' / 'ros2run')
    tmp = Path(tempfile.mkdtemp(prefix='bench_replay_monitor_'))
    bag = tmp / 'rec'
    subprocess.run([run, 'gear_sim', 'make_bag', str(bag), '--crack-tooth', '15',
                    '--crack-depth', '0.8', '--revolutions', str(REVOLUTIONS), '--seed', '4'],
                   check=True, stderr=subprocess.DEVNULL)
    recorded_s = REVOLUTIONS * 0.06
    env = dict(os.environ, ROS_DOMAIN_ID=str(process_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    cache = tempfile.gettempdir() + '/gear_bench_curves'
    mon = subprocess.Popen([run, 'gear_te_monitor', 'monitor', '--ros-args', '-p',
                            f'curves_cache:={cache}'], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('bench_replay_monitor')
    last = {}
    node.create_subscription(DiagnosticArray, DIAGNOSIS_TOPIC,
                             lambda m: last.update(parse_status(m.status[0])), DIAGNOSIS_QOS)
    from gear_msgs.msg import AngleSignal

    from gear_msgs_py.topics import TE_SPEED_QOS, TE_SPEED_TOPIC

    arrivals = []  # wall time of every TE-speed revolution the monitor publishes
    node.create_subscription(AngleSignal, TE_SPEED_TOPIC,
                             lambda m: arrivals.append(time.monotonic()), TE_SPEED_QOS)
    try:
        while not last:
            rclpy.spin_once(node, timeout_sec=0.1)
        t0 = time.monotonic()
        rep = subprocess.Popen([run, 'gear_encoder_bridge', 'replay', '--ros-args', '-p',
                                f'bag:={bag}', '-p', 'rate:=0.0'], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        while rep.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.05)
        wall = time.monotonic() - t0
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        mon.send_signal(2)
        mon.wait(10)
        node.destroy_node()
        rclpy.try_shutdown()
    v = last.get('values', {})
    if rep.returncode != 0:
        print(rep.stdout.read()[-2000:], file=sys.stderr)
    x = recorded_s / wall
    n = len(arrivals)
    stream = (arrivals[-1] - arrivals[0]) * n / max(n - 1, 1) if n > 1 else float('nan')
    xs = n * 0.06 / stream
    print(f'replay -> monitor, rate 0: {recorded_s:.0f} s recording in {wall:.2f} s including '
          f'the replay process start and discovery = {x:.1f}x real time; streaming part '
          f'(first to last TE revolution out of the monitor, {n} revolutions): {stream:.2f} s '
          f'= {xs:.1f}x real time ({xs / TARGET:.2f}x the 20x target)')
    print(f'  monitor: lost pulses '
          f'{v.get("lost_pulses")}, revolutions emitted {v.get("revolutions_emitted")} of '
          f'{REVOLUTIONS} recorded, dropped {v.get("dropped_revolutions")}; '
          f'"{last.get("message")}"')


if __name__ == '__main__':
    main()

"""Sustained pulse rate of the `sim` node (issue 3 target: >= 20x the Table 1 rig).

The target is 20 x 104,760 pulses/s across both encoders, without falling behind. Starts
the installed sim node at rate R and a subscriber in this process that counts the pulses it
receives and checks their continuity; prints the received pulse rate against the
target and the rate it was asked for, for a few R.
"""
import os
from pathlib import Path
import subprocess
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests' / 'tools'))
from ros_domains import process_domain  # noqa: E402  (a domain locked per machine)

RIG_RATE = 104_760.0
TARGET = 20 * RIG_RATE


def measure(rate: float, batch_size: int, seconds: float = 8.0):
    from gear_msgs.msg import EncoderIntervals
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS

    domain = process_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    sim = subprocess.Popen([os.path.join(root, 'scripts', 'ros2run'), 'gear_sim', 'sim',
                            '--ros-args', '-p', f'rate:={rate}', '-p',
                            f'batch_size:={batch_size}', '-p', 'crack_depth:=0.8'],
                           env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('bench_sim', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stats = {'pinion': [0, None, 0], 'gear': [0, None, 0]}  # pulses, next index, gaps
    t_first = []

    def on(msg, enc):
        s = stats[enc]
        if not t_first:
            t_first.append(time.monotonic())
        n = len(msg.intervals)
        if s[1] is not None and msg.first_pulse_index != s[1]:
            s[2] += 1
        s[0] += n
        s[1] = msg.first_pulse_index + n

    for enc, topic in ENCODER_TOPICS.items():
        node.create_subscription(EncoderIntervals, topic, lambda m, e=enc: on(m, e),
                                 ENCODER_QOS)
    deadline = time.monotonic() + 30
    while not t_first and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.1)
    base = sum(s[0] for s in stats.values())
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        ex.spin_once(timeout_sec=0.05)
    got = sum(s[0] for s in stats.values()) - base
    dt = time.monotonic() - t0
    sim.send_signal(2)
    _, err = sim.communicate(timeout=10)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    gaps = sum(s[2] for s in stats.values())
    behind = 'falling behind' in err
    return got / dt, gaps, behind


def main():
    print(f'{"rate":>5} {"batch":>6} {"pulses/s":>10} {"x rig":>6} {"asked":>7} '
          f'{"vs 20x target":>13} {"gaps":>5} {"behind?":>8}')
    for rate, batch in ((1.0, 1800), (20.0, 3600), (30.0, 3600), (50.0, 7200)):
        r, gaps, behind = measure(rate, batch)
        print(f'{rate:5.0f} {batch:6d} {r:10.3g} {r / RIG_RATE:6.1f} '
              f'{r / (rate * RIG_RATE):6.2f}x {r / TARGET:12.2f}x {gaps:5d} '
              f'{"yes" if behind else "no":>8}')


if __name__ == '__main__':
    main()

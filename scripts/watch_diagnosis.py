"""Print /gear/diagnosis to the terminal as it updates (used by `make demo`).

Usage: watch_diagnosis.py [--seconds S] [--until-crack] [--namespace NS]. One line when the
level or the tooth changes, and at most one line a second otherwise. ``--namespace /rig_a``
follows the monitor of that rig (``/rig_a/gear/diagnosis``). COLLECTING shows as OK
("collecting 4/10 revolutions"); STALE means silence. Exits 0 after ``S`` seconds or on
Ctrl-C; with ``--until-crack`` it exits as soon as a crack with a depth estimate is shown.
"""
import argparse
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.executors import ExternalShutdownException

from gear_msgs_py.diagnosis import LEVEL_NAMES, parse_status
from gear_msgs_py.topics import DIAGNOSIS_QOS, DIAGNOSIS_TOPIC, resolved


def line(status: dict, t: float) -> str:
    """One terminal line for a parsed status."""
    v = status['values']
    rpm = v.get('pinion_speed_rpm', math.nan)
    speed = f'{rpm:7.1f} rpm' if math.isfinite(rpm) else '    --- rpm'
    return (f'[{t:6.1f} s] {LEVEL_NAMES.get(status["level"], "?"):5} {speed}  '
            f'revs {int(v.get("revolutions", 0)):3d}  {status["message"]}')


def main() -> int:
    """Print diagnosis lines until the time is up or Ctrl-C."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=0.0, help='stop after S s (0: Ctrl-C)')
    ap.add_argument('--until-crack', action='store_true')
    ap.add_argument('--namespace', default='/', help="the rig's namespace (default: /)")
    args = ap.parse_args()
    rclpy.init(args=[])
    node = rclpy.create_node('watch_diagnosis')
    t0 = time.monotonic()
    state = {'last': None, 'printed': 0.0, 'done': False}

    def on_array(msg: DiagnosticArray):
        for st in msg.status:
            status = parse_status(st)
            now = time.monotonic() - t0
            # A new line when the level or the tooth changes, else at most once a second.
            key = (status['level'], status['values'].get('tooth_id'))
            if key != state['last'] or now - state['printed'] >= 1.0:
                print(line(status, now), flush=True)
                state['last'], state['printed'] = key, now
            depth = status['values'].get('depth_ratio', math.nan)
            if args.until_crack and status['level'] == 1 and math.isfinite(depth):
                state['done'] = True

    node.create_subscription(DiagnosticArray, resolved(DIAGNOSIS_TOPIC, args.namespace),
                             on_array, DIAGNOSIS_QOS)
    try:
        while rclpy.ok() and not state['done']:
            rclpy.spin_once(node, timeout_sec=0.1)
            if args.seconds and time.monotonic() - t0 > args.seconds:
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Live monitor vs offline timeline on the endurance recording (issue 13, "What must be shown").

The recording of bench_endurance.py (tooth 15 healthy for 60 s, then 0 -> 0.9 over 20 min at
1000 rpm, 21,000 revolutions; made once into ``--work`` and reused) is replayed with
``replay rate:=0`` (as fast as the monitor keeps up, no loss: the replay waits for the
monitor's consumer feedback) into the installed ``monitor`` with ``update_every:=10``, no
rate limit (``max_update_hz:=0``; its 20 Hz default drops diagnoses of a fast replay) and a
history file; the last ``/gear/crack`` gives the live onset and growth rate, the history file
the live rows. The same recording through ``diagnose --timeline 10`` (the offline timeline;
bench_endurance's output reused when there) gives the offline ones. Printed: both onsets
(target: within 60 s of each other, on tooth 15) and both growth rates with their 90 %
intervals (target: within 15 % of the truth and of each other), the rows, the history's
integrity check, the wall time of the replay.

Usage: ``source scripts/env.sh && nice -n 10 python bench/bench_endurance_live.py [--seed 0]
[--work /tmp/endurance_work]`` (a few minutes).
"""

import argparse
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'tests' / 'tools'))
from ros_domains import process_domain  # noqa: E402  (a domain locked per machine)

ONSET_S, TOOTH, Q0, Q1, RPM, MINUTES = 60.0, 15, 0.0, 0.9, 1000.0, 20.0


def main() -> None:
    """Make or reuse the recording, run both paths, print the comparison."""
    from diagnostic_msgs.msg import DiagnosticArray
    from gear_msgs.msg import CrackEstimate
    import rclpy

    from gear_msgs_py.estimate import crack_estimate_from_msg
    from gear_msgs_py.topics import CRACK_QOS, CRACK_TOPIC, DIAGNOSIS_QOS, DIAGNOSIS_TOPIC
    from gear_sim.crack_growth import CrackGrowth
    from gear_te_monitor.growth_rate import timeline_growth_rate
    from gear_te_monitor.history import iter_rows, open_read_only
    from gear_te_monitor.onset import find_onset

    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--work', type=Path, default=Path('/tmp/endurance_work'))
    args = ap.parse_args()
    work = args.work
    work.mkdir(parents=True, exist_ok=True)
    run = str(REPO / 'scripts' / 'ros2run')
    period = 60.0 / RPM
    revs = int(round((ONSET_S + 60.0 * MINUTES) / period))
    truth = CrackGrowth(TOOTH, Q0, Q1, ONSET_S, revs * period - ONSET_S)
    bag = work / f'grown_{args.seed}_{MINUTES:g}min'  # bench_endurance's name
    cache = work / 'cache'
    if not bag.exists():
        subprocess.run([run, 'gear_sim', 'make_bag', str(bag), '--revolutions', str(revs),
                        '--crack-growth', f'{Q0}:{Q1}', '--crack-onset-s', str(ONSET_S),
                        '--crack-tooth', str(TOOTH), '--speed-rpm', str(RPM),
                        '--seed', str(args.seed)], check=True, stderr=subprocess.DEVNULL)
    out = work / f'out_{args.seed}_{MINUTES:g}min'
    out.mkdir(exist_ok=True)
    if not (out / 't.json').exists():
        subprocess.run([run, 'gear_te_monitor', 'diagnose', str(bag), '--timeline', '10',
                        '--timeline-out', str(out / 't.json'), '--curves-cache', str(cache),
                        '--no-progress', '--force'], check=True, stdout=subprocess.DEVNULL)
    offline = json.loads((out / 't.json').read_text())
    db = work / f'live_{args.seed}.sqlite'
    for p in (db, Path(f'{db}-wal'), Path(f'{db}-shm')):
        p.unlink(missing_ok=True)
    env = dict(os.environ, ROS_DOMAIN_ID=str(process_domain()),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(env)
    mon = subprocess.Popen([run, 'gear_te_monitor', 'monitor', '--ros-args', '-p',
                            f'curves_cache:={cache}', '-p', 'update_every:=10', '-p',
                            'max_update_hz:=0.0', '-p',
                            f'history_db:={db}'], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True, start_new_session=True)
    rclpy.init()
    node = rclpy.create_node('bench_endurance_live')
    got = []
    node.create_subscription(CrackEstimate, CRACK_TOPIC,
                             lambda m: got.append(crack_estimate_from_msg(m)), CRACK_QOS)
    diag = []
    node.create_subscription(DiagnosticArray, DIAGNOSIS_TOPIC, diag.append, DIAGNOSIS_QOS)
    try:
        deadline = time.monotonic() + 120.0
        while not diag:  # the monitor is up (/gear/diagnosis says so before any data)
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() > deadline:
                raise SystemExit('bench_endurance_live: no /gear/diagnosis from the monitor')
        t0 = time.monotonic()
        rep = subprocess.run([run, 'gear_encoder_bridge', 'replay', '--ros-args', '-p',
                              f'bag:={bag}', '-p', 'rate:=0.0'], env=env,
                             capture_output=True, text=True)
        wall = time.monotonic() - t0
        t_end = time.monotonic() + 3.0
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        os.killpg(mon.pid, 2)
        _, err = mon.communicate(timeout=20)
        node.destroy_node()
        rclpy.try_shutdown()
    if rep.returncode != 0:
        raise SystemExit(f'replay failed: {rep.stderr.strip()[-500:]}')
    last = got[-1]
    con, _ = open_read_only(db)
    rows = list(iter_rows(con))
    ok = con.execute('PRAGMA integrity_check').fetchone()[0]
    con.close()
    live_onset = find_onset(rows)
    live_g = timeline_growth_rate(rows, live_onset.tooth_id) if live_onset else None
    off_on, off_g = offline['onset'], offline['growth_rate']
    rate = truth.rate_per_hour
    print(f'replay rate 0: {revs} revolutions ({revs * period:.0f} s of rig time) in '
          f'{wall:.0f} s; live rows {len(rows)} (offline {len(offline["rows"])}), '
          f'integrity {ok}')
    print(f'onset: live /gear/crack {last.onset_time:.2f} s (history rows: '
          f'{live_onset.time_s:.2f} s, tooth {live_onset.tooth_id}), offline '
          f'{off_on["time_s"]:.2f} s tooth {off_on["tooth_id"]}: live - offline '
          f'{last.onset_time - off_on["time_s"]:+.2f} s (target within 60 s)')
    print(f'growth: live /gear/crack {last.growth_rate_per_hour:.4f}/h '
          f'({last.growth_rate_low:.4f}-{last.growth_rate_high:.4f}), offline '
          f'{off_g["per_hour"]:.4f}/h ({off_g["low"]:.4f}-{off_g["high"]:.4f}), truth '
          f'{rate:.4f}/h: live {100 * (last.growth_rate_per_hour / rate - 1):+.2f} %, offline '
          f'{100 * (off_g["per_hour"] / rate - 1):+.2f} %, live - offline '
          f'{100 * (last.growth_rate_per_hour - off_g["per_hour"]) / rate:+.2f} % of the truth '
          f'(target 15 %)')
    if live_g is not None and not math.isclose(live_g.per_hour, last.growth_rate_per_hour,
                                               rel_tol=1e-9):
        print(f'note: the history rows refit give {live_g.per_hour:.4f}/h')
    print(f'monitor log tail: {err.strip().splitlines()[-1] if err.strip() else "(none)"}')


if __name__ == '__main__':
    main()

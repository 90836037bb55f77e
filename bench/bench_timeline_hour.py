"""``diagnose --timeline 10`` over a one-hour recording (issue 13's bench budget).

The bench makes the recording itself, in a temporary directory removed afterwards:
``make_bag`` at 1000 rpm for ``--minutes`` (default 60: 60,000 pinion revolutions, about
430 M pulses of both encoders), tooth 15 healthy for the first minute and then a crack
growing 0 -> 0.9 over the rest (the endurance case stretched to an hour). Depth curves
for the operating point are built into a temporary cache first (not timed). Then
``diagnose BAG --json d.json --timeline 10 --timeline-out t.json`` runs over it under
``/usr/bin/time``. Printed:

* make_bag: wall time and peak RSS (reported apart; not part of the budget);
* diagnose: wall time and peak RSS against the targets (<= 120 s, <= 300 MB on this
  2-core machine), the timeline's rows, and the pulses/s of the whole offline path
  (read + decode + TE + TSA + localise + estimate: every pulse of the recording over the
  diagnose wall time, process start included);
* the CPU time (user + system) of each: on a shared machine the wall time is the CPU time
  plus the waiting for a core, and the load average before and after says how much.

Usage: ``source scripts/env.sh && nice -n 10 python bench/bench_timeline_hour.py
[--minutes 60] [--seed 0]`` (about 3-5 minutes; about 3 GB in the temp directory while
it runs).
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
SRC = [str(p.parent) for p in sorted((REPO / 'src').glob('*/setup.py'))]
TARGET_S, TARGET_MB = 120.0, 300.0
RPM, TOOTH, ONSET_S = 1000.0, 15, 60.0


def env() -> dict:
    """This checkout's sources first on the path (as bench_endurance.py)."""
    e = dict(os.environ)
    e['PYTHONPATH'] = os.pathsep.join(SRC + [e.get('PYTHONPATH', '')])
    return e


def timed(cmd: list) -> tuple[float, float, float]:
    """Run ``cmd`` under /usr/bin/time: (wall s, peak RSS MB, CPU s = user + system)."""
    t0 = time.perf_counter()
    r = subprocess.run(['/usr/bin/time', '-f', 'PEAK_RSS_KB %M CPU_S %U %S',
                        *[str(c) for c in cmd]],
                       capture_output=True, text=True, env=env())
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f'bench_timeline_hour: {" ".join(map(str, cmd))}: '
                         f'{r.stderr.strip()[-2000:]}')
    kb = [ln for ln in r.stderr.splitlines() if ln.startswith('PEAK_RSS_KB ')][-1].split()
    return wall, int(kb[1]) / 1024.0, float(kb[3]) + float(kb[4])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--minutes', type=float, default=60.0, help='rig time recorded [min]')
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args()
    revs = int(round(args.minutes * RPM))
    pulses = revs * 3600 * (1 + 44 / 59)  # pinion + gear pulses (Table 1: 3600 lines, 44/59)
    print(f'load average before: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores',
          flush=True)
    with tempfile.TemporaryDirectory(prefix='bench_timeline_hour_') as d:
        tmp = Path(d)
        cache = tmp / 'cache'
        subprocess.run([sys.executable, '-m', 'gear_te_monitor.curves_cli', '--cache-dir',
                        cache, '--no-progress'], check=True, env=env(), capture_output=True)
        bag = tmp / 'hour'
        mb_wall, mb_rss, mb_cpu = timed([
            sys.executable, '-m', 'gear_sim.make_bag', bag, '--revolutions', revs,
            '--crack-growth', '0:0.9', '--crack-onset-s', ONSET_S, '--crack-tooth', TOOTH,
            '--speed-rpm', RPM, '--seed', args.seed])
        size = sum(f.stat().st_size for f in bag.rglob('*') if f.is_file())
        print(f'make_bag: {revs} revolutions ({pulses / 1e6:.0f} M pulses, {size / 1e9:.2f} GB) '
              f'in {mb_wall:.1f} s ({mb_cpu:.1f} s CPU), peak RSS {mb_rss:.0f} MB', flush=True)
        out = tmp / 'out'
        out.mkdir()
        dg_wall, dg_rss, dg_cpu = timed([
            sys.executable, '-m', 'gear_te_monitor.diagnose', bag, '--json', out / 'd.json',
            '--timeline', '10', '--timeline-out', out / 't.json', '--curves-cache', cache,
            '--no-progress'])
        t = json.loads((out / 't.json').read_text())
        rows = t['rows']
        onset = t.get('onset')
        shutil.rmtree(bag)
    def met(ok: bool) -> str:
        return 'met' if ok else 'NOT met'

    print(f'diagnose --timeline 10: {len(rows)} diagnoses over {revs} revolutions in '
          f'{dg_wall:.1f} s (target <= {TARGET_S:g} s: {met(dg_wall <= TARGET_S)}), '
          f'peak RSS {dg_rss:.0f} MB (target <= {TARGET_MB:g} MB: {met(dg_rss <= TARGET_MB)}); '
          f'whole offline path {pulses / dg_wall / 1e6:.2f} M pulses/s')
    print(f'  CPU time of diagnose {dg_cpu:.1f} s (user + system; what the wall time would be '
          f'with a core to itself): {pulses / dg_cpu / 1e6:.2f} M pulses per CPU second')
    if onset:
        print(f'  onset {onset["time_s"]:.1f} s on tooth {onset["tooth_id"]}; last row: '
              f'{rows[-1]["message"]}')
    print(f'load average after: {os.getloadavg()[0]:.1f}; recording removed')
    return 0


if __name__ == '__main__':
    sys.exit(main())

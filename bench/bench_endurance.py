"""The endurance acceptance case (issue 13): a crack growing over 20 minutes of rig time.

The recording is made by the bench itself, in a temporary directory removed afterwards:
``make_bag --crack-growth 0:0.9 --crack-onset-s 60`` on tooth 15 at 1000 rpm, healthy for
60 s, then 0 -> 0.9 over 1200 s (21,000 revolutions, about 151 M pulses). Then
``diagnose --timeline 10 --timeline-out t.json --mcap-out o.mcap`` runs over it (curves built
into a temporary cache first, not timed). Printed per seed:

* wall time and peak RSS of make_bag and of diagnose, pulses/s of the whole offline path;
* the onset (k of n persistence, gear_te_monitor.onset) against the time the true depth first
  reaches the README's detection limit, q = 0.1 at 1000 rpm (the depth the 60-revolution
  detection finds in 90 % of windows: 67/80 at 0.100, 78/80 at 0.105, 29/80 at 0.090;
  ``bench_detection.py --speeds 1000 --clocks 80 --depths 0.085 0.09 0.095 0.1 0.105 0.11
  0.115 --seeds 80``): target within 60 s, on tooth 15;
* from the detection limit up: the rows on another tooth or not CRACK, and the rows whose
  reported depth (a number, or "depth below R" = [0, R]) misses the truth by more than 0.07;
* the depth numbers against the truth (at each window's middle) wherever the truth is above
  the depth curves' own limits (0.32, where the curves start to rise out of their noise,
  and 0.39, the resolution: README "What the depth number means"): bias, spread, largest
  error, the share within 0.07 (target: all), the share of 90 % intervals holding the truth
  (stated: 90 %), rows without a number;
* the growth rate (gear_te_monitor.growth_rate) against the truth 2.7 / h (target 15 %),
  whether its 90 % interval holds the truth, and the interval's two parts (window noise,
  the curves' error; their coverage with the curves drawn anew: bench_growth_coverage.py).

Usage: ``source scripts/env.sh && python bench/bench_endurance.py [--seeds 0 1 2]
[--minutes 20]`` (about 3 minutes per seed on the 2-core machine).
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SRC = [str(p.parent) for p in sorted((REPO / 'src').glob('*/setup.py'))]
sys.path[:0] = SRC
DETECTION_LIMIT = 0.1    # README: the 60-revolution detection finds q >= 0.1 in 90 % of windows
DEPTH_LIMITS = (0.32, 0.39)  # README: the curves rise from about 0.32, resolution 0.39
ONSET_S, TOOTH, Q0, Q1, RPM = 60.0, 15, 0.0, 0.9, 1000.0


def env() -> dict:
    e = dict(os.environ)
    e['PYTHONPATH'] = os.pathsep.join(SRC + [e.get('PYTHONPATH', '')])
    return e


def timed(cmd: list) -> tuple[float, float]:
    """Run ``cmd`` under /usr/bin/time; (wall s, peak RSS MB of that process)."""
    t0 = time.perf_counter()
    r = subprocess.run(['/usr/bin/time', '-f', 'PEAK_RSS_KB %M', *[str(c) for c in cmd]],
                       capture_output=True, text=True, env=env())
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f'bench_endurance: {" ".join(map(str, cmd))}: {r.stderr.strip()}')
    kb = [ln for ln in r.stderr.splitlines() if ln.startswith('PEAK_RSS_KB ')][-1]
    return wall, int(kb.split()[1]) / 1024.0


def one_seed(seed: int, minutes: float, cache: Path, tmp: Path, reuse: bool) -> dict:
    from gear_sim.crack_growth import CrackGrowth

    period = 60.0 / RPM
    revs = int(round((ONSET_S + 60.0 * minutes) / period))
    truth = CrackGrowth(TOOTH, Q0, Q1, ONSET_S, revs * period - ONSET_S)
    bag = tmp / f'grown_{seed}_{minutes:g}min'
    mb_wall = mb_rss = float('nan')
    if not bag.exists():  # a --work directory keeps the recordings for the next run
        mb_wall, mb_rss = timed([sys.executable, '-m', 'gear_sim.make_bag', bag, '--revolutions',
                             revs, '--crack-growth', f'{Q0}:{Q1}', '--crack-onset-s', ONSET_S,
                                 '--crack-tooth', TOOTH, '--speed-rpm', RPM, '--seed', seed])
    out = tmp / f'out_{seed}_{minutes:g}min'
    out.mkdir(exist_ok=True)
    dg_wall = dg_rss = float('nan')
    if not (reuse and (out / 't.json').exists()):
        dg_wall, dg_rss = timed([sys.executable, '-m', 'gear_te_monitor.diagnose', bag, '--json',
                                 out / 'd.json', '--timeline', '10', '--timeline-out',
                                 out / 't.json', '--mcap-out', out / 'o.mcap',
                                 '--curves-cache', cache, '--no-progress', '--force'])
    t = json.loads((out / 't.json').read_text())
    rows = t['rows']
    pulses = revs * 3600 * (1 + 44 / 59)  # pinion + gear pulses (44/59 teeth)
    t_lim = truth.first_time_at(DETECTION_LIMIT)
    onset = t['onset']
    half = 0.5 * 10 * period  # the window's middle lies half a window before its end
    true = [truth.depth_at(r['time_s'] - half) for r in rows]
    detectable = [(r, q) for r, q in zip(rows, true, strict=True) if q >= DETECTION_LIMIT]

    def misses(r: dict, q: float) -> bool:
        if r['depth_ratio'] is not None:
            return abs(r['depth_ratio'] - q) > 0.07
        return not (r['depth_high'] is not None and q <= r['depth_high'] + 0.07)

    depth = {}
    for lim in DEPTH_LIMITS:
        above = [(r, q) for r, q in zip(rows, true, strict=True) if q >= lim]
        err = np.array([np.nan if r['depth_ratio'] is None else r['depth_ratio'] - q
                        for r, q in above])
        inside = [r['depth_low'] <= q <= r['depth_high'] for r, q in above
                  if r['depth_ratio'] is not None]
        depth[f'q>={lim}'] = {
            'rows': len(above), 'no_depth': int(np.isnan(err).sum()),
            'bias': float(np.nanmean(err)), 'spread': float(np.nanstd(err)),
            'max_abs_err': float(np.nanmax(np.abs(err))),
            'frac_within_0.07': float(np.mean(np.abs(err) <= 0.07)),
            'interval_coverage': float(np.mean(inside))}
    g = t['growth_rate']
    res = {
        'seed': seed, 'revolutions': revs, 'rows': len(rows),
        'make_bag_s': mb_wall, 'make_bag_rss_mb': mb_rss,
        'diagnose_s': dg_wall, 'diagnose_rss_mb': dg_rss, 'pulses_per_s': pulses / dg_wall,
        'onset_s': onset['time_s'] if onset else None,
        'onset_tooth': onset['tooth_id'] if onset else None,
        'limit_reached_s': t_lim,
        'onset_minus_limit_s': (onset['time_s'] - t_lim) if onset else None,
        'onset_true_depth': truth.depth_at(onset['time_s']) if onset else None,
        'detectable_rows': len(detectable),
        'detectable_not_crack_on_tooth': sum(1 for r, _ in detectable
                                             if r['state'] != 'crack' or r['tooth_id'] != TOOTH),
        'detectable_misses_0.07': sum(1 for r, q in detectable if misses(r, q)),
        'depth': depth,
        'rate_per_hour': g['per_hour'] if g else None,
        'rate_interval': [g['low'], g['high']] if g else None,
        'rate_truth': truth.rate_per_hour,
        'rate_rel_err': (g['per_hour'] / truth.rate_per_hour - 1.0) if g else None,
        'rate_inside': (g['low'] <= truth.rate_per_hour <= g['high']) if g else None,
        'rate_sigma_noise_rel': (g.get('noise_sigma', float('nan')) / truth.rate_per_hour
                                 if g else None),
        'rate_sigma_curves_rel': (g.get('curves_sigma', float('nan')) / truth.rate_per_hour
                                  if g else None),
        'mcap_bytes': (out / 'o.mcap').stat().st_size,
    }
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seeds', type=int, nargs='+', default=[0])
    ap.add_argument('--minutes', type=float, default=20.0, help='growth duration [min]')
    ap.add_argument('--work', type=Path, default=None,
                    help='keep the recordings and outputs in this directory and reuse the '
                         'recordings on the next run (default: a temporary directory, removed)')
    ap.add_argument('--reuse-timeline', action='store_true',
                    help='with --work: analyse the timelines already there, run no diagnose')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix='bench_endurance_') as d:
        tmp = Path(d) if args.work is None else args.work
        tmp.mkdir(parents=True, exist_ok=True)
        cache = tmp / 'cache'
        subprocess.run([sys.executable, '-m', 'gear_te_monitor.curves_cli', '--cache-dir',
                        cache, '--no-progress'], check=True, env=env(), capture_output=True)
        results = []
        for seed in args.seeds:
            r = one_seed(seed, args.minutes, cache, tmp, args.reuse_timeline)
            results.append(r)
            print(json.dumps(r, indent=None, default=float), flush=True)
    if len(results) > 1:
        for key in ('onset_minus_limit_s', 'q>=0.32.max_abs_err', 'q>=0.32.frac_within_0.07',
                    'q>=0.32.interval_coverage', 'q>=0.39.max_abs_err',
                    'q>=0.39.frac_within_0.07', 'rate_rel_err', 'diagnose_s', 'diagnose_rss_mb'):
            if key.startswith('q>='):
                lim, name = key[:7], key[8:]  # 'q>=0.32.name'
                v = np.array([r['depth'][lim][name] for r in results], dtype=float)
            else:
                v = np.array([r[key] for r in results if r[key] is not None], dtype=float)
            print(f'{key}: mean {v.mean():.4g}, sd {v.std(ddof=1):.3g}, '
                  f'min {v.min():.4g}, max {v.max():.4g} over {v.size} seeds')


if __name__ == '__main__':
    main()

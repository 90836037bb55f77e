"""Coverage of the growth rate's 90 % interval, with the curves drawn anew for every trial.

The interval (gear_te_monitor.growth_rate) has two parts: the windows' noise and the error
of the curves, which every window at one depth shares. Recordings with new seeds sample only
the first; each trial here also builds its own curves (``build_curves`` with ten seeds of
its own, as the monitor's default curves have ten), so the curves' error is sampled too.

Each trial: tooth 15 healthy for 10 s, then growing 0 -> 0.9 over 80 s at 1000 rpm (1,500
revolutions, the compressed schedule of bench_history_live; recording seed 100 + trial),
through the offline timeline (``--timeline 10``), onset and growth rate as ``diagnose``
gives them. Printed per trial: the rate against the truth (40.5 / h), its interval and
whether it holds the truth, the two parts of its spread, and what the old interval
(independent residuals only) would have said; then the coverage of both.

Usage: ``source scripts/env.sh && nice -n 10 python bench/bench_growth_coverage.py
[--trials 16]`` (about 30 s per trial on the 2-core machine).
"""

import argparse
import math

import numpy as np
from scipy.stats import t as student_t

from gear_rig.rig import load_rig
from gear_sim.crack_growth import CrackGrowth
from gear_sim.encoder import EncoderStream
from gear_te_monitor.cli import rig_at_or_fail
from gear_te_monitor.curves_build import build_curves
from gear_te_monitor.growth_rate import timeline_growth_rate
from gear_te_monitor.onset import find_onset
from gear_te_monitor.pipeline import MonitorSettings
from gear_te_monitor.timeline import TimelineRunner, parse_step

PERIOD_S = 0.06
REVS = 1500


def old_half_width(rows: list, tooth: int, start_s: float) -> float:
    """The independent-residual 90 % half-width over the same points [1/h]."""
    pts = [(r.time_s, r.depth_ratio) for r in rows if r.state == 'crack'
           and r.tooth_id == tooth and math.isfinite(r.depth_ratio) and r.time_s >= start_s]
    t, d = np.array(pts).T
    tc = t - t.mean()
    b = tc @ (d - d.mean()) / (tc @ tc)
    res = d - d.mean() - b * tc
    s_b = math.sqrt(res @ res / (t.size - 2) / (tc @ tc))
    return 3600.0 * float(student_t.ppf(0.95, t.size - 2)) * s_b


def trial(j: int) -> dict:
    """One trial: its own curves and recording seed."""
    rig = load_rig()
    settings = MonitorSettings(update_every=10)
    growth = CrackGrowth(15, 0.0, 0.9, 10.0, REVS * PERIOD_S - 10.0)
    built: dict = {}

    def curves_at(op: object) -> tuple:
        # one set per average the depth asks for (the short one, then the whole period)
        n_avg = op.depth_revolutions or settings.revolutions  # type: ignore[attr-defined]
        if n_avg not in built:
            seeds = [50_000 + 100 * j + s for s in range(10)]
            built[n_avg] = build_curves(rig_at_or_fail(rig, op),
                                        settings.max_order(rig.pinion.teeth),
                                        n_avg=n_avg, seeds=seeds)
        return built[n_avg], None

    runner = TimelineRunner(rig, settings, parse_step('10'), curves_at)
    for batch in EncoderStream(rig, revolutions=REVS, seed=100 + j, batch_size=1800,
                               growth=growth):
        runner.feed(batch)
    rows = runner.result().rows
    onset = find_onset(rows)
    g = timeline_growth_rate(rows, onset.tooth_id) if onset else None
    truth = growth.rate_per_hour
    if g is None:
        return {'trial': j, 'rate': None, 'truth': truth}
    old = old_half_width(rows, onset.tooth_id, g.start_s)
    return {'trial': j, 'truth': truth, 'rate': g.per_hour, 'low': g.low, 'high': g.high,
            'noise': g.noise_sigma, 'curves': g.curves_sigma, 'points': g.points,
            'inside': g.low <= truth <= g.high, 'old_inside': abs(g.per_hour - truth) <= old,
            'old_half': old, 'tooth': onset.tooth_id}


def main() -> None:
    """Run the trials and print the coverage."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--trials', type=int, default=16)
    args = ap.parse_args()
    out = []
    for j in range(args.trials):
        r = trial(j)
        out.append(r)
        if r['rate'] is None:
            print(f'trial {j}: no growth rate', flush=True)
            continue
        print(f"trial {j}: {r['rate']:.2f}/h ({r['low']:.2f}-{r['high']:.2f}) vs "
              f"{r['truth']:.2f}, {100 * (r['rate'] / r['truth'] - 1):+.1f} %, "
              f"{'inside' if r['inside'] else 'OUTSIDE'}; sigma noise "
              f"{100 * r['noise'] / r['truth']:.1f} %, curves {100 * r['curves'] / r['truth']:.1f} "
              f"%; old +-{100 * r['old_half'] / r['truth']:.1f} % "
              f"{'inside' if r['old_inside'] else 'OUTSIDE'}; {r['points']} points, tooth "
              f"{r['tooth']}", flush=True)
    done = [r for r in out if r['rate'] is not None]
    err = np.array([r['rate'] / r['truth'] - 1 for r in done])
    print(f"coverage: {sum(r['inside'] for r in done)} of {len(done)} (stated 90 %); the old "
          f"interval {sum(r['old_inside'] for r in done)} of {len(done)}; rate error mean "
          f'{100 * err.mean():+.2f} %, sd {100 * err.std(ddof=1):.2f} %')


if __name__ == '__main__':
    main()

"""Live history vs offline timeline on a growing crack, over seeds (issue 13 item 4).

The same batches (tooth 15 healthy for 10 s, then growing 0 -> 0.9 over 80 s at 1000 rpm,
1,500 revolutions; seeds other than the test's 5) go through the offline timeline
(``diagnose --timeline 10``'s TimelineRunner) and through the monitor's way of diagnosing
(``update_every`` 10, ``evaluate(final=False)``, rows by ``gear_te_monitor.history.live_row``
into a ``HistoryRecorder`` writing an SQLite file in a temporary directory). Printed per
seed: both onsets, both growth rates against the truth, the rows written and the time per
stored row; then the mean and spread of live - offline.

Usage: ``source scripts/env.sh && python bench/bench_history_live.py [--seeds 0 1 2 3]``
(about 20 s per seed on the 2-core machine; builds the default curves first if not cached).
"""

import argparse
import sqlite3
import tempfile
import time

import numpy as np

from gear_rig.rig import load_rig
from gear_sim.crack_growth import CrackGrowth
from gear_sim.encoder import EncoderStream
from gear_te_monitor.cli import curves_for
from gear_te_monitor.growth_rate import timeline_growth_rate
from gear_te_monitor.history import HistoryRecorder
from gear_te_monitor.onset import find_onset
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings
from gear_te_monitor.timeline import TimelineRunner, parse_step

PERIOD_S = 0.06


def run(seed: int, tmp: str) -> dict:
    """One seed: offline and live onset and growth rate, rows and write time."""
    rig = load_rig()
    settings = MonitorSettings(update_every=10)
    revs = 1500
    g = CrackGrowth(15, 0.0, 0.9, 10.0, revs * PERIOD_S - 10.0)

    def curves_at(op: object) -> tuple:
        c, p, _ = curves_for(rig, settings.max_order(rig.pinion.teeth), settings.revolutions,
                             None, False, op=op)
        return c, p

    offline = TimelineRunner(rig, settings, parse_step('10'), curves_at)
    live = MonitorPipeline(rig, settings)
    path = f'{tmp}/h{seed}.sqlite'
    rec = HistoryRecorder(path, rig, lambda *_: None)
    write_s = 0.0
    for batch in EncoderStream(rig, revolutions=revs, seed=seed, batch_size=1800, growth=g):
        offline.feed(batch)
        live.feed(batch)
        op = live.operating_point()
        if live.curves is None and op is not None:
            live.set_curves(curves_at(op)[0], op)
        if live.update_due:
            a = live.evaluate(0.0, final=False)
            t0 = time.perf_counter()
            rec.record_analysis(a, live)
            write_s += time.perf_counter() - t0
    rec.close()
    tl = offline.result()
    off = find_onset(tl.rows)
    con = sqlite3.connect(path)
    rows = con.execute('SELECT COUNT(*) FROM diagnosis').fetchone()[0]
    ok = con.execute('PRAGMA integrity_check').fetchone()[0]
    con.close()
    return {'truth': 0.9 / (g.duration_s / 3600.0), 'off': off, 'live': rec.trend.onset,
            'g_off': timeline_growth_rate(tl.rows, off.tooth_id) if off else None,
            'g_live': rec.trend.growth, 'rows': rows, 'ok': ok, 'write_s': write_s}


def main() -> None:
    """Run the seeds and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2, 3])
    args = ap.parse_args()
    d_on, d_g, e_g = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            r = run(seed, tmp)
            off, live, g_off, g_live = r['off'], r['live'], r['g_off'], r['g_live']
            print(f"seed {seed}: onset offline {off.time_s:.2f} s tooth {off.tooth_id}, live "
                  f"{live.time_s:.2f} s tooth {live.tooth_id}; growth offline "
                  f"{g_off.per_hour:.2f}/h, live {g_live.per_hour:.2f}/h (truth "
                  f"{r['truth']:.2f}); {r['rows']} rows, integrity {r['ok']}, "
                  f"{1e3 * r['write_s'] / max(r['rows'], 1):.3f} ms per row (trend + insert)",
                  flush=True)
            d_on.append(live.time_s - off.time_s)
            d_g.append((g_live.per_hour - g_off.per_hour) / r['truth'])
            e_g.append((g_live.per_hour - r['truth']) / r['truth'])
    print(f'live - offline onset: mean {np.mean(d_on):+.2f} s, sd {np.std(d_on, ddof=1):.2f} s; '
          f'growth: mean {100 * np.mean(d_g):+.2f} %, sd {100 * np.std(d_g, ddof=1):.2f} % of '
          f'the truth; live growth vs truth: mean {100 * np.mean(e_g):+.2f} %, sd '
          f'{100 * np.std(e_g, ddof=1):.2f} %')


if __name__ == '__main__':
    main()

"""The live trend's cost per diagnosis as the crack record grows (issue 10 item 4).

Rows every revolution at 1000 rpm (0.06 s) on one cracked tooth, each depth over a whole
hunting period (59 revolutions: 58 overlapping neighbours), the onset confirmed at once;
printed at 1,000 / 5,000 / 20,000 (/ more) crack rows: the time of one
``LiveTrend.add`` (the growth fit included, :class:`gear_te_monitor.growth_rate.GrowthStream`)
against the direct refit of all fitted points (:func:`refit_growth_rate`, the cost before).

Run: ``source scripts/env.sh && python bench/bench_live_trend.py [--rows 1000 5000 20000]``.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from gear_te_monitor.growth_rate import refit_growth_rate, row_point
from gear_te_monitor.history import LiveTrend
from gear_te_monitor.timeline import TimelineRow


def row(i: int, rng: np.random.Generator) -> TimelineRow:
    t = 0.06 * (i + 1)
    q = 0.3 + 1e-4 * t + 0.005 * rng.standard_normal()
    return TimelineRow(time_s=t, revolution=i, state='crack', tooth_id=15, depth_ratio=q,
                       depth_low=q - 0.016, depth_high=q + 0.016, indicators={},
                       speed_rpm=1000.0, pulse_loss=0.0, depth_window_s=59 * 0.06)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--rows', type=int, nargs='+', default=[1000, 5000, 20000])
    args = p.parse_args()
    rng = np.random.default_rng(0)
    trend = LiveTrend()
    pts: list = []
    i = 0
    print(f'{"crack rows":>10s} {"LiveTrend.add ms":>17s} {"refit ms":>9s}')
    for target in sorted(args.rows):
        while i < target - 50:
            r = row(i, rng)
            trend.add(r)
            pts.append(row_point(r))
            i += 1
        t0 = time.perf_counter()
        for _ in range(50):
            r = row(i, rng)
            trend.add(r)
            pts.append(row_point(r))
            i += 1
        add_ms = (time.perf_counter() - t0) / 50 * 1e3
        t, d, sg, w = (np.array(c) for c in zip(*pts))
        t0 = time.perf_counter()
        for _ in range(3):
            g = refit_growth_rate(t, d, sigmas=sg, windows_s=w)
        refit_ms = (time.perf_counter() - t0) / 3 * 1e3
        assert trend.onset is not None and g is not None
        assert math.isclose(trend.growth.per_hour, g.per_hour, rel_tol=1e-7)
        print(f'{target:10d} {add_ms:17.3f} {refit_ms:9.3f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

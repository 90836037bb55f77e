"""The depth where noise meets the curves' resolution (issue 13 between q 0.1 and 0.32).

An offline harness, statistically the endurance recording's windows at fixed depths and far
cheaper: for each depth, ``--windows`` TSAs of ``--revolutions`` revolutions are simulated
through the curves' own chain (``curves_build.simulated_tsa``: gear_sim's EncoderStream with
the rig's counter, the monitor's TE speed and TSA), each on a noise seed and a window of
revolutions no curve seed uses, and their indicators are inverted on curves built for that
operating point and average (``cli.curves_for``, cached under ``--cache``). Per depth:

* how many windows give a number, say "depth below R", or neither;
* the numbers' bias and spread against the truth, and how many lie within ``--tol`` (0.07,
  issue 13's bound);
* "within": a number within ``--tol`` or a bound R that holds the truth;
* coverage: the truth inside the number's 90 % interval or under the bound;
* the consistency test (estimator step 3): how many windows that have an S_r or S_alpha
  estimate leave it out as inconsistent with CF/IF/CLF.

``--revolutions 59`` is the whole-period depth the monitor reads once its long average holds
a hunting period (``depth_average.PERIOD``); 10 the paper's TSA, 19 what a 20-revolution
recording holds at 1500 rpm. Figures: package README, "How many revolutions the depth
averages".

Usage: ``python bench/bench_depth_censoring.py [--speed-rpm 1000] [--revolutions 10]
[--windows 100] [--depths Q ...] [--cache DIR]``.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
import tempfile
import time

import numpy as np

DEPTHS = (0.0, 0.1, 0.12, 0.15, 0.2, 0.25, 0.3, 0.32, 0.35, 0.4, 0.5, 0.6, 0.8)
SKIP_STEP, HUNT = 23, 59
"""Window w starts at revolution (23 w) mod 59: every phase of the 44/59 hunting period
(the gear turns on against the pinion and the window part of the noise is the gear's).
"""
FIRST_SEED = 700_000
"""Window seeds start here (the curves' seeds are 101 ... 1010 and their derivations)."""


def run(speed: float, revolutions: int, windows: int, depths: tuple, cache: Path,
        tol: float) -> None:
    """Print the table for one operating point and average."""
    from gear_rig.rig import load_rig
    from gear_te_monitor.cli import curves_for
    from gear_te_monitor.curves_build import simulated_tsa
    from gear_te_monitor.estimator import consistent_families, estimate_depth, fitted_curves
    from gear_te_monitor.indicators import indicators
    from gear_te_monitor.operating_point import OperatingPoint, rig_at
    from gear_te_monitor.pipeline import MonitorSettings
    from gear_te_monitor.tsa import band_limit

    base = load_rig()
    settings = MonitorSettings()
    order = settings.max_order(base.pinion.teeth)
    op = OperatingPoint(speed, base.operation.power, revolutions)
    t0 = time.perf_counter()
    curves = curves_for(base, order, revolutions, str(cache), False, op=op)[0]
    rig = rig_at(base, op)
    print(f'curves {op.label()} n_avg {revolutions}: {time.perf_counter() - t0:.1f} s '
          f'(cache {cache})')
    print(f'{"q":>5} {"num":>4} {"below":>5} {"R med":>6} {"bias":>7} {"sd":>6} '
          f'{"num<=tol":>8} {"within":>7} {"cover":>6} {"rej":>7}')
    for q in depths:
        cache_resp: dict = {}
        errs, within, cover, below, bounds, n_fam, n_rej = [], 0, 0, 0, [], 0, 0
        for w in range(windows):
            x = simulated_tsa(rig, float(q), revolutions, FIRST_SEED + 1000 * w + int(1e3 * q),
                              response_cache=cache_resp, skip=(SKIP_STEP * w) % HUNT)
            est = estimate_depth(curves, indicators(band_limit(x, order)))
            if est.status == 'estimate' and math.isfinite(est.depth_ratio):
                e = est.depth_ratio - q
                errs.append(e)
                within += abs(e) <= tol
                cover += est.depth_low <= q <= est.depth_high
            elif est.status == 'below':
                below += 1
                bounds.append(est.depth_high)
                within += q <= est.depth_high
                cover += q <= est.depth_high
            fams = est.families
            good = [i for i, f in enumerate(fams) if f.status == 'estimate'
                    and math.isfinite(f.sigma_q) and f.sigma_q > 0]
            if est.status == 'estimate' and 0 in good and len(good) > 1:
                dirs = {k: c.direction for k, c in fitted_curves(curves).items()}
                kept = consistent_families(curves, fams, good, 0, dirs)
                n_fam += len(good) - 1
                n_rej += len(good) - len(kept)
        n = len(errs)
        bias = f'{np.mean(errs):+7.3f}' if n else f'{"":>7}'
        sd = f'{np.std(errs, ddof=1):6.3f}' if n > 1 else f'{"":>6}'
        num_ok = sum(abs(e) <= tol for e in errs)
        rmed = f'{np.median(bounds):6.3f}' if bounds else f'{"":>6}'
        rej = f'{n_rej}/{n_fam}' if n_fam else ''
        print(f'{q:5.2f} {n:4d} {below:5d} {rmed} {bias} {sd} {num_ok:4d}/{n:<3d} '
              f'{within:3d}/{windows:<3d} {cover:3d}/{windows:<3d} {rej:>7}')


def main() -> None:
    """Parse the arguments and run."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--speed-rpm', type=float, default=1000.0)
    ap.add_argument('--revolutions', type=int, default=10)
    ap.add_argument('--windows', type=int, default=100)
    ap.add_argument('--depths', type=float, nargs='+', default=list(DEPTHS))
    ap.add_argument('--tol', type=float, default=0.07)
    ap.add_argument('--cache', type=Path, default=None,
                    help='curves cache directory (default: a temporary one)')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix='bench_cens_') as tmp:
        run(args.speed_rpm, args.revolutions, args.windows, tuple(args.depths),
            args.cache or Path(tmp), args.tol)


if __name__ == '__main__':
    main()

"""Curves at the operating point (issue 9 item 1): build time, binning cost, depth error.

Three sections:

1. **Build time** of the curves for a new operating point (21 depths x 3 seeds through the
   encoder chain; target <= 3 s on this machine) and the cache hit that follows, through
   ``cli.curves_for`` as ``diagnose`` calls it.
2. **Binning cost** (the measurement behind ``operating_point.SPEED_BIN_RPM``): curves with
   noise-free encoders (one seed: only the systematic effect) at n -+ 2.5 rpm; the second's
   indicators inverted on the first give the depth error of 5 rpm of speed mismatch, worst
   over the grid depths 0.3..1, per rpm. ``--binning`` runs it (about 1 min per speed).
3. **Depth error**: make_bag recordings (default noisy chain, 20 revolutions, tooth 15) at
   600 / 1000 / 1500 rpm, depths 0.4 / 0.6 / 0.8, several seeds, diagnosed by the
   MonitorPipeline over the last 10 revolutions with curves simulated *before* at the rig
   file's 1000 rpm and *after* at the recording's own operating point. Bias, seed-to-seed
   spread (sd) and worst |error|, plus the tooth hit rate.

``--revolutions N`` averages N revolutions (TSA and curves) instead of the monitor's 10: at
1500 rpm the CF curve is nearly flat below q = 0.4, and a longer average is what resolves it
there (a 20-revolution recording holds 19 complete revolutions; 18 leaves one to spare).

Usage: ``python bench/bench_operating_point.py [--seeds N] [--binning] [--revolutions N]
[--speeds RPM ...] [--depths Q ...]``.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import math
from pathlib import Path
import statistics
import tempfile
import time

import numpy as np

SPEEDS = (600.0, 1000.0, 1500.0)
DEPTHS = (0.4, 0.6, 0.8)
TOOTH = 15
BUILD_TARGET_S = 3.0
BIN_SPEEDS = (600.0, 950.0, 1000.0, 1500.0)


def build_time(cache: Path) -> None:
    """Section 1: a new operating point, built then read back from the cache."""
    from gear_rig.rig import load_rig
    from gear_te_monitor.cli import curves_for
    from gear_te_monitor.curves import DEFAULT_SEEDS
    from gear_te_monitor.operating_point import OperatingPoint
    from gear_te_monitor.pipeline import MonitorSettings

    rig, settings = load_rig(), MonitorSettings()
    order = settings.max_order(rig.pinion.teeth)
    print(f'1. curves for a new operating point (21 depths x {len(DEFAULT_SEEDS)} seeds, '
          '10-rev TSA)')
    for op in (OperatingPoint(1205.0, 2700.0), OperatingPoint(805.0, 2100.0)):
        t0 = time.perf_counter()
        _, path, built = curves_for(rig, order, settings.revolutions, str(cache), False, op=op)
        t_build = time.perf_counter() - t0
        t0 = time.perf_counter()
        _, path2, built2 = curves_for(rig, order, settings.revolutions, str(cache), False, op=op)
        t_hit = time.perf_counter() - t0
        assert built and not built2 and path == path2
        print(f'   {op.label():>18}: build {t_build:5.2f} s (target {BUILD_TARGET_S:g} s: '
              f'{"ok" if t_build <= BUILD_TARGET_S else "MISSED"}), then cache hit '
              f'{1e3 * t_hit:5.1f} ms')


def binning_cost() -> None:
    """Section 2: depth error per rpm of speed mismatch (noise-free chain)."""
    from gear_rig.rig import load_rig
    from gear_sim.encoder import CounterSettings
    from gear_te_monitor.curves import build_curves
    from gear_te_monitor.estimator import estimate_depth
    from gear_te_monitor.indicators import INDICATOR_KEYS
    from gear_te_monitor.operating_point import SPEED_BIN_RPM, SPEED_HYSTERESIS_RPM

    base = load_rig()
    step = 5.0

    def curves(n: float):  # noqa: ANN202 - IndicatorCurves
        return build_curves(base.with_values({'operation.pinion_speed_rpm': n}), 176,
                            seeds=(1,), counter=CounterSettings.ideal())

    worst = 0.0
    print('2. binning cost: depth error per rpm of speed mismatch (noise-free, q 0.3..1)')
    for n in BIN_SPEEDS:
        c0, c1 = curves(n - step / 2), curves(n + step / 2)
        errs = [estimate_depth(c0, {k: c1.values[k][i] for k in INDICATOR_KEYS}).depth_ratio
                - q for i, q in enumerate(c0.depths) if q >= 0.3]
        per = float(np.nanmax(np.abs(errs))) / step
        worst = max(worst, per)
        print(f'   {n:6.0f} rpm: max |dq| {per:.5f} per rpm, mean {np.nanmean(errs) / step:+.5f}')
    far = SPEED_BIN_RPM / 2 + SPEED_HYSTERESIS_RPM
    print(f'   bin {SPEED_BIN_RPM:g} rpm + hysteresis {SPEED_HYSTERESIS_RPM:g} rpm: at most '
          f'{far:g} rpm off -> at most {worst * far:.4f} in depth (budget 0.01)')


def depth_errors(root: Path, cache: Path, seeds: int, revolutions: int = 10,
                 speeds: tuple = SPEEDS, depths: tuple = DEPTHS, recorded: int = 20) -> None:
    """Section 3: the error table before and after, over speeds x depths x seeds."""
    from gear_io.sources import open_recording
    from gear_rig.rig import load_rig
    from gear_sim.make_bag import main as make_bag
    from gear_te_monitor.cli import curves_for
    from gear_te_monitor.operating_point import nominal_operating_point
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

    rig, settings = load_rig(), MonitorSettings(revolutions=revolutions)
    order = settings.max_order(rig.pinion.teeth)

    def curves_at(op):  # noqa: ANN001, ANN202 - OperatingPoint -> IndicatorCurves
        return curves_for(rig, order, settings.revolutions, str(cache), False, op=op)[0]

    nominal = curves_at(nominal_operating_point(rig))
    print(f'3. depth error, {seeds} seeds per cell (make_bag, tooth {TOOTH}, {recorded} '
          f'revolutions, TSA {revolutions}, the depth by depth_average); '
          'before: curves at the rig file\'s 1000 rpm, after: at the recording\'s speed')
    print(f'   {"rpm":>5} {"q":>4}  {"before bias":>11} {"sd":>6} {"max":>6}   '
          f'{"after bias":>10} {"sd":>6} {"max":>6}  tooth')
    all_after, all_before = [], []
    for speed in speeds:
        for depth in depths:
            before, after, hits, used = [], [], 0, set()
            for k in range(seeds):
                seed = 1000 + 97 * k
                out = root / f'b{speed:.0f}_{depth}_{seed}'
                with contextlib.redirect_stdout(io.StringIO()), \
                        contextlib.redirect_stderr(io.StringIO()):
                    rc = make_bag([str(out), '--crack-tooth', str(TOOTH), '--crack-depth',
                                   str(depth), '--revolutions', str(recorded), '--seed', str(seed),
                                   '--speed-rpm', str(speed)])
                if rc != 0:
                    raise SystemExit('make_bag failed')
                pipe = MonitorPipeline(rig, settings)
                for _, batch in open_recording(out).batches():
                    pipe.feed(batch)
                pipe.finish()
                op = pipe.operating_point()
                nominal_op = nominal_operating_point(rig)
                # deliberately the wrong curves ("before"): the rig file's speed, the TSA's
                # 10 revolutions
                pipe.set_curves(nominal, op.with_average())
                pipe.settings = MonitorSettings(revolutions=revolutions, detect_revolutions=0)
                a_before = pipe.evaluate()
                pipe.settings = settings
                pipe.set_curves(curves_at(op), op)
                a_after = pipe.evaluate()
                before.append(a_before.estimate.depth_ratio - depth)
                after.append(a_after.estimate.depth_ratio - depth)
                hits += int(a_after.estimate.tooth_id == TOOTH)
                used.add(a_after.depth_average.revolutions)
            all_before += before
            all_after += after

            def stats(e: list) -> str:
                n_none = sum(1 for x in e if not math.isfinite(x))
                e = [x for x in e if math.isfinite(x)]
                if not e:  # every estimate below the curves' resolution (depth NaN)
                    return f'{"no depth":>11} {"":6} {"":6}' + f' ({n_none} none)'
                sd = statistics.stdev(e) if len(e) > 1 else math.nan
                none = f' ({n_none} none)' if n_none else ''
                return f'{np.mean(e):+11.3f} {sd:6.3f} {np.max(np.abs(e)):6.3f}{none}'

            print(f'   {speed:5.0f} {depth:4.1f}  {stats(before)}   {stats(after)[1:]}  '
                  f'{hits}/{seeds}  depth over {sorted(used)} rev ({nominal_op.label()})')
    ab = np.abs([x for x in all_after if math.isfinite(x)])
    bb = np.abs([x for x in all_before if math.isfinite(x)])
    print(f'   all cells: mean |error| before {bb.mean():.3f} (max {bb.max():.3f}), '
          f'after {ab.mean():.3f} (max {ab.max():.3f}); '
          f'{int((ab <= 0.05).sum())}/{ab.size} within 0.05 after')


def main() -> None:
    """Run the sections."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=6, help='seeds per cell of the error table')
    ap.add_argument('--binning', action='store_true', help='also measure the binning cost')
    ap.add_argument('--revolutions', type=int, default=10,
                    help='revolutions averaged for the error table (TSA and curves)')
    ap.add_argument('--speeds', type=float, nargs='+', default=list(SPEEDS))
    ap.add_argument('--depths', type=float, nargs='+', default=list(DEPTHS))
    ap.add_argument('--no-build-time', action='store_true', help='skip section 1')
    ap.add_argument('--recording-revolutions', type=int, default=20,
                    help='revolutions of each make_bag recording')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix='bench_op_') as tmp:
        root = Path(tmp)
        if not args.no_build_time:
            build_time(root / 'cache_build')
        if args.binning:
            binning_cost()
        depth_errors(root, root / 'cache', args.seeds, args.revolutions, tuple(args.speeds),
                     tuple(args.depths), args.recording_revolutions)


if __name__ == '__main__':
    main()

"""Coverage of the 90 % depth interval, bias and spread of the depth (issue 9, item 4).

Recordings: gear_sim's ``make_bag`` (default noisy chain, 20 revolutions, tooth 15, default
rig), seeds 1..12 at each depth; diagnosed by ``MonitorPipeline`` over the last 10
revolutions with the default curves (built once into a temporary cache, timed). Printed per
depth: the depth estimates, their mean error (bias) and seed-to-seed std, how many 90 %
intervals contain the truth, the mean interval width and how many came back below the
resolution. Also: the time to build the curves with the default seeds, and with 3 seeds
(the old default) for comparison.

Run with ``make bench`` or ``source scripts/env.sh && python bench/bench_depth_interval.py
[--first-seed K] [DEPTH ...]`` (default depths 0.1 0.3 0.6 0.8 1.0; seeds K..K+11, default
1: the tests' seeds; 13 and above are seeds no test uses).
"""
import argparse
import math
from pathlib import Path
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(p.parent) for p in sorted((REPO / 'src').glob('*/setup.py'))]

from gear_io.sources import open_recording  # noqa: E402
from gear_rig.rig import load_rig  # noqa: E402
from gear_sim.make_bag import main as make_bag  # noqa: E402
from gear_te_monitor.curves import DEFAULT_SEEDS, build_curves  # noqa: E402
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings  # noqa: E402

N_SEEDS = 12


def main() -> None:
    """Print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--first-seed', type=int, default=1, help='first make_bag seed (12 used)')
    ap.add_argument('depths', type=float, nargs='*', default=[0.1, 0.3, 0.6, 0.8, 1.0])
    args = ap.parse_args()
    depths = args.depths
    seeds = range(args.first_seed, args.first_seed + N_SEEDS)
    rig = load_rig()
    settings = MonitorSettings()
    order = settings.max_order(rig.pinion.teeth)
    t0 = time.perf_counter()
    curves = build_curves(rig, order, n_avg=settings.revolutions)
    t_default = time.perf_counter() - t0
    t0 = time.perf_counter()
    build_curves(rig, order, n_avg=settings.revolutions, seeds=DEFAULT_SEEDS[:3])
    t_three = time.perf_counter() - t0
    print(f'curves build: {t_default:.2f} s with {len(DEFAULT_SEEDS)} seeds '
          f'(default), {t_three:.2f} s with 3')
    with tempfile.TemporaryDirectory() as tmp:
        for depth in depths:
            rows = []
            for seed in seeds:
                out = Path(tmp) / f'q{depth}_s{seed}'
                assert make_bag([str(out), '--crack-tooth', '15', '--crack-depth', str(depth),
                                 '--revolutions', '20', '--seed', str(seed)]) == 0
                pipe = MonitorPipeline(rig, settings, curves)
                for _, batch in open_recording(out).batches():
                    pipe.feed(batch)
                a = pipe.evaluate()
                e = a.estimate
                rows.append((e.depth_ratio, e.depth_low, e.depth_high, a.message))
                print(f'  q={depth:.2f} seed {seed:2d}: {a.message}')
            est = [r[0] for r in rows if math.isfinite(r[0])]
            below = sum(1 for r in rows if not math.isfinite(r[0]) and math.isfinite(r[2]))
            cover = sum(1 for r in rows if math.isfinite(r[1]) and math.isfinite(r[2])
                        and r[1] <= depth <= r[2])
            widths = [r[2] - r[1] for r in rows if math.isfinite(r[0])]
            bias = sum(est) / len(est) - depth if est else math.nan
            std = (sum((x - sum(est) / len(est)) ** 2 for x in est) / (len(est) - 1)) ** 0.5 \
                if len(est) > 1 else math.nan
            print(f'q={depth:.2f}: {len(est)} estimates, bias {bias:+.4f}, std {std:.4f}, '
                  f'mean width {sum(widths) / max(len(widths), 1):.4f}; truth inside the '
                  f'interval {cover}/{len(rows)}; below resolution {below}/{len(rows)}')


if __name__ == '__main__':
    main()

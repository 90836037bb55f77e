"""Detection behind encoder graduation errors with and without a healthy baseline (issue 10 item 3).

A rig with ``encoder.graduation_error`` on both encoders (the same encoders in every run:
the pattern is the encoders', ``CounterSettings.graduation_seed``), a healthy baseline from
``calibration.healthy_baseline`` of a 119-revolution recording, written as a calibrated rig
file (the baseline only; no fit), then ``MonitorPipeline`` with ``detect_revolutions`` 118
(two hunting periods) over 119-revolution streams: cracks of depth q on tooth 1 + seed % 44
and healthy runs, with and without the baseline. Printed: crack / pattern / healthy counts,
how many cracks were on the exact tooth, and with the baseline the depth of the corrected TSA
(``gear_te_monitor.depth_average``: model(0) + (x_long - baseline) against the model's own
curves for the same averaging): bias, seed-to-seed sd and worst error, and how many cracks
got a number within 0.07 of the truth (issue 10's bound).

Run: ``source scripts/env.sh && python bench/bench_graduation.py [--graduation 5e-6]
[--depth 0.4] [--seeds 10] [--healthy 20]``.
"""
import argparse
import math
from pathlib import Path
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(p.parent) for p in sorted((REPO / 'src').glob('*/setup.py'))]
sys.path.insert(0, str(REPO / 'src' / 'gear_te_monitor' / 'test'))

import numpy as np  # noqa: E402
from test_detection import calibrated_rig  # noqa: E402

from gear_msgs_py.estimate import CRACK  # noqa: E402
from gear_rig.rig import load_rig  # noqa: E402
from gear_sim.encoder import EncoderStream  # noqa: E402
from gear_sim.stiffness import CrackSpec  # noqa: E402
from gear_te_monitor.calibration import healthy_baseline  # noqa: E402
from gear_te_monitor.cli import curves_for  # noqa: E402
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--graduation', type=float, default=5e-6)
    p.add_argument('--depth', type=float, default=0.4)
    p.add_argument('--seeds', type=int, default=10)
    p.add_argument('--healthy', type=int, default=20)
    args = p.parse_args()
    base = load_rig().with_values({'encoder.graduation_error': args.graduation})
    baseline = healthy_baseline(list(EncoderStream(base, None, batch_size=1800,
                                                   revolutions=119, seed=1)), base, 10)
    cal = calibrated_rig(base, baseline, Path(tempfile.mkdtemp()) / 'cal.yaml')
    settings = MonitorSettings(detect_revolutions=118)
    cache = str(Path(tempfile.mkdtemp()) / 'cache')
    order = settings.max_order(base.pinion.teeth)
    print(f'graduation {args.graduation:g} rad rms on both encoders, 118-revolution detection')
    for name, rig in (('no baseline', base), ('baseline', cal)):
        for q, n in ((0.0, args.healthy), (args.depth, args.seeds)):
            t0 = time.perf_counter()
            crack = pattern = exact = 0
            errors, none = [], 0
            for seed in range(n):
                tooth = 1 + seed % 44
                pipe = MonitorPipeline(rig, settings)
                for b in EncoderStream(rig, CrackSpec(tooth, q) if q else None,
                                       batch_size=1800, revolutions=119, seed=500 + seed):
                    pipe.feed(b)
                pipe.finish()
                op = pipe.operating_point()
                pipe.set_curves(curves_for(rig, order, settings.revolutions, cache, False,
                                           op=op)[0], op)
                a = pipe.evaluate()
                crack += a.estimate.state == CRACK
                exact += a.estimate.state == CRACK and a.estimate.tooth_id == tooth
                pattern += bool(a.detection and a.detection.pattern)
                if q and a.estimate.state == CRACK:
                    d = a.estimate.depth_ratio
                    if d == d:
                        errors.append(d - q)
                    else:
                        none += 1
            depth = ''
            if errors:
                e = np.array(errors)
                depth = (f'; depth ({a.depth_average.method}, curves of '
                         f'{a.depth_average.curves_revolutions} rev) bias {e.mean():+.3f} '
                         f'sd {e.std(ddof=1) if e.size > 1 else math.nan:.3f} max '
                         f'{np.abs(e).max():.3f}, {int((np.abs(e) <= 0.07).sum())} within '
                         f'0.07, {none} without a number')
            elif q and crack:
                depth = f'; depth: {none} without a number'
            print(f'{name:>12} q {q:.2f}: crack {crack}/{n} (tooth exact {exact}), '
                  f'pattern {pattern}, healthy {n - crack - pattern}{depth}  '
                  f'{time.perf_counter() - t0:.0f} s', flush=True)


if __name__ == '__main__':
    main()

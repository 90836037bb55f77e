"""Depth on cases the curves and the tests were not tuned on: other teeth, off-grid depths.

The curves are simulated with the crack on tooth 15 at the grid depths 0, 0.05, ..., 1, and
the tests and the other depth benches use tooth 15 at grid depths. Here: ``make_bag``
recordings (default rig and noisy chain, 20 revolutions, diagnosed by ``MonitorPipeline``
over the last 10 with the default curves) in three groups, with seeds no test or bench uses:

- tooth 15 at off-grid depths 0.47, 0.57, 0.67, 0.73 (seeds 51-53);
- teeth 2, 7, 30, 44 at depths 0.45, 0.6, 0.75 (seed 61);
- teeth 2, 7, 30, 44 at off-grid depths 0.47, 0.57, 0.73 (seed 71).

Printed per group: bias and seed-to-seed sd of the depth error, the worst |error|, how many
90 % intervals hold the truth, and how often the tooth was right. ``--tooth-curves`` also
inverts the other teeth's recordings on curves simulated at the recording's own tooth (is a
tooth-specific curve what the error needs? It is not: the errors move by at most 0.016).

Run: ``source scripts/env.sh && python bench/bench_depth_generalisation.py [--tooth-curves]``
(about 40 s).
"""
import argparse
import contextlib
import io
import math
from pathlib import Path
import sys
import tempfile

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(p.parent) for p in sorted((REPO / 'src').glob('*/setup.py'))]

from gear_io.sources import open_recording  # noqa: E402
from gear_rig.rig import load_rig  # noqa: E402
from gear_sim.make_bag import main as make_bag  # noqa: E402
from gear_te_monitor.curves import build_curves  # noqa: E402
from gear_te_monitor.estimator import estimate_depth  # noqa: E402
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings  # noqa: E402

OTHER_TEETH = (2, 7, 30, 44)
GROUPS = {
    'tooth 15, off-grid depths': [(15, q, s) for q in (0.47, 0.57, 0.67, 0.73)
                                  for s in (51, 52, 53)],
    'teeth 2/7/30/44, grid depths': [(t, q, 61) for t in OTHER_TEETH for q in (0.45, 0.6, 0.75)],
    'teeth 2/7/30/44, off-grid': [(t, q, 71) for t in OTHER_TEETH for q in (0.47, 0.57, 0.73)],
}


def main() -> None:
    """Print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--tooth-curves', action='store_true',
                    help="also invert on curves simulated at the recording's own tooth")
    args = ap.parse_args()
    rig, settings = load_rig(), MonitorSettings()
    order = settings.max_order(rig.pinion.teeth)
    curves = build_curves(rig, order, n_avg=settings.revolutions)
    own = {t: build_curves(rig, order, n_avg=settings.revolutions, tooth=t)
           for t in OTHER_TEETH} if args.tooth_curves else {}
    everything = []
    with tempfile.TemporaryDirectory(prefix='bench_gen_') as tmp:
        for name, cases in GROUPS.items():
            errors, inside, teeth, moved = [], 0, 0, []
            for tooth, q, seed in cases:
                out = Path(tmp) / f't{tooth}_q{q}_s{seed}'
                with contextlib.redirect_stdout(io.StringIO()), \
                        contextlib.redirect_stderr(io.StringIO()):
                    rc = make_bag([str(out), '--crack-tooth', str(tooth), '--crack-depth',
                                   str(q), '--revolutions', '20', '--seed', str(seed)])
                if rc != 0:
                    raise SystemExit('make_bag failed')
                pipe = MonitorPipeline(rig, settings, curves)
                for _, batch in open_recording(out).batches():
                    pipe.feed(batch)
                e = pipe.evaluate().estimate
                errors.append(e.depth_ratio - q)
                inside += int(e.depth_low <= q <= e.depth_high)
                teeth += int(e.tooth_id == tooth)
                if tooth in own:
                    d = estimate_depth(own[tooth], pipe.evaluate().indicators)
                    moved.append(d.depth_ratio - e.depth_ratio)
            err = np.array(errors)
            everything += errors
            ok = err[np.isfinite(err)]
            print(f'{name:<30} n {err.size:2d}: bias {ok.mean():+.4f} sd {ok.std(ddof=1):.4f} '
                  f'max |error| {np.abs(ok).max():.3f}; interval holds the truth {inside}/'
                  f'{err.size}; tooth {teeth}/{err.size}'
                  + ('' if ok.size == err.size else f'; {err.size - ok.size} without a number'))
            if moved:
                print(f'{"":30} curves at the own tooth move the depth by at most '
                      f'{np.nanmax(np.abs(moved)):.3f} (mean {np.nanmean(moved):+.4f})')
    allv = np.array([x for x in everything if math.isfinite(x)])
    print(f'{"all":<30} n {allv.size:2d}: bias {allv.mean():+.4f} sd {allv.std(ddof=1):.4f}')


if __name__ == '__main__':
    main()

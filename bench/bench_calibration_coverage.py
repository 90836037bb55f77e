"""Are the calibration's stated uncertainties honest? Coverage over healthy seeds (issue 9).

For each rig perturbed from Table 1 the fit (``calibration.fit_rig``, as ``calibrate`` runs
it) is repeated on healthy 20-revolution recordings of several seeds. Per fitted parameter:
the mean fitted value over the truth, the seed-to-seed spread of the fitted value (sd), the
mean stated one-sigma uncertainty (sigma), their ratio, the rms of z = (value - truth) /
sigma and the share of seeds with |z| <= 1 (68 % if the uncertainty is honest) and
|z| <= 1.645 (90 %). sd / sigma well above 1 means the stated noise is too small; rms z
above sd / sigma means a bias (the value sits off the truth by more than it scatters).

Run: ``source scripts/env.sh && nice -n 10 python bench/bench_calibration_coverage.py
[--seeds N] [--first-seed S] [--rigs NAME ...] [--noise-draws K] [--profile-steps P]``
(about 10-40 s per fit on this machine, depending on its load).
"""
import argparse
import math
import time

import numpy as np

from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_te_monitor.calibration import fit_rig, healthy_baseline

PERTURBED = {
    'gear inertia -20 %': {'gear.inertia': 5.808e-3 * 0.8},
    'pinion mass -20 %': {'pinion.mass': 0.677 * 0.8},
    'bearing damping x2': {'model.bearing_damping_ratio': 2.0},
}


def _true_value(rig: object, key: str) -> float:
    obj = rig
    for part in key.split('.'):
        name = part[:-4] if part.endswith('_deg') else part
        obj = getattr(obj, name if hasattr(obj, name) else part)
    value = float(obj)
    return math.degrees(value) if key.endswith('_deg') else value


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=6)
    ap.add_argument('--rigs', nargs='+', default=list(PERTURBED))
    ap.add_argument('--first-seed', type=int, default=200)
    ap.add_argument('--noise-draws', type=int, default=None,
                    help='fit_rig noise_draws (0: the Gauss-Newton covariance alone)')
    ap.add_argument('--profile-steps', type=int, default=None,
                    help='fit_rig profile_steps (0: no profile along the weak direction; '
                         'default: fit_rig\'s)')
    args = ap.parse_args()
    base = load_rig()
    for name in args.rigs:
        true_rig = base.with_values(PERTURBED[name])
        rows: dict[str, list[tuple[float, float]]] = {}
        t0 = time.perf_counter()
        for k in range(args.seeds):
            seed = args.first_seed + k
            stream = EncoderStream(true_rig, None, batch_size=1800, revolutions=20, seed=seed)
            extra = {} if args.profile_steps is None else {'profile_steps': args.profile_steps}
            res = fit_rig(healthy_baseline(list(stream), base, 10), base,
                          noise_draws=args.noise_draws, **extra)
            for key, value in res.values.items():
                rows.setdefault(key, []).append((value, res.uncertainties[key]))
        print(f'{name}: {args.seeds} healthy seeds, {time.perf_counter() - t0:.0f} s')
        print(f'   {"parameter":<30} {"value/true":>10} {"sd":>10} {"sigma":>10} '
              f'{"sd/sigma":>8} {"rms z":>6} {"|z|<=1":>7} {"|z|<=1.645":>10}')
        for key, vs in rows.items():
            truth = _true_value(true_rig, key)
            v = np.array([a for a, _ in vs])
            s = np.array([b for _, b in vs])
            err = (v - truth + 180.0) % 360.0 - 180.0 if key.endswith('_deg') else v - truth
            z = err / np.where(s > 0, s, np.nan)
            ratio = (v.mean() / truth) if truth and not key.endswith('_deg') else math.nan
            sd = float(v.std(ddof=1)) if v.size > 1 else math.nan
            print(f'   {key:<30} {ratio:10.3f} {sd:10.3g} {s.mean():10.3g} '
                  f'{sd / s.mean():8.2f} {math.sqrt(np.nanmean(z ** 2)):6.2f} '
                  f'{np.mean(np.abs(z) <= 1):7.2f} {np.mean(np.abs(z) <= 1.645):10.2f}')


if __name__ == '__main__':
    main()

"""Where the calibration's heavy tail comes from: non-linearity, a local minimum, or the data.

Over 12 healthy seeds the stated sigma matches the fitted values' scatter on average
(``bench_calibration_coverage.py``), but single seeds land 2.5-3.6 sigma off along the fit's
weakest direction. For each seed this bench runs the fit as ``calibrate`` does
(``calibration.fit_rig``, plus the profile along the weak direction), keeps the final
least-squares problem (residual function, optimum, Jacobian) and prints, in the fit's
coordinates u (log of the positive unknowns, e(t)'s phase in rad):

* ``z_weak``: the error u_fit - u_true along the weakest direction of the stated covariance
  (its largest eigenvector, Gauss-Newton), in its sigma;
* ``lin``: the same error predicted by one Gauss-Newton step from the truth with the
  optimum's Jacobian, -(J^T J)^+ J^T r(u_true), over the actual one. 1 means the fit is
  linear there: the error is the data's (the noise the recording holds, mapped linearly),
  not the fit's curvature; far from 1 means non-linearity;
* ``t90-`` / ``t90+``: where the profile likelihood along the weak direction
  (``calibration.weak_profile``, the other coordinates refitted) reaches the 90 % level
  Delta chi^2 = 2.71, in Gauss-Newton sigmas (1.645 for a Gaussian likelihood), and
  ``wid``: the largest widening of a stated sigma it gave;
* ``dchi(true)``: the sum of squares at the true values (prior rows included) over that at
  the optimum, in units of the residual variance: positive, unless the optimiser stopped
  short of a better minimum nearer the truth (a local minimum / stopping early).

Run: ``source scripts/env.sh && nice -n 10 python bench/bench_calibration_tail.py
[--seeds N] [--first-seed S] [--rig NAME]`` (about 20-40 s per seed).
"""
import argparse
import math
import time

import numpy as np
import scipy.optimize

from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_te_monitor import calibration
from gear_te_monitor.calibration import PROFILE_STEPS
from gear_te_monitor.calibration_model import FIT_PARAMETERS, base_values

PERTURBED = {
    'gear inertia -20 %': {'gear.inertia': 5.808e-3 * 0.8},
    'pinion mass -20 %': {'pinion.mass': 0.677 * 0.8},
    'bearing damping x2': {'model.bearing_damping_ratio': 2.0},
}


def fit_coordinates(values: dict[str, float], base: dict[str, float]) -> np.ndarray:
    """U of fitted values (the fit's own coordinates, calibration._fit_one)."""
    return np.array([math.log(values[fp.key] / base[fp.key]) if fp.log and not fp.absolute
                     else math.log(values[fp.key]) if fp.log else values[fp.key]
                     for fp in FIT_PARAMETERS])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=12)
    ap.add_argument('--first-seed', type=int, default=209)
    ap.add_argument('--rig', default='gear inertia -20 %', choices=list(PERTURBED))
    args = ap.parse_args()
    base_rig = load_rig()
    true_rig = base_rig.with_values(PERTURBED[args.rig])
    calls: list[tuple] = []
    original = scipy.optimize.least_squares

    def recording(fun, x0, **kw):
        sol = original(fun, x0, **kw)
        calls.append((fun, sol))
        return sol

    scipy.optimize.least_squares = recording
    names = [fp.key.split('.')[-1].replace('_ratio', '').replace('_deg', '')
             for fp in FIT_PARAMETERS]
    print(f'{args.rig}: seeds {args.first_seed}..{args.first_seed + args.seeds - 1}')
    print(f'{"seed":>5} {"z_weak":>7} {"lin":>6} {"t90-":>6} {"t90+":>6} {"wid":>5} '
          f'{"dchi(true)":>10}  weak direction (unit, u) | z per parameter')
    for k in range(args.seeds):
        seed = args.first_seed + k
        t0 = time.perf_counter()
        calls.clear()
        stream = EncoderStream(true_rig, None, batch_size=1800, revolutions=20, seed=seed)
        baseline = calibration.healthy_baseline(list(stream), base_rig, 10)
        res = calibration.fit_rig(baseline, base_rig, profile_steps=PROFILE_STEPS)
        # The final fit (after the defect correction); the profile's fits come after it.
        fun, sol = [c for c in calls if c[1].x.size == len(FIT_PARAMETERS)][-1]
        at_speed = base_rig.with_values(
            {'operation.pinion_speed_rpm': baseline.pinion_speed_rpm})
        base = base_values(at_speed)
        truth = base_values(true_rig.with_values(
            {'operation.pinion_speed_rpm': baseline.pinion_speed_rpm}))
        u_fit, u_true = sol.x, fit_coordinates(truth, base)
        jac = sol.jac
        n_par = jac.shape[1]
        r_fit = sol.fun
        m = r_fit.size - n_par
        s2 = float(r_fit[:m] @ r_fit[:m]) / max(m - n_par, 1)
        hess_inv = np.linalg.pinv(jac.T @ jac, rcond=1e-12)
        cov = s2 * hess_inv
        # The stated sigma (the larger of Gauss-Newton and simulated noise) per coordinate.
        sig = np.array([res.uncertainties[fp.key] / res.values[fp.key] if fp.log
                        else math.radians(res.uncertainties[fp.key])
                        for fp in FIT_PARAMETERS])
        scale = np.sqrt(np.maximum(np.diag(cov), 1e-300))
        cov_stated = cov / np.outer(scale, scale) * np.outer(sig, sig)
        lam, vec = np.linalg.eigh(cov_stated)
        v, s_weak = vec[:, -1], math.sqrt(lam[-1])
        err = u_fit - u_true
        err[3] = (err[3] + math.pi) % (2 * math.pi) - math.pi
        z_weak = float(v @ err) / s_weak
        r_true = fun(u_true)
        du_lin = -hess_inv @ (jac.T @ r_true)
        lin = float(v @ du_lin) / float(v @ err) if abs(v @ err) > 0 else math.nan
        t90 = [math.nan, math.nan]
        prof = res.profile
        if prof is not None:
            for side, pts in enumerate(([(t, c) for t, c in zip(prof.t, prof.chi2) if t < 0],
                                        [(t, c) for t, c in zip(prof.t, prof.chi2) if t > 0])):
                if pts:
                    t_last, c_last = pts[-1]
                    t90[side] = abs(t_last) * 1.645 / math.sqrt(max(c_last, 1e-12))
        wid = float(np.max(prof.widening)) if prof is not None else math.nan
        d_true = (float(r_true @ r_true) - float(r_fit @ r_fit)) / s2
        z = err / sig
        print(f'{seed:5d} {z_weak:7.2f} {lin:6.2f} {t90[0]:6.2f} {t90[1]:6.2f} {wid:5.2f} '
              f'{d_true:10.2f}  '
              + ' '.join(f'{n}:{vi:+.2f}' for n, vi in zip(names, v)) + ' | '
              + ' '.join(f'{zi:+.1f}' for zi in z) + f'  ({time.perf_counter() - t0:.0f} s)',
              flush=True)


if __name__ == '__main__':
    main()

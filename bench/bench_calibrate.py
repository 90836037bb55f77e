"""Depth error before and after calibration on five perturbed rigs; calibrate wall time.

Issue 9 targets: |depth error| <= 0.07 after calibration at q = 0.4 and 0.8; ``calibrate``
on a 20-revolution healthy recording in <= 60 s on this machine.

For each rig perturbed from Table 1 (bearing damping x2, pinion mass -20 %, load -30 %, mesh
error x2, gear inertia -20 %): a healthy 20-revolution recording (seed 11) is calibrated
with the ``calibrate`` CLI against the nominal rig file (timed, wall clock, one process),
then cracked recordings of that rig (tooth 15, q = 0.4 and 0.8, test seeds 31..30+SEEDS,
never the calibration seed) are diagnosed through the monitor's chain with the nominal rig
file (its curves) and with the calibrated one (its baseline-carrying curves). Printed: mean
error (bias) and seed-to-seed standard deviation of the combined depth, before and after.

Run: ``source scripts/env.sh && python bench/bench_calibrate.py [--seeds N] [--extra]
[--rigs NAME ...]`` (needs
``make build``; curves are cached in a temporary directory, so the nominal curves are built
once per run).
"""
import argparse
import json
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from gear_io.bag_writer import write_bag
from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.stiffness import CrackSpec
from gear_te_monitor.curves import CurvesSpec
from gear_te_monitor.diagnose import replay
from gear_te_monitor.pipeline import MonitorSettings

PERTURBED = {
    'bearing damping x2': {'model.bearing_damping_ratio': 2.0},
    'pinion mass -20 %': {'pinion.mass': 0.677 * 0.8},
    'load -30 %': {'operation.power': 2700.0 * 0.7},
    'mesh error x2': {'model.mesh_error_amplitude': 2.0e-5},
    'gear inertia -20 %': {'gear.inertia': 5.808e-3 * 0.8},
}
EXTRA = {
    '`paper` coupling': {'model.coupling': 'paper'},
    '`physical` preset': {'model.preset': 'physical'},
}
DEPTHS = (0.4, 0.8)
CAL_SEED = 11
TARGET_S = 60.0


def _stream(rig, depth, seed, revolutions=20):
    crack = CrackSpec(15, depth) if depth > 0 else None
    return EncoderStream(rig, crack, batch_size=1800, revolutions=revolutions, seed=seed)


def _true_value(rig: object, key: str) -> float:
    """The rig's value of a dotted key (``pinion.mass`` -> rig.pinion.mass)."""
    obj = rig
    for part in key.split('.'):
        obj = getattr(obj, part)
    return float(obj)


def main() -> None:
    """Print the before/after table and the calibrate wall times."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=4, help='test seeds per depth (default 4)')
    ap.add_argument('--extra', action='store_true',
                    help='also the `paper` coupling and the `physical` preset')
    ap.add_argument('--rigs', nargs='+', metavar='NAME',
                    help='only these rigs (names as printed, e.g. "pinion mass -20 %%")')
    args = ap.parse_args()
    base = load_rig()
    settings = MonitorSettings()
    order = settings.max_order(base.pinion.teeth)
    work = Path(tempfile.mkdtemp(prefix='bench_calibrate_'))
    try:
        cache = work / 'cache'
        nominal = CurvesSpec(base, order, cache).get().curves
        rows, times = [], []
        rigs = dict(PERTURBED, **(EXTRA if args.extra else {}))
        if args.rigs:
            rigs = {name: rigs[name] for name in args.rigs}
        for name, values in rigs.items():
            true = base.with_values(values)
            d = work / name.replace(' ', '_').replace('%', 'pc').replace('`', '')
            d.mkdir()
            healthy = d / 'healthy'
            write_bag(healthy, _stream(true, 0.0, CAL_SEED))
            out, report = d / 'cal.yaml', d / 'report.json'
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, '-m', 'gear_te_monitor.calibrate_cli', healthy,
                                  '--out', out, '--json', report], capture_output=True,
                                 text=True)
            wall = time.perf_counter() - t0
            if res.returncode != 0:
                print(f'{name}: calibrate failed: {res.stderr.strip()}')
                continue
            times.append(wall)
            rep = json.loads(report.read_text())
            cal = load_rig(out)
            t1 = time.perf_counter()
            curves = CurvesSpec(cal, order, cache).get().curves
            t_curves = time.perf_counter() - t1
            for q in DEPTHS:
                before, after = [], []
                for seed in range(31, 31 + args.seeds):
                    batches = list(_stream(true, q, seed))
                    before.append(replay(batches, base, settings, nominal,
                                         progress=False).analysis.estimate.depth_ratio - q)
                    after.append(replay(batches, cal, settings, curves,
                                        progress=False).analysis.estimate.depth_ratio - q)
                rows.append((name, q, np.array(before), np.array(after), rep, wall, t_curves))
        print(f'{"rig":<20} {"q":>4} {"before bias/sd":>15} {"after bias/sd":>14} '
              f'{"max|after|":>10} {"status":>6} {"residual":>8} {"floor":>6} {"model":>13} '
              f'{"calib s":>7} {"curves s":>8}')
        for name, q, b, a, rep, wall, tc in rows:
            print(f'{name:<20} {q:>4.1f} {np.nanmean(b):>+7.3f}/{np.nanstd(b):.3f} '
                  f'{np.nanmean(a):>+7.3f}/{np.nanstd(a):.3f} {np.nanmax(np.abs(a)):>10.3f} '
                  f'{rep["status"]:>6} {rep["residual"]:>8.4f} {rep["noise_floor"]:>6.4f} '
                  f'{rep["te_mode"] + "/" + rep["coupling"]:>13} {wall:>7.1f} {tc:>8.1f}')
        print('fitted / true value of the mass, inertia and load (1 sigma of the fit):')
        for name, q, _, _, rep, _, _ in rows:
            if q != DEPTHS[0]:
                continue
            true = base.with_values(rigs[name])
            parts = []
            for key in ('pinion.mass', 'gear.inertia', 'operation.power'):
                par = rep.get('parameters', {}).get(key)
                if par:
                    ref = _true_value(true, key)
                    parts.append(f'{key} {par["value"] / ref:.3f} '
                                 f'(+-{par["uncertainty"] / ref:.3f})')
            print(f'   {name:<20} ' + ', '.join(parts))
        if times:
            print(f'calibrate wall time, 20-revolution healthy recording: '
                  f'mean {np.mean(times):.1f} s, max {np.max(times):.1f} s (target {TARGET_S:g} s)')
        print(f'({args.seeds} test seeds per depth; errors are depth estimate - truth)')
    finally:  # the recordings, calibrated rigs and curves are the bench's own
        shutil.rmtree(work, ignore_errors=True)


if __name__ == '__main__':
    main()

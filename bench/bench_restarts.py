"""Recovery after the issue-11 faults, over teeth, depths and seeds (ROS-free sweep).

For each case a cracked pinion at 1000 rpm (gear_sim.encoder.EncoderStream, default 80 MHz
counter chain) is diagnosed by MonitorPipeline after every revolution (as the live monitor:
``evaluate(final=False)``) with the default curves, and one fault is injected:

* ``misalign``: gear intervals x 1.03 for 3 s with true stamps (issue 11 item 1),
* ``speed``: 1000 -> 1500 rpm for 1.5 s and back (item 4),
* ``tick`` / ``hz1``: 0.3 s of absurd frames (1-tick counts, a 1 Hz clock; item 5).

It prints, per fault: confident wrong answers (a CRACK naming another tooth) over all
diagnoses, the recovery time after the clean data resume (first diagnosis with the right
tooth and a depth within 0.05) in pinion revolutions, and the bias and spread of the depth
over the diagnoses after recovery (the truth from the case), mean over the cases.

Usage: ``bench/bench_restarts.py [--cases N]`` (N cases per fault, default 6).
"""
import argparse
import math
import sys

import numpy as np

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.estimate import CRACK
from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.tooth_stiffness import CrackSpec
from gear_te_monitor.curves import default_cache_dir, load_or_build_curves
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

CLOCK_HZ = 80e6
REV_S = 0.06
DEPTH_TOL = 0.05


def batch_with(b: EncoderBatch, intervals: np.ndarray, stamp: float | None = None
               ) -> EncoderBatch:
    return EncoderBatch(b.encoder_id, b.pulses_per_rev, b.first_pulse_index,
                        b.stamp_s if stamp is None else stamp, intervals)


FAULTS = {
    'misalign': ((2.0, 5.0), lambda b: batch_with(b, np.asarray(b.intervals) * 1.03)
                 if b.encoder_id == 'gear' else b),
    'tick': ((2.0, 2.3), lambda b: batch_with(b, np.full(len(b.intervals), 1 / CLOCK_HZ))),
    'hz1': ((2.0, 2.3), lambda b: batch_with(b, np.round(np.asarray(b.intervals) * CLOCK_HZ),
                                             b.stamp_s * CLOCK_HZ)),
    'speed': ((2.0, 3.5), None),
}


def run_case(rig, curves, fault: str, tooth: int, depth: float, seed: int) -> dict:
    (t0, t1), change = FAULTS[fault]
    stream = EncoderStream(rig, CrackSpec(tooth, depth), batch_size=1800, seed=seed)
    pipe = MonitorPipeline(rig, MonitorSettings(), curves)
    diags, stepped = [], set()
    for b in stream:
        t = b.stamp_s
        if fault == 'speed':
            for at, rpm in ((t0, 1500.0), (t1, 1000.0)):
                if t >= at and at not in stepped:
                    stepped.add(at)
                    stream.set_operating_point(speed_rpm=rpm)
        elif t0 <= t < t1:
            b = change(b)
        pipe.feed(b)
        if pipe.update_due:
            diags.append((t, pipe.evaluate(t, final=False).estimate))
        if t > t1 + 3.0:
            break
    wrong = sum(e.state == CRACK and e.tooth_id != tooth for _, e in diags)
    t_ok = next((t for t, e in diags if t >= t1 and e.state == CRACK and e.tooth_id == tooth
                 and abs(e.depth_ratio - depth) <= DEPTH_TOL), math.inf)
    after = np.array([e.depth_ratio - depth for t, e in diags if t >= t_ok
                      and e.state == CRACK and math.isfinite(e.depth_ratio)])
    return {'wrong': wrong, 'n': len(diags), 'recovery_revs': (t_ok - t1) / REV_S,
            'bias': float(after.mean()) if after.size else math.nan,
            'sd': float(after.std()) if after.size else math.nan}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--cases', type=int, default=6)
    args = ap.parse_args()
    rig = load_rig()
    settings = MonitorSettings()
    curves = load_or_build_curves(rig, settings.max_order(rig.pinion.teeth),
                                  default_cache_dir(), n_avg=settings.revolutions)
    rng = np.random.default_rng(2026)
    cases = [(int(rng.integers(1, 45)), float(rng.choice([0.5, 0.6, 0.7, 0.8, 0.9])),
              100 + i) for i in range(args.cases)]
    print(f'{args.cases} cases per fault (tooth, depth, seed): {cases}')
    for fault in FAULTS:
        res = [run_case(rig, curves, fault, *c) for c in cases]
        rec = np.array([r['recovery_revs'] for r in res])
        print(f'{fault:9s} wrong answers {sum(r["wrong"] for r in res)}/'
              f'{sum(r["n"] for r in res)} diagnoses; recovery {np.median(rec):.1f} revs '
              f'median, {rec.max():.1f} worst (target: a few revolutions beyond the 10 of '
              f'an average); depth after recovery: bias '
              f'{np.nanmean([r["bias"] for r in res]):+.3f}, sd '
              f'{np.nanmean([r["sd"] for r in res]):.3f} (mean over cases)')
    return 0


if __name__ == '__main__':
    sys.exit(main())

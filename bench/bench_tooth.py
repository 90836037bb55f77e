"""Which tooth, with certainty: the matched tooth decision over issue 10's grid.

Grid: teeth 1, 15, 44 x depths 0.4, 0.8 x 600, 1000, 1500 rpm x presets paper, physical x
aluminium (E = 68.9 GPa, the rig file) and steel (E = 206 GPa), each over several noise
seeds (default 3; the tests use other seeds). Every recording: gear_sim's encoders with the
default noisy chain (80 MHz counter, 37 ppm, 1 ns jitter), 20 revolutions, through
MonitorPipeline over the last 10 (the offline API ``make_bag`` and ``diagnose`` share).

Per case it reports, over the seeds:

* ``matched``: the scorer decides (model.md 6.1: winner >= 5 score-noise sigmas, runner-up
  <= 80 % of the winner i.e. ``tooth_confidence`` >= 0.2, 3 sigmas apart) on the cracked
  tooth, whatever the zone rule's detection said;
* ``reported``: the pipeline's diagnosis is CRACK on exactly that tooth with a decided
  margin (needs the zone rule's detection too: detection is issue 10 items 3-4);
* ``zone rule``: what the paper's coverage rule (Fig. 10) alone would have named;
* the confidence (min, median), the winner's z (score / score noise) and fit (score / the
  score of a perfect fit in this noise, model.md 6.1), minimum over the seeds.

Then the healthy gears: no tooth may be named (z of the best tooth, max over seeds).
And the pipeline's evaluate() time with the tooth decision (median, p95 per diagnosis).

Run: ``source scripts/env.sh && python bench/bench_tooth.py [--seeds N] [--quick]
[--revolutions N]``. ``--quick`` runs 1000 rpm only; ``--revolutions 40`` averages 40
revolutions (the misses at 10 are weak signatures that a longer average lifts). About 0.5 s
per recording on one core (216 x seeds).
"""
import argparse
import itertools
import statistics
import time

import numpy as np

STEEL_E = 206e9
TEETH = (1, 15, 44)
DEPTHS = (0.4, 0.8)
SPEEDS = (600.0, 1000.0, 1500.0)
PRESETS = ('paper', 'physical')
MATERIALS = ('aluminium', 'steel')
SEED_BASE = 1000
"""Bench seeds are SEED_BASE + ..., apart from the tests' seeds (< 100)."""


def rig_for(preset, material, speed):
    from gear_rig.rig import load_rig

    values = {'model.preset': preset, 'operation.pinion_speed_rpm': speed}
    if material == 'steel':
        values['material.youngs_modulus'] = STEEL_E
    return load_rig().with_values(values)


def run(rig, tooth, depth, seed, times=None, averaged=10):
    from gear_sim.encoder import EncoderStream
    from gear_sim.stiffness import CrackSpec
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

    pipe = MonitorPipeline(rig, MonitorSettings(revolutions=averaged))
    crack = CrackSpec(tooth, depth) if depth > 0 else None
    for b in EncoderStream(rig, crack, batch_size=1800, revolutions=averaged + 10, seed=seed):
        pipe.feed(b)
    pipe.tooth_template()  # simulated once per operating point, outside the timing
    t0 = time.perf_counter()
    a = pipe.evaluate()
    if times is not None:
        times.append(time.perf_counter() - t0)
    return a


def main():
    from gear_msgs_py.estimate import CRACK
    from gear_te_monitor.tooth_scores import DECIDED, decide_tooth

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=3)
    ap.add_argument('--quick', action='store_true', help='1000 rpm only')
    ap.add_argument('--revolutions', type=int, default=10,
                    help='revolutions averaged (recordings are 10 longer; default 10)')
    args = ap.parse_args()
    speeds = (1000.0,) if args.quick else SPEEDS
    times = []
    total = {'matched': 0, 'reported': 0, 'zone': 0, 'n': 0, 'detected': 0, 'wrong': 0}
    by_group = {}
    print(f'{"preset":9s}{"material":10s}{"rpm":>6s}{"tooth":>6s}{"q":>5s} | '
          f'{"matched":>8s}{"reported":>9s}{"detected":>9s}{"zone rule":>10s} | '
          f'{"conf min":>8s}{"conf med":>9s}{"z min":>7s}{"fit min":>8s}  runner-ups')
    for preset, material, speed in itertools.product(PRESETS, MATERIALS, speeds):
        rig = rig_for(preset, material, speed)
        for tooth, depth in itertools.product(TEETH, DEPTHS):
            m = r = zr = det = 0
            confs, zs, fits, runners = [], [], [], set()
            for k in range(args.seeds):
                a = run(rig, tooth, depth, SEED_BASE + 97 * k + tooth, times,
                        args.revolutions)
                s = a.tooth_scores
                ok = s.best == tooth and decide_tooth(s).status == DECIDED
                m += ok
                det += a.localiser.detected
                # what the monitor reports: CRACK on this tooth, one tooth named (not "14 or
                # 15"); a CRACK on another tooth is a wrong report
                r += (a.estimate.state == CRACK and a.estimate.tooth_id == tooth
                      and ' or ' not in a.message.split(',')[0])
                total['wrong'] += (a.estimate.state == CRACK
                                   and a.estimate.tooth_id not in (0, tooth))
                zr += a.localiser.detected and a.localiser.tooth_id == tooth
                confs.append(s.confidence if s.best == tooth else 0.0)
                zs.append(s.z)
                fits.append(s.fit)
                runners.add(s.runner_up)
            n = args.seeds
            g = by_group.setdefault((preset, material, speed), [0, 0, 0])
            g[0] += m
            g[1] += r
            g[2] += n
            for key, v in (('matched', m), ('reported', r), ('zone', zr), ('n', n),
                           ('detected', det)):
                total[key] += v
            print(f'{preset:9s}{material:10s}{speed:6.0f}{tooth:6d}{depth:5.1f} | '
                  f'{m:4d}/{n:<3d}{r:5d}/{n:<3d}{det:5d}/{n:<3d}{zr:6d}/{n:<3d} | '
                  f'{min(confs):8.2f}{statistics.median(confs):9.2f}{min(zs):7.1f}'
                  f'{np.nanmin(fits):8.2f}  '
                  f'{sorted(runners)}', flush=True)
    n = total['n']
    print(f'\nall {n} recordings: matched tooth with a usable margin '
          f'{total["matched"]}/{n} = {100 * total["matched"] / n:.1f} % (target >= 95 %); '
          f'reported as CRACK on it {total["reported"]}/{n} = '
          f'{100 * total["reported"] / n:.1f} % (zone rule detected {total["detected"]}/{n}); '
          f'the zone coverage rule alone: {total["zone"]}/{n}; CRACK reported on a wrong '
          f'tooth: {total["wrong"]}/{n}')
    print('per preset/material/speed (matched, reported of n):')
    for key, (m, r, n) in by_group.items():
        print(f'  {key[0]:9s}{key[1]:10s}{key[2]:6.0f} rpm: {m}/{n} matched, {r}/{n} reported')
    print('\nhealthy gears (no tooth may be named):')
    for preset, material in itertools.product(PRESETS, MATERIALS):
        rig = rig_for(preset, material, 1000.0)
        named, zs = 0, []
        for k in range(max(args.seeds, 5)):
            a = run(rig, 15, 0.0, SEED_BASE + 500 + k, averaged=args.revolutions)
            named += a.estimate.tooth_id != 0
            zs.append(a.tooth_scores.z)
        print(f'  {preset:9s}{material:10s}: tooth named in {named}/{len(zs)}, '
              f'best-tooth z max {max(zs):.2f} median {statistics.median(zs):.2f} '
              f'(decision needs 5)')
    ms = np.array(times) * 1e3
    print(f'\nevaluate() with the tooth decision: median {np.median(ms):.2f} ms, '
          f'p95 {np.percentile(ms, 95):.2f} ms over {ms.size} diagnoses '
          f'(template simulated beforehand, once per operating point)')
    print('confidence = 1 - runner-up score / winner score; z = winner score / score noise; '
          'fit = winner score / sqrt(1 - noise share of the TSA energy)')


if __name__ == '__main__':
    main()

"""Detection rate and false alarms of the long-average crack test (issue 10, item 4).

Trials: gear_sim's encoder streams (default noisy chain: 37 ppm clock offset, 1 ns jitter)
of the default rig at each speed and counter clock, through the monitor's TE chain
(``te_speed_revolutions``), the last ``N`` revolutions (default 60) decided by
``gear_te_monitor.detection.detect_revolutions`` (matched filter against the model's crack
signature, threshold from the stated false-alarm probability 1e-6, nothing tuned on these
trials). The crack's tooth is ``1 + seed % 44`` so the seeds cover the pinion. Beside it, the
localiser's old rule (moving-average peak of 6 robust spreads) on the 10-revolution TSA of
the same trials. The receiver's rig file names the trial's counter clock (``encoder.clock_hz``)
and the detection gets the revolutions' speeds, so a counter that counts whole ticks per
revolution (600 rpm with the 37 ppm clock) has its repeating quantisation pattern in the
noise (``detection.counter_noise``).

Printed per (clock, speed, depth): detections / trials for the new test and the old rule,
the tooth the signature matched best (share exact), the mean and max statistic z and the
threshold; for depth 0 these are the false alarms.

Run: ``source scripts/env.sh && python bench/bench_detection.py [--seeds 40] [--healthy 200]
[--revolutions 60] [--speeds 600 1000 1500] [--depths 0.1 0.2 0.3 0.4] [--clocks 80 10]
[--set model.preset=physical]``.
"""
import argparse
import math
from pathlib import Path
import sys
import time

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(p.parent) for p in sorted((REPO / 'src').glob('*/setup.py'))]

import numpy as np  # noqa: E402

from gear_rig.geometry import contact_zones  # noqa: E402
from gear_rig.rig import load_rig  # noqa: E402
from gear_sim.dynamics import steady_state  # noqa: E402
from gear_sim.encoder import CounterSettings, EncoderStream  # noqa: E402
from gear_sim.stiffness import CrackSpec  # noqa: E402
from gear_te_monitor.detection import DETECT_FALSE_ALARM, detect_revolutions  # noqa: E402
from gear_te_monitor.localiser import localise  # noqa: E402
from gear_te_monitor.te import te_speed_revolutions  # noqa: E402
from gear_te_monitor.tsa import band_limit  # noqa: E402


def revolutions(rig, crack, n, seed, counter, cache, tables):
    def response(r, c):
        key = (r.fingerprint(), repr(c))
        if key not in cache:
            cache[key] = steady_state(r, c)
        return cache[key]

    stream = EncoderStream(rig, crack, batch_size=3600, revolutions=n + 1, seed=seed,
                           counter=counter, response_fn=response, tables_cache=tables)
    batches = {'pinion': [], 'gear': []}
    for b in stream:
        batches[b.encoder_id].append(b)
    g = rig.geometry
    res = te_speed_revolutions(batches['pinion'], batches['gear'], g.rb1, g.rb2,
                               lines_pinion=rig.encoder.lines, lines_gear=rig.encoder.lines)
    return res.te_speed[-n:], res.mean_speed_rad_s[-n:]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--seeds', type=int, default=40)
    p.add_argument('--healthy', type=int, default=200)
    p.add_argument('--revolutions', type=int, default=60)
    p.add_argument('--speeds', type=float, nargs='+', default=[600.0, 1000.0, 1500.0])
    p.add_argument('--depths', type=float, nargs='+', default=[0.1, 0.2, 0.3, 0.4])
    p.add_argument('--clocks', type=float, nargs='+', default=[80.0, 10.0])
    p.add_argument('--set', nargs='*', default=[], metavar='KEY=VALUE',
                   help='rig values, e.g. model.preset=physical material.name=steel')
    args = p.parse_args()
    values = {}
    for item in args.set:
        key, _, value = item.partition('=')
        try:
            values[key] = float(value)
        except ValueError:
            values[key] = value
    base = load_rig().with_values(values) if values else load_rig()
    order = 4 * base.pinion.teeth
    zones = contact_zones(base.geometry)
    step = 2 * math.pi / base.encoder.lines
    print(f'false-alarm probability {DETECT_FALSE_ALARM:g} per window, '
          f'{args.revolutions}-revolution detection average, band 1..{order} orders')
    print(f'{"clock":>6} {"rpm":>6} {"q":>5} {"trials":>6} {"new":>9} {"old(10)":>9} '
          f'{"tooth ok":>8} {"z mean":>7} {"z max":>7} {"z th":>5} {"pattern":>7} {"s":>5}')
    total_fa, total_healthy = 0, 0
    for mhz in args.clocks:
        for rpm in args.speeds:
            # the rig file names the counter the receiver has (its clock and jitter model
            # the quantisation pattern that does not drift: detection.counter_noise)
            rig = base.with_values({'operation.pinion_speed_rpm': rpm,
                                    'encoder.clock_hz': mhz * 1e6})
            counter = CounterSettings.from_rig(rig)
            cache, tables = {}, {}
            for q in [0.0, *args.depths]:
                t0 = time.perf_counter()
                n_trials = args.healthy if q == 0 else args.seeds
                new = old = exact = patterns = 0
                zs = []
                th = math.nan
                for seed in range(n_trials):
                    tooth = 1 + seed % 44
                    crack = CrackSpec(tooth, q) if q > 0 else None
                    revs, speeds = revolutions(rig, crack, args.revolutions, 7000 + seed,
                                               counter, cache, tables)
                    d = detect_revolutions(revs, rig, order, speeds_rad_s=speeds)
                    th = d.threshold
                    zs.append(d.statistic)
                    hit = d.detected and not d.pattern
                    new += hit
                    patterns += d.pattern
                    exact += hit and d.best_tooth == tooth
                    x = band_limit(revs[-10:].mean(axis=0), order)
                    old += localise(x, 44, zones, angle_start=0.5 * step).detected
                if q == 0:
                    total_fa += new
                    total_healthy += n_trials
                ok = f'{exact}/{new}' if q > 0 else '-'
                print(f'{mhz:>4g}MHz {rpm:>6g} {q:>5.3f} {n_trials:>6} {new:>4}/{n_trials:<4} '
                      f'{old:>4}/{n_trials:<4} {ok:>8} {np.mean(zs):>7.2f} {np.max(zs):>7.2f} '
                      f'{th:>5.2f} {patterns:>7} {time.perf_counter() - t0:>5.1f}')
    print(f'false alarms: {total_fa} of {total_healthy} healthy trials')


if __name__ == '__main__':
    main()

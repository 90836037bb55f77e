"""Cost of the estimator's full curve set (issue 3 target: <= 15 s).

21 crack depths (0, 0.05, ..., 1), each simulated through the encoder chain (80 MHz counter,
37 ppm, 1 ns jitter), TE speed and a 10-revolution TSA, for each of the 3 noise seeds the
monitor averages: 63 encoder simulations and 21 steady states. Baseline for the ratio: the
paper's MATLAB procedure, five minutes.
"""
import time

from gear_rig.rig import load_rig
from gear_te_monitor.curves import DEFAULT_SEEDS, build_curves
from gear_te_monitor.pipeline import MonitorSettings

TARGET_S = 15.0
PAPER_S = 300.0


def main():
    rig = load_rig()
    order = MonitorSettings().max_order(rig.pinion.teeth)
    best = float('inf')
    for _ in range(2):
        t0 = time.perf_counter()
        curves = build_curves(rig, order)
        best = min(best, time.perf_counter() - t0)
    n = len(curves.depths)
    print(f'curve set: {n} depths x {len(DEFAULT_SEEDS)} seeds x 10 revolutions: {best:.2f} s '
          f'(target {TARGET_S:g} s: {TARGET_S / best:.1f}x margin; paper MATLAB 5 min: '
          f'{PAPER_S / best:.0f}x faster)')
    print('  crest factor at q = 0, 0.5, 1:',
          ', '.join(f'{curves.values["crest_factor"][i]:.3f}' for i in (0, n // 2, n - 1)))


if __name__ == '__main__':
    main()

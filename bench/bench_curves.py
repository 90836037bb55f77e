"""Time to build the depth curves for a new operating point (issue 9 target: <= 3 s).

A curve set is 21 crack depths (0, 0.05, ..., 1) x 10 noise seeds through the rig's encoder
chain (80 MHz counter, 37 ppm, 1 ns jitter), TE speed (eq. 20) and TSA, with the depth's
average at that speed (``depth_average.rule_revolutions``: 10 revolutions up to 1000 rpm,
23 at 1500 rpm). Printed per speed: the best and worst of ``--repeat`` builds (wall time,
and the process's CPU time, less sensitive to other jobs on the machine; the load average
before the speed's builds) and where one build's wall time goes, measured part by part with
the same calls the build makes (single-threaded BLAS, as the build runs them):

* ``steady``: the noise-free dynamics solve per depth (``gear_sim.dynamics.steady_state``),
* ``edges``: the noise-free edge tables per depth (pinion, and the gear revolutions the
  seeds' windows replay),
* ``seeds``: the rest, the per-seed chain (counter noise and counts of the seed's whole
  recording, TE speed, TSA, indicators) and the curve statistics.

Usage: ``python bench/bench_curves.py [--speeds RPM ...] [--repeat N]``; run it on a quiet
machine (``uptime``) - the figures scale with the load.
"""
import argparse
import os
import time

import numpy as np

TARGET_S = 3.0


def parts(rig, n_avg: int) -> tuple[float, float]:
    """Seconds of the 21 steady states and of their edge tables (the seeds' revolutions)."""
    from gear_sim.dynamics import steady_state
    from gear_sim.edges import EdgeTables
    from gear_sim.stiffness import CrackSpec
    from gear_te_monitor.curves import DEFAULT_DEPTHS, DEFAULT_SEEDS, DEFAULT_TOOTH, SEED_SKIP

    last = n_avg + 1 + SEED_SKIP * (len(DEFAULT_SEEDS) - 1)
    t_steady = t_edges = 0.0
    for q in DEFAULT_DEPTHS:
        t0 = time.perf_counter()
        resp = steady_state(rig, CrackSpec(DEFAULT_TOOTH, float(q)) if q > 0 else None)
        t1 = time.perf_counter()
        p = resp.params
        tables = EdgeTables.build(resp.encoder_angles(rig.model.te_mode), rig.encoder.lines,
                                  p.n1, p.n2)
        tables.solve_gear_revolutions(range(last + 1))
        t_edges += time.perf_counter() - t1
        t_steady += t1 - t0
    return t_steady, t_edges


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--speeds', type=float, nargs='+', default=[600.0, 1000.0, 1500.0])
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args()

    from gear_rig.rig import load_rig
    from gear_te_monitor.blas_threads import one_blas_thread
    from gear_te_monitor.curves import CURVES_CODE_VERSION, DEFAULT_SEEDS, build_curves
    from gear_te_monitor.depth_average import rule_revolutions
    from gear_te_monitor.operating_point import OperatingPoint, rig_at
    from gear_te_monitor.pipeline import MonitorSettings

    base, settings = load_rig(), MonitorSettings()
    print(f'curves code version {CURVES_CODE_VERSION}; load average '
          f'{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    for speed in args.speeds:
        rig = rig_at(base, OperatingPoint(speed, base.operation.power))
        order = settings.max_order(rig.pinion.teeth)
        n_avg = rule_revolutions(speed, settings.revolutions)
        load = os.getloadavg()[0]
        walls, cpus = [], []
        for _ in range(max(args.repeat, 1)):
            t0, c0 = time.perf_counter(), time.process_time()
            curves = build_curves(rig, order, n_avg=n_avg)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        with one_blas_thread():
            t_steady, t_edges = parts(rig, n_avg)
        best, worst = min(walls), max(walls)
        cf = curves.values['crest_factor']
        print(f'{speed:6.0f} rpm, {len(curves.depths)} depths x {len(DEFAULT_SEEDS)} seeds x '
              f'{n_avg:2d} revolutions (load {load:.2f}): wall best {best:5.2f} s, worst '
              f'{worst:5.2f} s; CPU {min(cpus):4.2f}-{max(cpus):4.2f} s '
              f'({"ok" if worst <= TARGET_S else "over"} the {TARGET_S:g} s target; '
              f'steady {t_steady:.2f} s, edges {t_edges:.2f} s, '
              f'seeds {best - t_steady - t_edges:.2f} s); CF at q = 0, 0.5, 1: '
              + ', '.join(f'{v:.3f}' for v in np.take(cf, [0, len(cf) // 2, -1])))


if __name__ == '__main__':
    main()

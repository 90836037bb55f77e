"""Live path's cost while a curves build runs: in a thread vs in a child process (issue 10).

The monitor's revolution path (``MonitorPipeline.feed`` of the revolution's batches and the
diagnosis it triggers, ROS-free) is run here at the rig's real-time pulse rate (Table 1:
104,760 pulses/s) in the main thread while a :class:`gear_te_monitor.curves.CurvesLoader`
builds the whole-hunting-period curves (``n_avg`` 59, the diagnoser's second set) into an
empty cache, then again with the loader idle. Printed per mode: the per-revolution time,
median and p95, in wall time and in CPU time of the measuring thread, during the build and
idle. A build in a thread shares the process's GIL: the revolution path waits for it (wall
time up, its own CPU time about the same). In a child process the build has its own GIL and
runs at :data:`gear_te_monitor.curves.CHILD_NICENESS`.

Figures (shared 2-core machine, load average 1.5-1.8, 2 builds per mode, two runs;
per-revolution time, p95 wall / p95 CPU in ms):

=================  =================  =================
build runs in      during the build   idle
=================  =================  =================
thread             16.6 / 6.7,        5.6 / 5.5,
                   15.9 / 7.4         9.4 / 7.4
child process      8.7 / 7.6,         9.7 / 6.1,
                   11.6 / 8.1         8.7 / 7.9
=================  =================  =================

In a thread the build roughly doubles or triples the wall p95 at unchanged CPU time (the
revolution path waits for the GIL); in a child the wall p95 during a build is within the
idle spread. The child's build takes longer in wall time (5.0-5.3 s in the thread, 5.9-6.7
s in the child: spawn and imports, about 1 s, and niceness 10).

Run: ``source scripts/env.sh && python bench/bench_loader_gil.py [--rounds N]``
"""
from functools import partial
import tempfile
import time

import numpy as np

RIG_RATE = 104_760.0  # pulses/s, both encoders (Table 1 rig)


def revolution_times(pipe, batches, stop):
    """Feed ``batches`` at real time until ``stop()``; per revolution (wall, CPU) in ms."""
    wall, cpu = [], []
    acc_w = acc_c = 0.0
    t_next = time.perf_counter()
    for b in batches:
        if stop():
            break
        t_next += len(b.intervals) / RIG_RATE
        delay = t_next - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        w0, c0 = time.perf_counter(), time.thread_time()
        done = pipe.feed(b)
        if done:
            pipe.evaluate(final=False)
        acc_w += time.perf_counter() - w0
        acc_c += time.thread_time() - c0
        if done:
            wall.append(acc_w * 1e3)
            cpu.append(acc_c * 1e3)
            acc_w = acc_c = 0.0
    return np.array(wall), np.array(cpu)


def stats(x):
    return f'median {np.median(x):5.2f} p95 {np.percentile(x, 95):6.2f} ms (n {len(x)})'


def main(rounds):
    from gear_rig.rig import load_rig
    from gear_sim.encoder import EncoderStream
    from gear_sim.stiffness import CrackSpec
    from gear_te_monitor.curves import CurvesLoader, CurvesSpec, curves_of
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

    rig = load_rig()
    settings = MonitorSettings()
    max_order = settings.max_order(rig.geometry.N1)
    warm = CurvesSpec(rig, max_order, tempfile.gettempdir() + '/gear_bench_curves')
    curves = warm.get().curves
    batches = list(EncoderStream(rig, CrackSpec(15, 0.8), batch_size=1800, revolutions=700,
                                 seed=3))
    for processes in (False, True):
        label = 'child process' if processes else 'thread       '
        busy_w, busy_c, idle_w, idle_c, build_s = [], [], [], [], []
        for _ in range(rounds):
            pipe = MonitorPipeline(rig, settings, curves)
            revolution_times(pipe, batches[:300], lambda: False)  # TSA and window full
            with tempfile.TemporaryDirectory() as cold:
                loader = CurvesLoader(processes=processes)
                spec = CurvesSpec(rig, max_order, cold, n_avg=59)
                t0 = time.perf_counter()
                loader.request(partial(curves_of, spec))
                w, c = revolution_times(pipe, batches[300:], lambda: loader.wait(0))
                build_s.append(time.perf_counter() - t0)
                assert loader.wait(600) and loader.ready, loader.error
            busy_w.append(w)
            busy_c.append(c)
            w, c = revolution_times(pipe, batches[300:300 + len(w) * 6], lambda: False)
            idle_w.append(w)
            idle_c.append(c)
        print(f'build in a {label}: {np.mean(build_s):.1f} s per build ({rounds} builds)')
        print(f'  during the build: wall {stats(np.concatenate(busy_w))}, '
              f'CPU {stats(np.concatenate(busy_c))}')
        print(f'  idle            : wall {stats(np.concatenate(idle_w))}, '
              f'CPU {stats(np.concatenate(idle_c))}')


if __name__ == '__main__':
    import argparse
    import os

    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--rounds', type=int, default=2, help='builds per mode')
    main(p.parse_args().rounds)
    print(f'load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')

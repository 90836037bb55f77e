"""Where one live diagnosis's time goes: a per-stage cost table (issue 10's p95 item).

A 1000 rpm stream with a 0.8-deep crack on tooth 15 (``gear_sim.encoder.EncoderStream``,
the rig file's noisy counter) is fed through :class:`gear_te_monitor.pipeline.MonitorPipeline`
with the default settings (10-revolution TSA, 60-revolution detection cut to the 59-revolution
hunting period) until the long average is full; then the bench diagnoses after each of
``--revolutions`` further revolutions as the monitor node does (``evaluate(final=False)``),
followed by everything the node does with a diagnosis: the history row (an SQLite file in
the temp directory), the ``/gear/tsa`` and ``/gear/moving_average`` messages (3600 floats
each), ``/gear/crack``, the ``/gear/diagnosis`` KeyValues and, unless ``--no-dds``, the DDS
publication of all four through rclpy (a real publisher in this process, a subscription
on each topic so the data is actually serialised and delivered; LOCALHOST, a locked domain).

Every stage is timed by wrapping the function the chain calls (same code, same order);
times are inclusive (a stage's sub-stages are indented below it); a stage the chain did not
call is left out (the tooth scores' noise comes from the long average's stored spectra once
it holds the short TSA's revolutions, else from ``order_noise_power``'s own transforms).
The garbage collector's own pauses during the diagnoses are timed by ``gc.callbacks``.

Run: ``source scripts/env.sh && python bench/bench_diagnosis_cost.py``.
"""
from __future__ import annotations

import argparse
from collections import defaultdict
import functools
import gc
import os
from pathlib import Path
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests' / 'tools'))

TARGET_MS = 5.0
"""The live node's per-revolution p95 target (issue 10); a diagnosis must fit well inside."""

# (module, attribute, label, depth): the stages, in the order the chain calls them.
STAGES = (
    ('gear_te_monitor.pipeline', 'MonitorPipeline.fault_reason', 'input health (fault_reason)', 1),
    ('gear_te_monitor.pipeline', 'MonitorPipeline.depth_curves', 'curves lookup', 1),
    ('gear_te_monitor.pipeline', 'MonitorPipeline.tooth_template', 'template lookup', 1),
    ('gear_te_monitor.pipeline', 'order_noise_power', 'order_noise_power (10 x rfft)', 1),
    ('gear_te_monitor.pipeline', 'spectral_noise_power', 'score noise (stored spectra)', 1),
    ('gear_te_monitor.pipeline', 'long_detection', 'long detection', 1),
    ('gear_te_monitor.detection', 'detect', 'detect (noise, z, thresholds)', 2),
    ('gear_te_monitor.pipeline', 'analyse', 'analyse', 1),
    ('gear_te_monitor.analysis', 'band_limit', 'band_limit (x2)', 2),
    ('gear_te_monitor.analysis', 'localise', 'localiser (moving average, zone)', 2),
    ('gear_te_monitor.analysis', 'indicators', 'indicators (eqs. 24-28)', 2),
    ('gear_te_monitor.analysis', 'condition_metrics', 'condition metrics (1 in 10)', 2),
    ('gear_te_monitor.analysis', 'estimate_depth', 'depth (curve inversion)', 2),
    ('gear_te_monitor.analysis', 'tooth_decision', 'tooth scores + decision', 2),
    ('gear_te_monitor.analysis', 'call_crack', 'crack call', 2),
    ('gear_te_monitor.pipeline', 'with_calibration', 'calibration state', 1),
)


class Timer:
    """Wall time per stage label [s]: running sums, and per diagnosis the sums' increase."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = defaultdict(float)
        self.counts: dict[str, int] = defaultdict(int)
        self.per_diagnosis: list[dict[str, float]] = []
        self.active = False
        self._mark: dict[str, float] = {}

    def wrap(self, fn, label: str):
        """``fn`` timed under ``label`` while :attr:`active`."""
        @functools.wraps(fn)
        def timed(*args, **kwargs):
            if not self.active:
                return fn(*args, **kwargs)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.sums[label] += time.perf_counter() - t0
                self.counts[label] += 1
        return timed

    def measure(self, label: str, fn, *args, **kwargs):
        """``fn(*args, **kwargs)`` timed under ``label``."""
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        self.sums[label] += time.perf_counter() - t0
        self.counts[label] += 1
        return out

    def start(self) -> None:
        """A diagnosis begins."""
        self._mark = dict(self.sums)

    def stop(self) -> None:
        """It ended: keep what each stage took in it."""
        self.per_diagnosis.append({k: v - self._mark.get(k, 0.0) for k, v in self.sums.items()
                                   if v != self._mark.get(k, 0.0)})


def install(timer: Timer) -> None:
    """Wrap every stage of :data:`STAGES` where the chain looks it up."""
    import importlib

    for module, attr, label, _ in STAGES:
        mod = importlib.import_module(module)
        owner, name = mod, attr
        if '.' in attr:
            cls, name = attr.split('.')
            owner = getattr(mod, cls)
        if hasattr(owner, name):  # (an older version of the chain may lack a stage)
            setattr(owner, name, timer.wrap(getattr(owner, name), label))


class GcClock:
    """Time spent inside the garbage collector (gc.callbacks)."""

    def __init__(self) -> None:
        self.pauses: list[tuple[int, float]] = []
        self._t0 = 0.0
        gc.callbacks.append(self._cb)

    def _cb(self, phase: str, info: dict) -> None:
        if phase == 'start':
            self._t0 = time.perf_counter()
        else:
            self.pauses.append((info['generation'], time.perf_counter() - self._t0))


def dds_publishers():
    """(publishers by name, spin(), close() -> delivered counts); None without rclpy.

    A subscription in this process on each topic, so the data is serialised and delivered.
    """
    try:
        from diagnostic_msgs.msg import DiagnosticArray
        from gear_msgs.msg import AngleSignal, CrackEstimate
        import rclpy
        from ros_domains import process_domain
    except ImportError:
        return None
    from gear_msgs_py.topics import (
        CRACK_QOS,
        CRACK_TOPIC,
        DIAGNOSIS_QOS,
        DIAGNOSIS_TOPIC,
        MOVING_AVERAGE_QOS,
        MOVING_AVERAGE_TOPIC,
        TSA_QOS,
        TSA_TOPIC,
    )

    os.environ.update(ROS_DOMAIN_ID=str(process_domain()),
                      ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    rclpy.init()
    node = rclpy.create_node('bench_diagnosis_cost')
    pubs, got = {}, defaultdict(int)
    for name, typ, topic, qos in (('tsa', AngleSignal, TSA_TOPIC, TSA_QOS),
                                  ('moving_average', AngleSignal, MOVING_AVERAGE_TOPIC,
                                   MOVING_AVERAGE_QOS),
                                  ('crack', CrackEstimate, CRACK_TOPIC, CRACK_QOS),
                                  ('diagnosis', DiagnosticArray, DIAGNOSIS_TOPIC, DIAGNOSIS_QOS)):
        pubs[name] = node.create_publisher(typ, topic, qos)
        node.create_subscription(typ, topic, lambda _m, n=name: got.__setitem__(n, got[n] + 1),
                                 qos)

    def close() -> dict:
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.05)
        node.destroy_node()
        rclpy.try_shutdown()
        return dict(got)

    def spin() -> None:
        for _ in range(8):
            rclpy.spin_once(node, timeout_sec=0.0)

    return pubs, spin, close


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--revolutions', type=int, default=200, help='diagnoses timed')
    p.add_argument('--no-dds', action='store_true', help='leave out the DDS publication')
    args = p.parse_args()

    from gear_msgs_py.codecs import angle_signal_msg
    from gear_msgs_py.diagnosis import diagnosis_array, diagnosis_status
    from gear_msgs_py.estimate import crack_estimate_msg
    from gear_rig.rig import load_rig
    from gear_sim.encoder import EncoderStream
    from gear_sim.stiffness import CrackSpec
    from gear_te_monitor.curves import load_or_build_curves
    from gear_te_monitor.history import HistoryRecorder
    from gear_te_monitor.localiser_levels import moving_average_levels
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

    rig = load_rig()
    settings = MonitorSettings()
    warm = settings.detect_revolutions + settings.revolutions + 2
    total = warm + args.revolutions + 1
    batches = list(EncoderStream(rig, CrackSpec(15, 0.8), batch_size=1800,
                                 revolutions=total, seed=3))
    curves = load_or_build_curves(rig, settings.max_order(rig.pinion.teeth),
                                  tempfile.gettempdir() + '/gear_bench_curves')
    timer = Timer()
    install(timer)
    pipe = MonitorPipeline(rig, settings, curves)
    tmp = tempfile.TemporaryDirectory(prefix='gear_bench_cost_')
    history = HistoryRecorder(os.path.join(tmp.name, 'history.sqlite'), rig,
                              lambda _lvl, _line: None)
    dds = None if args.no_dds else dds_publishers()
    step = 360.0 / rig.encoder.lines
    seen = 0
    clock, warmed = None, False
    totals, feeds = [], []
    message = ''

    def keyvalues(a, stamp):
        extra = pipe.counters()
        extra.update(a.metrics)
        extra.update(moving_average_levels(a.localiser, settings))
        extra['curves_ready'] = int(pipe.depth_curves()[0] is not None)
        return diagnosis_array([diagnosis_status(a.estimate, rig.gearbox_name, rig.rig_id,
                                                 a.message, extra=extra)], stamp)

    for b in batches:
        t0 = time.perf_counter()
        revs = pipe.feed(b)
        t_feed = time.perf_counter() - t0
        seen += len(revs)
        if not (revs and pipe.update_due):
            continue
        if seen < warm:  # filling the averages; one diagnosis makes the template and caches
            if not warmed and seen >= warm - 3:
                pipe.evaluate(float(seen), final=False)
                warmed = True
            continue
        if clock is None:
            clock, timer.active = GcClock(), True
        feeds.append(t_feed)
        timer.start()
        t0 = time.perf_counter()
        a = timer.measure('evaluate (the pipeline)', pipe.evaluate, float(seen), final=False)
        timer.measure('history row (SQLite)', history.record_analysis, a, pipe)
        n = a.estimate.revolutions
        tsa = timer.measure('tsa message (3600 floats)', angle_signal_msg, 'tsa', 'mm/s',
                            a.tsa * 1e3, 0.5 * step, step, n, float(seen))
        ma = timer.measure('moving-average message', angle_signal_msg, 'moving_average',
                           'mm/s', a.localiser.moving_average * 1e3, 0.5 * step, step, n,
                           float(seen))
        crack = timer.measure('crack message', crack_estimate_msg, a.estimate)
        diag = timer.measure('diagnosis KeyValues', keyvalues, a, float(seen))
        if dds is not None:
            pubs, spin, _ = dds
            for name, msg in (('tsa', tsa), ('moving_average', ma), ('crack', crack),
                              ('diagnosis', diag)):
                timer.measure('DDS publish (4 topics)', pubs[name].publish, msg)
        totals.append(time.perf_counter() - t0)
        timer.stop()
        if dds is not None:
            spin()  # deliver to the subscriptions, outside the timed region
        message = a.message
    timer.active = False
    gc.callbacks.remove(clock._cb)
    got = dds[2]() if dds is not None else {}
    history.close()
    tmp.cleanup()

    rows = [('evaluate (the pipeline)', 0)] + [(label, depth) for *_, label, depth in STAGES]
    rows += [(k, 0) for k in ('history row (SQLite)', 'tsa message (3600 floats)',
                              'moving-average message', 'crack message', 'diagnosis KeyValues',
                              'DDS publish (4 topics)')]
    n_diag = len(totals)
    print(f'one diagnosis after each of {n_diag} revolutions, 1000 rpm, crack 15/0.8, '
          f'default settings (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} '
          f'cores); {message}')
    print(f'{"stage (per diagnosis; inclusive)":46s} {"in":>5s} {"median ms":>10s} '
          f'{"p95 ms":>8s} {"mean ms":>8s}')
    for label, depth in rows:
        per = np.array([d[label] for d in timer.per_diagnosis if label in d]) * 1e3
        if not per.size:
            continue
        print(f'{"  " * depth + label:46s} {per.size:5d} {np.median(per):10.3f} '
              f'{np.percentile(per, 95):8.3f} {np.mean(per):8.3f}')
    for label, v in (('feed of the batch completing the revolution', feeds),
                     ('whole diagnosis incl. messages', totals)):
        v = np.asarray(v) * 1e3
        print(f'{label:46s} {v.size:5d} {np.median(v):10.3f} {np.percentile(v, 95):8.3f} '
              f'{np.mean(v):8.3f}')
    print(f'target: a whole diagnosis well under {TARGET_MS} ms (the live p95 per revolution)')
    pauses = clock.pauses
    gms = np.array([d for _, d in pauses] or [0.0]) * 1e3
    gens = defaultdict(int)
    for g, _ in pauses:
        gens[g] += 1
    print(f'garbage collector during the {n_diag} diagnoses: {len(pauses)} pauses '
          f'({", ".join(f"gen {g}: {n}" for g, n in sorted(gens.items())) or "none"}), '
          f'median {np.median(gms):.3f} ms, max {np.max(gms):.3f} ms, '
          f'total {np.sum(gms):.1f} ms')
    if got:
        print(f'DDS messages delivered to the subscriptions: {got}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

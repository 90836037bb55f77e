"""The pipeline restarts its average instead of diagnosing mixed data (issue 11 items 1, 4, 5).

Model data (gear_sim.encoder.EncoderStream, the default 80 MHz counter chain) with scripted
faults, diagnosed by MonitorPipeline after every revolution with the default curves. Each
case uses its own tooth, depth and noise seed (none of them the one the rules were tried
on: tooth 15, depth 0.8, seed 3). Tolerances: the tooth exact and the depth of every
diagnosis after a recovery within 0.07, issue 11's bound (as tests/test_fault_injection.py):
a single 10-revolution window's 90 % interval is about +-0.05 at q 0.5-0.6, so 0.05 over a
run of some twenty windows is not a bound the estimator promises.
Recovery must come within ``RECOVERY_REVOLUTIONS`` of clean data: one full average (10)
plus the batches that confirm a moved time base (3 gear batches of 1800 intervals, 1.5
pinion revolutions) plus the revolutions the TE stream holds while gear data catch up (2).
"""
from collections.abc import Callable
import math
import re

import numpy as np
import pytest

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.estimate import COLLECTING, CRACK, FAULT
from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.tooth_stiffness import CrackSpec
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

SETTINGS = MonitorSettings()
DEPTH_TOL = 0.07
RECOVERY_REVOLUTIONS = SETTINGS.revolutions + 4
REV_S = 60.0 / 1000.0  # one pinion revolution at the rig's 1000 rpm [s]
CLOCK_HZ = 80e6  # the rig's counter clock (rigs/table1.yaml encoder.clock_hz)

Fault = Callable[[EncoderBatch], EncoderBatch]


@pytest.fixture(scope='module')
def rig():
    return load_rig()


def with_intervals(b: EncoderBatch, intervals: np.ndarray, stamp_s: float | None = None
                   ) -> EncoderBatch:
    return EncoderBatch(b.encoder_id, b.pulses_per_rev, b.first_pulse_index,
                        b.stamp_s if stamp_s is None else stamp_s, intervals)


def run(rig, curves, crack: CrackSpec, seed: int, until_s: float,
        fault: Fault | None = None, fault_window: tuple[float, float] = (0.0, 0.0),
        script: Callable[[EncoderStream, float], None] | None = None):
    """Diagnoses [(rig time of the batch, Analysis)] after every revolution."""
    stream = EncoderStream(rig, crack, batch_size=1800, seed=seed)
    pipe = MonitorPipeline(rig, SETTINGS, curves)
    out = []
    for b in stream:
        t = b.stamp_s
        if script is not None:
            script(stream, t)
        if fault is not None and fault_window[0] <= t < fault_window[1]:
            b = fault(b)
        pipe.feed(b)
        if pipe.update_due:
            out.append((t, pipe.evaluate(t, final=False)))  # as the node
        if t > until_s:
            break
    return pipe, out


def assert_correct(diags, tooth: int, depth: float):
    assert diags, 'no diagnosis'
    for t, a in diags:
        assert a.estimate.state == CRACK and a.estimate.tooth_id == tooth, (t, a.message)
        assert abs(a.estimate.depth_ratio - depth) <= DEPTH_TOL, (t, a.message)


def recovery(diags, t_clean: float, tooth: int, depth: float):
    """(diagnoses between t_clean and the first correct one, the first correct one's time)."""
    after = [(t, a) for t, a in diags if t >= t_clean]
    for i, (t, a) in enumerate(after):
        e = a.estimate
        if e.state == CRACK and e.tooth_id == tooth and abs(e.depth_ratio - depth) <= DEPTH_TOL:
            return after[:i], t
    return after, math.inf


# -- item 1: time bases misaligned by wrong but plausible intervals -------------------------

def test_gear_intervals_3_percent_long_for_3_s_are_a_fault_and_the_time_bases_recover(
        rig, default_curves):
    tooth, depth = 31, 0.7
    t0, t1 = 1.5, 4.5  # the 3 s of gear intervals x 1.03

    def long_gear(b):
        return with_intervals(b, np.asarray(b.intervals) * 1.03) if b.encoder_id == 'gear' \
            else b

    pipe, diags = run(rig, default_curves, CrackSpec(tooth, depth), 11, t1 + 3.0, long_gear,
                      (t0, t1))
    assert_correct([d for d in diags if 1.0 <= d[0] < t0], tooth, depth)
    during = [a for t, a in diags if t0 + 0.1 <= t < t1]
    assert during and all(a.estimate.state == FAULT for a in during), \
        {a.message for a in during if a.estimate.state != FAULT}
    assert 'gear encoder stamp disagrees with its summed intervals' in during[-1].message
    before, t_ok = recovery(diags, t1, tooth, depth)
    assert t_ok - t1 <= RECOVERY_REVOLUTIONS * REV_S, [a.message for _, a in before]
    assert all(a.estimate.state == FAULT for _, a in before), [a.message for _, a in before]
    moved = [float(m.group(1)) for _, a in before
             if (m := re.search(r'summed intervals ran ([0-9.]+) ms ahead of its stamps',
                                a.message))]
    # 3 % of 3 s of intervals, give or take the 3 % of one 40 ms gear batch at either end
    assert moved and abs(moved[0] - 30.0 * (t1 - t0)) <= 2 * 30.0 * 0.04, moved
    assert_correct([d for d in diags if d[0] >= t_ok], tooth, depth)
    assert pipe.counters()['time_base_restarts'] == 1


def test_one_wrong_stamp_is_a_fault_but_keeps_the_time_base(rig, default_curves):
    tooth, depth = 9, 0.9
    hit = []

    def one_bad_stamp(b):
        if b.encoder_id != 'pinion' or hit:
            return b
        hit.append(b.stamp_s)
        return with_intervals(b, np.asarray(b.intervals), b.stamp_s + 0.25)

    pipe, diags = run(rig, default_curves, CrackSpec(tooth, depth), 12, 3.0, one_bad_stamp,
                      (1.5, 3.0))
    t_bad = hit[0]
    first_after = next(a for t, a in diags if t >= t_bad)
    assert first_after.estimate.state == FAULT
    assert 'pinion encoder stamp disagrees with its summed intervals by 250 ms' \
        in first_after.message
    _, t_ok = recovery(diags, t_bad, tooth, depth)
    assert t_ok - t_bad <= RECOVERY_REVOLUTIONS * REV_S
    assert_correct([d for d in diags if d[0] >= t_ok], tooth, depth)
    assert pipe.counters()['time_base_restarts'] == 0  # the next stamps agreed again


# -- item 4: a speed step -------------------------------------------------------------------

def test_speed_step_and_back_restarts_the_average_and_never_mixes_speeds(rig, default_curves):
    tooth, depth = 5, 0.6
    steps = {1.5: 1500.0, 3.0: 1000.0}
    done = set()

    def script(stream, t):
        for at, rpm in steps.items():
            if t >= at and at not in done:
                done.add(at)
                stream.set_operating_point(speed_rpm=rpm)

    _, diags = run(rig, default_curves, CrackSpec(tooth, depth), 13, 5.0, script=script)
    assert_correct([d for d in diags if 1.0 <= d[0] < 1.5], tooth, depth)
    for t, a in diags:  # no TSA spans both speeds: nothing confident but the right tooth
        if a.estimate.state == CRACK:
            assert a.estimate.tooth_id == tooth, (t, a.message)
            assert a.estimate.revolutions == SETTINGS.revolutions
    collecting = [a for t, a in diags if a.estimate.state == COLLECTING and t > 1.5]
    assert any(a.message.startswith('speed changed (1000 -> 1500 rpm), collecting')
               for a in collecting), [a.message for a in collecting]
    assert any(a.message.startswith('speed changed (1500 -> 1000 rpm), collecting')
               for a in collecting), [a.message for a in collecting]
    at_1500 = [a for t, a in diags if 2.0 <= t < 3.0 and a.estimate.state == CRACK]
    assert at_1500 and all(abs(a.estimate.pinion_speed_rpm - 1500.0) < 1.0 for a in at_1500)
    assert all(math.isnan(a.estimate.depth_ratio) for a in at_1500)  # no 1500 rpm curves
    _, t_ok = recovery(diags, 3.0, tooth, depth)
    assert t_ok - 3.0 <= RECOVERY_REVOLUTIONS * REV_S
    assert_correct([d for d in diags if d[0] >= t_ok], tooth, depth)


# -- item 5: absurd but CRC-valid frames as the live bridge converts them --------------------

def one_tick_counts(b):
    return with_intervals(b, np.full(len(b.intervals), 1.0 / CLOCK_HZ))


def one_hz_clock(b):  # counts and the edge timer read at 1 Hz instead of 80 MHz
    counts = np.round(np.asarray(b.intervals) * CLOCK_HZ)
    return with_intervals(b, counts, b.stamp_s * CLOCK_HZ)


def max_counts(b):
    return with_intervals(b, np.full(len(b.intervals), (2.0**32 - 1) / CLOCK_HZ))


def max_edge_ticks(b):
    return with_intervals(b, np.asarray(b.intervals), (2.0**64 - 1) / CLOCK_HZ)


@pytest.mark.parametrize('fault, tooth, depth, seed, reason', [
    (one_tick_counts, 22, 0.8, 21, 'imply a pinion speed of 1.'),
    (one_hz_clock, 40, 0.7, 22, 'outside the plausible'),
    (max_counts, 3, 0.9, 23, 'outside the plausible'),
    (max_edge_ticks, 17, 0.8, 24, 'stamp disagrees with its summed intervals'),
])
def test_absurd_frames_are_a_fault_with_the_reason_and_the_monitor_recovers(
        rig, default_curves, fault, tooth, depth, seed, reason):
    t0, t1 = 1.5, 1.8
    _, diags = run(rig, default_curves, CrackSpec(tooth, depth), seed, 3.5, fault, (t0, t1))
    assert_correct([d for d in diags if 1.0 <= d[0] < t0], tooth, depth)
    hit = [a for t, a in diags if a.estimate.state == FAULT]
    assert hit and reason in hit[0].message, [a.message for a in hit[:1]]
    before, t_ok = recovery([(t, a) for t, a in diags if t < 1e6], t1, tooth, depth)
    assert t_ok - t1 <= RECOVERY_REVOLUTIONS * REV_S, [a.message for _, a in before][-3:]
    assert all(a.estimate.state != CRACK for _, a in before)
    assert_correct([d for d in diags if t_ok <= d[0] < 1e6], tooth, depth)


# -- an input fault's data leave the long average -------------------------------------------

def test_an_input_fault_leaves_none_of_its_revolutions_in_the_long_average(rig, default_curves):
    # The detection and the whole-period depth read the long average, a hunting period
    # (59 revolutions, 3.5 s) deep: revolutions averaged before or while the input was broken
    # (here every other gear batch lost for 1 s: persistent pulse loss) would stay in it that
    # long after the fault ends, and a smeared crack read "healthy" or "depth below 0.21".
    # A FAULT starts both averages afresh: after it the long average holds no revolution
    # older than the last FAULT, and refills.
    tooth, depth, t0, t1 = 22, 0.6, 4.0, 5.0
    stream = EncoderStream(rig, CrackSpec(tooth, depth), batch_size=1800, seed=14)
    pipe = MonitorPipeline(rig, SETTINGS, default_curves)
    diags, gear_batches = [], 0
    for b in stream:
        t = b.stamp_s
        if t0 <= t < t1 and b.encoder_id == 'gear':
            gear_batches += 1
            if gear_batches % 2:
                continue
        pipe.feed(b)
        if pipe.update_due:
            diags.append((t, pipe.evaluate(t, final=False), pipe.held_revolutions))
        if t > t1 + 9.0:
            break
    assert max(h for t, _, h in diags if t < t0) >= SETTINGS.detect_revolutions
    faults = [t for t, a, _ in diags if a.estimate.state == FAULT]
    # (the pulse-loss window looks back LOSS_WINDOW_BATCHES batches: 3.4 s here)
    assert faults and all(t0 <= t < t1 + 5.0 for t in faults), faults
    t_f = faults[-1]
    after = [(t, a, h) for t, a, h in diags if t > t_f]
    assert all(h <= (t - t_f) / REV_S + 2 for t, _, h in after), \
        [(round(t - t_f, 2), h) for t, _, h in after[:5]]
    assert after[-1][2] >= SETTINGS.detect_revolutions  # refilled
    assert_correct([(t, a) for t, a, _ in after if a.estimate.state != COLLECTING][-5:],
                   tooth, depth)

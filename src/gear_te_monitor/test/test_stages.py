"""The chain's two stages (issue 14): te_tsa_stage -> TsaSnapshot -> diagnoser_stage.

The TSA snapshot must be a sufficient statistic: through the gear/tsa message and back,
the diagnoser stage gives exactly the composed pipeline's diagnosis; the detection's
statistics step (in the TSA stage) and decision step (in the diagnoser) together give the
long detection's answer bit for bit; a snapshot the diagnoser cannot use is a FAULT with
the reason and no depth.
"""
from dataclasses import replace
import math

import numpy as np
import pytest

from gear_msgs_py.estimate import COLLECTING, CRACK, FAULT
from gear_msgs_py.tsa_snapshot import (
    STATUS_COLLECTING,
    STATUS_FAULT,
    STATUS_OK,
    tsa_signal_msg,
    tsa_snapshot_from_msg,
)
from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.stiffness import CrackSpec
from gear_te_monitor.detection import (
    detect,
    detection_orders,
    long_decision,
    long_statistics,
    template_shifts,
)
from gear_te_monitor.diagnoser_stage import DiagnoserStage
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings
from gear_te_monitor.te_tsa_stage import TeTsaStage


@pytest.fixture(scope='module')
def rig():
    return load_rig()


@pytest.fixture(scope='module')
def fed(rig):
    """A pipeline fed 61 revolutions of a 0.5-deep crack on tooth 15."""
    pipe = MonitorPipeline(rig, MonitorSettings())
    for b in EncoderStream(rig, CrackSpec(15, 0.5), batch_size=1800, revolutions=61, seed=5):
        pipe.feed(b)
    return pipe


def test_statistics_and_decision_are_the_one_step_detection_bit_for_bit(rig, fed):
    # The one-step decision: detect() on the held coefficients cut to whole hunting periods.
    template = fed.tooth_template()
    order = MonitorSettings().max_order(44)
    coef = fed.detector.coefficients
    coef = coef[coef.shape[0] - (coef.shape[0] // 59) * 59:]
    orders = detection_orders(44, order, 3600)
    spec = np.zeros(3600 // 2 + 1, dtype=np.complex128)
    spec[fed.detector.orders] = coef.mean(axis=0)
    rms = float(np.sqrt(np.mean(np.fft.irfft(spec, 3600) ** 2)))
    want = detect(coef[:, orders], 44, orders, template_shifts(template, orders),
                  rms=rms, n_samples=3600, period=59)
    spec[orders] = coef[:, orders].mean(axis=0)
    want_tsa = np.fft.irfft(spec, 3600)
    got, got_tsa = long_decision(long_statistics(fed.detector, rig, order, 3600), rig,
                                 template, order, 3600)
    assert want is not None and want.detected
    assert (got.statistic, got.threshold, got.energy, got.energy_threshold, got.best_tooth,
            got.revolutions, got.pattern) == (want.statistic, want.threshold, want.energy,
                                              want.energy_threshold, want.best_tooth,
                                              want.revolutions, want.pattern)
    np.testing.assert_array_equal(got.tooth_z, want.tooth_z)
    np.testing.assert_array_equal(got.noise, want.noise)
    np.testing.assert_array_equal(got_tsa, want_tsa)


@pytest.mark.parametrize('detect', [60, 0])  # 0: the TSA's own noise names the tooth
def test_the_snapshot_through_gear_tsa_gives_the_pipelines_diagnosis(rig, default_curves,
                                                                     detect):
    settings = MonitorSettings(detect_revolutions=detect)
    pipe = MonitorPipeline(rig, settings, default_curves)
    for b in EncoderStream(rig, CrackSpec(15, 0.8), batch_size=1800, revolutions=40, seed=8):
        pipe.feed(b)
    a = pipe.evaluate(12.5)
    assert a.estimate.state == CRACK and a.estimate.tooth_id == 15, a.message
    assert math.isfinite(a.estimate.depth_ratio)
    snap = tsa_snapshot_from_msg(tsa_signal_msg(pipe.last_snapshot))
    b = DiagnoserStage(rig, settings, default_curves).diagnose(snap, 12.5)
    assert b.message == a.message
    x, y = a.estimate.numbers(), b.estimate.numbers()
    assert x.keys() == y.keys()
    for k in x:
        assert x[k] == y[k] or (math.isnan(x[k]) and math.isnan(y[k])), k
    # The tooth scores' noise too (the TSA's noise power, or the detection's).
    assert a.tooth_scores is not None
    np.testing.assert_array_equal(a.tooth_scores.scores, b.tooth_scores.scores)
    assert a.tooth_scores.noise == b.tooth_scores.noise


def test_the_depth_window_travels_with_the_snapshot(rig, default_curves):
    """At 1500 rpm the depth reads 23 revolutions of the long average (depth_average).

    The snapshot carries that window, so the diagnoser inverts the same TSA as the pipeline.
    """
    from gear_te_monitor.operating_point import OperatingPoint, rig_at

    fast = rig_at(rig, OperatingPoint(1500.0, rig.operation.power))
    settings = MonitorSettings()
    pipe = MonitorPipeline(fast, settings)
    for b in EncoderStream(fast, CrackSpec(15, 0.8), batch_size=1800, revolutions=30, seed=8):
        pipe.feed(b)
    pipe.finish()
    op = pipe.operating_point()
    assert op.depth_revolutions == 23  # ceil(10 (1500 / 1000)^2)
    pipe.set_curves(default_curves, op)  # stand-in curves: the transport is under test here
    a = pipe.evaluate(3.0)
    assert (a.depth_average.method, a.depth_average.revolutions) == ('long', 23)
    snap = tsa_snapshot_from_msg(tsa_signal_msg(pipe.last_snapshot))
    assert snap.depth_revolutions == 23 and snap.held_revolutions >= 23
    stage = DiagnoserStage(fast, settings)
    stage.set_curves(default_curves, op)
    b = stage.diagnose(snap, 3.0)
    assert b.depth_average == a.depth_average and b.message == a.message
    x, y = a.estimate.numbers(), b.estimate.numbers()
    for k in x:
        assert x[k] == y[k] or (math.isnan(x[k]) and math.isnan(y[k])), k
    # Without its window the diagnoser cannot read the depth's TSA: it says so, no depth.
    snap.depth_window, snap.depth_revolutions = np.zeros(0, dtype=np.complex128), 0
    with pytest.raises(ValueError, match='depth window'):
        DiagnoserStage(fast, settings, default_curves, op).diagnose(snap, 3.0)


def test_whole_period_depth_once_its_curves_are_ready_the_short_one_until_then(
        rig, default_curves):
    """61 revolutions held at 1000 rpm: the depth wants the 59-revolution detection window.

    Until curves for that average are handed over, the diagnoser inverts the 10-revolution
    TSA on the short curves it has (and says so in ``depth_average``); then the detection
    window on the new ones. The curves stand in (the choice is under test, not the depth).
    """
    from gear_te_monitor.depth_average import order_tsa

    pipe = MonitorPipeline(rig, MonitorSettings())
    for b in EncoderStream(rig, CrackSpec(15, 0.5), batch_size=1800, revolutions=62, seed=6):
        pipe.feed(b)
    pipe.finish()
    snap = pipe.snapshot(1.0)
    assert snap.held_revolutions == 60 and snap.detection.revolutions == 59
    stage = DiagnoserStage(rig, MonitorSettings())
    op = stage.operating_point(speed_rpm=snap.speed_rpm, held=snap.held_revolutions)
    assert op.average == (59, False)
    short_op = op.with_average()
    stage.set_curves(default_curves, short_op)
    a = stage.diagnose(snap, 1.0)
    assert (a.depth_average.method, a.depth_average.revolutions) == ('tsa', 10)
    assert a.estimate.state == CRACK and 'not ready' not in a.message, a.message
    assert stage.operating_point() == op  # still asks for the whole-period curves
    assert stage.depth_curves()[1] == short_op  # the curves in use say so
    stage.set_curves(default_curves, op)
    b = stage.diagnose(snap, 2.0)
    assert (b.depth_average.method, b.depth_average.revolutions) == ('period', 59)
    assert b.depth_average.curves_revolutions == 59
    # the TSA it inverted is the detection window's
    from gear_te_monitor.indicators import indicators
    from gear_te_monitor.tsa import band_limit

    order = MonitorSettings().max_order(rig.pinion.teeth)
    ind = indicators(band_limit(order_tsa(snap.detection.window_mean, rig.encoder.lines), order))
    assert b.estimate.crest_factor == pytest.approx(ind['crest_factor'], rel=1e-12)
    # another speed bin forgets both sets
    stage.set_curves(default_curves, short_op.__class__(1500.0, short_op.power_w))
    assert stage.depth_curves(snap.speed_rpm, snap.held_revolutions)[0] is None
    # a snapshot without that window (an earlier release's): the short average, no fault
    stage.set_curves(default_curves, short_op)
    old = replace(snap, detection=None)
    c = stage.diagnose(old, 3.0)
    assert c.depth_average.method == 'tsa' and c.estimate.state != FAULT, c.message


def test_the_tsa_stage_says_collecting_then_gives_the_tsa_and_its_statistics(rig):
    stage = TeTsaStage(rig, MonitorSettings())
    snaps = []
    for b in EncoderStream(rig, None, batch_size=1800, revolutions=14, seed=2):
        if stage.feed(b):
            snaps.append(stage.snapshot(final=False))
    first = snaps[0]
    assert first.status == STATUS_COLLECTING and first.tsa.size == 0
    assert first.reason == f'collecting {first.revolutions}/10 revolutions'
    ok = [s for s in snaps if s.status == STATUS_OK]
    assert ok and ok[0].revolutions == 10 and ok[0].tsa.size == 3600
    assert ok[0].noise_power.size == 177 and ok[0].detection is not None
    assert ok[0].detection.mean.size == ok[0].detection.variance.size == 172
    assert (ok[0].rig_id, ok[0].lines, ok[0].pinion_teeth, ok[0].gear_teeth) == (
        rig.rig_id, 3600, 44, 59)
    assert 990 < ok[0].speed_rpm < 1010 and ok[0].counters['lost_pulses'] == 0


def good_snapshot(fed):
    return replace(fed.snapshot(final=False))


@pytest.mark.parametrize('change,reason', [
    ({'rig_id': 'rig-b'}, "TSA from rig rig-b, this diagnoser's rig is rezaei2021-table1"),
    ({'lines': 1000}, "TSA of 1000 lines per revolution, this diagnoser's rig has 3600"),
    ({'pinion_teeth': 43}, "TSA of a 43/59 teeth pair, this diagnoser's rig is 44/59"),
    ({'max_order': 50}, "TSA statistics up to order 50, this diagnoser's band is 176"),
    ({'revolutions_target': 20}, "TSA of 20 revolutions, this diagnoser's curves are for 10"),
])
def test_a_tsa_the_diagnoser_cannot_use_is_a_fault_with_its_reason(rig, fed, default_curves,
                                                                  change, reason):
    stage = DiagnoserStage(rig, MonitorSettings(), default_curves)
    assert stage.diagnose(good_snapshot(fed)).estimate.state == CRACK
    a = stage.diagnose(replace(good_snapshot(fed), **change))
    assert a.estimate.state == FAULT and a.message == reason
    assert math.isnan(a.estimate.depth_ratio) and a.estimate.tooth_id == 0


def test_the_tsas_own_state_passes_through(rig, fed):
    stage = DiagnoserStage(rig, MonitorSettings())
    a = stage.diagnose(replace(good_snapshot(fed), status=STATUS_FAULT, tsa=np.zeros(0),
                               reason='input fault: gear encoder silent: no data for 1.2 s'))
    assert a.estimate.state == FAULT
    assert a.message == 'input fault: gear encoder silent: no data for 1.2 s'
    assert math.isnan(a.estimate.depth_ratio)
    c = stage.diagnose(replace(good_snapshot(fed), status=STATUS_COLLECTING, tsa=np.zeros(0),
                               revolutions=3, reason='collecting 3/10 revolutions'))
    assert c.estimate.state == COLLECTING and c.message == 'collecting 3/10 revolutions'

"""depth_average: the depth's average length by speed, its TSA from the long average."""
import math

import numpy as np
import pytest

from gear_rig.rig import load_rig
from gear_te_monitor.depth_average import (
    CORRECTED,
    LONG,
    PERIOD,
    REFERENCE_TIMING_NOISE_S,
    TSA,
    depth_average,
    depth_tsa,
    graduation_free,
    rig_timing_noise,
    rule_revolutions,
    timing_noise,
    window_mean,
)
from gear_te_monitor.detection import OrderAccumulator
from gear_te_monitor.tsa import band_limit, tsa

RIG = load_rig()
M = RIG.encoder.lines
ORDER = 4 * RIG.pinion.teeth


def test_the_rule_keeps_the_snr_of_10_revolutions_at_1000_rpm():
    # noise ~ omega^2 / sqrt(N), signal ~ omega: N ~ omega^2
    assert rule_revolutions(1000.0, 10) == 10
    assert rule_revolutions(600.0, 10) == 10  # never below the monitor's TSA
    assert rule_revolutions(1500.0, 10) == 23  # 22.5 up
    assert rule_revolutions(2000.0, 10) == 40
    assert rule_revolutions(math.nan, 10) == 10


def test_the_rule_follows_the_counter_noise_it_compensates():
    # tau^2 = 1/(6 f^2) + 2 sigma_j^2: the default rig is the reference counter
    assert rig_timing_noise(RIG) == pytest.approx(REFERENCE_TIMING_NOISE_S, rel=1e-12)
    ten = timing_noise(10e6, 1e-9)
    ratio = (ten / REFERENCE_TIMING_NOISE_S) ** 2
    # the tick dominates: 64 x without jitter, the 1 ns jitter (7 % at 80 MHz) makes it 60 x
    assert ratio == pytest.approx((1 / 6e14 + 2e-18) / (1 / 6 / 6.4e15 + 2e-18), rel=1e-12)
    assert 59 < ratio < 61
    assert rule_revolutions(1000.0, 10, timing_noise_s=ten) == math.ceil(10 * ratio)
    assert rule_revolutions(1500.0, 10, timing_noise_s=ten) == math.ceil(22.5 * ratio)
    assert rule_revolutions(1500.0, 10, timing_noise_s=0.0) == 10  # ideal counter
    slow = RIG.with_values({'encoder.clock_hz': 10e6})
    rng = np.random.default_rng(3)
    acc, _ = accumulator(40, rng)
    got = depth_average(slow, 1000.0, 10, acc.count, ORDER, M)  # every held revolution
    assert (got.method, got.revolutions, got.wanted) == (LONG, 40, math.ceil(10 * ratio))
    assert depth_average(RIG, 1000.0, 10, acc.count, ORDER, M).method == TSA
    with pytest.raises(ValueError):
        timing_noise(-1.0, 1e-9)


def accumulator(n, rng, pattern=None):
    acc = OrderAccumulator(60, np.arange(ORDER + 1))
    revs = []
    for _ in range(n):
        r = rng.normal(0.0, 1e-3, M) + (0 if pattern is None else pattern)
        revs.append(r)
        acc.add(r, 1500.0 * 2 * math.pi / 60)
    return acc, np.array(revs)


def test_the_depth_averages_what_the_stream_holds_up_to_the_rule():
    rng = np.random.default_rng(1)
    acc, _ = accumulator(15, rng)
    got = depth_average(RIG, 1500.0, 10, acc.count, ORDER, M)
    assert (got.method, got.revolutions, got.curves_revolutions, got.wanted) == (LONG, 15, 15, 23)
    acc, _ = accumulator(30, rng)
    assert depth_average(RIG, 1500.0, 10, acc.count, ORDER, M).revolutions == 23
    assert depth_average(RIG, 1000.0, 10, acc.count, ORDER, M).method == TSA
    assert depth_average(RIG, 1500.0, 10, 0, ORDER, M).method == TSA  # no long average
    assert depth_average(RIG, 1500.0, 10, acc.count, 0, M).method == TSA  # raw TSA: not rebuilt


def test_a_whole_hunting_period_held_gives_the_whole_period_depth():
    # 44/59 teeth: the period is 59 revolutions; the depth then reads all of them, at
    # every speed (more than the rule's 10 or 23), on curves of 59 revolutions
    rng = np.random.default_rng(4)
    acc, revs = accumulator(60, rng)
    for speed, rule in ((1000.0, 10), (1500.0, 23)):
        got = depth_average(RIG, speed, 10, acc.count, ORDER, M)
        assert (got.method, got.revolutions, got.curves_revolutions, got.wanted) == (
            PERIOD, 59, 59, rule)
        assert got.from_detection_window and not got.corrected
    # the short average the diagnoser falls back on while those curves are built
    assert depth_average(RIG, 1000.0, 10, acc.count, ORDER, M, whole_periods=False).method == TSA
    short = depth_average(RIG, 1500.0, 10, acc.count, ORDER, M, whole_periods=False)
    assert (short.method, short.revolutions) == (LONG, 23)
    acc58, _ = accumulator(58, rng)  # one short of a period: the rule's average
    assert depth_average(RIG, 1000.0, 10, acc58.count, ORDER, M).method == TSA
    avg = depth_average(RIG, 1000.0, 10, acc.count, ORDER, M)
    x = depth_tsa(avg, window_mean(acc, avg.revolutions), RIG, M)
    np.testing.assert_allclose(x, band_limit(tsa(revs[-59:]), ORDER), atol=1e-15)


def test_the_long_tsa_is_the_band_limited_tsa_of_the_last_revolutions():
    rng = np.random.default_rng(2)
    acc, revs = accumulator(30, rng)
    avg = depth_average(RIG, 1500.0, 10, acc.count, ORDER, M)
    x = depth_tsa(avg, window_mean(acc, avg.revolutions), RIG, M)
    np.testing.assert_allclose(x, band_limit(tsa(revs[-23:]), ORDER), atol=1e-15)


def test_the_corrected_tsa_removes_the_baseline_at_every_order(tmp_path):
    from test_detection import calibrated_rig

    class Baseline:  # what calibrate measured: a healthy TSA holding the pattern
        tsa = None
        revolutions = 119

    rng = np.random.default_rng(3)
    theta = 2 * np.pi * (np.arange(M) + 0.5) / M
    pattern = 2e-3 * np.sin(7 * theta) + 1e-3 * np.cos(44 * theta)  # non-mesh and mesh order
    Baseline.tsa = pattern.copy()
    cal = calibrated_rig(RIG, Baseline, tmp_path / 'cal.yaml')
    acc, revs = accumulator(60, rng, pattern)
    avg = depth_average(cal, RIG.operation.pinion_speed_rpm, 10, acc.count, ORDER, M)
    assert avg.method == CORRECTED and avg.revolutions == 59  # one whole hunting period
    assert avg.curves_revolutions == round(1 / (1 / 59 + 1 / 119))
    model0 = np.cos(3 * theta)
    x = depth_tsa(avg, window_mean(acc, avg.revolutions), cal, M, model0)
    noise = band_limit(tsa(revs[-59:]) - pattern, ORDER)
    np.testing.assert_allclose(x, model0 + noise, atol=1e-12)
    # another speed than the baseline's: no correction, the pattern stays (and says so)
    assert depth_average(cal, 1.02 * RIG.operation.pinion_speed_rpm, 10, acc.count, ORDER,
                         M).method != CORRECTED
    with pytest.raises(ValueError, match='healthy TSA'):
        depth_tsa(avg, window_mean(acc, avg.revolutions), cal, M)


def test_graduation_free_drops_the_calibration_and_the_line_errors(tmp_path):
    from test_detection import calibrated_rig

    class Baseline:
        tsa = np.zeros(M)
        revolutions = 20

    base = RIG.with_values({'encoder.graduation_error': 5e-6})
    cal = calibrated_rig(base, Baseline, tmp_path / 'cal.yaml')
    bare = graduation_free(cal)
    assert bare.calibration is None and bare.encoder.graduation_error == 0.0
    assert bare.fingerprint() == RIG.fingerprint()

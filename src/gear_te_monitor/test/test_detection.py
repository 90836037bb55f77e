"""Crack detection by the long average (issue 10 item 4): the statistic and the pipeline.

The statistic's tolerances follow from its definition: for a healthy TSA each tooth's z is
N(0, 1) (Student t with the pooled variance's dof), so over many pure-noise trials its mean is
0 and its std 1 to within the sampling error; a signature of known whitened size gives z of
that size. The pipeline cases are a small fixed sample of the bench's trials
(bench/bench_detection.py prints the rates over 40 seeds and 200 healthy trials): at 1000 rpm
with the default 80 MHz chain and 60 revolutions, a 0.2-deep crack on teeth 1, 15 and 44 is
found with the exact tooth, healthy gears stay healthy, a speed change restarts the long
average, and a pinion graduation error without a baseline is not reported as a crack.
"""
import math

import numpy as np
import pytest

from gear_msgs_py.estimate import CRACK, HEALTHY
from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.stiffness import CrackSpec
from gear_te_monitor.detection import (
    DETECT_FALSE_ALARM,
    NOISE_BAND,
    OrderAccumulator,
    detect,
    detection_orders,
    matched_threshold,
    tooth_shifts,
)
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

N1, M, K_MAX = 44, 3600, 176


def noise_coefficients(rng, n, orders, sigma=1.0):
    """Order coefficients of n revolutions of white noise (sample std sigma)."""
    return np.fft.rfft(rng.standard_normal((n, M)) * sigma, axis=1)[:, orders]


def a_signature(orders):
    """A smooth, localised test signature (a Gaussian pulse on tooth 15's angle)."""
    theta = (np.arange(M) + 0.5) * 2 * math.pi / M
    pulse = np.exp(-0.5 * ((theta - 2.1) / 0.05) ** 2)
    return np.fft.rfft(pulse)[orders]


def test_the_statistic_is_standard_normal_on_noise_and_never_alarms():
    rng = np.random.default_rng(1)
    orders = detection_orders(N1, K_MAX, M)
    sig = a_signature(orders)
    zs, alarms = [], 0
    for _ in range(300):
        c = noise_coefficients(rng, 20, orders)
        var = np.sum(np.abs(c - c.mean(0)) ** 2, axis=0) / 19 / 20
        mean = c.mean(0)
        shifted = tooth_shifts(sig, orders, N1)
        half = var / 2
        zs.append(np.sum((np.conj(shifted[14]) * mean).real / half)
                  / np.sqrt(np.sum(np.abs(shifted[14]) ** 2 / half)))
        alarms += detect(c, N1, orders, sig).detected
    zs = np.asarray(zs)
    # 300 draws: the mean of N(0,1) is within 4/sqrt(300) = 0.23, the std within ~0.2.
    assert abs(zs.mean()) < 0.23
    assert zs.std() == pytest.approx(1.0, abs=0.2)
    assert alarms == 0   # P(any of 300) <= 300 * 1e-6


def test_a_signature_of_known_size_is_found_on_its_tooth():
    rng = np.random.default_rng(2)
    orders = detection_orders(N1, K_MAX, M)
    sig = a_signature(orders)
    n, sigma = 30, 1.0
    c = noise_coefficients(rng, n, orders, sigma)
    # Whitened size of the signature: sqrt(sum |S|^2 / (v/2)), v = M sigma^2 / n.
    size = math.sqrt(np.sum(np.abs(sig) ** 2) / (M * sigma ** 2 / n / 2))
    target = 12.0
    on_tooth_7 = tooth_shifts(sig, orders, N1)[6] * (target / size)
    d = detect(c + on_tooth_7[None, :], N1, orders, sig)
    assert d.detected and not d.pattern
    assert d.best_tooth == 7
    assert d.statistic == pytest.approx(target, abs=4.0)   # +- 4 sigma of the noise
    assert d.threshold == pytest.approx(
        matched_threshold(DETECT_FALSE_ALARM, N1, 2 * (n - 1) * NOISE_BAND))


def test_a_pattern_the_signature_does_not_explain_is_not_a_crack():
    rng = np.random.default_rng(3)
    orders = detection_orders(N1, K_MAX, M)
    c = noise_coefficients(rng, 30, orders)
    pattern = rng.standard_normal(orders.size) * 3.0 * math.sqrt(M / 30)  # 3 sigma per order
    d = detect(c + pattern[None, :], N1, orders, a_signature(orders))
    assert d.pattern
    assert d.energy > d.energy_threshold


def test_the_long_average_restarts_on_a_speed_change():
    acc = OrderAccumulator(60, np.arange(5))
    rev = np.ones(M)
    for _ in range(40):
        acc.add(rev, 104.72)
    assert acc.count == 40
    acc.add(rev, 104.72 * 1.004)   # within 0.5 %: the same operating point
    assert acc.count == 41 and acc.resets == 0
    acc.add(rev, 115.0)
    assert acc.count == 1 and acc.resets == 1


@pytest.fixture(scope='module')
def rig():
    return load_rig()


def run(rig, crack, seed, revolutions=61, speed_change_at=None):
    pipe = MonitorPipeline(rig, MonitorSettings())
    stream = EncoderStream(rig, crack, batch_size=1800, revolutions=revolutions, seed=seed)
    for b in stream:
        pipe.feed(b)
    return pipe, pipe.evaluate()


@pytest.mark.parametrize('tooth', [1, 15, 44])
def test_a_0_2_crack_at_1000_rpm_is_found_over_60_revolutions(rig, tooth):
    pipe, a = run(rig, CrackSpec(tooth, 0.2), seed=900 + tooth)
    assert pipe.detector.count == 60
    assert a.estimate.state == CRACK, a.message
    assert a.estimate.tooth_id == tooth, a.message
    assert a.detection.statistic > a.detection.threshold


@pytest.mark.parametrize('seed', [11, 12, 13])
def test_healthy_stays_healthy_over_60_revolutions(rig, seed):
    _, a = run(rig, None, seed)
    assert a.estimate.state == HEALTHY, a.message
    assert 'no crack signature over 59 revolutions' in a.message


# -- 600 rpm: the 37 ppm clock counts whole ticks per revolution (counter_pattern) ---------


@pytest.mark.parametrize('seed', [31, 32])
def test_at_600_rpm_the_repeating_counter_pattern_is_noise_not_a_pattern(rig, seed):
    """At 600 rpm the quantisation pattern repeats every revolution (8,000,296 ticks).

    The revolution scatter does not see it; without the counter's pattern in the noise the
    healthy gear read "graduation error or run-out suspected" (200 of 200 bench trials).
    """
    _, a = run(rig.with_values({'operation.pinion_speed_rpm': 600.0}), None, seed)
    assert a.estimate.state == HEALTHY, a.message
    assert not a.detection.pattern, a.message
    assert 'no crack signature over 59 revolutions' in a.message


@pytest.mark.parametrize('tooth', [1, 44])
def test_at_600_rpm_a_0_2_crack_is_found_on_its_tooth(rig, tooth):
    """Before the counter's pattern was modelled, 3 of 40 bench seeds (37 read "pattern")."""
    _, a = run(rig.with_values({'operation.pinion_speed_rpm': 600.0}), CrackSpec(tooth, 0.2),
               seed=950 + tooth)
    assert a.estimate.state == CRACK, a.message
    assert a.estimate.tooth_id == tooth, a.message
    assert not a.detection.pattern


def test_a_graduation_pattern_without_a_baseline_is_no_crack_and_no_depth(rig):
    r = rig.with_values({'encoder.graduation_error': 5e-6})
    _, a = run(r, None, 21)
    assert a.estimate.state == HEALTHY, a.message
    assert math.isnan(a.estimate.depth_ratio) and a.estimate.tooth_id == 0
    assert 'graduation error or run-out suspected: calibrate' in a.message


# -- a healthy baseline removes the pinion encoder's graduation pattern (issue 10 item 3) ----

GRADUATION = 5e-6   # rad rms on both encoders, the case


def calibrated_rig(base, baseline, path, rig_id=None):
    """``base`` with a calibration section whose baseline is ``baseline`` (no fit needed)."""
    import yaml

    from gear_rig.calibration import baseline_sha256, write_baseline
    from gear_rig.rig import load_rig as load

    bl = path.with_suffix('.baseline.npz')
    write_baseline(bl, baseline.tsa, lines=base.encoder.lines, pinion_teeth=base.pinion.teeth,
                   gear_teeth=base.gear.teeth, pinion_speed_rpm=base.operation.pinion_speed_rpm,
                   power=base.operation.power, revolutions=baseline.revolutions,
                   rig_id=base.rig_id if rig_id is None else rig_id)
    doc = base.to_dict()
    doc['calibration'] = {
        'status': 'ok', 'residual': 0.0, 'noise_floor': 0.0, 'threshold': 0.0,
        'te_mode': base.model.te_mode, 'coupling': base.model.coupling, 'parameters': {},
        'operating_point': {'pinion_speed_rpm': base.operation.pinion_speed_rpm,
                            'power': base.operation.power},
        'recording': {'name': 'healthy', 'sha256': '0' * 64},
        'baseline': {'file': bl.name, 'sha256': baseline_sha256(baseline.tsa),
                     'revolutions': baseline.revolutions},
        'base_rig': '', 'warning': ''}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load(path)


@pytest.fixture(scope='module')
def graduated(rig, tmp_path_factory):
    from gear_te_monitor.calibration import healthy_baseline

    base = rig.with_values({'encoder.graduation_error': GRADUATION})
    stream = EncoderStream(base, None, batch_size=1800, revolutions=61, seed=1)
    baseline = healthy_baseline(list(stream), base, 10)
    d = tmp_path_factory.mktemp('graduated')
    return base, baseline, calibrated_rig(base, baseline, d / 'cal.yaml'), d


def test_with_the_encoders_baseline_a_graduated_healthy_gear_reads_healthy(graduated):
    base, _, cal, _ = graduated
    _, before = run(base, None, 3)
    assert 'graduation error or run-out suspected' in before.message
    _, a = run(cal, None, 3)
    assert a.estimate.state == HEALTHY, a.message
    assert 'no crack signature over 59 revolutions' in a.message
    # The pattern is gone: the energy left is that of noise (below its own threshold).
    assert a.detection.energy < a.detection.energy_threshold


def test_behind_a_baseline_the_long_average_holds_two_hunting_periods(rig, graduated):
    from gear_te_monitor.detection import long_average_revolutions
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

    _, _, cal, _ = graduated
    assert long_average_revolutions(60, rig) == 60  # no calibration: as requested
    assert long_average_revolutions(60, cal) == 2 * 59  # the block noise needs two periods
    assert long_average_revolutions(200, cal) == 200 and long_average_revolutions(0, cal) == 0
    assert MonitorPipeline(cal, MonitorSettings()).detector.capacity == 118


def test_the_baseline_is_not_subtracted_at_another_speed(graduated):
    _, _, cal, _ = graduated
    _, a = run(cal.with_values({'operation.pinion_speed_rpm': 1100.0}), None, 3)
    assert 'graduation error or run-out suspected' in a.message


def test_a_baseline_of_other_encoders_is_refused_with_one_line(graduated):
    from gear_rig.schema import RigError

    base, baseline, _, d = graduated
    with pytest.raises(RigError) as exc:
        calibrated_rig(base, baseline, d / 'other.yaml', rig_id='another-rig')
    msg = str(exc.value)
    assert '\n' not in msg
    assert "measured on rig 'another-rig' (other encoders)" in msg or \
        'measured on rig another-rig (other encoders)' in msg


def test_over_whole_hunting_periods_a_gear_synchronous_term_is_not_noise():
    """A gear-synchronous term is noise to the revolution scatter, not to whole periods.

    A term rotating by 2 pi N1/N2 per revolution (the gear encoder's pattern seen from the
    pinion) cancels from the mean over 59 revolutions and inflates the revolution scatter,
    not the scatter of whole hunting periods.
    """
    from gear_te_monitor.detection import block_noise, hunting_period, pooled_noise

    rng = np.random.default_rng(4)
    period = hunting_period(44, 59)
    assert period == 59
    n, k = 4 * period, 176
    noise = (rng.standard_normal((n, k)) + 1j * rng.standard_normal((n, k))) / math.sqrt(2)
    gear = 10.0 * np.exp(2j * math.pi * np.outer(np.arange(n), np.ones(k)) * 44 / 59)
    c = noise + gear
    mean, v_block, dof = block_noise(c, period, band=44)
    v_rev, _ = pooled_noise(c)
    true = 1.0 / n                        # unit complex variance per revolution, mean of n
    assert np.median(v_block) == pytest.approx(true, rel=0.35)   # 3 dof x 44 orders
    assert np.median(v_rev) > 50 * true
    assert np.max(np.abs(mean - noise.mean(axis=0))) < 1e-9     # the gear term cancels


def test_with_the_baseline_a_0_4_crack_behind_5e_6_graduation_is_found(graduated):
    """Two hunting periods (118 revolutions): tooth exact; healthy stays healthy."""
    _, _, cal, _ = graduated
    settings = MonitorSettings(detect_revolutions=118)

    def diagnose(crack, seed):
        pipe = MonitorPipeline(cal, settings)
        for b in EncoderStream(cal, crack, batch_size=1800, revolutions=119, seed=seed):
            pipe.feed(b)
        return pipe.evaluate()

    a = diagnose(CrackSpec(15, 0.4), 4)
    assert a.estimate.state == CRACK, a.message
    assert a.estimate.tooth_id == 15, a.message
    h = diagnose(None, 7)
    assert h.estimate.state == HEALTHY, h.message
    assert 'no crack signature over 118 revolutions' in h.message


def test_newest_coefficients_oldest_first_across_the_ring() -> None:
    acc = OrderAccumulator(4, np.arange(6))
    revs = [np.cos(np.arange(64) * 2 * np.pi / 64 * (1 + i)) + i for i in range(6)]
    for r in revs:
        acc.add(r)
    full = np.array([np.fft.rfft(r)[:6] for r in revs])
    np.testing.assert_array_equal(acc.newest(3, 5), full[3:])
    np.testing.assert_array_equal(acc.newest(3, 2), full[3:, :3])
    assert acc.newest(5, 5) is None          # only 4 held
    assert acc.newest(2, 6) is None          # order 6 not stored
    assert OrderAccumulator(4, np.arange(1, 6)).newest(1, 3) is None  # not orders 0, 1, ...


def test_the_speeds_come_oldest_first_across_the_ring() -> None:
    # the counter's pattern fits a line through the running tick count: order matters
    acc = OrderAccumulator(4, np.arange(3), speed_tolerance=0.5)
    for i in range(6):
        acc.add(np.ones(16), 100.0 + i)
    np.testing.assert_array_equal(acc.ordered_speeds, [102.0, 103.0, 104.0, 105.0])
    acc.reset()
    acc.add(np.ones(16), 100.0)
    np.testing.assert_array_equal(acc.ordered_speeds, [100.0])


def test_pipeline_long_average_holds_the_tsa_revolutions_spectra() -> None:
    """What the tooth scores' noise reuses is the rfft of the short TSA's revolutions."""
    rig = load_rig()
    pipe = MonitorPipeline(rig, MonitorSettings())
    for b in EncoderStream(rig, CrackSpec(15, 0.5), batch_size=1800, revolutions=14, seed=2):
        pipe.feed(b)
    n, top = pipe.accumulator.count, MonitorSettings().max_order(rig.pinion.teeth)
    assert n == 10
    spectra = pipe.detector.newest(n, top)
    assert spectra is not None
    expected = np.fft.rfft(pipe.accumulator.revolutions, axis=1)[:, :top + 1]
    np.testing.assert_array_equal(spectra, expected)

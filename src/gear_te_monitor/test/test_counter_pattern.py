"""The counter's repeating quantisation pattern (gear_te_monitor.counter_pattern).

Analytic cases of the sawtooth sum (model.md 5: the error of a floor quantiser is a
sawtooth of the phase, variance 1/12 tick^2), the tick count measured from revolution
durations, and a check against the chain: at 600 rpm the 37 ppm clock counts exactly
8,000,296 ticks per revolution, so the TSA keeps the pattern the revolution scatter misses.
"""
import math

import numpy as np
import pytest

from gear_te_monitor.counter_pattern import (
    HARMONICS,
    coherent_share,
    order_variance,
    pattern_variance,
    ticks_per_revolution,
    unseen_variance,
)

TAIL = 1.0 / (2 * math.pi ** 2 * HARMONICS)
"""Bound on the harmonics not summed, sum_{m > H} 1/(2 pi^2 m^2) < 1/(2 pi^2 H) [ticks^2]."""


def test_a_pattern_that_does_not_drift_keeps_the_full_quantisation_variance():
    for n in (1, 10, 59):
        assert 1 / 12 - TAIL < coherent_share(0.0, n, 0.0) < 1 / 12


def test_half_a_tick_per_revolution_over_two_revolutions_halves_the_step():
    # odd harmonics cancel between the two phases: a quantiser of half the step, (1/2)^2/12;
    # the even harmonics m = 2j not summed, j > H/2, add up to less than TAIL / 2
    assert 1 / 48 - TAIL / 2 < coherent_share(0.5, 2, 0.0) < 1 / 48


def test_jitter_damps_each_harmonic_by_its_characteristic_function():
    sigma = 0.08   # 1 ns at 80 MHz [ticks]
    m = np.arange(1, HARMONICS + 1)
    expected = np.sum(np.exp(-4 * math.pi ** 2 * m ** 2 * sigma ** 2) / (2 * math.pi ** 2 * m ** 2))
    assert coherent_share(0.0, 20, sigma) == pytest.approx(expected, rel=1e-12)
    assert coherent_share(0.0, 20, sigma) < 0.55 / 12


def test_what_the_scatter_misses():
    # no drift: the scatter sees nothing of the pattern, the TSA holds all of it
    assert unseen_variance(0.0, 59, 1, 0.0) == pytest.approx(coherent_share(0.0, 59, 0.0))
    assert unseen_variance(0.0, 59, 1, 0.0) > 1 / 12 - TAIL
    # an even drift over a tick (1000 rpm, 80 MHz: 0.6 per revolution, 1 ns jitter): the
    # scatter over-counts, nothing is added
    assert unseen_variance(0.6, 59, 1, 0.08) == 0.0
    # one block: no scatter, nothing to compare with
    assert unseen_variance(0.0, 59, 59, 0.0) == 0.0


def test_the_tick_count_per_revolution_is_measured_from_the_durations():
    f = 80e6
    true_c = 4_800_177.6                       # 1000 rpm at 37 ppm
    x = 0.37 + true_c * np.arange(61)
    counts = np.diff(np.floor(x))              # whole ticks per revolution
    speeds = 2 * math.pi * f / counts
    c = ticks_per_revolution(speeds, f)
    assert c == pytest.approx(true_c, abs=1.5 / 60 ** 1.5)
    assert ticks_per_revolution(2 * math.pi * f / np.full(20, 8_000_296.0), f) == 8_000_296.0
    # durations that are not whole ticks of this clock, or a wandering speed: no pattern
    assert ticks_per_revolution(2 * math.pi * f / (counts + 0.3), f) is None
    assert ticks_per_revolution(2 * math.pi * f / (counts + np.arange(60) % 4), f) is None
    assert ticks_per_revolution(speeds[:1], f) is None


def test_the_pattern_in_te_speed_is_the_differenced_edge_error():
    # a = R_p Omega^2 L / (2 pi f_c) m/s per tick; order k of an M-sample white difference
    k = np.array([1, 900, 1800])
    v = order_variance(1.0, k, 3600, 3600, 100.0, 0.03, 80e6)
    a = 0.03 * 100.0 ** 2 * 3600 / (2 * math.pi * 80e6)
    assert v == pytest.approx(3600 * a * a * 4 * np.sin(math.pi * k / 3600) ** 2, rel=1e-12)
    assert v[2] == pytest.approx(4 * 3600 * a * a, rel=1e-12)


@pytest.fixture(scope='module')
def at_600_rpm():
    from gear_rig.rig import load_rig
    from gear_sim.encoder import CounterSettings, EncoderStream
    from gear_te_monitor.te import te_speed_revolutions

    rig = load_rig().with_values({'operation.pinion_speed_rpm': 600.0})
    g = rig.geometry

    def revolutions(counter, seed, n=59):
        batches = {'pinion': [], 'gear': []}
        for b in EncoderStream(rig, None, batch_size=3600, revolutions=n + 1, seed=seed,
                               counter=counter):
            batches[b.encoder_id].append(b)
        res = te_speed_revolutions(batches['pinion'], batches['gear'], g.rb1, g.rb2,
                                   lines_pinion=rig.encoder.lines,
                                   lines_gear=rig.encoder.lines)
        return res.te_speed[-n:], res.mean_speed_rad_s[-n:]

    return rig, revolutions, CounterSettings


def test_at_600_rpm_the_tsa_holds_the_pattern_the_scatter_misses(at_600_rpm):
    """The TSA's deviation from the noise-free TSA over the detection band, 6 seeds.

    The model is the expectation for line phases spread uniformly over a tick; the chain's
    are a deterministic sequence (2222.308 ticks per line), so per band of orders it holds
    0.4-1.3 of the model. Over the whole band: within a factor 1.5 either way. The
    revolution scatter alone accounts for under a fifth of it.
    """
    from gear_te_monitor.detection import detection_orders, order_coefficients, pooled_noise

    rig, revolutions, counter_settings = at_600_rpm
    orders = detection_orders(44, 176, rig.encoder.lines)
    ideal, _ = revolutions(counter_settings.ideal(), 1)
    reference = order_coefficients(ideal, orders).mean(axis=0)
    counter = counter_settings.from_rig(rig)
    measured, scatter, model = 0.0, 0.0, 0.0
    for seed in range(6):
        te, speeds = revolutions(counter, 200 + seed)
        c = order_coefficients(te, orders)
        measured += np.sum(np.abs(c.mean(axis=0) - reference) ** 2)
        v, _ = pooled_noise(c)
        scatter += np.sum(v)
        extra = pattern_variance(speeds, 1, orders, rig.encoder.lines, rig.encoder.lines,
                                 rig.geometry.rb1, rig.encoder.clock_hz, rig.encoder.jitter_s)
        assert extra is not None
        model += np.sum(extra)
    assert scatter < 0.2 * measured
    assert 1 / 1.5 < measured / (scatter + model) < 1.5

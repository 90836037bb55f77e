"""The growth-rate interval: correlated window noise and the curves' shared error."""
import math

import numpy as np
import pytest

from gear_te_monitor.curves_build import DEFAULT_DEPTHS
from gear_te_monitor.growth_rate import (
    CURVE_SEEDS,
    Z95,
    fit_growth_rate,
    newey_west_lags,
    row_sigma,
)
from gear_te_monitor.monotone import SMOOTH_WINDOW, local_quadratic

RATE_H = 2.7  # the acceptance case's rate [1/h]
T = np.arange(0.0, 480.0, 0.6)  # the last half of its windows: 10 revolutions at 1000 rpm
Q = 0.45 + RATE_H / 3600.0 * T  # true depth over the fitted span
SIGMA = 0.03 - 0.02 * (Q - 0.45) / 0.45  # one window's depth spread, 0.03 -> 0.01


def covered(rates: list) -> int:
    return sum(g.low <= RATE_H <= g.high for g in rates)


def test_interval_holds_the_truth_under_correlated_window_noise():
    """AR(1) residuals (phi 0.5): independent-residual intervals would cover about 60 %."""
    rng = np.random.default_rng(7)
    fits = []
    for _ in range(200):
        w = rng.normal(0.0, 0.02, T.size)
        e = np.zeros(T.size)
        for i in range(T.size):
            e[i] = (0.5 * e[i - 1] if i else 0.0) + w[i]
        fits.append(fit_growth_rate(T, Q + e))
    assert newey_west_lags(T.size) == 6
    assert covered(fits) >= 160  # about 86 % expected with 6 lags; binomial sd 2.5 %


def test_interval_holds_the_truth_when_windows_share_revolutions():
    """Whole-period depths (59 revolutions) every 10 share revolutions with 5 neighbours.

    Means over 6 windows of white noise, 50 points (the compressed endurance schedule's last
    half): Newey-West alone covered about 66 %; with the overlap's known correlation the
    interval covers about 90 %. Windows that only abut change nothing.
    """
    rng = np.random.default_rng(9)
    t = np.arange(50) * 0.6
    q = 0.45 + 40.5 / 3600.0 * t
    inside = 0
    for _ in range(400):
        w = rng.normal(0.0, 0.01, t.size + 5)
        e = np.convolve(w, np.ones(6) / math.sqrt(6), mode='valid')  # 6 windows share
        g = fit_growth_rate(t, q + e, windows_s=np.full(t.size, 6 * 0.6))
        inside += g.low <= 40.5 <= g.high
        assert fit_growth_rate(t, q + e, windows_s=np.full(t.size, 0.6)) == \
            fit_growth_rate(t, q + e)
    assert inside >= 0.85 * 400, inside  # stated 90 %; binomial sd 1.5 %


def test_interval_holds_the_curves_shared_error():
    """Every trial draws its own curves: grid means of 10 seeds, smoothed as the fit does.

    The error is the same for every window at one depth, so only the curves' part of the
    interval covers it (without it: about 40 %).
    """
    rng = np.random.default_rng(8)
    smoother = local_quadratic(DEFAULT_DEPTHS, SMOOTH_WINDOW)
    s_grid = np.interp(DEFAULT_DEPTHS, Q, SIGMA)
    with_curves, noise_only = [], []
    for _ in range(200):
        grid_err = smoother @ (rng.normal(size=DEFAULT_DEPTHS.size) * s_grid
                               / math.sqrt(CURVE_SEEDS))
        d = Q + np.interp(Q, DEFAULT_DEPTHS, grid_err) + rng.normal(0.0, 1.0, T.size) * SIGMA
        with_curves.append(fit_growth_rate(T, d, sigmas=SIGMA))
        noise_only.append(fit_growth_rate(T, d))
    assert 170 <= covered(with_curves) <= 195  # 90 % expected
    assert covered(noise_only) < 120
    g = with_curves[0]
    assert g.curves_sigma > 2 * g.noise_sigma  # the curves' part dominates here
    half = g.high - g.per_hour
    assert half == pytest.approx(g.per_hour - g.low, rel=1e-12)
    assert half > 1.6 * math.hypot(g.noise_sigma, g.curves_sigma)


def test_row_sigma_is_the_interval_over_two_z95():
    assert row_sigma(0.5, 0.5 + 2 * Z95 * 0.03) == pytest.approx(0.03, rel=1e-12)


def test_json_carries_both_parts():
    d = fit_growth_rate(T, Q, sigmas=SIGMA).to_json_dict()
    assert {'per_hour', 'low', 'high', 'noise_sigma', 'curves_sigma'} <= set(d)
    assert d['curves_sigma'] > 0 and d['low'] < RATE_H < d['high']


def test_the_interval_quantile_is_scipys_student_t_bit_for_bit():
    # fit_growth_rate calls scipy.stats.t.ppf's kernel (special.stdtrit) directly, once per
    # live diagnosis: the same quantile for every degrees of freedom a fit can have.
    from scipy.special import stdtrit
    from scipy.stats import t as student_t

    for dof in range(1, 3000):
        assert float(stdtrit(dof, 0.95)) == float(student_t.ppf(0.95, dof)), dof


@pytest.mark.parametrize('windows', ['whole_period', 'abutting', 'mixed', 'one_unknown',
                                     'falling'])
def test_stream_fits_what_the_refit_fits(windows):
    """GrowthStream's running sums give the direct fit of the selection at every point.

    Rows every revolution with 59-revolution windows (58 overlapping neighbours), windows
    that abut, whole periods alternating with single revolutions, and one window unknown
    (Newey-West alone while it is in the span, and a few spreads unknown), and a depth
    that falls (the fitted depth decreasing in time, the curves' part read backwards).
    The fitted line stays within the curves' depths (beyond them the refit's spread at a
    grid end is that of whichever clipped point its argsort puts last). The tolerance 1e-7
    is numerical: the sums of products in x lose up to about 1e-9 to cancellation (the
    rate is shown to 3 digits); a wrong term or a pair counted twice is off by percent.
    """
    from gear_te_monitor.growth_rate import GrowthStream, refit_growth_rate

    rng = np.random.default_rng(11)
    m = 1500
    t = 500.0 + np.cumsum(rng.uniform(0.055, 0.065, m))
    d = 0.2 + 0.5 * (t - t[0]) / (t[-1] - t[0]) + 0.005 * rng.standard_normal(m)
    sg = 0.005 + 0.01 * rng.uniform(size=m)
    if windows == 'one_unknown':
        sg[[3, 400, 401, 1200]] = np.nan
    if windows == 'falling':
        d = 0.7 - 0.5 * (t - t[0]) / (t[-1] - t[0]) + 0.005 * rng.standard_normal(m)
    w = {'whole_period': np.full(m, 59 * 0.06), 'abutting': np.diff(t, prepend=t[0] - 0.06),
         'mixed': np.where(np.arange(m) % 300 < 150, 59 * 0.06, 0.06),
         'one_unknown': np.where(np.arange(m) == 700, np.nan, 59 * 0.06),
         'falling': np.full(m, 59 * 0.06)}[windows]
    stream = GrowthStream()
    fitted = 0
    for i in range(m):
        stream.append(t[i], d[i], sg[i], w[i])
        if i % 37 and i != m - 1:
            continue
        got = stream.fit()
        want = refit_growth_rate(t[:i + 1], d[:i + 1], sigmas=sg[:i + 1],
                                 windows_s=w[:i + 1])
        assert (got is None) == (want is None)
        if want is None:
            continue
        fitted += 1
        assert (got.points, got.start_s, got.end_s) == (want.points, want.start_s, want.end_s)
        for key in ('per_hour', 'low', 'high', 'noise_sigma', 'curves_sigma'):
            assert getattr(got, key) == pytest.approx(getattr(want, key), rel=1e-7), key
    assert fitted >= 40


def test_stream_refuses_points_out_of_order():
    from gear_te_monitor.growth_rate import GrowthStream

    stream = GrowthStream()
    stream.append(1.0, 0.3, 0.01, 0.6)
    with pytest.raises(ValueError):
        stream.append(1.0, 0.31, 0.01, 0.6)
    with pytest.raises(ValueError):
        stream.append(2.0, math.nan, 0.01, 0.6)

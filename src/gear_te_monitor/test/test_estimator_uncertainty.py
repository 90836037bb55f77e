"""Honest numbers (issue 9, item 4): monotone fit, 90 % interval, resolution and flags.

Synthetic curves with a known spread and slope; the figures each test expects follow from
the rules stated in :mod:`gear_te_monitor.estimator` (module docstring), computed here
independently of the code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm
from scipy.stats import t as student_t

from gear_te_monitor.curves import DEFAULT_DEPTHS
from gear_te_monitor.estimator import (
    CONSISTENCY_FALSE_REJECT,
    FAMILY_CORRELATION_FLOOR,
    IndicatorCurves,
    estimate_depth,
    gls_combine,
)
from gear_te_monitor.indicators import INDICATOR_KEYS
from gear_te_monitor.monotone import (
    SLOPE_STEP,
    SPREAD_WINDOW,
    Z90,
    invert_curve,
    isotonic_increasing,
    monotone_fit,
)

Q = DEFAULT_DEPTHS
N_SEEDS = 5
DOF = (N_SEEDS - 1) * (2 * SPREAD_WINDOW + 1)
T90 = float(student_t.ppf(0.95, DOF))


def linear_curves(sigma: float = 0.02, sa_slope: float = 0.0,
                  correlation: np.ndarray | None = None) -> IndicatorCurves:
    """Straight curves with constant spreads.

    CF/IF/CLF = a + b q (b = 1, 1.2, 1.3), spread proportional to b (one depth spread);
    S_r flat; S_alpha 1.7 + sa_slope q with spread sigma.
    """
    values = {"crest_factor": 1.5 + 1.0 * Q, "impulse_factor": 1.7 + 1.2 * Q,
              "clearance_factor": 1.9 + 1.3 * Q, "s_r": np.full(Q.size, 0.1),
              "s_alpha": 1.7 + sa_slope * Q}
    spread = {"crest_factor": np.full(Q.size, sigma),
              "impulse_factor": np.full(Q.size, 1.2 * sigma),
              "clearance_factor": np.full(Q.size, 1.3 * sigma), "s_r": np.full(Q.size, 0.002),
              "s_alpha": np.full(Q.size, sigma)}
    return IndicatorCurves(Q, values, {"source": "synthetic"}, spread, correlation, N_SEEDS)


# Variance of a 5-point quadratic (Savitzky-Golay) smoother's output over that of its
# inputs: sum of the squared weights, (-3, 12, 17, 12, -3)/35 at the centre, (9, 13, 12, 6,
# -5)/35 one point from the end and (31, 9, -3, -5, 3)/35 at the end (the standard tables).
SG_CENTRE, SG_NEXT, SG_END = 595 / 1225, 455 / 1225, 1085 / 1225
SG_FACTOR = np.array([SG_END, SG_NEXT] + [SG_CENTRE] * (Q.size - 4) + [SG_NEXT, SG_END])


def mean_sigma(sigma: float, q: float) -> float:
    """Spread of the smoothed 5-seed curve mean at q (constant input spread sigma)."""
    return sigma * math.sqrt(float(np.interp(q, Q, SG_FACTOR)) / N_SEEDS)


def delta_sigma(sigma: float, slope: float, q: float = 0.6) -> float:
    """The delta-method depth spread at q of a straight curve with a constant spread."""
    noise = math.hypot(sigma, mean_sigma(sigma, q))
    a, b = max(0.0, q - SLOPE_STEP), min(1.0, q + SLOPE_STEP)
    slope_err = math.hypot(mean_sigma(sigma, a), mean_sigma(sigma, b)) / (b - a)
    return noise / (slope - Z90 * slope_err)


def cf_values(q: float) -> dict[str, float]:
    return {"crest_factor": 1.5 + q, "impulse_factor": 1.7 + 1.2 * q,
            "clearance_factor": 1.9 + 1.3 * q, "s_r": 0.1, "s_alpha": 1.7}


# --------------------------------------------------------------------------- the fit


def test_isotonic_pools_violators() -> None:
    blocks = isotonic_increasing([1.0, 3.0, 2.0, 4.0], [1.0, 1.0, 1.0, 1.0])
    assert [(a, b) for a, b, _, _ in blocks] == [(0, 1), (1, 3), (3, 4)]
    assert blocks[1][2] == pytest.approx(2.5)
    weighted = isotonic_increasing([3.0, 2.0], [3.0, 1.0])
    assert weighted == [(0, 2, pytest.approx(2.75), 4.0)]


def test_noisy_non_monotone_curve_inverts_within_the_noise() -> None:
    """A convex curve whose 5-seed mean carries noise (several local reversals).

    The measured value is the noise-free curve at q; the fit's error is that of the noisy
    mean, sigma / sqrt(5) over a slope of at least 1: within 4 of those (and the grid's
    interpolation error, far smaller) for every depth from 0.3 up.
    """
    rng = np.random.default_rng(7)
    sigma = 0.02
    true = 1.47 + 1.5 * np.maximum(Q - 0.15, 0.0) ** 1.3 + 0.6 * np.maximum(Q - 0.15, 0.0)
    noisy = true + rng.normal(0.0, sigma / math.sqrt(N_SEEDS), Q.size)
    assert np.any(np.diff(noisy) < 0)  # really not monotone
    spread = np.full(Q.size, sigma)
    for q in np.linspace(0.3, 1.0, 15):
        value = float(np.interp(q, Q, true))
        q_hat, flag = invert_curve(Q, noisy, value, spread, N_SEEDS)
        slope = float(np.interp(q, Q[1:], np.diff(true) / np.diff(Q)))
        assert flag in ("ok", "high")
        assert abs(q_hat - q) <= 4 * sigma / math.sqrt(N_SEEDS) / slope + 0.01, q


@pytest.mark.parametrize("where", [5, 10, 19])
def test_one_wiggle_cannot_clip(where: int) -> None:
    """One value pushed above its right neighbour (at q = 0.25, 0.5 or 0.95).

    The old final-monotonic-run rule clipped every depth below the wiggle to the wiggle;
    the fit pools just the two points, so values away from them invert exactly.
    """
    v = 1.5 + Q.copy()
    v[where] = v[where + 1] + 0.01
    for q in (0.1, 0.6, 0.85):
        if abs(q - Q[where]) < 0.15:
            continue
        q_hat, flag = invert_curve(Q, v, 1.5 + q)
        assert flag == "ok" and q_hat == pytest.approx(q, abs=1e-9)
    # Near the wiggle: within the pooled pair's span.
    q_hat, _ = invert_curve(Q, v, 1.5 + Q[where])
    assert Q[where] - 0.05 <= q_hat <= Q[where + 1] + 0.05


def test_direction_is_decided_by_the_whole_curve() -> None:
    """An initial dip (1.2 - q up to 0.2) then a long rise: the curve is rising."""
    v = np.where(Q <= 0.2, 1.2 - Q, 1.0 + 2.0 * (Q - 0.2))
    fit = monotone_fit(Q, v)
    assert fit.direction == 1
    q_hat, flag = invert_curve(Q, v, 1.0 + 2.0 * 0.5)
    assert flag == "ok" and q_hat == pytest.approx(0.7, abs=1e-9)


# --------------------------------------------------------------------------- interval


def test_interval_follows_spread_and_slope() -> None:
    """CF/IF/CLF are one family: the interval is that of one of them, not sqrt(3) narrower."""
    curves = linear_curves()
    est = estimate_depth(curves, cf_values(0.6))
    sigma_q = delta_sigma(0.02, 1.0)  # each member has the same depth spread
    assert est.depth_ratio == pytest.approx(0.6, abs=1e-9)
    assert est.sigma == pytest.approx(sigma_q, rel=1e-9)
    assert est.depth_low == pytest.approx(0.6 - T90 * sigma_q, rel=1e-9)
    assert est.depth_high == pytest.approx(0.6 + T90 * sigma_q, rel=1e-9)
    assert est.status == "estimate"
    assert est.flags["s_r"] == "flat" and est.flags["s_alpha"] == "flat"


def test_extra_sigma_widens_in_quadrature() -> None:
    curves = linear_curves()
    base = estimate_depth(curves, cf_values(0.6))
    wide = estimate_depth(curves, cf_values(0.6), extra_sigma=0.03)
    assert wide.depth_ratio == base.depth_ratio
    assert wide.sigma == pytest.approx(math.hypot(base.sigma, 0.03), rel=1e-12)
    assert wide.depth_high - wide.depth_ratio == pytest.approx(T90 * wide.sigma, rel=1e-9)
    with pytest.raises(ValueError):
        estimate_depth(curves, cf_values(0.6), extra_sigma=-1.0)


def test_second_family_combined_with_its_correlation() -> None:
    """S_alpha rising at 0.8 per unit with spread 0.02: two families, GLS at rho >= floor."""
    corr = np.eye(len(INDICATOR_KEYS))
    curves = linear_curves(sa_slope=0.8, correlation=corr)
    measured = cf_values(0.6)
    measured["s_alpha"] = 1.7 + 0.8 * 0.65  # S_alpha says 0.65 (2 sigma off: consistent)
    est = estimate_depth(curves, measured)
    s1, s2 = delta_sigma(0.02, 1.0), delta_sigma(0.02, 0.8)
    assert s2 < s1 / FAMILY_CORRELATION_FLOOR  # a positive weight
    rho = FAMILY_CORRELATION_FLOOR
    w2 = (s1**2 - rho * s1 * s2) / (s1**2 + s2**2 - 2 * rho * s1 * s2)
    var = (s1**2 * s2**2 * (1 - rho**2)) / (s1**2 + s2**2 - 2 * rho * s1 * s2)
    assert est.weights[2] == pytest.approx(w2, rel=1e-9) and est.weights[1] == 0.0
    assert est.depth_ratio == pytest.approx(0.6 + w2 * 0.05, rel=1e-9)
    assert est.sigma == pytest.approx(math.sqrt(var), rel=1e-9)


def test_inconsistent_family_left_out() -> None:
    """A family beyond the 1e-3 two-sided quantile of its difference from CF does not join.

    Near a flat curve's resolution a noise draw reads a deep crack with a small spread (the
    endurance case's S_r: 0.75 +- 0.04 beside CF's 0.375); the GLS would move the depth by
    a third of that. The threshold is z(1 - 5e-4) of the difference's spread at the
    curves' own correlation (0 here; not the combination's floor), so 3.2 spreads stay in
    and 3.4 go out.
    """
    corr = np.eye(len(INDICATOR_KEYS))
    curves = linear_curves(sa_slope=0.8, correlation=corr)
    s1, s2 = delta_sigma(0.02, 1.0), delta_sigma(0.02, 0.8)
    rho = 0.0
    s_diff = math.sqrt(s1**2 + s2**2 - 2 * rho * s1 * s2)
    z = norm.ppf(1 - CONSISTENCY_FALSE_REJECT / 2)
    for k, joins in ((0.97, True), (1.03, False)):
        measured = cf_values(0.6)
        measured["s_alpha"] = 1.7 + 0.8 * (0.6 + k * z * s_diff)
        est = estimate_depth(curves, measured)
        assert (est.weights[2] > 0) == joins, k
        if not joins:
            assert est.depth_ratio == pytest.approx(0.6, rel=1e-9)
            assert est.sigma == pytest.approx(s1, rel=1e-9)


def test_gls_drops_negative_weights() -> None:
    # Correlation 0.9 with a 3x noisier estimate: its GLS weight would be negative.
    q, s, w = gls_combine([0.6, 0.9], [0.02, 0.06], [[1.0, 0.9], [0.9, 1.0]])
    assert (q, s) == (pytest.approx(0.6), pytest.approx(0.02)) and list(w) == [1.0, 0.0]


# --------------------------------------------------------------------------- resolution


def test_resolution_rule_on_a_straight_curve() -> None:
    """Rise q vs z90 (sigma_tot(0) + sigma_tot(q)) with a constant spread sigma."""
    curves = linear_curves(sigma=0.05)
    fit = monotone_fit(Q, curves.values["crest_factor"], curves.spread["crest_factor"],
                       N_SEEDS)
    # sigma_tot = sigma (1 + SG factor / n)^0.5; at q ~ 0.18 the smoother is centred.
    expected = Z90 * 0.05 * (math.sqrt(1 + SG_END / N_SEEDS) + math.sqrt(1 + SG_CENTRE / N_SEEDS))
    assert expected <= fit.resolution <= expected + 1.0 / 400  # the rule's grid step


def test_value_in_the_healthy_spread_is_below_resolution() -> None:
    curves = linear_curves(sigma=0.05)
    fit = monotone_fit(Q, curves.values["crest_factor"], curves.spread["crest_factor"],
                       N_SEEDS)
    q_det = fit.resolution
    reported = q_det + T90 * delta_sigma(0.05, 1.0, q_det)
    for q in (0.0, 0.03, q_det - 0.01):
        est = estimate_depth(curves, cf_values(q))
        assert est.status == "below" and math.isnan(est.depth_ratio)
        assert est.depth_low == 0.0
        assert est.depth_high == pytest.approx(reported, rel=1e-9)
        assert est.resolution == est.depth_high
        assert all(est.flags[k] == "low" for k in ("crest_factor", "impulse_factor"))
        assert all(math.isnan(est.depth[k]) for k in ("crest_factor", "impulse_factor"))
    # Below the healthy value itself: still below resolution, never a number.
    low = {k: v - 0.2 for k, v in cf_values(0.0).items()}
    assert estimate_depth(curves, low).status == "below"
    # Above the detection depth: a number with its interval.
    est = estimate_depth(curves, cf_values(q_det + 0.05))
    assert est.status == "estimate" and est.depth_ratio == pytest.approx(q_det + 0.05)


def test_flat_start_sets_the_resolution() -> None:
    """A curve flat up to q = 0.2 (the model's CF below 0.2): nothing under it is resolved."""
    v = 1.47 + np.maximum(Q - 0.2, 0.0) * 1.2
    fit = monotone_fit(Q, v, np.full(Q.size, 0.007), N_SEEDS)
    assert fit.resolution > 0.2
    # Values on the flat part invert below the resolution.
    assert invert_curve(Q, v, 1.47, np.full(Q.size, 0.007), N_SEEDS)[1] == "low"


# --------------------------------------------------------------------------- flags


def test_flags_and_their_depths() -> None:
    curves = linear_curves(sa_slope=0.5, correlation=np.eye(5))
    measured = cf_values(0.6)
    measured["crest_factor"] = 1.5 + 1.3  # beyond the end: a lower bound of 1.0
    measured["impulse_factor"] = math.nan
    measured["s_alpha"] = 1.7 + 0.5 * 0.05  # below S_alpha's resolution
    est = estimate_depth(curves, measured)
    assert est.flags == {"crest_factor": "high", "impulse_factor": "invalid",
                         "clearance_factor": "ok", "s_r": "flat", "s_alpha": "low"}
    assert est.depth["crest_factor"] == 1.0
    assert math.isnan(est.depth["impulse_factor"]) and math.isnan(est.depth["s_r"])
    assert math.isnan(est.depth["s_alpha"])
    # The five-indicator mean counts the "ok" estimates only.
    assert est.depth_mean_all == pytest.approx(est.depth["clearance_factor"])
    ext = est.to_json_dict(extended=True)
    assert ext["depth_flags"] == est.flags
    assert ext["depth_interval"] == [est.depth_low, est.depth_high]


def test_far_beyond_the_curves_is_no_number() -> None:
    curves = linear_curves()
    est = estimate_depth(curves, {k: v + 5.0 for k, v in cf_values(1.0).items()})
    assert est.status == "beyond" and math.isnan(est.depth_ratio)
    assert est.depth_low == 1.0 and math.isnan(est.depth_high)
    assert all(est.flags[k] == "high" for k in ("crest_factor", "impulse_factor",
                                                "clearance_factor"))
    assert est.to_json_dict(extended=True)["depth_interval"] == [1.0, None]


def test_just_beyond_the_end_within_the_noise_is_the_end() -> None:
    curves = linear_curves()
    est = estimate_depth(curves, {k: v + 0.01 for k, v in cf_values(1.0).items()})
    assert est.status == "estimate" and est.depth_ratio == 1.0
    assert est.depth_high == 1.0 and est.depth_low < 1.0

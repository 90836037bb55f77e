"""gear_te_monitor.monotone: the vectorised evaluations equal the scalar ones bit for bit."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_te_monitor.monotone import Z90, curve_resolution, monotone_fit


def _curves():
    """Rising and falling fits with a spread (smoothed mean), without one, and flat-ended."""
    q = np.linspace(0.0, 1.0, 21)
    rng = np.random.default_rng(4)
    rising = 1.0 + 0.8 * q ** 2 + rng.normal(0, 0.01, q.size)
    falling = 2.0 - 0.5 * q ** 1.5 + rng.normal(0, 0.02, q.size)
    spread = 0.02 + 0.03 * q
    return [monotone_fit(q, rising, spread, 3), monotone_fit(q, falling, spread, 3),
            monotone_fit(q, rising), monotone_fit(q, np.minimum(rising, 1.3), spread, 5)]


def _resolution_by_points(curve) -> float:
    """The resolution rule of MonotoneCurve.resolution, one grid depth at a time."""
    if curve.direction == 0:
        return math.nan
    if curve.sigma is None:
        return float(curve.knot_q[0])
    v0, s0 = curve.value(curve.q_start), curve.noise(curve.q_start)
    for q in np.linspace(curve.q_start, curve.q_end, 401):
        rise = curve.direction * (curve.value(float(q)) - v0)
        if rise > 0 and rise >= Z90 * (s0 + curve.noise(float(q))):
            return max(float(q), float(curve.knot_q[0]))
    return math.nan


@pytest.mark.parametrize('index', range(4))
def test_values_and_noises_equal_the_scalar_evaluations(index: int) -> None:
    curve = _curves()[index]
    q = np.linspace(-0.1, 1.1, 97)  # beyond both ends too (clamped)
    np.testing.assert_array_equal(curve.values(q), [curve.value(float(x)) for x in q])
    np.testing.assert_array_equal(curve.noises(q), [curve.noise(float(x)) for x in q])


@pytest.mark.parametrize('index', range(4))
def test_resolution_is_the_first_grid_depth_that_resolves(index: int) -> None:
    curve = _curves()[index]
    expected = _resolution_by_points(curve)
    assert curve_resolution(curve) == expected or (math.isnan(expected)
                                                   and math.isnan(curve_resolution(curve)))
    assert curve.resolution == curve_resolution(curve)
    assert 'resolution' in vars(curve)  # computed once and kept with the curve


def test_resolution_of_a_curve_that_never_resolves_is_nan() -> None:
    q = np.linspace(0.0, 1.0, 11)
    curve = monotone_fit(q, 1.0 + 1e-4 * q, np.full(q.size, 0.1), 3)
    assert curve.direction == 1
    assert math.isnan(curve.resolution)


def test_scalar_cubic_equals_scipy_bit_for_bit() -> None:
    """The plain-float PCHIP of value() and the root search against scipy's PPoly."""
    from scipy.interpolate import PchipInterpolator

    from gear_te_monitor.monotone import ScalarCubic

    rng = np.random.default_rng(11)
    for _ in range(60):
        x = np.unique(rng.uniform(0.0, 1.0, int(rng.integers(2, 25))))
        if x.size < 2:
            continue
        y = np.cumsum(rng.uniform(0.0, 1.0, x.size)) * rng.choice([-1.0, 1.0]) \
            * 10.0 ** rng.uniform(-3, 3)
        p = PchipInterpolator(x, y)
        q = np.concatenate([rng.uniform(x[0], x[-1], 300), x])
        fast = ScalarCubic(p)
        np.testing.assert_array_equal([fast(float(v)) for v in q], p(q))


@pytest.mark.parametrize('index', range(4))
def test_inversion_roundtrip(index: int) -> None:
    curve = _curves()[index]
    if curve.direction == 0:
        return
    for q in np.linspace(float(curve.knot_q[0]), float(curve.knot_q[-1]), 9)[1:-1]:
        got, side = curve.invert(curve.value(float(q)))
        assert side == 0
        assert curve.value(got) == pytest.approx(curve.value(float(q)), abs=1e-12)

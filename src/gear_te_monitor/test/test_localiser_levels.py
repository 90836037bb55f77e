"""The moving average's levels the monitor reports for plots (model.md section 6)."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gear_te_monitor.localiser import localise
from gear_te_monitor.localiser_levels import moving_average_levels
from gear_te_monitor.pipeline import MonitorSettings

N1, M = 44, 3600
THETA = np.arange(M) * 2.0 * math.pi / M
ZONES = np.column_stack([np.arange(N1), np.arange(N1) + 2.2]) * 2.0 * math.pi / N1


def burst_tsa(gain: float, seed: int) -> np.ndarray:
    """Mesh harmonic [m/s] amplified by ``gain`` over [118, 128] deg, 1 % noise."""
    rng = np.random.default_rng(seed)
    env = 1.0 + gain * ((THETA >= math.radians(118.0)) & (THETA < math.radians(128.0)))
    return 1e-3 * (np.sin(N1 * THETA + 0.2) * env + 0.01 * rng.standard_normal(M))


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_zone_threshold_is_the_level_the_zone_is_cut_at(seed: int) -> None:
    s = MonitorSettings()
    loc = localise(burst_tsa(0.5, seed), N1, ZONES, detect_sigma=s.detect_sigma,
                   detect_rel=s.detect_rel, thresh_sigma=s.thresh_sigma, thresh_rel=s.thresh_rel)
    assert loc.detected
    lv = moving_average_levels(loc, s)
    m_mm = loc.moving_average * 1e3
    assert lv['ma_baseline_mm_s'] == pytest.approx(np.median(m_mm), rel=1e-12)
    # The peak reaches the detection level, and the observed zone [alpha1, alpha2] is the run
    # of samples above the zone threshold around the peak (no gaps to merge here).
    assert m_mm.max() >= lv['ma_detect_level_mm_s'] > lv['ma_baseline_mm_s']
    above = np.flatnonzero(m_mm > lv['ma_zone_threshold_mm_s'])
    step = 2.0 * math.pi / M
    angles = (above + 0.0) * step
    assert angles.min() == pytest.approx(loc.alpha1, abs=1e-9)
    assert angles.max() == pytest.approx(loc.alpha2, abs=1e-9)


def test_detection_level_separates_detected_from_not() -> None:
    """A burst below the detection level is not detected; one above it is."""
    s = MonitorSettings()
    for gain in (0.0, 0.002, 0.01, 0.05, 0.5):
        loc = localise(burst_tsa(gain, 3), N1, ZONES)
        lv = moving_average_levels(loc, s)
        assert (loc.moving_average.max() * 1e3 >= lv['ma_detect_level_mm_s']) == loc.detected


def test_no_analysis_gives_nan_levels() -> None:
    lv = moving_average_levels(None, MonitorSettings())
    assert all(math.isnan(v) for v in lv.values()) and len(lv) == 3
    broken = SimpleNamespace(baseline=math.nan, spread=0.0, peak=0.0)
    assert all(math.isnan(v) for v in moving_average_levels(broken, MonitorSettings()).values())

"""The moving average's levels behind the localiser's decision, for dashboards (model.md 6).

The localiser (:func:`gear_te_monitor.localiser.find_crack_zone`) decides on the moving
average m (eq. 21) with its baseline mu0 = median(m), its robust spread sigma0 (1.4826 MAD)
and its peak P = max(m) - mu0: a fault is detected when P >= max(detect_sigma sigma0,
detect_rel mu0), and the zone is where m > tau = mu0 + max(thresh_sigma sigma0, thresh_rel P).
:func:`moving_average_levels` gives these as the three heights a plot of m draws, in the
unit of the published moving average (mm/s), so the monitor reports them as KeyValues of
``gear/diagnosis`` and no dashboard restates the rule.
"""
from __future__ import annotations

import math
from typing import Any

from gear_msgs_py.diagnosis import MA_LEVEL_KEYS

MM_PER_M = 1e3


def moving_average_levels(loc: Any, settings: Any) -> dict[str, float]:
    """Baseline, detection level and zone threshold of a moving average [mm/s].

    Args:
        loc: The :class:`gear_te_monitor.localiser.LocaliserResult` (baseline, spread and
            peak of m in m/s), or None (no analysis yet: every level NaN).
        settings: Holds ``detect_sigma``, ``detect_rel``, ``thresh_sigma``, ``thresh_rel``
            (:class:`gear_te_monitor.pipeline.MonitorSettings`).

    Returns:
        ``ma_baseline_mm_s`` (mu0), ``ma_detect_level_mm_s`` (mu0 + max(detect_sigma sigma0,
        detect_rel mu0): the height the peak must reach), ``ma_zone_threshold_mm_s`` (tau).
    """
    if loc is None or not all(math.isfinite(v) for v in (loc.baseline, loc.spread, loc.peak)):
        return dict.fromkeys(MA_LEVEL_KEYS, math.nan)
    mu0, sigma0, peak = loc.baseline, loc.spread, max(loc.peak, 0.0)
    detect = mu0 + max(settings.detect_sigma * sigma0, settings.detect_rel * mu0)
    tau = mu0 + max(settings.thresh_sigma * sigma0, settings.thresh_rel * peak)
    return {'ma_baseline_mm_s': mu0 * MM_PER_M, 'ma_detect_level_mm_s': detect * MM_PER_M,
            'ma_zone_threshold_mm_s': tau * MM_PER_M}

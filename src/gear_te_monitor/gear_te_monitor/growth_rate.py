"""How fast the crack grows: a straight line through the recent depth estimates (model.md 7.1).

Over the last part of the record (default the last half of the span between the first
crack diagnosis with a depth estimate and the last one), the depth estimates d_i at times
t_i of the crack diagnoses on the onset's tooth are fitted by least squares,
d = a + b t. The growth rate is b [depth ratio per hour] and its 90 % interval
b +- t_{0.95, m-2} s_b, with s_b the slope's standard error from the fit's residuals (the
windows are disjoint, so their noise is taken as independent). Diagnoses below the curves'
resolution (no depth) or beyond them are left out; fewer than ``min_points`` estimates give
no rate.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gear_te_monitor.timeline import TimelineRow

DEFAULT_FRACTION = 0.5
MIN_POINTS = 5


@dataclass(frozen=True)
class GrowthRate:
    """A fitted growth rate.

    Attributes:
        per_hour: Slope b [depth ratio / h].
        low: Lower end of its 90 % interval [1/h].
        high: Upper end [1/h].
        points: Estimates fitted.
        start_s: First fitted time [s].
        end_s: Last fitted time [s].
    """

    per_hour: float
    low: float
    high: float
    points: int
    start_s: float
    end_s: float

    def to_json_dict(self) -> dict:
        """The contract's ``growth_rate`` object (per_hour, low, high) plus the fit's span."""
        return {'per_hour': self.per_hour, 'low': self.low, 'high': self.high,
                'points': self.points, 'span_s': [self.start_s, self.end_s]}


def fit_growth_rate(times_s: np.ndarray, depths: np.ndarray,
                    min_points: int = MIN_POINTS) -> GrowthRate | None:
    """Least-squares slope of depth over time with its 90 % interval; None if too few points.

    Args:
        times_s: Times [s].
        depths: Depth ratios at those times (non-finite values are left out).
        min_points: Fewest finite points to fit (>= 3).
    """
    from scipy.stats import t as student_t

    t = np.asarray(times_s, dtype=float)
    d = np.asarray(depths, dtype=float)
    ok = np.isfinite(t) & np.isfinite(d)
    t, d = t[ok], d[ok]
    m = t.size
    if m < max(min_points, 3) or float(np.ptp(t)) <= 0.0:
        return None
    tc = t - t.mean()
    sxx = float(tc @ tc)
    b = float(tc @ (d - d.mean())) / sxx
    resid = d - d.mean() - b * tc
    s_b = math.sqrt(float(resid @ resid) / (m - 2) / sxx)
    half = float(student_t.ppf(0.95, m - 2)) * s_b
    return GrowthRate(3600.0 * b, 3600.0 * (b - half), 3600.0 * (b + half), m,
                      float(t[0]), float(t[-1]))


def timeline_growth_rate(rows: Sequence[TimelineRow], tooth_id: int,
                         fraction: float = DEFAULT_FRACTION,
                         min_points: int = MIN_POINTS) -> GrowthRate | None:
    """The growth rate over the last ``fraction`` of the record's depth estimates.

    Args:
        rows: Timeline rows, oldest first.
        tooth_id: The cracked tooth (the onset's): other teeth's diagnoses are left out.
        fraction: Part of the span with depth estimates that is fitted, (0, 1].
        min_points: Fewest estimates to fit.
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f'fraction {fraction!r} must be in (0, 1]')
    pts = [(r.time_s, r.depth_ratio) for r in rows
           if r.state == 'crack' and r.tooth_id == tooth_id and math.isfinite(r.depth_ratio)]
    return points_growth_rate([p[0] for p in pts], [p[1] for p in pts], fraction, min_points)


def points_growth_rate(times_s: Sequence[float], depths: Sequence[float],
                       fraction: float = DEFAULT_FRACTION,
                       min_points: int = MIN_POINTS) -> GrowthRate | None:
    """:func:`timeline_growth_rate` of the onset tooth's finite crack depths, oldest first.

    The live monitor (:class:`gear_te_monitor.history.LiveTrend`) keeps these points
    instead of every row; both paths fit the same selection.

    Args:
        times_s: Times of the crack diagnoses with a depth [s], increasing.
        depths: Their depth ratios (finite).
        fraction: Part of the span with depth estimates that is fitted, (0, 1].
        min_points: Fewest estimates to fit.
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f'fraction {fraction!r} must be in (0, 1]')
    if len(times_s) == 0:
        return None
    t = np.asarray(times_s, dtype=float)
    d = np.asarray(depths, dtype=float)
    start = t[-1] - fraction * (t[-1] - t[0])
    sel = t >= start
    return fit_growth_rate(t[sel], d[sel], min_points)

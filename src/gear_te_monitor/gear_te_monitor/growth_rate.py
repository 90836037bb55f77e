"""How fast the crack grows: a straight line through the recent depth estimates (model.md 7.1).

Over the last part of the record (default the last half of the span between the first
crack diagnosis with a depth estimate and the last one), the depth estimates d_i at times
t_i of the crack diagnoses on the onset's tooth are fitted by least squares,
d = a + b t. The growth rate is b [depth ratio per hour]. Diagnoses below the curves'
resolution (no depth) or beyond them are left out; fewer than ``min_points`` estimates give
no rate.

Its 90 % interval is b +- t_{0.95, m-2} s_b with two parts in s_b (model.md 7.1):

* **Window noise**, by the Newey-West (Bartlett kernel) estimator of the slope's variance
  with the usual bandwidth L = floor(4 (m/100)^(2/9)) (6 lags for 800 windows). Successive
  windows share no revolution, but their noise need not be independent (patterns longer
  than a window, such as the 44/59 pair's hunting period of 59 pinion revolutions, about 6
  windows, survive a 10-revolution TSA): on the acceptance case the residuals correlate by
  up to about 0.1 over the first lags.
* **Windows that share revolutions.** A depth over a whole hunting period (59 revolutions,
  :data:`gear_te_monitor.depth_average.PERIOD`) diagnosed every 10 revolutions shares
  revolutions with its 5 neighbours each side (lag-1 correlation about 0.8); over the few
  windows of a short record the Newey-West estimate then falls to about 0.6 of the slope's
  spread (66 % coverage for a stated 90 %: its residual autocovariances are biased low).
  With each depth's window known (``TimelineRow.depth_window_s``, ending at its time) the
  correlation the overlap makes is known too: two means of white per-revolution noise over
  windows that overlap by o correlate at R_ij = o / sqrt(w_i w_j). The slope's variance is
  then s^2 a'Ra (a the least-squares weights, s^2 = r'r / (m - tr(HR)) the noise variance
  from the residuals r, unbiased under R, H the hat matrix), with the Student factor for
  m_eff - 2 dof, m_eff = m^2 / sum R (:func:`overlap_variance`); the larger of it and
  Newey-West's is used. On simulated moving-average windows (6 sharing, 50 / 150 / 800
  points) that covers 91 / 90 / 90 % (Newey-West alone 66 / 81 / 88 %). Windows that
  share nothing (10 revolutions every 10) keep Newey-West alone, as before.
* **The curves' error**, which every window at one depth shares and no number of windows
  averages away. Each depth of the curves is the mean of ``n_seeds`` noise seeds, so its
  error in depth units has the spread sigma(q) / sqrt(n_seeds), sigma(q) one window's depth
  spread, independent from one grid depth to the next (each depth draws its own seeds);
  the fit then smooths the grid by the local quadratic over +-SMOOTH_WINDOW depths
  (:func:`gear_te_monitor.monotone.local_quadratic`), so neighbouring depths share it, and
  a window at depth q sees the smoothed error interpolated between grid depths. The slope
  is linear in these errors, so its variance is sum_j v_j^2 sigma_j^2 / n_seeds, with v
  the slope's weights on the grid depths' errors (:func:`curves_slope_variance`);
  sigma_j is the windows' spread interpolated at grid depth j and each window's spread
  comes from its 90 % interval, (high - low) / (2 z_0.95) (the estimator's Student factor
  for the curves' pooled dof is within 2 % of z). The isotonic pooling after the smoother
  is left out (it only pools where the curve is flat against its noise).

On the 20-minute acceptance case the window noise is about 0.6 % of the rate and the
curves' part about 2 %, and the rate of three recordings (same curves) lay +0.1 to +1.4 %
off the truth: the old interval (independent residuals only, +-0.9 %) missed it on one.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
import math
from typing import TYPE_CHECKING

import numpy as np

from gear_te_monitor.curves_build import DEFAULT_DEPTHS, DEFAULT_SEEDS

if TYPE_CHECKING:
    from gear_te_monitor.timeline import TimelineRow

DEFAULT_FRACTION = 0.5
MIN_POINTS = 5
CURVE_SEEDS = len(DEFAULT_SEEDS)
"""Noise seeds behind the default curves' means."""
Z95 = 1.6448536269514722
"""z_0.95: a row's 90 % depth interval is +- Z95 sigma (normal quantile)."""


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
        noise_sigma: The slope's standard error from the window noise [1/h].
        curves_sigma: Its standard error from the curves' shared error [1/h] (0 without
            the rows' spreads).
    """

    per_hour: float
    low: float
    high: float
    points: int
    start_s: float
    end_s: float
    noise_sigma: float = math.nan
    curves_sigma: float = 0.0

    def to_json_dict(self) -> dict:
        """The contract's ``growth_rate`` object (per_hour, low, high) plus the fit's span."""
        return {'per_hour': self.per_hour, 'low': self.low, 'high': self.high,
                'points': self.points, 'span_s': [self.start_s, self.end_s],
                'noise_sigma': self.noise_sigma, 'curves_sigma': self.curves_sigma}


def row_sigma(depth_low: float, depth_high: float) -> float:
    """A window's depth spread from its 90 % interval, (high - low) / (2 z_0.95) [-]."""
    return (depth_high - depth_low) / (2.0 * Z95)


OVERLAP_MIN = 0.01
"""Overlap (fraction of the windows) under which two depth windows count as apart."""


def overlap_variance(t: np.ndarray, w: np.ndarray, resid: np.ndarray, tc: np.ndarray,
                     sxx: float) -> tuple[float, float] | None:
    """Slope variance and effective points m_eff for windows that share revolutions.

    Point i's depth is a mean over (t_i - w_i, t_i]; R_ij = overlap / sqrt(w_i w_j) (module
    docstring). None when no two windows overlap (or a window is unknown). Banded: only the
    lags at which some pair overlaps are summed (about 6 for whole periods every 10).
    """
    m = t.size
    if m < 3 or not np.all(np.isfinite(w)) or np.any(w <= 0):
        return None
    a = tc / sxx
    # sums over the band of R: sum R, a'Ra and X'RX (X = [1, tc]) for the hat matrix trace
    sum_r, ara = float(m), float(a @ a)
    xrx = np.array([[m, tc.sum()], [tc.sum(), tc @ tc]], dtype=float)
    overlapping = False
    for lag in range(1, m):
        lo, hi = t[:-lag], t[lag:]  # pairs (i, i + lag), t increasing
        start_hi = hi - w[lag:]
        o = np.clip(np.minimum(lo, hi) - np.maximum(lo - w[:-lag], start_hi), 0.0, None)
        r = o / np.sqrt(w[:-lag] * w[lag:])
        r[r < OVERLAP_MIN] = 0.0  # windows that abut (stamps and speeds a rounding apart)
        if not np.any(r > 0):
            break
        overlapping = True
        sum_r += 2.0 * float(r.sum())
        ara += 2.0 * float((a[:-lag] * a[lag:]) @ r)
        c0, c1 = tc[:-lag], tc[lag:]
        xrx += np.array([[2.0 * r.sum(), (r * (c0 + c1)).sum()],
                         [(r * (c0 + c1)).sum(), 2.0 * (r * c0 * c1).sum()]])
    if not overlapping:
        return None
    xtx = np.array([[m, tc.sum()], [tc.sum(), sxx]], dtype=float)
    tr_hr = float(np.trace(np.linalg.solve(xtx, xrx)))
    s2 = float(resid @ resid) / max(m - tr_hr, 1.0)
    return s2 * ara, m * m / sum_r


def newey_west_lags(m: int) -> int:
    """The Newey-West bandwidth floor(4 (m/100)^(2/9)) for ``m`` points (at least 1)."""
    return max(1, int(4.0 * (m / 100.0) ** (2.0 / 9.0)))


@lru_cache(maxsize=1)
def _smoother() -> np.ndarray:
    """The curve fit's smoother on the default depth grid (computed once)."""
    from gear_te_monitor.monotone import SMOOTH_WINDOW, local_quadratic

    return local_quadratic(DEFAULT_DEPTHS, SMOOTH_WINDOW)


def curves_slope_variance(weights: np.ndarray, depth: np.ndarray, sigmas: np.ndarray,
                          fine: np.ndarray, curve_seeds: int) -> float:
    """Variance of a slope sum_i w_i d_i from the curves' shared error (module docstring).

    Args:
        weights: The slope's weight w_i on each point's depth [1/s].
        depth: Each point's depth on the fitted line [-] (where it reads the curves).
        sigmas: Each point's depth spread [-] (NaN where unknown).
        fine: Where ``sigmas`` is finite.
        curve_seeds: Noise seeds behind each grid depth's curve mean.

    Returns:
        The slope's variance [1/s^2].
    """
    grid = DEFAULT_DEPTHS
    q = np.clip(depth, grid[0], grid[-1])
    k = np.clip(np.searchsorted(grid, q, side='right') - 1, 0, grid.size - 2)
    frac = (q - grid[k]) / (grid[k + 1] - grid[k])
    on_grid = np.zeros(grid.size)  # the slope's weights on the smoothed grid values
    np.add.at(on_grid, k, weights * (1.0 - frac))
    np.add.at(on_grid, k + 1, weights * frac)
    v = on_grid @ _smoother()  # ... and on the raw grid means
    order = np.argsort(q[fine])
    s_grid = np.interp(grid, q[fine][order], sigmas[fine][order])
    return float(np.sum(v ** 2 * s_grid ** 2)) / curve_seeds


def fit_growth_rate(times_s: np.ndarray, depths: np.ndarray,
                    min_points: int = MIN_POINTS, sigmas: np.ndarray | None = None,
                    curve_seeds: int = CURVE_SEEDS,
                    windows_s: np.ndarray | None = None) -> GrowthRate | None:
    """Least-squares slope of depth over time with its 90 % interval; None if too few points.

    Args:
        times_s: Times [s].
        depths: Depth ratios at those times (non-finite values are left out).
        min_points: Fewest finite points to fit (>= 3).
        sigmas: Each depth's spread (:func:`row_sigma`); None leaves the curves' part out.
        curve_seeds: Noise seeds behind the curve means (``IndicatorCurves.n_seeds``).
        windows_s: Each depth's window [s], ending at its time (:func:`overlap_variance`);
            None or any NaN: Newey-West alone.
    """
    from scipy.special import stdtrit  # scipy.stats.t.ppf's own kernel, without the
    # argument handling that costs 50 us per call (each live diagnosis fits once)

    t = np.asarray(times_s, dtype=float)
    d = np.asarray(depths, dtype=float)
    sg = np.full(t.shape, np.nan) if sigmas is None else np.asarray(sigmas, dtype=float)
    ws = np.full(t.shape, np.nan) if windows_s is None else np.asarray(windows_s, dtype=float)
    ok = np.isfinite(t) & np.isfinite(d)
    t, d, sg, ws = t[ok], d[ok], sg[ok], ws[ok]
    m = t.size
    if m < max(min_points, 3) or float(np.ptp(t)) <= 0.0:
        return None
    tc = t - t.mean()
    sxx = float(tc @ tc)
    b = float(tc @ (d - d.mean())) / sxx
    resid = d - d.mean() - b * tc
    u = tc * resid  # Newey-West: var b = sum_l w_l sum_i u_i u_(i+l) / sxx^2
    s_u = float(u @ u)
    lags = newey_west_lags(m)
    for lag in range(1, min(lags, m - 1) + 1):
        s_u += 2.0 * (1.0 - lag / (lags + 1.0)) * float(u[:-lag] @ u[lag:])
    var_noise = max(s_u, 0.0) * m / (m - 2) / sxx ** 2
    dof = m - 2.0
    shared = overlap_variance(t, ws, resid, tc, sxx)
    if shared is not None:
        var_noise = max(var_noise, shared[0])
        dof = max(min(dof, shared[1] - 2.0), 1.0)
    fine = np.isfinite(sg)
    var_curves = 0.0
    if curve_seeds > 0 and fine.sum() >= 2:
        var_curves = curves_slope_variance(tc / sxx, d.mean() + b * tc, sg, fine, curve_seeds)
    s_b = math.sqrt(var_noise + var_curves)
    half = float(stdtrit(dof, 0.95)) * s_b  # Student t 95 % quantile, dof as above
    return GrowthRate(3600.0 * b, 3600.0 * (b - half), 3600.0 * (b + half), m,
                      float(t[0]), float(t[-1]), 3600.0 * math.sqrt(var_noise),
                      3600.0 * math.sqrt(var_curves))


def row_point(row: TimelineRow) -> tuple[float, float, float, float] | None:
    """(time [s], depth, spread, window [s]) of a crack row with a depth; None otherwise.

    The points the growth is fitted to (of the onset's tooth: ``row.tooth_id``).
    """
    if row.state != 'crack' or not math.isfinite(row.depth_ratio):
        return None
    return (row.time_s, row.depth_ratio, row_sigma(row.depth_low, row.depth_high),
            row.depth_window_s)


def timeline_growth_rate(rows: Sequence[TimelineRow], tooth_id: int,
                         fraction: float = DEFAULT_FRACTION,
                         min_points: int = MIN_POINTS,
                         curve_seeds: int = CURVE_SEEDS) -> GrowthRate | None:
    """The growth rate over the last ``fraction`` of the record's depth estimates.

    Args:
        rows: Timeline rows, oldest first.
        tooth_id: The cracked tooth (the onset's): other teeth's diagnoses are left out.
        fraction: Part of the span with depth estimates that is fitted, (0, 1].
        min_points: Fewest estimates to fit.
        curve_seeds: Noise seeds behind the curve means.
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f'fraction {fraction!r} must be in (0, 1]')
    pts = [p for r in rows if r.tooth_id == tooth_id and (p := row_point(r)) is not None]
    return points_growth_rate([p[0] for p in pts], [p[1] for p in pts], fraction, min_points,
                              [p[2] for p in pts], curve_seeds, [p[3] for p in pts])


def points_growth_rate(times_s: Sequence[float], depths: Sequence[float],
                       fraction: float = DEFAULT_FRACTION,
                       min_points: int = MIN_POINTS,
                       sigmas: Sequence[float] | None = None,
                       curve_seeds: int = CURVE_SEEDS,
                       windows_s: Sequence[float] | None = None) -> GrowthRate | None:
    """:func:`timeline_growth_rate` of the onset tooth's finite crack depths, oldest first.

    The live monitor (:class:`gear_te_monitor.history.LiveTrend`) keeps these points
    instead of every row, in a :class:`GrowthStream`; this fits them by one too (fed in
    order), so the offline timeline's rate is the live trend's to the bit. Points out of
    order or not finite: :func:`refit_growth_rate`.

    Args:
        times_s: Times of the crack diagnoses with a depth [s], increasing.
        depths: Their depth ratios (finite).
        fraction: Part of the span with depth estimates that is fitted, (0, 1].
        min_points: Fewest estimates to fit.
        sigmas: Their spreads (:func:`row_sigma`); None leaves the curves' part out.
        curve_seeds: Noise seeds behind the curve means.
        windows_s: Their depth windows [s] (:func:`overlap_variance`); None: unknown.
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f'fraction {fraction!r} must be in (0, 1]')
    t = np.asarray(times_s, dtype=float)
    d = np.asarray(depths, dtype=float)
    if t.size == 0:
        return None
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(d)) and np.all(np.diff(t) > 0)):
        return refit_growth_rate(t, d, fraction, min_points, sigmas, curve_seeds, windows_s)
    stream = GrowthStream(fraction, min_points, curve_seeds)  # the live trend's own sums:
    sg = np.full(t.shape, np.nan) if sigmas is None else np.asarray(sigmas, dtype=float)
    ws = np.full(t.shape, np.nan) if windows_s is None else np.asarray(windows_s, dtype=float)
    for point in zip(t.tolist(), d.tolist(), sg.tolist(), ws.tolist()):  # the same bits
        stream.append(*point)
    return stream.fit()


def refit_growth_rate(times_s: Sequence[float], depths: Sequence[float],
                      fraction: float = DEFAULT_FRACTION, min_points: int = MIN_POINTS,
                      sigmas: Sequence[float] | None = None, curve_seeds: int = CURVE_SEEDS,
                      windows_s: Sequence[float] | None = None) -> GrowthRate | None:
    """:func:`points_growth_rate` by :func:`fit_growth_rate` over the selected points.

    The direct form (O(points)), for points out of order or not finite and as the
    reference :class:`GrowthStream`'s sums are tested against.
    """
    if len(times_s) == 0:
        return None
    t = np.asarray(times_s, dtype=float)
    d = np.asarray(depths, dtype=float)
    start = t[-1] - fraction * (t[-1] - t[0])
    sel = t >= start
    sg = None if sigmas is None else np.asarray(sigmas, dtype=float)[sel]
    ws = None if windows_s is None else np.asarray(windows_s, dtype=float)[sel]
    return fit_growth_rate(t[sel], d[sel], min_points, sg, curve_seeds, ws)


STREAM_LAGS = 40
"""Newey-West lags :class:`GrowthStream` keeps (``newey_west_lags`` reaches it at 3e6 points)."""


class GrowthStream:
    """:func:`points_growth_rate` of a growing record, O(window) per point (live trend).

    The same fit (the last ``fraction`` of the span, least squares, Newey-West, overlap
    correlation, the curves' part) from running sums over the fitted points: each point is
    added once when it arrives and taken out once when the fitted span's start passes it,
    so a point costs O(STREAM_LAGS + overlapping neighbours), not a refit of the record.
    With x = t - t_0 (t_0 the first point's time) and phi_i = [x d, d, x, x^2, 1]:

    * least squares from the sums of x, d, x^2, x d, d^2 over the fitted points;
    * Newey-West: u_i = tc_i r_i = c . phi_i with c = [1, -X, -D + 2 b X, -b, X D - b X^2]
      (X, D the means, b the slope), so sum_i u_i u_(i+l) = c' M_l c with
      M_l = sum_i phi_i phi_(i+l)' kept for l <= STREAM_LAGS;
    * overlap: each pair of fitted points whose windows overlap adds R, R x_i, R x_j and
      R x_i x_j; a'Ra, sum R and tr(HR) (:func:`overlap_variance`) follow from these and
      the means. All overlapping pairs are summed (``overlap_variance`` stops at the first
      lag at which no pair overlaps: the same pairs unless the windows' lengths change
      within the span);
    * the curves' part (:func:`curves_slope_variance`) from prefix sums of x and x^2
      over the runs of points in each grid cell, O(grid log points)
      (:meth:`_curves_variance`).

    Sums of products in x lose digits to cancellation: the slope and interval agree with
    :func:`points_growth_rate` to about 1e-10 relative over hours of record (the test
    asks 1e-8).

    Args:
        fraction: Part of the span with depth estimates that is fitted, (0, 1].
        min_points: Fewest estimates to fit.
        curve_seeds: Noise seeds behind the curve means.
    """

    def __init__(self, fraction: float = DEFAULT_FRACTION, min_points: int = MIN_POINTS,
                 curve_seeds: int = CURVE_SEEDS) -> None:
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f'fraction {fraction!r} must be in (0, 1]')
        self.fraction, self.min_points, self.curve_seeds = fraction, min_points, curve_seeds
        self._a = np.empty((4, 64))  # time [s], depth, sigma, window [s] per point
        self._phi = np.empty((64, 5))
        self.size = 0
        self.front = 0  # first fitted point
        self._ls = np.zeros(6)  # n, sum x, sum d, sum x^2, sum x d, sum d^2 (fitted)
        self._m = np.zeros((STREAM_LAGS + 1, 5, 5))
        self._pairs = np.zeros(4)  # sum R, R x_i, R x_j, R x_i x_j over overlapping pairs
        self._unknown = 0  # fitted points without a usable window
        # prefix sums of x and x^2 over all points (index i: the points before i), and the
        # points with a finite spread (index, x, spread), for the curves' part
        self._prefix = np.zeros((2, 65))
        self._fine = np.empty((3, 64))
        self._n_fine = 0
        self._overlaps = 0  # fitted pairs with R > 0
        self._w_max = 0.0

    @property
    def last_time_s(self) -> float:
        """The newest point's time [s] (-inf before any)."""
        return float(self._a[0, self.size - 1]) if self.size else -math.inf

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Times [s], depths, their spreads and depth windows [s] of all points (views)."""
        t, d, sg, w = self._a[:, :self.size]
        return t, d, sg, w

    def append(self, time_s: float, depth: float, sigma: float,
               window_s: float = math.nan) -> None:
        """Add a point later than the last one (time and depth finite)."""
        if not (math.isfinite(time_s) and math.isfinite(depth)):
            raise ValueError(f'growth point ({time_s!r}, {depth!r}) is not finite')
        if not time_s > self.last_time_s:
            raise ValueError(f'growth point at {time_s!r} s is not after the last one')
        if self.size == self._a.shape[1]:  # doubling: amortised O(1) per point
            self._a = np.concatenate([self._a, np.empty_like(self._a)], axis=1)
            self._phi = np.concatenate([self._phi, np.empty_like(self._phi)])
        j = self.size
        self._a[:, j] = time_s, depth, sigma, window_s
        x = time_s - self._a[0, 0]
        self._phi[j] = x * depth, depth, x, x * x, 1.0
        if j + 1 == self._prefix.shape[1]:
            self._prefix = np.concatenate([self._prefix, np.zeros_like(self._prefix)], axis=1)
        self._prefix[:, j + 1] = self._prefix[0, j] + x, self._prefix[1, j] + x * x
        if math.isfinite(sigma):
            if self._n_fine == self._fine.shape[1]:
                self._fine = np.concatenate([self._fine, np.empty_like(self._fine)], axis=1)
            self._fine[:, self._n_fine] = j, x, sigma
            self._n_fine += 1
        self.size += 1
        self._include(j)
        t = self._a[0, :self.size]
        start = time_s - self.fraction * (time_s - t[0])  # points_growth_rate's selection
        while t[self.front] < start:
            self._exclude(self.front)
            self.front += 1

    def _window_ok(self, i: int) -> bool:
        w = self._a[3, i]
        return bool(math.isfinite(w) and w > 0.0)

    def _pair_sums(self, i: np.ndarray | int, j: np.ndarray | int) -> tuple[np.ndarray, int]:
        """[sum R, R x_i, R x_j, R x_i x_j] of the pairs (i, j), i before j; and how many."""
        t, w, x = self._a[0], self._a[3], self._phi[:, 2]
        o = np.clip(t[i] - np.maximum(t[i] - w[i], t[j] - w[j]), 0.0, None)
        r = o / np.sqrt(w[i] * w[j])
        r = np.where(np.isfinite(r) & (r >= OVERLAP_MIN), r, 0.0)
        xi, xj = x[i], x[j]
        return (np.array([r.sum(), (r * xi).sum(), (r * xj).sum(), (r * xi * xj).sum()]),
                int(np.count_nonzero(r)))

    def _include(self, j: int) -> None:
        """Add point j (the newest) to the sums."""
        phi = self._phi
        x, d = phi[j, 2], phi[j, 1]
        self._ls += (1.0, x, d, x * x, x * d, d * d)
        lo = max(self.front, j - STREAM_LAGS)
        self._m[j - np.arange(lo, j + 1)] += phi[lo:j + 1, :, None] * phi[j][None, None, :]
        if not self._window_ok(j):
            self._unknown += 1
            return
        t, w = self._a[0], self._a[3, j]
        self._w_max = max(self._w_max, w)
        k0 = self.front + int(np.searchsorted(t[self.front:j], t[j] - w, side='right'))
        if k0 < j:
            sums, n = self._pair_sums(np.arange(k0, j), j)
            self._pairs += sums
            self._overlaps += n

    def _exclude(self, i: int) -> None:
        """Take point i (the first fitted one) out of the sums."""
        phi, last = self._phi, self.size - 1
        x, d = phi[i, 2], phi[i, 1]
        self._ls -= (1.0, x, d, x * x, x * d, d * d)
        hi = min(last, i + STREAM_LAGS)
        self._m[np.arange(i, hi + 1) - i] -= phi[i][None, :, None] * phi[i:hi + 1, None, :]
        if not self._window_ok(i):
            self._unknown -= 1
            return
        t = self._a[0]
        k1 = i + 1 + int(np.searchsorted(t[i + 1:last + 1], t[i] + self._w_max, side='left'))
        if k1 > i + 1:
            sums, n = self._pair_sums(i, np.arange(i + 1, k1))
            self._pairs -= sums
            self._overlaps -= n

    def _curves_variance(self, xm: float, dm: float, b: float, sxx: float) -> float:
        """:func:`curves_slope_variance` of the fitted points in O(grid log points).

        The fitted depth q_i = D + b (x_i - X) is monotone in time, so the points in each
        grid cell are a run of consecutive points (found by bisection on x), and the
        slope's weights on a cell's two grid depths are sums of 1, x and x^2 over the run
        (prefix sums); each grid depth's spread is interpolated between the two fine
        points whose fitted depths bracket it (:func:`numpy.interp` over the points
        ordered by fitted depth). A flat line (b = 0) takes the direct form. Fitted depths
        beyond the grid are clipped to its ends as there; a grid end that several clipped
        points reach takes the spread of the one nearest in fitted depth (the direct form's
        argsort takes whichever of the ties it puts last).
        """
        lo, hi = self.front, self.size
        f_lo = int(np.searchsorted(self._fine[0, :self._n_fine], lo))
        xf, sf = self._fine[1, f_lo:self._n_fine], self._fine[2, f_lo:self._n_fine]
        if xf.size < 2:
            return 0.0
        if b == 0.0 or not math.isfinite(b):
            t, _, sg, _ = self._a[:, lo:hi]
            tc = self._phi[lo:hi, 2] - xm
            return curves_slope_variance(tc / sxx, dm + b * tc, sg, np.isfinite(sg),
                                         self.curve_seeds)
        grid = DEFAULT_DEPTHS
        x = self._phi[lo:hi, 2]
        xs = xm + (grid - dm) / b  # x at which the fitted depth crosses each grid depth
        n = hi - lo
        if b > 0:  # points at or above grid depth j: [first[j], n)
            first = np.searchsorted(x, xs, side='left')
            above_lo, above_hi = first, np.full(grid.size, n)
        else:  # ... [0, last[j])
            last = np.searchsorted(x, xs, side='right')
            above_lo, above_hi = np.zeros(grid.size, dtype=np.int64), last

        def sums(a: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Sums of tc and tc^2 over the runs [a, c) of fitted points."""
            a, c = np.minimum(a, c) + lo, c + lo
            s0 = (c - a).astype(float)
            s1 = self._prefix[0, c] - self._prefix[0, a]
            s2 = self._prefix[1, c] - self._prefix[1, a]
            return s1 - xm * s0, s2 - 2.0 * xm * s1 + xm * xm * s0

        # cell k holds the points at or above g_k and not at or above g_(k+1)
        if b > 0:
            cell_a, cell_c = above_lo[:-1], above_lo[1:]
            below = (np.array([0]), above_lo[:1])
        else:
            cell_a, cell_c = above_hi[1:], above_hi[:-1]
            below = (above_hi[:1], np.array([n]))
        top = (above_lo[-1:], above_hi[-1:])
        t1, t2 = sums(cell_a, cell_c)
        width = np.diff(grid)
        w_frac = ((dm - grid[:-1]) * t1 + b * t2) / (sxx * width)
        on_grid = np.zeros(grid.size)
        on_grid[:-1] += t1 / sxx - w_frac
        on_grid[1:] += w_frac
        on_grid[0] += sums(*below)[0][0] / sxx  # clipped to the grid's ends
        on_grid[-1] += sums(*top)[0][0] / sxx
        v = on_grid @ _smoother()
        # the spreads at the grid depths: np.interp over the fine points by fitted depth;
        # p = fine points fitted below each grid depth, the bracket is (p - 1, p) in that order
        nf = xf.size
        p = (np.searchsorted(xf, xs, side='left') if b > 0
             else nf - np.searchsorted(xf, xs, side='right'))
        p0, p1 = np.clip(p - 1, 0, nf - 1), np.clip(p, 0, nf - 1)
        i0, i1 = (p0, p1) if b > 0 else (nf - 1 - p0, nf - 1 - p1)
        q0 = np.clip(dm + b * (xf[i0] - xm), grid[0], grid[-1])
        q1 = np.clip(dm + b * (xf[i1] - xm), grid[0], grid[-1])
        span = q1 - q0
        with np.errstate(divide='ignore', invalid='ignore'):
            slope = np.where(span > 0, (sf[i1] - sf[i0]) / span, 0.0)
        s_grid = np.where(p <= 0, sf[i1], np.where(p >= nf, sf[i0],
                                                    slope * (grid - q0) + sf[i0]))
        return float(np.sum(v ** 2 * s_grid ** 2)) / self.curve_seeds

    def fit(self) -> GrowthRate | None:
        """The growth rate of the points so far (:func:`points_growth_rate`); None: too few."""
        from scipy.special import stdtrit

        m = self.size - self.front
        if m < max(self.min_points, 3):
            return None
        lags = newey_west_lags(m)
        if lags > STREAM_LAGS:  # beyond the kept lags (3e6 points): the refit
            t, d, sg, w = self.arrays()
            return refit_growth_rate(t, d, self.fraction, self.min_points, sg,
                                     self.curve_seeds, w)
        n, sx, sd, sxx_raw, sxd_raw, sdd_raw = (float(v) for v in self._ls)
        xm, dm = sx / n, sd / n
        sxx = sxx_raw - sx * xm
        b = (sxd_raw - sx * dm) / sxx
        c = np.array([1.0, -xm, -dm + 2.0 * b * xm, -b, xm * dm - b * xm * xm])
        cm = c @ self._m[:min(lags, m - 1) + 1] @ c  # sum_i u_i u_(i+l), l = 0..
        weights = 2.0 * (1.0 - np.arange(1, cm.size) / (lags + 1.0))
        s_u = float(cm[0] + weights @ cm[1:])
        var_noise = max(s_u, 0.0) * m / (m - 2) / sxx ** 2
        dof = m - 2.0
        if self._unknown == 0 and self._overlaps > 0:
            p0, pxi, pxj, pxx = (float(v) for v in self._pairs)
            q = pxx - xm * (pxi + pxj) + xm * xm * p0  # sum over pairs of R tc_i tc_j
            sum_r = m + 2.0 * p0
            ara = (sxx + 2.0 * q) / sxx ** 2
            tr_hr = sum_r / m + (sxx + 2.0 * q) / sxx
            rss = max((sdd_raw - sd * dm) - b * (sxd_raw - sx * dm), 0.0)
            s2 = rss / max(m - tr_hr, 1.0)
            var_noise = max(var_noise, s2 * ara)
            dof = max(min(dof, m * m / sum_r - 2.0), 1.0)
        t = self._a[0, self.front:self.size]
        var_curves = self._curves_variance(xm, dm, b, sxx) if self.curve_seeds > 0 else 0.0
        s_b = math.sqrt(var_noise + var_curves)
        half = float(stdtrit(dof, 0.95)) * s_b
        return GrowthRate(3600.0 * b, 3600.0 * (b - half), 3600.0 * (b + half), m,
                          float(t[0]), float(t[-1]), 3600.0 * math.sqrt(var_noise),
                          3600.0 * math.sqrt(var_curves))

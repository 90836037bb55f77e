"""Monotone fit and inversion of one indicator-vs-depth curve (model.md section 7, steps 1-2).

An indicator's simulated mean curve over crack depth ratio q is replaced by a monotone fit
that noise cannot break (:func:`monotone_fit`, :class:`MonotoneCurve`): a local quadratic
smooths the mean, a weighted isotonic regression pools every wiggle with its neighbours and
a PCHIP through the pooled blocks gives a smooth monotone curve. A measured value is
inverted on it (:func:`invert_curve`, :func:`invert_one`) with its depth spread by the delta
method (sigma_q = sigma / |slope|) and the indicator's resolution. How the five
indicators' inversions combine into one estimate with a 90 % interval is
:mod:`gear_te_monitor.estimator`'s; the reasoning for each step is in its module docstring.
No file I/O, no ROS code.
"""
from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from functools import cached_property, lru_cache
import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq

#: Inversion outcome per indicator, in depth terms (see the module docstring).
Flag = Literal["ok", "low", "high", "flat", "invalid"]

Z90 = 1.6448536269514722
"""Two-sided 90 % normal quantile (the resolution rule's factor)."""
SPREAD_WINDOW = 2
"""Grid points each side pooled into the spread at a depth (variances averaged)."""
SMOOTH_WINDOW = 2
"""Grid points each side of the local quadratic that smooths a curve's mean before the
isotonic fit (0 = none; only with a stored spread)."""
SLOPE_STEP = 0.10
"""Half width of the secant giving the curve's slope for the delta method [depth ratio]."""


def float_vector(values: ArrayLike, name: str) -> NDArray[np.float64]:
    """``values`` as a read-only 1-D float64 copy of at least two finite points."""
    arr = np.array(values, dtype=np.float64, copy=True)
    if arr.ndim != 1 or arr.size < 2:
        raise ValueError(f"{name} must be a 1-D array of at least two points")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values")
    arr.setflags(write=False)
    return arr


def pooled_spread(spread: ArrayLike, window: int = SPREAD_WINDOW) -> NDArray[np.float64]:
    """Spread pooled over +-``window`` neighbouring depths: sqrt of the mean variance.

    A std over a few seeds is itself noisy (3 seeds: 2 dof); pooling 2 window + 1 depths
    multiplies the dof, at the price of smearing a step in the spread over a grid step.
    """
    s = np.asarray(spread, dtype=np.float64)
    var = s**2
    out = np.empty_like(s)
    for i in range(s.size):
        lo, hi = max(0, i - window), min(s.size, i + window + 1)
        out[i] = math.sqrt(float(np.mean(var[lo:hi])))
    return out


def isotonic_increasing(y: ArrayLike, w: ArrayLike) -> list[tuple[int, int, float, float]]:
    """Weighted isotonic (non-decreasing) regression by pool-adjacent-violators.

    Args:
        y: Values in grid order.
        w: Positive weights.

    Returns:
        Blocks ``(start, stop, value, weight)``, values strictly increasing, covering
        ``y[start:stop]`` in order.
    """
    blocks: list[list[float]] = []  # [start, stop, value, weight]
    for i, (yi, wi) in enumerate(zip(np.asarray(y, float), np.asarray(w, float), strict=True)):
        blocks.append([i, i + 1, float(yi), float(wi)])
        while len(blocks) > 1 and blocks[-2][2] >= blocks[-1][2]:
            b = blocks.pop()
            a = blocks[-1]
            wt = a[3] + b[3]
            a[2] = (a[2] * a[3] + b[2] * b[3]) / wt
            a[1], a[3] = b[1], wt
    return [(int(a), int(b), v, wt) for a, b, v, wt in blocks]


@dataclass(frozen=True, eq=False)
class MonotoneCurve:
    """A monotone fit of one indicator's curve, with its noise (module docstring, 1-2).

    Attributes:
        depths: The curve's depth grid.
        direction: +1 rising, -1 falling with depth, 0 flat (no fit).
        knot_q: Knot depths (one per pooled block), increasing.
        knot_v: Fitted values at the knots (monotone in ``direction``; strictly but for the
            two knots of a pooled first or last block).
        sigma: Pooled seed-to-seed spread of one measurement at each grid depth; None when
            the curves carry no spread.
        n_seeds: Seeds behind the curve mean (its noise is sigma / sqrt(n_seeds)).
        dof: Degrees of freedom of ``sigma`` (0 when unknown).
        mean_var: Variance of the smoothed curve mean at each grid depth (None: the raw
            mean's, sigma^2 / n_seeds).
    """

    depths: NDArray[np.float64]
    direction: int
    knot_q: NDArray[np.float64]
    knot_v: NDArray[np.float64]
    sigma: NDArray[np.float64] | None
    n_seeds: int
    dof: int
    mean_var: NDArray[np.float64] | None = None

    @property
    def q_start(self) -> float:
        """Shallow end of the curve's depth range."""
        return float(self.depths[0])

    @property
    def q_end(self) -> float:
        """Deep end of the curve's depth range (normally 1)."""
        return float(self.depths[-1])

    def _pchip(self) -> PchipInterpolator | None:
        if self.knot_q.size < 2:
            return None
        return _pchip(self.knot_q.tobytes(), self.knot_v.tobytes())

    def _scalar(self) -> ScalarCubic | None:
        if self.knot_q.size < 2:
            return None
        return _scalar_pchip(self.knot_q.tobytes(), self.knot_v.tobytes())

    def value(self, q: float) -> float:
        """Fitted indicator value at depth ``q`` (constant beyond the first / last knot)."""
        p = self._scalar()
        if p is None:
            return float(self.knot_v[0])
        qq = min(max(float(q), float(self.knot_q[0])), float(self.knot_q[-1]))
        return p(qq)

    def slope(self, q: float) -> float:
        """Secant slope of the fit over [q - h, q + h] within the range (h = SLOPE_STEP)."""
        a = max(self.q_start, q - SLOPE_STEP)
        b = min(self.q_end, q + SLOPE_STEP)
        if b <= a:
            return 0.0
        return (self.value(b) - self.value(a)) / (b - a)

    def spread(self, q: float) -> float:
        """Seed-to-seed spread of one measurement at depth ``q`` (NaN without a spread)."""
        if self.sigma is None:
            return math.nan
        return float(np.interp(q, self.depths, self.sigma))

    def noise(self, q: float) -> float:
        """Spread of a measurement's distance from the fitted curve at depth ``q``.

        The measurement's own spread widened by the noise of the curve mean:
        sigma sqrt(1 + 1/n_seeds) (NaN without a spread).
        """
        return math.sqrt(self.spread(q) ** 2 + self.mean_noise(q) ** 2)

    def mean_noise(self, q: float) -> float:
        """Standard deviation of the fitted curve's mean at ``q`` (NaN without a spread)."""
        if self.sigma is None:
            return math.nan
        if self.mean_var is None:
            return self.spread(q) / math.sqrt(self.n_seeds)
        return math.sqrt(float(np.interp(q, self.depths, self.mean_var)))

    def slope_bound(self, q: float) -> float:
        """Lower 95 % confidence bound of |slope| at ``q`` (0 when not significant).

        The secant's two ends carry the curve mean's noise sigma / sqrt(n_seeds), so the
        slope is uncertain by sqrt(s_a^2 + s_b^2) / (b - a) / sqrt(n_seeds); without a
        spread, |slope| itself. A curve whose slope the seeds do not pin down (S_r, S_alpha
        at most depths) thereby cannot claim a small depth spread.
        """
        slope = abs(self.slope(q))
        if self.sigma is None:
            return slope
        a = max(self.q_start, q - SLOPE_STEP)
        b = min(self.q_end, q + SLOPE_STEP)
        if b <= a:
            return 0.0
        err = math.hypot(self.mean_noise(a), self.mean_noise(b)) / (b - a)
        return max(slope - Z90 * err, 0.0)

    def invert(self, measured: float) -> tuple[float, int]:
        """Depth whose fitted value is ``measured``.

        Returns:
            (q, side): side 0 inside the fit's value range; -1 below its shallow end
            (q = the first knot); +1 beyond its deep end (q = the curve's end).
        """
        d = self.direction
        s = d * measured
        s_first, s_last = d * float(self.knot_v[0]), d * float(self.knot_v[-1])
        if s < s_first:
            return float(self.knot_q[0]), -1
        if s > s_last:
            return self.q_end, 1
        if s == s_last:
            return float(self.knot_q[-1]), 0
        p = self._scalar()
        assert p is not None  # s_first < s_last needs two knots
        q_hat = brentq(lambda q: d * (p(q) - measured), float(self.knot_q[0]),
                       float(self.knot_q[-1]), xtol=1e-15, rtol=8.9e-16)
        return float(q_hat), 0

    def values(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`value` at every depth of ``q`` (one PCHIP evaluation, same numbers)."""
        p = self._pchip()
        if p is None:
            return np.full(np.shape(q), float(self.knot_v[0]))
        return np.asarray(p(np.clip(q, float(self.knot_q[0]), float(self.knot_q[-1]))),
                          dtype=np.float64)

    def noises(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """:meth:`noise` at every depth of ``q`` (NaN without a spread)."""
        if self.sigma is None:
            return np.full(np.shape(q), math.nan)
        spread = np.interp(q, self.depths, self.sigma)
        if self.mean_var is None:
            mean = spread / math.sqrt(self.n_seeds)
        else:
            mean = np.sqrt(np.interp(q, self.depths, self.mean_var))
        return np.sqrt(spread ** 2 + mean ** 2)

    @cached_property
    def resolution(self) -> float:
        """Lowest resolvable depth: the rise from q = 0 reaches z90 (sigma(0) + sigma(q)).

        Without a spread, the first knot (where the fit starts to rise). NaN when the rise
        never reaches it (a flat curve). Computed once per curve (a curve never changes).
        """
        return curve_resolution(self)


@lru_cache(maxsize=256)
def _pchip(q_bytes: bytes, v_bytes: bytes) -> PchipInterpolator:
    """PCHIP through the knots, built once per curve (the monitor inverts at every update)."""
    return PchipInterpolator(np.frombuffer(q_bytes), np.frombuffer(v_bytes))


class ScalarCubic:
    """One PCHIP evaluated at one depth at a time, in plain floats (same numbers as scipy).

    ``PchipInterpolator.__call__`` costs about 5 us of array handling per scalar; the
    inversion's root search and the slopes call it dozens of times per diagnosis. This
    evaluates the same piecewise cubic the same way (the interval by bisection of the
    breakpoints, then ``c3 + c2 s + c1 s^2 + c0 s^3`` accumulated in that order with the
    powers of ``s = q - x_i`` built by repeated products, as scipy's ``PPoly`` does), so
    every value equals ``float(pchip(q))`` bit for bit (tests/test_monotone.py checks it).
    Inside the breakpoints only (the callers clamp).
    """

    __slots__ = ('_x', '_c0', '_c1', '_c2', '_c3', '_last')

    def __init__(self, pchip: PchipInterpolator) -> None:
        self._x = [float(v) for v in pchip.x]
        self._c0, self._c1, self._c2, self._c3 = ([float(v) for v in pchip.c[i]]
                                                  for i in range(4))
        self._last = len(self._x) - 2

    def __call__(self, q: float) -> float:
        """The cubic's value at ``q`` (``x[0] <= q <= x[-1]``)."""
        i = min(max(bisect_right(self._x, q) - 1, 0), self._last)
        s = q - self._x[i]
        res = self._c3[i]
        z = s
        res = res + self._c2[i] * z
        z = z * s
        res = res + self._c1[i] * z
        z = z * s
        return res + self._c0[i] * z


@lru_cache(maxsize=256)
def _scalar_pchip(q_bytes: bytes, v_bytes: bytes) -> ScalarCubic:
    """:class:`ScalarCubic` of the PCHIP through the knots, built once per curve."""
    return ScalarCubic(_pchip(q_bytes, v_bytes))


def curve_resolution(curve: MonotoneCurve) -> float:
    """See :attr:`MonotoneCurve.resolution`."""
    if curve.direction == 0:
        return math.nan
    first = float(curve.knot_q[0])
    if curve.sigma is None:
        return first
    v0, s0 = curve.value(curve.q_start), curve.noise(curve.q_start)
    grid = np.linspace(curve.q_start, curve.q_end, 401)
    rise = curve.direction * (curve.values(grid) - v0)
    hit = np.flatnonzero((rise > 0) & (rise >= Z90 * (s0 + curve.noises(grid))))
    return max(float(grid[hit[0]]), first) if hit.size else math.nan


def monotone_fit(depths: ArrayLike, values: ArrayLike, spread: ArrayLike | None = None,
                 n_seeds: int = 0) -> MonotoneCurve:
    """Monotone fit of one indicator curve (module docstring, steps 1-2).

    Args:
        depths: Depth grid q, strictly increasing.
        values: Mean indicator values on that grid.
        spread: Seed-to-seed std of the indicator per depth (None: unknown, unit weights).
        n_seeds: Seeds behind the mean (for the curve-mean noise and the dof).

    Returns:
        The :class:`MonotoneCurve`.
    """
    q = float_vector(depths, "depths")
    v = float_vector(values, "values")
    if q.shape != v.shape:
        raise ValueError("depths and values must have the same length")
    s = None if spread is None else float_vector(spread, "spread")
    return _fit(q.tobytes(), v.tobytes(), None if s is None else s.tobytes(), int(n_seeds))


@lru_cache(maxsize=256)
def _fit(q_b: bytes, v_b: bytes, s_b: bytes | None, n_seeds: int) -> MonotoneCurve:
    """:func:`monotone_fit` on bytes, cached: the live monitor fits the same curves often."""
    q, v = np.frombuffer(q_b), np.frombuffer(v_b)
    sigma = None
    dof = 0
    if s_b is not None:
        raw = pooled_spread(np.frombuffer(s_b))
        # No seed spread at all (one seed or noise-free chain): fall back to no spread.
        if n_seeds >= 2 and np.any(raw > 0):
            floor = max(float(np.max(raw)) * 1e-3, 1e-300)
            sigma = np.maximum(raw, floor)
            sigma.setflags(write=False)
            dof = (n_seeds - 1) * (2 * SPREAD_WINDOW + 1)
    w = np.ones_like(v) if sigma is None else n_seeds / sigma**2
    mean_var = None
    if sigma is not None and SMOOTH_WINDOW > 0 and q.size > 2 * SMOOTH_WINDOW + 1:
        smoother = local_quadratic(q, SMOOTH_WINDOW)
        v = smoother @ v
        mean_var = (smoother**2) @ (sigma**2) / n_seeds
        mean_var.setflags(write=False)
        w = 1.0 / mean_var
    # Direction from the whole curve: sign of the weighted least-squares slope.
    qm = np.average(q, weights=w)
    slope = float(np.sum(w * (q - qm) * (v - np.average(v, weights=w))))
    direction = int(np.sign(slope))
    if direction == 0:
        knots_q, knots_v = q[:1].copy(), v[:1].copy()
    else:
        blocks = isotonic_increasing(direction * v, w)
        if len(blocks) < 2:
            direction = 0
        kq: list[float] = []
        kv: list[float] = []
        for n, (a, b, val, _) in enumerate(blocks):
            if n in (0, len(blocks) - 1) and b - a > 1:
                # The end blocks span to the curve's ends: flat from q[a] to q[b - 1].
                kq += [float(q[a]), float(q[b - 1])]
                kv += [direction * val] * 2
            else:
                kq.append(float(np.average(q[a:b], weights=w[a:b])))
                kv.append(direction * val)
        knots_q, knots_v = np.array(kq), np.array(kv)
    for arr in (knots_q, knots_v):
        arr.setflags(write=False)
    return MonotoneCurve(q, direction, knots_q, knots_v, sigma, max(n_seeds, 1), dof, mean_var)


def local_quadratic(q: NDArray[np.float64], half: int) -> NDArray[np.float64]:
    """Linear smoother (n, n): a least-squares quadratic through 2 half + 1 grid points.

    Each row gives a point's value of the quadratic through the points around it (the
    window shifted inward at the ends): a Savitzky-Golay filter on a possibly uneven grid.
    Quadratics pass unchanged, and independent noise of a curve mean falls to about 0.7 of
    its own (window 5), as if it had twice the seeds.
    """
    n, m = q.size, 2 * half + 1
    out = np.zeros((n, n))
    for i in range(n):
        lo = min(max(0, i - half), n - m)
        x = q[lo:lo + m] - q[i]
        basis = np.vstack([np.ones(m), x, x**2]).T
        out[i, lo:lo + m] = np.linalg.pinv(basis)[0]
    return out


def invert_curve(depths: ArrayLike, values: ArrayLike, measured: float,
                 spread: ArrayLike | None = None, n_seeds: int = 0) -> tuple[float, Flag]:
    """Depth ratio whose fitted indicator value equals the measured one (one indicator).

    Args:
        depths: Depth grid q, strictly increasing.
        values: Indicator values on that grid.
        measured: The measured indicator value.
        spread: Seed-to-seed spread per depth (None: unknown).
        n_seeds: Seeds behind the curve.

    Returns:
        (q_hat, flag): "ok" with the depth; "low" (below the resolution) and "flat" /
        "invalid" with NaN; "high" with the curve's deep end, a lower bound.
    """
    inv = invert_one(monotone_fit(depths, values, spread, n_seeds), measured)
    return inv.depth, inv.flag


@dataclass(frozen=True)
class Inversion:
    """One indicator's inversion (module docstring).

    Attributes:
        flag: See :data:`Flag`.
        depth: Reported depth: the estimate when "ok", the curve's end when "high" (a
            lower bound), NaN otherwise.
        q: Internal depth (also below the resolution), clamped to the fit's range; NaN for
            "flat" / "invalid".
        sigma_q: Delta-method depth spread (NaN without a spread; inf on a flat piece).
        resolution: The curve's lowest resolvable depth (NaN for a flat curve).
        excess: How far beyond the curve's deep end the value lies, in spreads (0 inside;
            inf beyond without a spread).
    """

    flag: Flag
    depth: float
    q: float
    sigma_q: float
    resolution: float
    excess: float


def invert_one(curve: MonotoneCurve, measured: float) -> Inversion:
    """Invert one fitted curve (module docstring, steps 1-2, 5-6)."""
    nan = math.nan
    if not math.isfinite(measured):
        return Inversion("invalid", nan, nan, nan, curve.resolution, 0.0)
    res = curve.resolution
    if curve.direction == 0 or not math.isfinite(res):
        return Inversion("flat", nan, nan, nan, res, 0.0)
    q, side = curve.invert(measured)
    slope = curve.slope_bound(q)
    noise = curve.noise(q)
    sigma_q = noise / slope if slope > 0 else math.inf
    if side > 0:
        end = curve.noise(curve.q_end)
        gap = abs(measured - float(curve.knot_v[-1]))
        excess = gap / end if end > 0 else math.inf
        return Inversion("high", curve.q_end, q, sigma_q, res, excess)
    if q < res:
        return Inversion("low", nan, q, sigma_q, res, 0.0)
    return Inversion("ok", q, q, sigma_q, res, 0.0)

"""Crack depth estimation by inverting indicator-vs-depth curves (model.md section 7).

The five indicators of eqs. 24-28, measured on the TSA of the TE speed, are located on curves
of the same indicators simulated for crack depth ratios q = 0 ... 1 (paper Fig. 11, Table 2).

How a measured value becomes a number a person can trust (model.md 7, "Inversion"):

1. **Monotone fit.** Each indicator's mean curve is replaced by a monotone fit that noise
   cannot break (:func:`monotone_fit`): with a stored spread the mean is first smoothed by
   a local quadratic over +-:data:`SMOOTH_WINDOW` depths (:func:`local_quadratic`; the
   curve mean's noise, independent between depths since each depth draws its own seeds,
   falls to about 0.7 and is tracked through it); the direction is the sign of the weighted
   least-squares slope of the *whole* curve; a weighted isotonic regression (pool adjacent
   violators, weights n_seeds / sigma^2) pools every wiggle with its neighbours; a PCHIP
   through the pooled blocks (one knot per block at its weighted mean depth; the first and
   last blocks keep their whole span, flat, so a flat start such as the model's CF below
   q = 0.2 does not begin to rise early) gives a monotone, smooth curve.
   A wiggle anywhere only flattens the fit locally; it never cuts the curve short.
2. **Noise.** The curves carry the seed-to-seed spread sigma(q) of each indicator (a TSA of
   as many revolutions as the measurement's); it is pooled over neighbouring depths
   (:data:`SPREAD_WINDOW`) and widened by sqrt(1 + 1/n_seeds) for the noise of the curve
   mean itself. By the delta method the depth spread of one indicator is
   sigma_q = sigma / |slope|, the slope a secant of the fit over +-:data:`SLOPE_STEP`,
   taken at its lower 95 % confidence bound given the curve mean's noise
   (:meth:`MonotoneCurve.slope_bound`): a curve whose slope the seeds do not pin down
   (S_r, S_alpha over most depths) cannot claim a small spread and win the combination.
3. **Families.** CF, IF and CLF are one quantity in disguise (their ratios stay constant
   within 0.6 % over every depth and their seed residuals correlate at 0.998): they are one
   measurement (:data:`FAMILIES`), their depth the mean of the three and their sigma the
   mean of the three sigmas (perfect correlation). S_r and S_alpha are families of their
   own. Families above their resolution are combined by generalised least squares with the
   pooled seed-residual correlation the curves carry, at least
   :data:`FAMILY_CORRELATION_FLOOR` (weights kept non-negative), after a consistency test
   (:func:`consistent_families`): a family whose depth differs from the best-resolving
   family's by more than the 1e-3 two-sided quantile of the difference's spread is left
   out (a flat curve just over its resolution reads a deep crack with a small spread).
4. **Interval.** depth_ratio +- t sigma_c, t the 95 % Student quantile for the dof of the
   pooled spread (90 % two-sided), clipped to the curve's depth range; ``extra_sigma`` (a
   calibration's parameter uncertainty, depth units) is added in quadrature.
5. **Resolution.** An indicator detects depth q when its fitted rise from q = 0 is at least
   z90 (sigma_tot(0) + sigma_tot(q)) (z90 = 1.645): a healthy gear's 95th percentile and
   the crack's 5th percentile just meet there (the detection depth q_det, per indicator).
   The combined estimate is *below resolution* when the best-resolving family's depth lies
   under its q_det (a value inside the healthy spread always does): ``depth_ratio`` NaN,
   interval [0, resolution], where the resolution reported is q_det + t sigma_q(q_det)
   (with ``extra_sigma``), so that a crack deeper than it reads above q_det with the
   interval's confidence and "depth below 0.34" is a true statement.
6. **Beyond the curves.** A value past the curve's deep end (q = 1) is flagged ``high`` and
   its depth is the curve's end as a lower bound (>=); when the best family lies more than
   :data:`OUTSIDE_SIGMA` sigmas beyond, the measurement is outside the model: ``depth_ratio``
   NaN, ``depth_low`` the curve's end, ``depth_high`` NaN.

Per-indicator flags (depth terms): ``ok``; ``low`` below the indicator's resolution (depth
NaN); ``high`` beyond the curve's deep end (depth = the end, a bound); ``flat`` the fitted
curve never rises above its noise; ``invalid`` the value is missing or not finite. The
five-indicator mean of the ``ok`` estimates (what the paper's Table 2 average 0.821 is) is
reported beside the combined estimate.

Curves without a stored spread (old files, hand-made curves) still invert: no interval, the
resolution is where the fit starts to rise, and the combined estimate is the CF/IF/CLF mean
(the paper's text).

Building, storing and caching the curves needs the dynamic model (gear_sim) and the file
system and is :mod:`gear_te_monitor.curves`'s job; this module holds the curves' data type
and the combination (steps 3-6), and :mod:`gear_te_monitor.monotone` the fit and inversion
of one curve (steps 1-2): no file I/O, no ROS code.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
import json
import math
import os
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import t as student_t

from gear_te_monitor.indicators import INDICATOR_KEYS
from gear_te_monitor.monotone import (
    Flag,
    Inversion,
    MonotoneCurve,
    float_vector,
    invert_one,
    monotone_fit,
)

#: The crest, impulse and clearance factors: one family (the paper's estimate).
RATIO_KEYS: tuple[str, ...] = ("crest_factor", "impulse_factor", "clearance_factor")

#: Indicator families combined as independent-ish measurements (step 3 above).
FAMILIES: tuple[tuple[str, ...], ...] = (RATIO_KEYS, ("s_r",), ("s_alpha",))

#: What the combined estimate is: a number with an interval, below the curves' resolution,
#: beyond the curves' end, or nothing (no usable indicator).
Status = Literal["estimate", "below", "beyond", "none"]

LEVEL = 0.90
"""Coverage of the depth interval."""
FAMILY_CORRELATION_FLOOR = 0.5
"""Least correlation assumed between two families' depth errors in the combination.

The curves' seeds vary only the counter noise over one fixed window of revolutions; there
the residual correlation of CF with S_r / S_alpha is only about 0.0-0.2. Across make_bag
recordings (12 seeds, 20 revolutions, q = 0.6) it is 0.49 / 0.65, and S_r / S_alpha scatter
40 % more than the curves' spread says. The floor keeps the weakly sloped families from
pulling the estimate on the strength of a correlation the curves understate."""
OUTSIDE_SIGMA = 3.0
"""Sigmas beyond the curve's end past which a value is outside the model."""
CONSISTENCY_FALSE_REJECT = 1e-3
"""Probability that a family which measures the same depth as the best-resolving one is
left out of the combination by the consistency test (:func:`consistent_families`)."""


@dataclass(frozen=True, eq=False)
class IndicatorCurves:
    """Indicator values against crack depth ratio for one rig and processing chain.

    Attributes:
        depths: Crack depth ratios q (dimensionless, strictly increasing, normally 0 ... 1).
        values: One array per indicator of :data:`INDICATOR_KEYS`, same length as depths:
            the mean over the noise seeds.
        metadata: JSON-serialisable description of what the curves were built from (rig
            fingerprint, preset, te_mode, encoder chain, n_avg, seeds, code version ...).
            Normalised through :func:`canonical_json` as stored on disk (tuples become
            lists).
        spread: Optional, per indicator: the seed-to-seed standard deviation (ddof 1) of
            the indicator at each depth, i.e. the noise of one measured TSA of as many
            revolutions as the curves'. None: unknown (no interval).
        correlation: Optional (5, 5) correlation of the indicators' seed residuals (value
            minus the depth's mean) pooled over all depths, in :data:`INDICATOR_KEYS`
            order. None: families are taken as uncorrelated.
        n_seeds: Seeds behind each mean; 0 = the length of ``metadata["seeds"]``.
    """

    depths: NDArray[np.float64]
    values: Mapping[str, NDArray[np.float64]]
    metadata: Mapping[str, object] = field(default_factory=dict)
    spread: Mapping[str, NDArray[np.float64]] | None = None
    correlation: NDArray[np.float64] | None = None
    n_seeds: int = 0

    def __post_init__(self) -> None:
        """Validate and freeze the arrays."""
        depths = float_vector(self.depths, "depths")
        if not np.all(np.diff(depths) > 0):
            raise ValueError("depths must be strictly increasing")
        if set(self.values) != set(INDICATOR_KEYS):
            raise ValueError(f"values needs exactly the keys {INDICATOR_KEYS}")
        values = {}
        for key in INDICATOR_KEYS:
            arr = float_vector(self.values[key], f"values[{key!r}]")
            if arr.shape != depths.shape:
                raise ValueError(f"values[{key!r}] has {arr.size} points, depths {depths.size}")
            values[key] = arr
        spread = None
        if self.spread is not None:
            if set(self.spread) != set(INDICATOR_KEYS):
                raise ValueError(f"spread needs exactly the keys {INDICATOR_KEYS}")
            spread = {}
            for key in INDICATOR_KEYS:
                arr = float_vector(self.spread[key], f"spread[{key!r}]")
                if arr.shape != depths.shape or np.any(arr < 0):
                    raise ValueError(f"spread[{key!r}] must be {depths.size} values >= 0")
                spread[key] = arr
        corr = None
        if self.correlation is not None:
            corr = np.array(self.correlation, dtype=np.float64, copy=True)
            n = len(INDICATOR_KEYS)
            if corr.shape != (n, n) or not np.all(np.isfinite(corr)) or np.any(abs(corr) > 1):
                raise ValueError(f"correlation must be a finite ({n}, {n}) matrix in [-1, 1]")
            corr.setflags(write=False)
        metadata = json.loads(canonical_json(dict(self.metadata)))
        n_seeds = int(self.n_seeds)
        if n_seeds < 0:
            raise ValueError("n_seeds must be >= 0")
        if n_seeds == 0 and isinstance(metadata.get("seeds"), list):
            n_seeds = len(metadata["seeds"])
        object.__setattr__(self, "depths", depths)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "metadata", metadata)
        object.__setattr__(self, "spread", spread)
        object.__setattr__(self, "correlation", corr)
        object.__setattr__(self, "n_seeds", n_seeds)


# --------------------------------------------------------------------------- combination


def mean_depth(
    depth: Mapping[str, float],
    flags: Mapping[str, Flag] | None = None,
    keys: tuple[str, ...] = RATIO_KEYS,
) -> float:
    """Mean of the per-indicator depth estimates (section 7, inversion step 4; check 18).

    Args:
        depth: Depth estimate per indicator key.
        flags: Flag per key; when given, only keys flagged "ok" are averaged.
        keys: Indicators to average: :data:`RATIO_KEYS` (CF, IF, CLF) by default, or
            :data:`~gear_te_monitor.indicators.INDICATOR_KEYS` for the five-indicator mean.

    Returns:
        The mean of the finite, in-range estimates among ``keys``; NaN if there is none.
    """
    used = [
        float(depth[k])
        for k in keys
        if k in depth and math.isfinite(float(depth[k])) and (flags is None or flags.get(k) == "ok")
    ]
    return float(np.mean(used)) if used else math.nan


@dataclass(frozen=True)
class FamilyEstimate:
    """One family's depth (module docstring, step 3).

    Attributes:
        keys: The family's indicators.
        q: Mean internal depth of its usable members (NaN if none).
        sigma_q: Mean of their depth spreads (perfectly correlated members).
        resolution: Mean of their resolutions.
        status: "estimate", "below" (q under the resolution), "beyond" (every member lies
            more than OUTSIDE_SIGMA beyond the curve's end; when only some do, they are
            left out of the mean) or "none".
    """

    keys: tuple[str, ...]
    q: float
    sigma_q: float
    resolution: float
    status: Status


def _family(keys: tuple[str, ...], inv: Mapping[str, Inversion]) -> FamilyEstimate:
    used = [inv[k] for k in keys if inv[k].flag in ("ok", "low", "high")]
    if not used:
        return FamilyEstimate(keys, math.nan, math.nan, math.nan, "none")
    res = float(np.mean([i.resolution for i in used]))
    # Members far beyond the curve's end are outside the model: the family is beyond the
    # curves when all are; otherwise they are left out (a sibling contradicts them).
    near = [i for i in used if not (i.flag == "high" and not i.excess <= OUTSIDE_SIGMA)]
    if not near:
        return FamilyEstimate(keys, used[0].q, math.nan, res, "beyond")
    q = float(np.mean([i.q for i in near]))
    sigma = float(np.mean([i.sigma_q for i in near]))
    status: Status = "below" if q < res else "estimate"
    return FamilyEstimate(keys, q, sigma, res, status)


def family_correlation(curves: IndicatorCurves, families: list[FamilyEstimate],
                       directions: Mapping[str, int],
                       floor: float = FAMILY_CORRELATION_FLOOR) -> NDArray[np.float64]:
    """Correlation of the families' depth errors from the curves' residual correlation.

    A depth error is the value error divided by the slope, so the indicators' residual
    correlation carries over with the sign of the slopes; between two families it is the
    mean over their member pairs, and at least ``floor`` (also when the curves carry no
    correlation): :data:`FAMILY_CORRELATION_FLOOR` for the combination, 0 for the
    consistency test (:func:`consistent_families`), at most 0.99.
    """
    n = len(families)
    out = np.eye(n)
    index = {k: i for i, k in enumerate(INDICATOR_KEYS)}
    for a in range(n):
        for b in range(a + 1, n):
            r = float(floor)
            if curves.correlation is not None:
                r = max(r, float(np.mean([
                    curves.correlation[index[i], index[j]] * directions[i] * directions[j]
                    for i in families[a].keys for j in families[b].keys])))
            out[a, b] = out[b, a] = min(r, 0.99)
    return out


def consistent_families(curves: IndicatorCurves, families: Sequence[FamilyEstimate],
                        good: list[int], ref: int,
                        directions: Mapping[str, int]) -> list[int]:
    """The families of ``good`` whose depth agrees with the reference family's (step 3).

    The combination assumes every family measures one depth with Gaussian errors of
    spread sigma_q. Near a flat curve's resolution that fails: S_r is flat up to about
    q = 0.6 and then steep, so a noise draw that lifts it over its detection depth reads a
    deep crack with a small sigma_q (a true 0.37 read S_r 0.75 +- 0.04 beside CF 0.375 +-
    0.037, and the combination said 0.49). A family is kept when its difference from the
    reference family ``ref`` (the best-resolving one) lies within the two-sided
    ``1 - CONSISTENCY_FALSE_REJECT`` quantile of its spread,
    sqrt(sigma_f^2 + sigma_ref^2 - 2 r sigma_f sigma_ref) with r from
    :func:`family_correlation` *without* the combination's floor (the curves' own pooled
    residual correlation, at least 0); one that agrees is thus dropped with probability
    about 1e-3.

    Why no floor here: the floor (0.5) is a conservative choice for the *combination*
    (it keeps weakly sloped families from pulling the estimate), but in a difference a
    correlation assumed too high shrinks the spread and rejects families that agree. On
    10-revolution windows at 1000 rpm the CF / S_r and CF / S_alpha depth errors correlate
    at 0.04-0.35 (the curves carry 0.15 / 0.19), and with r = 0.5 the test's z scatters
    1.4 times wider than assumed for S_alpha at q = 0.8 (4 of 119 windows left out, 30
    times the nominal rate; ``bench/bench_depth_censoring.py``). A correlation assumed
    too low only widens the test (make_bag recordings correlate more, 0.49 / 0.65).

    Args:
        curves: The curves (their residual correlation).
        families: Every family's estimate.
        good: Indices of the families with an estimate and a finite spread.
        ref: Index of the reference family (in ``good``).
        directions: Slope sign per indicator key.

    Returns:
        The indices kept, in ``good``'s order (``ref`` always among them).
    """
    z = _consistency_z()
    a = families[ref]
    kept = []
    for i in good:
        b = families[i]
        if i != ref:
            r = float(family_correlation(curves, [a, b], directions, floor=0.0)[0, 1])
            var = a.sigma_q ** 2 + b.sigma_q ** 2 - 2.0 * r * a.sigma_q * b.sigma_q
            if abs(b.q - a.q) > z * math.sqrt(max(var, 0.0)):
                continue
        kept.append(i)
    return kept


def gls_combine(q: ArrayLike, sigma: ArrayLike, corr: ArrayLike) -> tuple[float, float, NDArray]:
    """Generalised least-squares mean of correlated estimates, weights kept >= 0.

    q_c = w'q with w = C^-1 1 / (1' C^-1 1), var q_c = 1 / (1' C^-1 1), C the covariance
    from ``sigma`` and ``corr``. A negative weight (an estimate whose information is already
    in a better, correlated one) drops that estimate and the rest are recombined.

    Returns:
        (q_c, sigma_c, weights) over all inputs (0 for dropped ones).
    """
    q, s = np.asarray(q, float), np.asarray(sigma, float)
    r = np.asarray(corr, float)
    keep = list(range(q.size))
    while True:
        c = r[np.ix_(keep, keep)] * np.outer(s[keep], s[keep])
        ci1 = np.linalg.solve(c, np.ones(len(keep)))
        total = float(ci1.sum())
        w = ci1 / total
        if np.all(w >= 0) or len(keep) == 1:
            weights = np.zeros(q.size)
            weights[keep] = w
            return float(w @ q[keep]), math.sqrt(1.0 / total), weights
        keep.pop(int(np.argmin(w)))


@dataclass(frozen=True)
class DepthEstimate:
    """Crack depth ratio estimates from one set of measured indicators (section 7).

    Attributes:
        depth: Reported depth per indicator key (see :class:`Inversion`.depth).
        flags: Inversion flag per indicator key (see :data:`Flag`).
        depth_ratio: The combined estimate (NaN below resolution, beyond the curves, or
            with no usable indicator).
        depth_ratio_all5: Mean of the five indicators' "ok" estimates (Table 2's average).
        depth_low: Lower end of the 90 % interval (0 below resolution, the curve's end
            beyond it; NaN without a spread).
        depth_high: Upper end (the resolution below it; NaN beyond the curves or without
            a spread).
        sigma: Standard deviation of ``depth_ratio`` (depth units, NaN when unknown).
        resolution: Lowest depth the best-resolving family resolves.
        status: See :data:`Status`.
        families: The per-family estimates behind the combination.
        weights: Weight of each family (``families`` order) in ``depth_ratio``.
    """

    depth: dict[str, float]
    flags: dict[str, Flag]
    depth_ratio: float
    depth_ratio_all5: float
    depth_low: float = math.nan
    depth_high: float = math.nan
    sigma: float = math.nan
    resolution: float = math.nan
    status: Status = "estimate"
    families: tuple[FamilyEstimate, ...] = ()
    weights: tuple[float, ...] = ()

    @property
    def depth_mean_all(self) -> float:
        """The five-indicator mean (contract name; = ``depth_ratio_all5``)."""
        return self.depth_ratio_all5

    @property
    def interval(self) -> tuple[float, float]:
        """(depth_low, depth_high)."""
        return self.depth_low, self.depth_high

    def to_json_dict(self, extended: bool = False) -> dict[str, object]:
        """JSON object of the ``estimate_depth`` CLI contract (NaN written as null).

        Args:
            extended: Also include ``depth_interval``, ``depth_flags``, ``depth_mean_all``
                (and its older name ``depth_ratio_all5``), ``depth_status`` and
                ``depth_resolution``.

        Returns:
            {"depth": {key: value}, "depth_ratio": value} (+ the extended keys).
        """

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        out: dict[str, object] = {
            "depth": {k: num(self.depth[k]) for k in INDICATOR_KEYS},
            "depth_ratio": num(self.depth_ratio),
        }
        if extended:
            out["depth_interval"] = [num(self.depth_low), num(self.depth_high)]
            out["depth_flags"] = {k: self.flags[k] for k in INDICATOR_KEYS}
            out["depth_mean_all"] = num(self.depth_ratio_all5)
            out["depth_ratio_all5"] = num(self.depth_ratio_all5)
            out["depth_status"] = self.status
            out["depth_resolution"] = num(self.resolution)
        return out


def fitted_curves(curves: IndicatorCurves) -> dict[str, MonotoneCurve]:
    """The monotone fit of every indicator curve (cached per curve content).

    Kept with ``curves`` too (the live monitor inverts the same curves at every update),
    as long as it holds the same arrays.
    """
    held = (curves.depths, curves.n_seeds, *(curves.values[k] for k in INDICATOR_KEYS),
            *(() if curves.spread is None else (curves.spread[k] for k in INDICATOR_KEYS)))
    kept = curves.__dict__.get('_fitted')
    if kept is not None and len(kept[0]) == len(held) \
            and all(a is b for a, b in zip(kept[0], held, strict=True)):
        return dict(kept[1])
    fits = {k: monotone_fit(curves.depths, curves.values[k],
                            None if curves.spread is None else curves.spread[k],
                            curves.n_seeds) for k in INDICATOR_KEYS}
    object.__setattr__(curves, '_fitted', (held, fits))  # frozen: not a field
    return dict(fits)


@lru_cache(maxsize=1)
def _consistency_z() -> float:
    """The consistency test's two-sided normal quantile (one scipy call, not one a diagnosis)."""
    from scipy.stats import norm

    return float(norm.ppf(1.0 - CONSISTENCY_FALSE_REJECT / 2.0))


@lru_cache(maxsize=64)
def _t_quantile(p: float, dof: float) -> float:
    """Student t quantile ``p`` at ``dof`` degrees of freedom (one scipy call per pair)."""
    return float(student_t.ppf(p, dof))


def estimate_depth(curves: IndicatorCurves, measured: Mapping[str, float], *,
                   extra_sigma: float = 0.0, level: float = LEVEL) -> DepthEstimate:
    """Invert every indicator curve and combine the families (module docstring, 1-6).

    Args:
        curves: Indicator-vs-depth curves built with the same chain as the measurement.
        measured: Measured indicator values by key; a missing key counts as "invalid".
        extra_sigma: More depth uncertainty added in quadrature to the combined spread
            (a calibration's parameter uncertainty) [depth ratio].
        level: Coverage of the interval (0.9 = 90 %).

    Returns:
        The :class:`DepthEstimate`.
    """
    if not (math.isfinite(extra_sigma) and extra_sigma >= 0):
        raise ValueError(f"extra_sigma must be a finite value >= 0, not {extra_sigma!r}")
    if not 0 < level < 1:
        raise ValueError(f"level must lie in (0, 1), not {level!r}")
    fits = fitted_curves(curves)
    inv = {k: invert_one(fits[k], float(measured.get(k, math.nan))) for k in INDICATOR_KEYS}
    depth = {k: inv[k].depth for k in INDICATOR_KEYS}
    flags: dict[str, Flag] = {k: inv[k].flag for k in INDICATOR_KEYS}
    all5 = mean_depth(depth, flags, INDICATOR_KEYS)
    fams = tuple(_family(keys, inv) for keys in FAMILIES)
    nan = math.nan

    def result(ratio: float, low: float, high: float, sigma: float, res: float,
               status: Status, weights: tuple[float, ...] = ()) -> DepthEstimate:
        return DepthEstimate(depth, flags, ratio, all5, low, high, sigma, res, status, fams,
                             weights)

    usable = [f for f in fams if f.status != "none"]
    if not usable:
        return result(nan, nan, nan, nan, nan, "none")
    ref = min(usable, key=lambda f: f.resolution)  # the best-resolving family
    q_start = min(fits[k].q_start for k in INDICATOR_KEYS)
    q_end = max(fits[k].q_end for k in INDICATOR_KEYS)
    has_spread = curves.spread is not None and all(fits[k].sigma is not None
                                                   for k in INDICATOR_KEYS)
    dof = min(fits[k].dof for k in INDICATOR_KEYS)
    z = _t_quantile(0.5 + level / 2, dof) if has_spread and dof > 0 else 0.0
    # The resolution reported: a crack this deep reads above the detection depth with the
    # interval's confidence (ref.resolution + z sigma_q there).
    resolution = ref.resolution
    if has_spread:
        used = [k for k in ref.keys if inv[k].flag != "invalid"]
        sig = [fits[k].noise(ref.resolution) / fits[k].slope_bound(ref.resolution)
               if fits[k].slope_bound(ref.resolution) > 0 else math.inf for k in used]
        resolution = min(q_end, ref.resolution + math.hypot(z * float(np.mean(sig)),
                                                            z * extra_sigma))
    if ref.status == "below":
        return result(nan, q_start, resolution, nan, resolution, "below")
    if ref.status == "beyond":
        return result(nan, q_end, nan, nan, resolution, "beyond")
    if not has_spread:
        return result(ref.q, nan, nan, nan, resolution, "estimate")
    good = [i for i, f in enumerate(fams) if f.status == "estimate"
            and math.isfinite(f.sigma_q) and f.sigma_q > 0]
    if not good:
        return result(ref.q, nan, nan, nan, resolution, "estimate")
    directions = {k: fits[k].direction for k in INDICATOR_KEYS}
    if fams.index(ref) in good:
        good = consistent_families(curves, fams, good, fams.index(ref), directions)
    corr = family_correlation(curves, [fams[i] for i in good], directions)
    q_c, sigma_c, w = gls_combine([fams[i].q for i in good], [fams[i].sigma_q for i in good],
                                  corr)
    weights = [0.0] * len(fams)
    for i, wi in zip(good, w, strict=True):
        weights[i] = float(wi)
    sigma = math.hypot(sigma_c, extra_sigma)
    low = max(q_start, q_c - z * sigma)
    high = min(q_end, q_c + z * sigma)
    return result(q_c, low, high, sigma, resolution, "estimate", tuple(weights))


# --------------------------------------------------------------------------- metadata JSON


def _json_default(obj: object) -> object:
    """JSON form of the numpy and path values :func:`canonical_json` accepts."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def canonical_json(obj: object) -> str:
    """Canonical JSON text: sorted keys, no whitespace, ASCII, shortest round-trip floats.

    numpy scalars and arrays become plain numbers and lists, paths become strings. NaN and
    infinities are rejected, as they have no JSON form.

    Args:
        obj: A JSON-serialisable object.

    Returns:
        The canonical JSON text.
    """
    return json.dumps(
        obj,
        sort_keys=True,
        separators=(",", ":"),
        ensure_ascii=True,
        allow_nan=False,
        default=_json_default,
    )

"""Crack detection against the TSA's own noise (model.md section 6, "Detection").

The localiser's rule (a moving-average peak of 6 robust spreads, section 6) measures the
peak against the spread of the moving average itself, so a longer average does not lower
what it can find relative to its false alarms. Here the decision is a hypothesis test on the
TSA's non-mesh shaft orders ``1..max_order`` (mesh orders ``N1 m`` excluded: a healthy
gear's TSA is mesh-periodic, model.md 6, Fig. 8 argument):

* **Noise of the TSA.** The per-order variance of a TSA of N revolutions is the
  revolution-to-revolution scatter of each order's coefficient divided by N, pooled over
  :data:`NOISE_BAND` neighbouring orders (``2 (N - 1)`` degrees of freedom per order). This
  is the textbook bound for independent revolutions; where the counter's quantisation
  pattern drifts by a fraction of a tick per revolution (model.md 5) the true TSA noise is
  smaller and the test conservative. Where it does not drift (a whole number of clock ticks
  per revolution: 600 rpm with the default 37 ppm clock), the pattern repeats, survives the
  TSA and is not in the scatter; its variance, from the counter's clock and jitter and the
  tick count the revolutions' durations show, is added (:func:`counter_noise`,
  :mod:`gear_te_monitor.counter_pattern`). With a window of two or more hunting periods
  (``H = N2 / gcd(N1, N2)`` pinion revolutions, 59 for 44/59) the noise is instead the
  scatter of the TSAs of whole hunting periods, divided by their number
  (:func:`block_noise`): over a hunting period the gear encoder's graduation pattern, and
  its cross terms with the pinion's, cancel from the TSA but not from the revolution
  scatter, which they inflate by an order of magnitude at 5e-6 rad.
* **Matched filter.** With the model's crack signature ``S`` (the tooth decision's
  template, :mod:`gear_te_monitor.tooth_template`: the TSA of a crack minus the healthy TSA,
  noise-free, at the operating point; :func:`template_shifts`) shifted to each pinion tooth,
  the whitened correlation
  ``z_j = sum Re(conj(S_j) X) / (v/2) / sqrt(sum |S_j|^2 / (v/2))`` is N(0, 1) for a healthy
  gear (Student t with the variance's dof). The crack is detected when ``max_j z_j`` exceeds
  the one-sided quantile of ``false_alarm / N1`` (Bonferroni over the teeth): a stated false
  alarm probability per independent window, not a tuned threshold.
* **Energy statistic** ``T = sum 2 |X|^2 / v``, chi-square with ``2K`` dof for a healthy
  gear, thresholded at its ``false_alarm`` quantile (F-corrected for the estimated
  variance). Reported with every decision and used for the "not a crack" rule below; it
  decides only when :func:`detect` is given no signature (the pipeline always has one). It
  is less robust than z: with a 10 MHz counter at 1000 rpm the healthy T averaged 1.16-1.18
  times its chi-square mean over 59 revolutions (30 trials) while the revolution scatter was
  the whole noise: 600,022.2 ticks per revolution repeat their pattern every 5 revolutions
  and 1 ns of jitter (0.01 tick) does not dither it. With the counter's repeating share
  (:func:`counter_noise`) it averages 0.93-0.97.
* **Not a crack.** A pinion-synchronous pattern that is not a crack (a pinion encoder
  graduation error, run-out) also correlates with the signature. The energy the best
  signature does not explain, ``T - z^2``, is then itself significant (above the energy
  threshold) and larger than the explained part ``z^2``: the decision is "pinion-synchronous
  pattern, not a crack signature (graduation error or run-out suspected: calibrate)", never a
  crack with a depth. A healthy baseline from ``calibrate`` removes such a pattern first.

All spectra are ``np.fft.rfft`` coefficients of the M-sample revolution [m/s]. The module
imports no ROS code; the statistic is a function of a TSA spectrum, its noise and a
signature, so other tooth decisions can reuse it.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gear_te_monitor.tsa import fill_missing

if TYPE_CHECKING:
    from gear_msgs_py.tsa_snapshot import DetectionStatistics
    from gear_rig.calibration import Calibration
    from gear_rig.rig import Rig
    from gear_te_monitor.tooth_scores import SignatureTemplate

DETECT_FALSE_ALARM = 1.0e-6
"""Probability that a healthy gear's independent detection window reads crack [-]."""
DETECT_REVOLUTIONS = 60
"""Revolutions of the long detection average (reset on an operating-point change)."""
MIN_DETECT_REVOLUTIONS = 5
"""Fewer revolutions give no noise estimate worth the name: the localiser's rule decides."""
NOISE_BAND = 9
"""Neighbouring non-mesh orders pooled for each order's noise variance."""
BLOCK_NOISE_BAND = 44
"""Orders pooled for the noise from hunting-period blocks (few blocks: wide pooling)."""
SIGNATURE_TOOTH = 15
"""Tooth the signature is simulated on; other teeth are phase shifts of it."""
BASELINE_SPEED_RTOL = 0.005
"""A healthy baseline is subtracted within this relative speed of its own [-]."""
VARIANCE_FLOOR_REL = 1.0e-6
"""Per-order noise rms floor relative to the TSA's rms, the noise-free chain's accuracy
(model.md 5: the chain reproduces the TE speed to 0.04 mm/s rms of ~100 mm/s)."""


def detection_orders(n_teeth: int, max_order: int, n_samples: int) -> NDArray[np.int64]:
    """Shaft orders the detection uses: 1..max_order without the mesh orders N1 m.

    Args:
        n_teeth: Pinion teeth N1.
        max_order: Highest order (the chain's band limit); <= 0 means all (M/2 - 1).
        n_samples: Samples per revolution M.
    """
    top = n_samples // 2 - 1 if max_order <= 0 else min(int(max_order), n_samples // 2 - 1)
    k = np.arange(1, top + 1)
    return k[k % int(n_teeth) != 0]


def order_coefficients(revolutions: ArrayLike, orders: NDArray[np.int64]) -> NDArray:
    """The rfft coefficients at ``orders`` of each revolution (NaN samples filled), (N, K)."""
    revs = np.atleast_2d(np.asarray(revolutions, dtype=np.float64))
    if np.isnan(revs).any():
        revs = np.array([fill_missing(r) if np.isnan(r).any() else r for r in revs])
    return np.fft.rfft(revs, axis=1)[:, orders]


def pooled_noise(coefficients: NDArray, band: int = NOISE_BAND,
                 floor: float = 0.0) -> tuple[NDArray[np.float64], float]:
    """Variance of the mean coefficient per order from the revolution scatter, and its dof.

    Args:
        coefficients: (N, K) complex order coefficients of N >= 2 revolutions.
        band: Orders pooled (a centred running mean of the per-order variances).
        floor: Lower bound of the returned variance (noise-free input).

    Returns:
        ``(v, dof)``: ``v[k] = E|mean_k - true_k|^2`` (real and imaginary part each v/2)
        and the degrees of freedom of each pooled estimate, ``2 (N - 1) band``.
    """
    c = np.asarray(coefficients)
    n = c.shape[0]
    if n < 2:
        raise ValueError('the noise needs at least two revolutions')
    per = np.sum(np.abs(c - c.mean(axis=0)) ** 2, axis=0) / (n - 1) / n
    band = max(1, min(int(band), per.size))
    kernel = np.ones(band)
    pooled = np.convolve(per, kernel, mode='same') / np.convolve(np.ones_like(per), kernel,
                                                                 mode='same')
    return np.maximum(pooled, floor), 2.0 * (n - 1) * band


def hunting_period(n_pinion: int, n_gear: int) -> int:
    """Pinion revolutions after which the same teeth (and encoder lines) meet again."""
    return int(n_gear) // math.gcd(int(n_pinion), int(n_gear))


def block_noise(coefficients: NDArray, period: int, band: int = BLOCK_NOISE_BAND,
                floor: float = 0.0) -> tuple[NDArray, NDArray[np.float64], float]:
    """The TSA over whole hunting periods and its noise from the periods' scatter.

    Args:
        coefficients: (N, K) order coefficients of consecutive revolutions, oldest first,
            N >= 2 ``period``.
        period: Hunting period H [revolutions].
        band: Orders pooled.
        floor: Lower bound of the variance.

    Returns:
        ``(mean, v, dof)``: the mean over the last B H revolutions (B = N // H), its
        per-order noise variance (scatter of the B period means / B) and its dof.
    """
    c = np.asarray(coefficients)
    blocks = c.shape[0] // int(period)
    if blocks < 2:
        raise ValueError('the block noise needs two hunting periods')
    means = c[c.shape[0] - blocks * period:].reshape(blocks, period, -1).mean(axis=1)
    var, dof = pooled_noise(means, band, floor)
    return means.mean(axis=0), var, dof


def tooth_shifts(signature: NDArray, orders: NDArray[np.int64], n_teeth: int,
                 tooth: int = SIGNATURE_TOOTH) -> NDArray:
    """The signature of ``tooth`` moved to every tooth 1..N1, (N1, K).

    Tooth j meshes (j - tooth) mesh periods 2 pi / N1 later in pinion angle than ``tooth``,
    so order k turns by ``exp(-i k 2 pi (j - tooth) / N1)``.
    """
    j = np.arange(1, int(n_teeth) + 1) - int(tooth)
    return signature[None, :] * np.exp(-2j * np.pi * np.outer(j, orders) / int(n_teeth))


def matched_statistics(mean: NDArray, variance: NDArray[np.float64],
                       shifted: NDArray) -> NDArray[np.float64]:
    """Whitened matched-filter statistic z_j of each candidate signature (N(0,1) if healthy).

    Args:
        mean: (K,) TSA order coefficients.
        variance: (K,) their noise variance (:func:`pooled_noise`).
        shifted: (J, K) candidate signatures (:func:`tooth_shifts`).
    """
    half = 0.5 * np.asarray(variance, dtype=np.float64)
    num = np.sum((np.conj(shifted) * mean[None, :]).real / half, axis=1)
    den = np.sqrt(np.sum(np.abs(shifted) ** 2 / half, axis=1))
    return num / np.where(den > 0, den, np.inf)


def energy_statistic(mean: NDArray, variance: NDArray[np.float64]) -> float:
    """``T = sum 2 |X_k|^2 / v_k``: chi-square with 2K dof for a healthy gear."""
    return float(np.sum(2.0 * np.abs(mean) ** 2 / np.asarray(variance, dtype=np.float64)))


@lru_cache(maxsize=64)
def matched_threshold(false_alarm: float, n_teeth: int, dof: float) -> float:
    """One-sided threshold of max_j z_j: Student t quantile of ``false_alarm / N1``."""
    from scipy.stats import t as student_t

    return float(student_t.isf(false_alarm / int(n_teeth), dof))


@lru_cache(maxsize=64)
def energy_threshold(false_alarm: float, n_orders: int, dof: float) -> float:
    """Threshold of T: ``2K`` times the F(2K, dof) quantile of ``false_alarm``."""
    from scipy.stats import f as fisher_f

    return float(2 * n_orders * fisher_f.isf(false_alarm, 2 * n_orders, dof))


@dataclass(frozen=True)
class Detection:
    """One detection decision.

    Attributes:
        detected: The statistic exceeds its threshold.
        method: ``'signature'`` (matched filter), ``'energy'`` or ``'none'`` (too few
            revolutions: the localiser's rule decides).
        statistic: max_j z_j (signature) or T (energy).
        threshold: The statistic's threshold at :attr:`false_alarm`.
        revolutions: Revolutions behind the TSA.
        false_alarm: The stated false-alarm probability.
        best_tooth: Tooth of the largest z_j (1-based; 0 without a signature).
        energy: T, reported with either method (NaN for ``'none'``).
        energy_threshold: T's threshold at :attr:`false_alarm`.
        pattern: A significant pinion-synchronous pattern the signature does not explain
            (``T - z^2`` above the energy threshold and above ``z^2``): not a crack.
        noise: (K,) the variance of the TSA's order coefficients the decision used, at
            the detection orders (None for ``'none'``): the tooth decision on the long TSA
            scores its teeth against the same noise.
        tooth_z: (N1,) z_j of every tooth (None without a signature): the whitened scores
            the crack call names the tooth from (:mod:`gear_te_monitor.crack_call`).
    """

    detected: bool
    method: str
    statistic: float
    threshold: float
    revolutions: int
    false_alarm: float = DETECT_FALSE_ALARM
    best_tooth: int = 0
    energy: float = math.nan
    energy_threshold: float = math.nan
    pattern: bool = False
    noise: NDArray[np.float64] | None = field(default=None, repr=False, compare=False)
    tooth_z: NDArray[np.float64] | None = field(default=None, repr=False, compare=False)

    @property
    def margin(self) -> float:
        """Statistic over threshold (> 1: detected)."""
        return self.statistic / self.threshold if self.threshold > 0 else math.nan

    def to_json_dict(self) -> dict[str, object]:
        """The decision for the diagnosis JSON (key ``detection``)."""
        return {'detected': bool(self.detected), 'method': self.method,
                'statistic': float(self.statistic), 'threshold': float(self.threshold),
                'revolutions': int(self.revolutions), 'false_alarm': float(self.false_alarm),
                'best_tooth': int(self.best_tooth), 'energy': float(self.energy),
                'energy_threshold': float(self.energy_threshold),
                'pattern': bool(self.pattern)}


NOT_DECIDED = Detection(False, 'none', math.nan, math.nan, 0)


def detect(coefficients: NDArray, n_teeth: int, orders: NDArray[np.int64],
           signature: NDArray | None = None, false_alarm: float = DETECT_FALSE_ALARM,
           rms: float = 0.0, n_samples: int = 0, baseline_noise: float = 0.0,
           period: int = 0, pattern: NDArray[np.float64] | None = None) -> Detection:
    """Decide crack / healthy from the order coefficients of N revolutions.

    Args:
        coefficients: (N, K) order coefficients at ``orders`` (:func:`order_coefficients`).
        n_teeth: Pinion teeth N1.
        orders: The orders of the columns (:func:`detection_orders`).
        signature: (K,) model crack signature on :data:`SIGNATURE_TOOTH`
            (a test signal), or (N1, K) already moved to every tooth
            (:func:`tooth_shifts`); None = energy statistic.
        false_alarm: Stated false-alarm probability per independent window.
        rms: The TSA's rms [m/s], for the noise floor (:data:`VARIANCE_FLOOR_REL`).
        n_samples: Samples per revolution M (the floor's white-noise scale).
        baseline_noise: A subtracted baseline's variance relative to the TSA's
            (N / N_baseline: the same chain over N_baseline revolutions).
        period: Hunting period H; with N >= 2 H revolutions (consecutive, oldest first)
            the TSA and its noise are those of whole periods (:func:`block_noise`).
        pattern: (K,) variance beyond the scatter (:func:`counter_noise`); None = 0.
    """
    c = np.asarray(coefficients)
    n = c.shape[0]
    if n < MIN_DETECT_REVOLUTIONS:
        return Detection(False, 'none', math.nan, math.nan, n, false_alarm)
    mean, var, dof = detection_moments(c, rms, n_samples, period, pattern)
    return decide(mean, var * (1.0 + float(baseline_noise)), dof, n, n_teeth, orders,
                  signature, false_alarm)


def detection_moments(coefficients: NDArray, rms: float, n_samples: int, period: int = 0,
                      pattern: NDArray[np.float64] | None = None
                      ) -> tuple[NDArray, NDArray[np.float64], float]:
    """The statistics step of :func:`detect`: the TSA's order coefficients and their noise.

    Args:
        coefficients: (N, K) order coefficients of N >= 2 revolutions, oldest first.
        rms: The TSA's rms [m/s] for the noise floor (:data:`VARIANCE_FLOOR_REL`).
        n_samples: Samples per revolution M.
        period: Hunting period H; with N >= 2 H the mean and noise of whole periods
            (:func:`block_noise`), else of the revolutions (:func:`pooled_noise`).
        pattern: (K,) variance the TSA holds beyond that scatter, added to it: the
            counter's repeating quantisation pattern (:func:`counter_noise`); None = 0.

    Returns:
        ``(mean, v, dof)``: the mean coefficients [m/s], their variance with its floor
        ``M (1e-6 rms)^2 / N`` and its degrees of freedom.
    """
    c = np.asarray(coefficients)
    n = c.shape[0]
    floor = int(n_samples) * (VARIANCE_FLOOR_REL * rms) ** 2 / n
    if period > 0 and n >= 2 * period:
        mean, var, dof = block_noise(c, period, floor=floor)
    else:
        var, dof = pooled_noise(c, floor=floor)
        mean = c.mean(axis=0)
    if pattern is not None:
        var = var + pattern
    return mean, var, dof


def counter_noise(speeds_rad_s: ArrayLike | None, rig: Rig, orders: NDArray[np.int64],
                  n_samples: int, period: int = 0) -> NDArray[np.float64] | None:
    """The counter's repeating quantisation pattern as TSA variance at ``orders`` [(m/s)^2].

    The revolution scatter does not see a quantisation pattern that does not drift from one
    revolution to the next (a whole number of clock ticks per revolution, e.g. 600 rpm with
    the default 37 ppm clock), although the TSA holds it in full
    (:mod:`gear_te_monitor.counter_pattern`, model.md 6 "Detection"). ``speeds_rad_s``: the
    window's revolutions, oldest first, as :func:`detection_moments` gets them (cut to whole
    hunting periods; the scatter is that of the periods when there are two or more); the
    rig's counter clock and jitter. None: nothing to add (no speeds, or no repeating pattern).
    """
    from gear_te_monitor.counter_pattern import pattern_variance

    if speeds_rad_s is None:
        return None
    w = np.asarray(speeds_rad_s, dtype=np.float64)
    block = int(period) if period > 0 and w.size >= 2 * period else 1
    enc = rig.encoder
    return pattern_variance(w, block, orders, n_samples, enc.lines, rig.geometry.rb1,
                            enc.clock_hz, enc.jitter_s)


def decide(mean: NDArray, var: NDArray[np.float64], dof: float, n: int, n_teeth: int,
           orders: NDArray[np.int64], signature: NDArray | None = None,
           false_alarm: float = DETECT_FALSE_ALARM) -> Detection:
    """The decision step of :func:`detect` on given moments (:func:`detection_moments`).

    ``mean`` (K,) coefficients, ``var`` (K,) their variance (a subtracted baseline's noise
    already added), ``dof`` its degrees of freedom, ``n`` the revolutions behind them; the
    other arguments as :func:`detect`'s.
    """
    t_energy = energy_statistic(mean, var)
    th_energy = energy_threshold(false_alarm, orders.size, dof)
    if signature is None or not np.any(signature):
        return Detection(t_energy > th_energy, 'energy', t_energy, th_energy, n, false_alarm,
                         0, t_energy, th_energy, noise=var)
    shifted = signature if np.ndim(signature) == 2 else tooth_shifts(signature, orders, n_teeth)
    z = matched_statistics(mean, var, shifted)
    best = int(np.argmax(z))
    th = matched_threshold(false_alarm, n_teeth, dof)
    unexplained = t_energy - max(float(z[best]), 0.0) ** 2
    pattern = bool(unexplained > th_energy and unexplained > float(z[best]) ** 2)
    return Detection(bool(z[best] > th), 'signature', float(z[best]), th, n, false_alarm,
                     best + 1, t_energy, th_energy, pattern, var, np.asarray(z))


def template_shifts(template: SignatureTemplate, orders: NDArray[np.int64]) -> NDArray:
    """The model's signature on every tooth at ``orders``, (N1, K), from the tooth template.

    The tooth decision's template (:mod:`gear_te_monitor.tooth_template`): one simulation
    per operating point serves both the detection and the tooth decision.

    ``template.rotated`` holds the conjugated spectra per tooth; :func:`matched_statistics`
    conjugates again.
    """
    if orders.size and int(orders[-1]) > template.max_order:
        raise ValueError(f'the template reaches order {template.max_order}, the detection '
                         f'{int(orders[-1])}')
    return np.conj(template.rotated[:, orders])


class OrderAccumulator:
    """The long detection average: order coefficients of the last N revolutions.

    Stores each revolution's coefficients at :func:`detection_orders` (one rfft when it is
    added), so a 60-revolution decision costs no more than a 10-revolution one. The speed of
    every revolution is kept: :meth:`add` resets the average when a revolution's speed leaves
    ``tolerance`` of the held mean (the operating point changed; the signal is not
    stationary across it).

    Args:
        capacity: Revolutions N held (:data:`DETECT_REVOLUTIONS`).
        orders: Orders stored.
        speed_tolerance: Relative speed change that restarts the average.
    """

    def __init__(self, capacity: int, orders: NDArray[np.int64],
                 speed_tolerance: float = 0.005) -> None:
        if capacity < 1:
            raise ValueError('capacity must be >= 1')
        self.orders = np.asarray(orders, dtype=np.int64)
        self.capacity = int(capacity)
        self.speed_tolerance = float(speed_tolerance)
        self._coef = np.zeros((self.capacity, self.orders.size), dtype=np.complex128)
        self._speed = np.zeros(self.capacity)
        self._next = 0
        self.count = 0
        self.resets = 0

    def reset(self) -> None:
        """Forget the held revolutions."""
        self._next = 0
        self.count = 0

    def add(self, revolution: ArrayLike, speed_rad_s: float = math.nan) -> None:
        """Add one revolution (NaN samples filled) at mean speed ``speed_rad_s``."""
        if self.count and math.isfinite(speed_rad_s):
            held = float(np.mean(self.speeds))
            if abs(speed_rad_s / held - 1.0) > self.speed_tolerance:
                self.reset()
                self.resets += 1
        self._coef[self._next] = order_coefficients(revolution, self.orders)[0]
        self._speed[self._next] = speed_rad_s
        self._next = (self._next + 1) % self.capacity
        self.count = min(self.count + 1, self.capacity)

    @property
    def speeds(self) -> NDArray[np.float64]:
        """Mean speeds of the held revolutions [rad/s] (any order)."""
        return self._speed[: self.count] if self.count < self.capacity else self._speed

    def newest(self, n: int, max_order: int) -> NDArray | None:
        """(n, max_order + 1) coefficients of orders 0..max_order of the newest n revolutions.

        Oldest first; None when fewer are held or the stored orders are not 0, 1, ...,
        max_order (the pipeline stores exactly those, so the tooth scores' noise,
        ``tooth_scores.spectral_noise_power``, reuses them instead of transforming the
        short TSA's revolutions again).
        """
        top = int(max_order) + 1
        if n < 1 or self.count < n or self.orders.size < top \
                or not np.array_equal(self.orders[:top], np.arange(top)):
            return None
        rows = (self._next - n + np.arange(n)) % self.capacity
        return self._coef[rows, :top]

    @property
    def coefficients(self) -> NDArray:
        """(count, K) coefficients of the held revolutions, oldest first."""
        if self.count < self.capacity:
            return self._coef[: self.count]
        return np.roll(self._coef, -self._next, axis=0)

    @property
    def ordered_speeds(self) -> NDArray[np.float64]:
        """(count,) mean speeds of the held revolutions [rad/s], oldest first."""
        if self.count < self.capacity:
            return self._speed[: self.count]
        return np.roll(self._speed, -self._next)


def long_average_revolutions(requested: int, rig: Rig) -> int:
    """Revolutions the long detection average holds (two hunting periods behind a baseline).

    ``requested``, or at least two hunting periods H on a rig whose calibration carries a
    healthy baseline. The monitor then subtracts the pinion encoder's pattern (graduation
    errors, run-out: :func:`baseline_correction`); what is left of the encoders' patterns
    is the gear encoder's, which cancels only over whole hunting periods and inflates the
    revolution scatter many-fold (model.md 6). The noise is then the scatter of the
    period TSAs (:func:`block_noise`), which needs two periods: ``max(requested, 2 H)``
    (118 revolutions for 44/59 teeth, 7 s at 1000 rpm). 0 (the long average off) stays 0.
    """
    n = int(requested)
    cal = rig.calibration
    if n <= 0 or cal is None or np.asarray(cal.baseline_tsa).size == 0:
        return n
    return max(n, 2 * hunting_period(rig.geometry.N1, rig.geometry.N2))


def detect_revolutions(revolutions: Sequence[ArrayLike] | NDArray, rig: Rig, max_order: int,
                       false_alarm: float = DETECT_FALSE_ALARM,
                       signature: bool = True,
                       speeds_rad_s: ArrayLike | None = None) -> Detection:
    """:func:`detect` over whole revolutions of a recording (offline trials, tests).

    Like the pipeline (:func:`long_detection`), the window is cut to whole hunting periods.

    Args:
        revolutions: (N, M) TE-speed revolutions [m/s].
        rig: Rig at the recording's operating point (teeth; the signature's model).
        max_order: Band limit in shaft orders.
        false_alarm: Stated false-alarm probability.
        signature: Use the model's signature (else the energy statistic).
        speeds_rad_s: (N,) mean speed of each revolution [rad/s] (``TeResult``'s), for the
            counter's repeating pattern (:func:`counter_noise`); None = not modelled.
    """
    from gear_te_monitor.tooth_template import template_for

    revs = np.atleast_2d(np.asarray(revolutions, dtype=np.float64))
    n1 = rig.geometry.N1
    period = hunting_period(n1, rig.geometry.N2)
    speeds = None if speeds_rad_s is None else np.asarray(speeds_rad_s, dtype=np.float64)
    if speeds is not None and speeds.shape != revs.shape[:1]:
        raise ValueError(f'{speeds.size} speeds for {revs.shape[0]} revolutions')
    if revs.shape[0] >= period:   # whole hunting periods, as the pipeline
        keep = (revs.shape[0] // period) * period
        revs = revs[revs.shape[0] - keep:]
        speeds = None if speeds is None else speeds[speeds.size - keep:]
    orders = detection_orders(n1, max_order, revs.shape[1])
    sig = template_shifts(template_for(rig, max_order), orders) if signature else None
    rms = float(np.sqrt(np.nanmean(np.nanmean(revs, axis=0) ** 2)))
    return detect(order_coefficients(revs, orders), n1, orders, sig, false_alarm, rms,
                  revs.shape[1], period=period,
                  pattern=counter_noise(speeds, rig, orders, revs.shape[1], period))


def baseline_correction(calibration: Calibration | None, speed_rpm: float,
                        orders: NDArray[np.int64]) -> tuple[NDArray | None, int]:
    """The healthy baseline's coefficients at ``orders`` to subtract, and its revolutions.

    The pinion encoder's graduation pattern (and any other healthy pinion-synchronous content:
    run-out, profile errors) survives every TSA; the baseline TSA of ``calibrate`` holds it
    as the monitor's chain sees it. In TE speed the pattern scales with the speed
    (``R_p omega d eps / d theta``), so it is removed only within
    :data:`BASELINE_SPEED_RTOL` of the baseline's speed; elsewhere (None) the "not a crack"
    rule of :func:`detect` still keeps a pattern from reading as a crack.
    """
    if calibration is None or calibration.baseline_tsa.size == 0:
        return None, 0
    if abs(speed_rpm / calibration.pinion_speed_rpm - 1.0) > BASELINE_SPEED_RTOL:
        return None, 0
    return (np.fft.rfft(calibration.baseline_tsa)[orders],
            max(int(calibration.baseline_revolutions), 1))


def _whole_periods(accumulator: OrderAccumulator, rig: Rig
                   ) -> tuple[float, int, int, NDArray]:
    """The long average's window: speed [rpm], N1, hunting period H, coefficients.

    The held coefficients are cut to whole periods once it holds one (oldest first).
    """
    speed = float(np.mean(accumulator.speeds)) * 60.0 / (2.0 * math.pi)
    n1 = rig.geometry.N1
    period = hunting_period(n1, rig.geometry.N2)
    coef = accumulator.coefficients
    if coef.shape[0] >= period:
        coef = coef[coef.shape[0] - (coef.shape[0] // period) * period:]
    return speed, n1, period, coef


def long_detection(accumulator: OrderAccumulator, rig: Rig,
                   template: SignatureTemplate | None, max_order: int, n_samples: int,
                   false_alarm: float = DETECT_FALSE_ALARM
                   ) -> tuple[Detection | None, NDArray[np.float64] | None]:
    """The decision of the long average and its TSAs [m/s] (the pipeline's hook).

    The window is the held revolutions, cut to whole hunting periods once it holds one
    (:func:`hunting_period`: the gear encoder's pattern then cancels from the TSA). The
    signature is the model's at the measured operating point (``template``, the tooth
    decision's: :func:`gear_te_monitor.tooth_template.template_at`). A
    calibrated rig's healthy baseline is subtracted from the non-mesh orders first
    (:func:`baseline_correction`), its own noise (the same chain over its revolutions)
    added to the variance. The statistics step (:func:`long_statistics`, the TSA stage's)
    and the decision (:func:`long_decision`, the diagnoser's) in one call.

    Returns:
        ``(detection, tsa)``: the decision and the corrected TSA of orders 0..max_order
        for the zone and tooth (the depth keeps the monitor's TSA, as its curves were
        built); None, None below :data:`MIN_DETECT_REVOLUTIONS` revolutions or without a
        template (the model cannot run at the operating point: the short TSA decides).
    """
    return long_decision(long_statistics(accumulator, rig, max_order, n_samples), rig,
                         template, max_order, n_samples, false_alarm)


def detection_noise_power(detection: Detection, template: SignatureTemplate
                          ) -> NDArray[np.float64] | None:
    """The detection's noise as the tooth decision's per-order noise power P_n.

    Both are variances of the TSA's rfft coefficients; the detection's are at the non-mesh
    orders 1..max_order (:func:`detection_orders`), the scores' at orders 0..max_order
    with DC and the mesh orders at 0 (``tooth_scores.order_noise_power``). None when the
    bands differ.
    """
    if detection.noise is None:
        return None
    orders = detection_orders(template.n_teeth, template.max_order, template.n_samples)
    if orders.size != detection.noise.size:
        return None
    power = np.zeros(template.max_order + 1)
    power[orders] = detection.noise
    return power


def long_statistics(accumulator: OrderAccumulator, rig: Rig, max_order: int, n_samples: int
                    ) -> DetectionStatistics | None:
    """The statistics step of :func:`long_detection`, computed where the revolutions are.

    The held revolutions cut to whole hunting periods, their mean spectrum over
    ``accumulator.orders`` (the long TSA) and, at :func:`detection_orders`, the mean and
    noise of :func:`detection_moments` (floor from the uncorrected TSA's rms, as
    :func:`long_detection`). None below :data:`MIN_DETECT_REVOLUTIONS`. With
    :func:`long_decision` it gives :func:`long_detection`'s answer: bit for bit without a
    baseline; with one, the baseline is subtracted from the means rather than from each
    revolution (equal up to rounding).
    """
    from gear_msgs_py.tsa_snapshot import DetectionStatistics

    if accumulator.count < MIN_DETECT_REVOLUTIONS:
        return None
    speed, n1, period, coef = _whole_periods(accumulator, rig)
    orders = detection_orders(n1, max_order, n_samples)
    window = coef.mean(axis=0)
    mean = np.zeros(n_samples // 2 + 1, dtype=np.complex128)
    mean[accumulator.orders] = window
    rms = float(np.sqrt(np.mean(np.fft.irfft(mean, n_samples) ** 2)))
    c = coef[:, orders]
    speeds = accumulator.ordered_speeds[accumulator.count - coef.shape[0]:]
    m, var, dof = detection_moments(c, rms, n_samples, period,
                                    counter_noise(speeds, rig, orders, n_samples, period))
    window = window.copy()
    window[orders] = c.mean(axis=0)  # summed as long_detection sums its long TSA
    return DetectionStatistics(int(coef.shape[0]), speed, window, m, var, float(dof))


def long_decision(stats: DetectionStatistics | None, rig: Rig,
                  template: SignatureTemplate | None, max_order: int, n_samples: int,
                  false_alarm: float = DETECT_FALSE_ALARM
                  ) -> tuple[Detection | None, NDArray[np.float64] | None]:
    """The decision step of :func:`long_detection` on :func:`long_statistics`.

    The calibrated rig's healthy baseline (:func:`baseline_correction`) is subtracted from
    the means and its noise added; the matched filter and the thresholds of
    :func:`decide`. Returns ``(detection, long TSA [m/s])`` as :func:`long_detection`;
    None, None without statistics or template.

    Raises:
        ValueError: The statistics do not fit the rig and band (other orders).
    """
    if stats is None or template is None:
        return None, None
    n1 = rig.geometry.N1
    orders = detection_orders(n1, max_order, n_samples)
    window = np.asarray(stats.window_mean)
    if stats.mean.size != orders.size or stats.variance.size != orders.size \
            or window.size <= int(orders[-1] if orders.size else 0):
        raise ValueError(f'detection statistics of {stats.mean.size} orders, the rig and band '
                         f'need {orders.size}')
    base, n_base = baseline_correction(rig.calibration, stats.speed_rpm, orders)
    full = np.zeros(n_samples // 2 + 1, dtype=np.complex128)
    full[: window.size] = window
    m = stats.mean if base is None else stats.mean - base
    full[orders] = window[orders] if base is None else window[orders] - base
    extra = 0.0 if base is None else stats.revolutions / n_base
    signature = template_shifts(template, orders)
    return (decide(m, stats.variance * (1.0 + extra), stats.dof, stats.revolutions, n1, orders,
                   signature, false_alarm), np.fft.irfft(full, n_samples))

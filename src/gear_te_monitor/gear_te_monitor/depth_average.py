"""How many revolutions the depth estimate averages, and the TSA it inverts (model.md 7).

The paper averages 10 revolutions at 1000 rpm (Fig. 6), and the monitor publishes that TSA
(``/gear/tsa``) and localises on it. The depth needs more at higher speeds, for a reason of
physics rather than tuning:

* the counter's noise of one TE-speed sample is
  ``sigma_TE ~ R_p Omega / (sqrt(6) f_c) sqrt(dt_1^-2 + dt_2^-2)`` (model.md 5) with pulse
  intervals ``dt ~ 1 / Omega``: it grows as ``Omega^2`` (a fixed clock tick on a shorter
  interval). More precisely, an interval is the difference of two edge counts, each off by
  the tick's quantisation (uniform, variance ``1 / (12 f_c^2)``) and the edge jitter
  (variance ``sigma_j^2``), so its timing error has the variance
  ``tau^2 = 1 / (6 f_c^2) + 2 sigma_j^2`` (:func:`timing_noise`), and a speed
  ``dtheta / dt`` is off by ``Omega^2 tau / dtheta``: ``sigma_TE ~ Omega^2 tau``;
* the crack's signature in TE speed (the time derivative of the TE, eq. 18) grows as
  ``Omega``.

The TSA of N revolutions divides the noise by ``sqrt(N)``, so the same signal-to-noise ratio
as N_tsa revolutions at the reference speed and counter needs

    N_depth = ceil(N_tsa (n / n_ref)^2 (tau / tau_ref)^2),   N_depth >= N_tsa,

with ``n_ref`` = :data:`DEPTH_REFERENCE_RPM` (the paper's 1000 rpm, where its 10
revolutions resolve the depth; ``bench/bench_operating_point.py``) and ``tau_ref`` the
timing noise of the counter that was measured on (:data:`REFERENCE_CLOCK_HZ`,
:data:`REFERENCE_JITTER_S`, model.md 5's defaults): with that counter 10 up to 1000 rpm, 23
at 1500 rpm, 40 at 2000 rpm; a 10 MHz counter (tau^2 60 times larger: the tick dominates,
the 1 ns jitter adds 7 % at 80 MHz) asks 60 times the revolutions, an ideal one
(``clock_hz`` 0, jitter 0) N_tsa. The rig file's ``encoder.clock_hz`` and ``jitter_s``
give tau (:func:`rig_timing_noise`). It is limited by what the stream holds: the long detection
average (:class:`gear_te_monitor.detection.OrderAccumulator`) keeps the order coefficients
0..max_order of its last revolutions, which rebuild the band-limited TSA of any length up to
its count exactly (the indicators are computed on the band-limited TSA anyway,
:func:`gear_te_monitor.tsa.band_limit`). So ``N_depth = max(N_tsa, min(rule, held))``; the
depth curves are simulated for that N (their seed spread must be that of the TSA they are
compared with), and :func:`depth_average` is the one place the choice is made, for the live
monitor and ``diagnose`` alike.

**Over whole hunting periods, once the operating point is steady** (:data:`PERIOD`). The
rule's N keeps the signal-to-noise ratio of the paper's 10 revolutions, and the depth it
gives is noise-limited near the curves' resolution: with 10 revolutions at 1000 rpm the
crest-factor family's curve is flat below q = 0.2 and rises out of its noise only at about
q = 0.31 (numbers from 0.38), so between the detection limit (q = 0.1, detected over the
long average's 60 revolutions) and 0.32 most windows can only say "depth below 0.38", and
the ones that give a number are the upper tail of the noise (issue 13: true 0.2-0.25 read
0.31-0.35). Once the long detection average holds a whole hunting period H of the pair
(59 revolutions for 44/59 teeth: 3.5 s at 1000 rpm), the depth inverts the TSA of its last
whole periods, ``N = (held // H) H`` (the snapshot's detection window), on curves simulated
for that N: the noise falls by sqrt(N / N_rule) and the gear's window-dependent pattern,
which a shorter window keeps (model.md 7: S_r scatters 40 % more over revolutions 10-19
than over 1-10), cancels over the whole period (as in the curves: each seed's window is a
whole period too). On simulated windows at 1000 rpm (``bench/bench_depth_censoring.py``)
the resolution falls from 0.38 to 0.21: at q = 0.2 51 of 60 windows give a number, from
0.25 on all, every one within 0.07 (sd 0.015-0.019 at 0.2-0.3), where the 10-revolution
TSA gave one in 1-30 % of the windows at 0.2-0.3, 0.03-0.13 high. The crack grows by
0.003 over those 59 revolutions on the 20-minute endurance case (model.md 7.1), well
inside the depth's spread. Curves for 59 revolutions
cost about 3.4 times the first ones (8.6 s of CPU against 2.5 s; the steady states are
shared, the seeds' streams grow with N): the first curves (the rule's N) are built
first, and the diagnoser keeps inverting those, on their window, until the whole-period
curves are ready; the ``depth_average`` of the diagnosis says which it used.
Speed changes restart the long average, so the whole-period depth only exists at a steady
operating point.

**Behind a graduation error** (model.md 6, "Graduation errors with a healthy baseline").
A calibrated rig whose healthy baseline was measured at this speed carries the encoders'
pinion-synchronous pattern; with at least one hunting period H of revolutions held (the gear
encoder's pattern then cancels from the TSA) the depth inverts the corrected TSA

    x_c = model(0) + (x_long - x_baseline),

x_long the TSA over the whole hunting periods held, x_baseline the measured healthy TSA and
model(0) the noise-free healthy TSA of the (calibrated) model at this operating point: every
healthy pinion-synchronous term cancels at every order, and what is left is the model's
healthy signal plus the crack's change plus noise. Its noise is that of the window plus
that of the baseline, i.e. of ``N_eff = 1 / (1 / N_window + 1 / N_baseline)`` revolutions,
and the curves are those of the model itself (no calibration section, no graduation error)
simulated for N_eff revolutions. Without a baseline at this speed, or with less than a
hunting period held, the pattern keeps its "not a crack (calibrate)" reading
(:mod:`gear_te_monitor.detection`).

Imports no ROS code.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gear_te_monitor.detection import baseline_correction, detection_orders, hunting_period

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_te_monitor.detection import OrderAccumulator
    from gear_te_monitor.operating_point import OperatingPoint

DEPTH_REFERENCE_RPM = 1000.0
"""Speed at which the monitor's TSA length resolves the depth (the paper's 1000 rpm) [rpm]."""
REFERENCE_CLOCK_HZ = 80.0e6
"""Counter clock of the rig on which N_tsa was found to resolve the depth at
:data:`DEPTH_REFERENCE_RPM` (model.md 5's default counter) [Hz]."""
REFERENCE_JITTER_S = 1.0e-9
"""Edge jitter of that counter (model.md 5's default) [s]."""


def timing_noise(clock_hz: float, jitter_s: float) -> float:
    """Rms timing error of one pulse interval: sqrt(1 / (6 f_c^2) + 2 sigma_j^2) [s].

    Both edges of an interval carry the tick's quantisation (variance 1 / (12 f_c^2)) and
    their jitter sigma_j (module docstring). ``clock_hz`` 0 (or inf): ideal timing, no
    quantisation.
    """
    f, j = float(clock_hz), float(jitter_s)
    if not (math.isfinite(j) and j >= 0) or not f >= 0:
        raise ValueError(f'timing noise needs a clock >= 0 and a jitter >= 0, not {f!r}, {j!r}')
    quant = 0.0 if f == 0 or math.isinf(f) else 1.0 / (6.0 * f * f)
    return math.sqrt(quant + 2.0 * j * j)


REFERENCE_TIMING_NOISE_S = timing_noise(REFERENCE_CLOCK_HZ, REFERENCE_JITTER_S)
"""tau_ref: the reference counter's :func:`timing_noise` [s]."""


def rig_timing_noise(rig: Rig) -> float:
    """The rig's counter :func:`timing_noise` (``encoder.clock_hz``, ``jitter_s``) [s]."""
    return timing_noise(rig.encoder.clock_hz, rig.encoder.jitter_s)

TSA, LONG, PERIOD, CORRECTED = 'tsa', 'long', 'period', 'corrected'
"""Where the depth's TSA comes from: the monitor's TSA, the long average's last N
revolutions, the long average's whole hunting periods, or the long average corrected by
the healthy baseline."""


def rule_revolutions(speed_rpm: float, tsa_revolutions: int,
                     reference_rpm: float = DEPTH_REFERENCE_RPM,
                     timing_noise_s: float = REFERENCE_TIMING_NOISE_S) -> int:
    """Revolutions the depth needs: ceil(N_tsa (n / n_ref)^2 (tau / tau_ref)^2), >= N_tsa.

    Args:
        speed_rpm: Measured pinion speed [rpm] (NaN: N_tsa).
        tsa_revolutions: The monitor's TSA length N_tsa.
        reference_rpm: The speed where N_tsa suffices with the reference counter.
        timing_noise_s: The rig's counter timing noise tau (:func:`rig_timing_noise`) [s];
            default the reference counter's.
    """
    n = int(tsa_revolutions)
    s = float(speed_rpm)
    tau = float(timing_noise_s)
    if not (math.isfinite(s) and s > 0 and math.isfinite(tau) and tau >= 0):
        return n
    factor = (s / reference_rpm) ** 2 * (tau / REFERENCE_TIMING_NOISE_S) ** 2
    return max(n, math.ceil(n * factor - 1e-9))


@dataclass(frozen=True)
class DepthAverage:
    """Which TSA the depth inverts and the average its curves must be simulated for.

    Attributes:
        method: :data:`TSA`, :data:`LONG` or :data:`CORRECTED`.
        revolutions: Revolutions of the measured window behind the depth's TSA.
        curves_revolutions: The curves' ``n_avg``: ``revolutions``, or for
            :data:`CORRECTED` the window and baseline together (N_eff).
        wanted: What the speed rule asks for (:func:`rule_revolutions`).
    """

    method: str
    revolutions: int
    curves_revolutions: int
    wanted: int

    @property
    def from_detection_window(self) -> bool:
        """The TSA of the long detection average's whole periods (PERIOD or CORRECTED)."""
        return self.method in (PERIOD, CORRECTED)

    @property
    def corrected(self) -> bool:
        """The graduation-corrected TSA (curves of the model without the baseline)."""
        return self.method == CORRECTED

    def to_json_dict(self) -> dict[str, object]:
        """The diagnose JSON's ``depth_average``."""
        return {'method': self.method, 'revolutions': int(self.revolutions),
                'curves_revolutions': int(self.curves_revolutions), 'wanted': int(self.wanted)}


def long_revolutions(speed_rpm: float, tsa_revolutions: int, held: int, max_order: int,
                     n_samples: int,
                     timing_noise_s: float = REFERENCE_TIMING_NOISE_S) -> int:
    """Revolutions of the long average the depth reads without a baseline (module doc).

    ``max(N_tsa, min(rule, held))``; N_tsa (the monitor's TSA) when the band cannot be
    rebuilt from the stored orders (``max_order`` 0 or >= M/2: the raw TSA). The TSA
    stage averages that window (:func:`window_mean`) for the diagnoser. ``timing_noise_s``:
    the rig's counter (:func:`rig_timing_noise`).
    """
    n_tsa = int(tsa_revolutions)
    if not 0 < max_order < n_samples // 2:
        return n_tsa
    return max(n_tsa, min(rule_revolutions(speed_rpm, n_tsa, timing_noise_s=timing_noise_s),
                          int(held)))


def window_mean(accumulator: OrderAccumulator, revolutions: int) -> NDArray[np.complex128]:
    """Mean order coefficients (orders 0..max_order) of the newest ``revolutions`` held."""
    return accumulator.coefficients[-int(revolutions):].mean(axis=0)


def depth_average(rig: Rig, speed_rpm: float, tsa_revolutions: int, held: int,
                  max_order: int, n_samples: int,
                  whole_periods: bool = True) -> DepthAverage:
    """The depth's average at ``speed_rpm`` given what the long average holds (module doc).

    :data:`CORRECTED` behind a baseline at this speed, else :data:`PERIOD` once a whole
    hunting period is held, else the rule's :data:`LONG` (or the monitor's :data:`TSA`).

    Args:
        rig: The rig (teeth; its calibration baseline, if any).
        speed_rpm: Mean speed of the averaged revolutions [rpm].
        tsa_revolutions: The monitor's TSA length N_tsa (and revolutions it holds).
        held: Revolutions the long detection average holds (its orders 0..max_order;
            0: no long average, the monitor's TSA).
        max_order: The chain's band limit; 0 or >= M/2 (the raw TSA) keeps the TSA, which
            the stored orders cannot rebuild.
        n_samples: Samples per revolution M.
        whole_periods: Allow :data:`PERIOD` (False: the short average the diagnoser uses
            while the whole-period curves are not ready, or without a detection window).
    """
    n_tsa = int(tsa_revolutions)
    tau = rig_timing_noise(rig)
    wanted = rule_revolutions(speed_rpm, n_tsa, timing_noise_s=tau)
    keep = DepthAverage(TSA, n_tsa, n_tsa, wanted)
    held = int(held)
    if held <= 0 or not 0 < max_order < n_samples // 2:
        return keep
    period = hunting_period(rig.geometry.N1, rig.geometry.N2)
    orders = detection_orders(rig.geometry.N1, max_order, n_samples)
    _, n_base = baseline_correction(rig.calibration, speed_rpm, orders)
    if n_base and held >= period:
        window = (held // period) * period
        n_eff = max(1, round(1.0 / (1.0 / window + 1.0 / n_base)))
        return DepthAverage(CORRECTED, window, n_eff, wanted)
    if whole_periods and held >= period:
        window = (held // period) * period
        return DepthAverage(PERIOD, window, window, wanted)
    n = long_revolutions(speed_rpm, n_tsa, held, max_order, n_samples, tau)
    if n == n_tsa:
        return keep
    return DepthAverage(LONG, n, n, wanted)


def order_tsa(mean: NDArray, n_samples: int) -> NDArray[np.float64]:
    """The TSA [m/s] whose rfft is ``mean`` (mean coefficients of orders 0..K-1), (M,)."""
    spec = np.zeros(n_samples // 2 + 1, dtype=np.complex128)
    c = np.asarray(mean)
    spec[: c.size] = c
    return np.fft.irfft(spec, n_samples)


def depth_tsa(average: DepthAverage, mean: NDArray, rig: Rig, n_samples: int,
              model_healthy: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """The TSA the depth inverts for ``average`` [m/s] (not for :data:`TSA`: the caller's).

    ``mean``: the mean order coefficients (orders 0..max_order) of the window
    ``average`` names (:func:`window_mean`; the TSA stage's snapshot carries it).
    :data:`LONG`: the band-limited TSA of the last ``average.revolutions`` revolutions held;
    :data:`PERIOD`: that of the detection window's whole hunting periods.
    :data:`CORRECTED`: ``model(0) + (x_long - x_baseline)`` band-limited, x_long over the
    last whole hunting periods, ``model_healthy`` model(0) (:func:`healthy_model_tsa`).
    """
    x = order_tsa(mean, n_samples)
    if not average.corrected:
        return x
    if model_healthy is None:
        raise ValueError('the corrected depth TSA needs the model\'s healthy TSA')
    base = np.fft.rfft(np.asarray(rig.calibration.baseline_tsa, dtype=np.float64))
    spec = np.zeros(n_samples // 2 + 1, dtype=np.complex128)
    k = np.asarray(mean).size
    spec[:k] = base[:k]
    return np.asarray(model_healthy, dtype=np.float64) + x - np.fft.irfft(spec, n_samples)


def graduation_free(rig: Rig) -> Rig:
    """``rig`` as the model alone: no calibration section, no graduation error.

    The curves of the corrected TSA (module docstring): at the calibrated parameters, with
    the rig's counter, but without what the baseline removed.
    """
    bare = replace(rig, calibration=None)
    if bare.encoder.graduation_error:
        bare = bare.with_values({'encoder.graduation_error': 0.0})
    return bare


_HEALTHY_CACHE: dict[str, NDArray[np.float64]] = {}
HEALTHY_CACHE_SIZE = 16
"""Healthy model TSAs kept in memory (one per operating point visited)."""


def _healthy_model(rig: Rig) -> NDArray[np.float64]:
    from gear_sim.encoder import CounterSettings
    from gear_te_monitor.curves_build import simulated_tsa

    key = rig.fingerprint()
    hit = _HEALTHY_CACHE.get(key)
    if hit is None:
        hit = simulated_tsa(rig, 0.0, 1, 0, counter=CounterSettings.ideal())
        hit.setflags(write=False)
        while len(_HEALTHY_CACHE) >= HEALTHY_CACHE_SIZE:
            _HEALTHY_CACHE.pop(next(iter(_HEALTHY_CACHE)))
        _HEALTHY_CACHE[key] = hit
    return hit


def healthy_model_tsa(rig: Rig, op: OperatingPoint) -> NDArray[np.float64]:
    """model(0): the noise-free healthy TSA [m/s] of the model at ``op`` (cached).

    The rig's model at the operating point, without calibration or graduation error
    (:func:`graduation_free`), through the curves' own chain
    (:func:`gear_te_monitor.curves_build.simulated_tsa`, ideal encoders, one revolution).
    """
    from gear_te_monitor.operating_point import rig_at

    return _healthy_model(rig_at(graduation_free(rig), op))

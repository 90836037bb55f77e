"""The counter's quantisation pattern that survives the TSA (model.md sections 5 and 6).

The pinion encoder's edge ``k`` of revolution ``r`` is counted at
``c = floor(x_k + r C + n)`` ticks (model.md 5: a free-running clock, ``x_k`` the edge's
phase in ticks, ``C`` the clock ticks per revolution, ``n`` the jitter in ticks). Its
quantisation error, ``e = c - (x_k + r C)``, is a sawtooth of the phase,
``e = -1/2 + sum_m sin(2 pi m (x_k + r C + n)) / (pi m)`` (plus the jitter). Only the
fractional part of ``C``, the pattern's drift ``delta`` per revolution, moves it from one
revolution to the next: when ``C`` is a whole number of ticks (600 rpm with the default 37 ppm
clock: 8,000,296 ticks at 80 MHz, 1,000,037 at 10 MHz) the same pattern repeats every
revolution, survives the TSA in full and is absent from the revolution-to-revolution scatter
the detection takes its noise from (:mod:`gear_te_monitor.detection`).

**Coherent share.** With the phases ``x_k`` spread uniformly over a tick (true of 3600 lines
on any clock that does not divide them), the mean error of N revolutions at one line has the
variance [ticks^2]

``g_N = sum_m |D_N(m delta)|^2 exp(-4 pi^2 m^2 sigma^2) / (2 pi^2 m^2)``,
``D_N(u) = (1/N) sum_r exp(2 pi i u r)``,

(``sigma`` the jitter in ticks, whose dithering damps harmonic ``m`` by ``exp(-2 pi^2 m^2
sigma^2)``): ``g_1 = 1/12`` without jitter, ``g_N = g_1`` with ``delta = 0``, and ``g_N``
falls as ``1/N^2`` for a drift spread evenly over a tick. A noise estimate from the scatter of
blocks of ``b`` revolutions (``b = 1``, or a hunting period) over ``B = N / b`` blocks sees
``(g_b - g_N) / (B - 1)`` of it; the rest, :func:`unseen_variance`, is what the TSA holds and
the scatter does not.

**In TE speed.** TE speed at pinion interval ``i`` is ``R_p (2 pi / L) / dt_i`` minus the
gear's part (eq. 20), ``dt_i = (c_{i+1} - c_i) / f_c``, so an edge error ``e`` [ticks] moves
it by ``-R_p Omega^2 L (e_{i+1} - e_i) / (2 pi f_c)`` [m/s]. For edge errors independent
from line to line with variance ``g``, the rfft coefficient of order ``k`` of the M-sample
revolution has the variance ``M a^2 g 4 sin^2(pi k / M)``, ``a = R_p Omega^2 L / (2 pi f_c)``
(:func:`order_variance`): the differencing makes the pattern blue, small at the low orders
the crack signature lives in. The gear encoder's own pattern is gear-synchronous: it cancels
from a TSA of whole hunting periods at every non-mesh order, and is in the scatter otherwise.

**What the receiver knows.** The clock f_c (the rig file's ``encoder.clock_hz``) and the
jitter (``encoder.jitter_s``), not the clock's offset. ``C`` is measured: each revolution's
duration is a whole number of ticks, ``C_r = 2 pi f_c / Omega_r``; their running sum
``S_r = floor(x_0 + r C)`` fixes ``C`` by a straight-line fit to ``O(1 / N^1.5)`` ticks
(:func:`ticks_per_revolution`). When the ``C_r`` are not whole ticks (not this counter) or
spread over more than two ticks (the speed wanders, which dithers the pattern), no coherent
pattern is assumed.

Checked against the chain (``test_counter_pattern``): at 600 rpm / 80 MHz, 59 revolutions,
6 seeds, the TSA's deviation from the noise-free TSA over orders 1-176 is 0.90 of scatter +
this model, the scatter alone 7 % of it; per band of orders (1-20, 20-60, 60-120, 120-176)
0.4-1.3 of the prediction, because the chain's line phases are a deterministic sequence
(2222.308 ticks per line), not uniform draws. At 10 MHz / 1000 rpm (drift 0.2 tick, 5
revolutions to repeat) the healthy energy statistic falls from 1.16-1.18 to 0.93-0.97 of its
chi-square mean (:mod:`gear_te_monitor.detection`).
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

HARMONICS = 256
"""Sawtooth harmonics m summed (the rest, sum_{m>256} 1/(2 pi^2 m^2) = 2.0e-4 ticks^2, is
0.24 % of 1/12 without jitter, nothing with the default 1 ns at 10 or 80 MHz)."""
WHOLE_TICK_TOL = 0.01
"""Revolution durations within this many ticks of whole numbers are counter-timed [ticks]."""
CONSTANT_RATE_TICKS = 2.0
"""Revolution durations spread over at most this many ticks: a constant rate [ticks]."""


def ticks_per_revolution(speeds_rad_s: ArrayLike, clock_hz: float) -> float | None:
    """Clock ticks per revolution C [ticks] of consecutive revolutions, or None.

    Args:
        speeds_rad_s: Mean speed of each revolution, oldest first [rad/s]
            (``2 pi / duration``, the duration summed from whole ticks).
        clock_hz: The counter's nominal clock f_c [Hz].

    Returns:
        The slope of the running tick count over the revolutions (least squares), or None
        when the durations are not whole ticks or spread over more than
        :data:`CONSTANT_RATE_TICKS` (no repeating pattern to model) or fewer than two.
    """
    w = np.asarray(speeds_rad_s, dtype=np.float64)
    if w.size < 2 or not np.all(np.isfinite(w)) or np.any(w <= 0) or clock_hz <= 0:
        return None
    counts = 2.0 * math.pi * float(clock_hz) / w
    whole = np.round(counts)
    if np.max(np.abs(counts - whole)) > WHOLE_TICK_TOL or np.ptp(whole) > CONSTANT_RATE_TICKS:
        return None
    # S_r - S_0 = floor(x_0 + r C) - floor(x_0): fit the fractional part about the first count
    s = np.concatenate(([0.0], np.cumsum(whole - whole[0])))
    r = np.arange(s.size, dtype=np.float64) - 0.5 * (s.size - 1)
    slope = float(np.dot(r, s - s.mean()) / np.dot(r, r))
    return float(whole[0]) + slope


def coherent_share(drift: float, n: int, jitter_ticks: float) -> float:
    """g_N: variance of the mean quantisation error of N revolutions at one line [ticks^2].

    Args:
        drift: Pattern drift per revolution, the fractional part of C [ticks].
        n: Revolutions averaged N >= 1.
        jitter_ticks: rms edge jitter sigma [ticks].
    """
    n = int(n)
    d = _dirichlet_squared(_HARMONIC * float(drift), n)
    damp = np.exp(-4.0 * math.pi ** 2 * float(jitter_ticks) ** 2 * _HARMONIC ** 2)
    return float(np.sum(d * damp * _WEIGHT))


_HARMONIC = np.arange(1, HARMONICS + 1, dtype=np.float64)
_WEIGHT = 1.0 / (2.0 * math.pi ** 2 * _HARMONIC ** 2)


def _dirichlet_squared(u: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """``|D_N(u)|^2 = sin^2(pi N u) / (N sin(pi u))^2``, 1 where u is a whole number."""
    s = np.sin(math.pi * u)
    whole = np.abs(s) < 1e-12
    with np.errstate(divide='ignore', invalid='ignore'):
        d = (np.sin(math.pi * n * u) / (n * np.where(whole, 1.0, s))) ** 2
    return np.where(whole, 1.0, d)


def unseen_variance(drift: float, n: int, block: int, jitter_ticks: float) -> float:
    """The TSA's quantisation variance the scatter of ``block``-revolution means misses [ticks^2].

    ``g_N - (g_b - g_N) / (B - 1)`` with ``B = N // b`` blocks (module docstring), at least 0.
    """
    b = max(int(block), 1)
    blocks = int(n) // b
    if blocks < 2:
        return 0.0
    g_n = coherent_share(drift, blocks * b, jitter_ticks)
    g_b = coherent_share(drift, b, jitter_ticks)
    return max(g_n - (g_b - g_n) / (blocks - 1), 0.0)


def order_variance(edge_variance: float, orders: ArrayLike, n_samples: int, lines: int,
                   speed_rad_s: float, base_radius: float, clock_hz: float
                   ) -> NDArray[np.float64]:
    """Variance of the TSA's rfft coefficients from a pinion edge-error pattern [(m/s)^2].

    Args:
        edge_variance: Per-line variance of the pattern [ticks^2].
        orders: Shaft orders k.
        n_samples: Samples per revolution M.
        lines: Pinion encoder lines L.
        speed_rad_s: Pinion speed Omega [rad/s].
        base_radius: Pinion base radius R_p [m] (eq. 20).
        clock_hz: Counter clock f_c [Hz].
    """
    k = np.asarray(orders, dtype=np.float64)
    a = base_radius * speed_rad_s ** 2 * int(lines) / (2.0 * math.pi * float(clock_hz))
    return (int(n_samples) * a * a * float(edge_variance)
            * 4.0 * np.sin(math.pi * k / int(n_samples)) ** 2)


def pattern_variance(speeds_rad_s: ArrayLike, block: int, orders: ArrayLike, n_samples: int,
                     lines: int, base_radius: float, clock_hz: float, jitter_s: float
                     ) -> NDArray[np.float64] | None:
    """Per-order variance the TSA of these revolutions holds beyond their scatter [(m/s)^2].

    The counter's repeating quantisation pattern (module docstring) for a detection window of
    consecutive revolutions, oldest first, whose noise is taken from the scatter of
    ``block``-revolution means. None when the window shows no constant tick count per
    revolution (:func:`ticks_per_revolution`) or the unseen share is 0.
    """
    w = np.asarray(speeds_rad_s, dtype=np.float64)
    c = ticks_per_revolution(w, clock_hz)
    if c is None:
        return None
    drift = c - math.floor(c)
    extra = unseen_variance(drift, w.size, block, float(jitter_s) * float(clock_hz))
    if extra <= 0.0:
        return None
    return order_variance(extra, orders, n_samples, lines, float(np.mean(w)), base_radius,
                          clock_hz)

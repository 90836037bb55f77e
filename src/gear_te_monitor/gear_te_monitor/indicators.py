"""Dimensionless condition indicators of the TE-speed TSA (paper eqs. 24-28, model.md s. 7).

The indicators are computed on x, the TSA of the TE speed over one revolution (paper Fig. 6),
not on |x|, the moving average or the residual. All five are dimensionless, so the unit of x
does not matter. S_r keeps the sign of x: the convention TE = R_p theta_p - R_g theta_g must be
kept upstream. The module imports no ROS code.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

# Indicator names, in the order of the paper and of the CrackEstimate message: one home, the
# message's dataclass; re-exported here for the science modules.
from gear_msgs_py.estimate import INDICATOR_KEYS

__all__ = ["INDICATOR_KEYS", "clearance_factor", "crest_factor", "impulse_factor", "indicators",
           "s_alpha", "s_r"]


def _signal(x: ArrayLike) -> NDArray[np.float64]:
    """Validate and return x as a finite 1-D float array that is not identically zero."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 1 or arr.size < 2:
        raise ValueError("indicators need a 1-D signal of at least two samples")
    if not np.all(np.isfinite(arr)):
        raise ValueError("indicator input contains non-finite values")
    if not np.any(arr):
        raise ValueError("indicator input is identically zero")
    return arr


def _centred(x: ArrayLike) -> NDArray[np.float64]:
    """Return x - mean(x), rejecting a signal without variation."""
    arr = _signal(x)
    dev = arr - np.mean(arr)
    if not np.any(dev):
        raise ValueError("indicator input is constant (zero variance)")
    return dev


def crest_factor(x: ArrayLike) -> float:
    """Crest factor CF = max|x_i| / RMS, RMS = sqrt(mean x_i^2) (eq. 24).

    Args:
        x: Signal samples (any unit).

    Returns:
        CF, dimensionless (sqrt(2) for a sine, 1 for a square wave).

    Raises:
        ValueError: If x is empty, non-finite or identically zero.
    """
    arr = _signal(x)
    return float(np.max(np.abs(arr)) / np.sqrt(np.mean(arr * arr)))


def impulse_factor(x: ArrayLike) -> float:
    """Impulse factor IF = max|x_i| / mean|x_i| (eq. 25).

    Args:
        x: Signal samples (any unit).

    Returns:
        IF, dimensionless (pi/2 for a sine, 1 for a square wave).

    Raises:
        ValueError: If x is empty, non-finite or identically zero.
    """
    arr = np.abs(_signal(x))
    return float(np.max(arr) / np.mean(arr))


def clearance_factor(x: ArrayLike) -> float:
    """Clearance factor CLF = max|x_i| / (mean sqrt|x_i|)^2 (eq. 26).

    Args:
        x: Signal samples (any unit).

    Returns:
        CLF, dimensionless (1 for a square wave).

    Raises:
        ValueError: If x is empty, non-finite or identically zero.
    """
    arr = np.abs(_signal(x))
    return float(np.max(arr) / np.mean(np.sqrt(arr)) ** 2)


def s_r(x: ArrayLike) -> float:
    """Skewness S_r = m3 / m2^(3/2) with central moments m_k = mean (x_i - xbar)^k (eq. 27).

    The sign is kept: S_r(-x) = -S_r(x).

    Args:
        x: Signal samples (any unit).

    Returns:
        S_r, dimensionless (0 for a symmetric signal such as a sine).

    Raises:
        ValueError: If x is empty, non-finite or constant.
    """
    dev = _centred(x)
    m2 = np.mean(dev * dev)
    m3 = np.mean(dev * dev * dev)
    return float(m3 / m2**1.5)


def s_alpha(x: ArrayLike) -> float:
    """S_alpha = mean|x_i - xbar|^3 / (mean|x_i - xbar|)^3 (eq. 28).

    Args:
        x: Signal samples (any unit).

    Returns:
        S_alpha, dimensionless (pi^2/6 for a sine, 1 for a square wave).

    Raises:
        ValueError: If x is empty, non-finite or constant.
    """
    dev = np.abs(_centred(x))
    return float(np.mean(dev**3) / np.mean(dev) ** 3)


def indicators(x: ArrayLike) -> dict[str, float]:
    """All five indicators of eqs. 24-28 of one signal.

    Args:
        x: The TSA of the TE speed over one revolution (any unit).

    Returns:
        A dict with exactly the keys of :data:`INDICATOR_KEYS` (crest_factor, impulse_factor,
        clearance_factor, s_r, s_alpha), in that order.

    Raises:
        ValueError: If x is empty, non-finite or constant.
    """
    arr = _signal(x)
    return {
        "crest_factor": crest_factor(arr),
        "impulse_factor": impulse_factor(arr),
        "clearance_factor": clearance_factor(arr),
        "s_r": s_r(arr),
        "s_alpha": s_alpha(arr),
    }

"""The eq.-20 core of the TE speed: one sample per pinion interval (step 3).

The paper's TE speed (eq. 18) is dTE/dt = R_p dtheta_p/dt - R_g dtheta_g/dt with base radii
R_p, R_g. With encoder intervals Delta theta apart (eq. 19) eq. 20 reads
TE' = Delta theta (R_p / Delta t_1 - R_g / Delta t_2); here the gear speed is taken at the
pinion interval's midpoint (:mod:`gear_te_monitor.te_gear`, step 2):

    TE'_i = R_p Delta theta_p / Delta t_1,i - R_g omega_g(t1_i)   [m/s],
    t1_i = t0_i + Delta t_1,i / 2,

and sample i belongs to pinion angle (k_i + 1/2) Delta theta_p, k_i = pinion pulse index mod
lines (:func:`sample_angles`). Because every sample is tied to a pinion pulse index, the
output is in the angle domain and does not depend on speed. A linear speed ramp with a
rigid transmission gives TE' = 0 exactly (the mean of a linear speed over an interval is its
midpoint value, and linear interpolation is exact for it); otherwise the alignment error is
at most R_g max|d^3 theta_g/dt^3| h_g^2 / 6 (gear interval mean: h^2/24; linear
interpolation: h^2/8) + R_p max|d^3 theta_p/dt^3| h_p^2 / 24 (pinion interval mean), h_g
and h_p being the longest gear and pinion intervals.

:func:`te_core` is a pure function over numpy arrays: each output element depends only on
its own pinion interval and the two gear knots around it, so any partition of the data
gives the same bits. SI units (s, rad, m, m/s).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from gear_te_monitor.te_common import NO_GEAR, OK
from gear_te_monitor.te_gear import GearKnots


def sample_angles(lines: int = 3600) -> NDArray[np.float64]:
    """Pinion angles of the TE-speed samples of one revolution, (k + 1/2) * 2*pi/lines [rad].

    Args:
        lines: Pinion encoder lines per revolution.

    Returns:
        Array (lines,) of angles in rad from the pinion index mark.
    """
    return (np.arange(lines, dtype=np.float64) + 0.5) * (2.0 * math.pi / lines)


def te_core(
    t0: NDArray[np.float64],
    dt: NDArray[np.float64],
    pcode: NDArray[np.int8],
    gear: GearKnots,
    v_scale: float,
    gear_radius: float,
) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """TE speed (eq. 20 with model.md s. 5 alignment) and a status code per pinion interval.

    TE'_i = R_p Delta theta_p / dt_i - R_g omega_g(tm_i), tm_i = t0_i + dt_i / 2, omega_g
    linear between the gear knots around tm_i. Samples whose code is not OK are NaN.

    Args:
        t0: Pinion interval start times (internal pinion time) [s], increasing.
        dt: Pinion intervals [s].
        pcode: Pinion sample status: OK, GAP (interval lost, placeholder timing) or BAD
            (interval received non-finite, zero or negative).
        gear: Gear knots in the pinion time base.
        v_scale: R_p * Delta theta_p [m*rad].
        gear_radius: R_g [m].

    Returns:
        (te, code): TE speed [m/s] and the per-sample code (OK, NO_GEAR, GAP, BAD). A
        non-OK pinion code overrides the gear's, so a missing pinion sample's code does not
        depend on which gear knots are held.
    """
    tm = t0 + 0.5 * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        vp = v_scale / dt
    gear_speed = gear.speed_at(tm)
    if gear_speed is None:
        code = np.where(pcode != OK, pcode, NO_GEAR).astype(np.int8)
        vp[:] = np.nan
        return vp, code
    wg, code = gear_speed
    te = vp - gear_radius * wg
    if pcode.any():
        missing = pcode != OK
        code[missing] = pcode[missing]
    if code.any():
        te[code != OK] = np.nan
    return te, code


__all__ = ["sample_angles", "te_core"]

"""The calibration's model: its unknowns and the fast form of the chain (issue 9; ROS-free).

:mod:`gear_te_monitor.calibration` fits the model's unknowns (:data:`FIT_PARAMETERS`) to a
healthy recording's TSA; this module holds what is fitted and what it is compared with.

The unknowns
------------
Each :class:`FitParameter` is a dotted rig key with its fit coordinate (log of positive
quantities, the mesh error phase in rad), bounds and prior width; :func:`base_values` reads
them off a rig, :func:`apply_values` puts them into the model's ``ModelParameters`` and
:func:`rig_values` turns them back into rig-file keys (phase in degrees).

The fast model
--------------
The measured TSA x (3600 samples, m/s) is compared in the shaft-order domain, orders
1..``max_order`` (:func:`orders`; DC is dropped: the counter's ppm offset shifts it, and
neither the crack's signature nor the localiser depends on it). The model signal is the
noise-free steady state (:func:`gear_sim.dynamics.steady_state`, model.md 4.6) measured as
the chain measures it (:func:`chain_tsa`: edge times where the encoder angles reach their
lines, pinion interval means, gear knots interpolated at the pinion midpoints, eq. 20),
vectorised over one revolution: 25-30 ms an evaluation, within 0.1 % of the full encoder
simulation (:func:`model_tsa`). (A plain filter of ``Response.te_speed`` misses the
sample-time shift by the static angle deviation, 3 % of the signal.)

SI units inside; degrees only in the rig file's keys.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_sim.equations import ModelParameters

# --------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class FitParameter:
    """One fitted unknown of the model.

    Attributes:
        key: Dotted rig key (``model.mesh_damping_ratio``; angles by their ``_deg`` key).
        log: Fitted as log(value) (positive quantities); else linearly (the phase, in rad).
        lower: Lower bound relative to the base value (log, unless ``absolute``) or absolute
            [rad] (linear).
        upper: Upper bound, same convention.
        absolute: The bounds of a log parameter are absolute values, not relative ones.
        prior: Width of the prior around the base rig's value in fit units (log: 0.3 is a
            factor 1.35 for one sigma); None = no prior.
    """

    key: str
    log: bool = True
    lower: float = 0.01
    upper: float = 100.0
    absolute: bool = False
    prior: float | None = None


FIT_PARAMETERS: tuple[FitParameter, ...] = (
    # Damping ratios between 0.3 % and 400 %: beyond 4 the explicit RK4 step of the
    # steady state (S = 7200 per revolution) is no longer stable.
    FitParameter('model.mesh_damping_ratio', lower=0.003, upper=4.0, absolute=True,
                 prior=1.0),
    FitParameter('model.bearing_damping_ratio', lower=0.003, upper=4.0, absolute=True,
                 prior=1.0),
    FitParameter('model.mesh_error_amplitude', lower=1e-8, upper=1e-3, absolute=True,
                 prior=1.0),
    FitParameter('model.mesh_error_phase_deg', log=False, lower=-4 * math.pi,
                 upper=4 * math.pi),
    FitParameter('pinion.mass', lower=0.25, upper=4.0, prior=0.3),
    FitParameter('gear.inertia', lower=0.25, upper=4.0, prior=0.3),
    FitParameter('operation.power', lower=0.1, upper=10.0, prior=0.3),
)
"""The unknowns fitted by default (the issue's minimum set plus mass, inertia and load)."""


def base_values(rig: Rig) -> dict[str, float]:
    """The rig's value of every fitted key, in fit units (phase in rad)."""
    mo = rig.model
    return {'model.mesh_damping_ratio': mo.mesh_damping_ratio,
            'model.bearing_damping_ratio': mo.bearing_damping_ratio,
            'model.mesh_error_amplitude': mo.mesh_error_amplitude,
            'model.mesh_error_phase_deg': mo.mesh_error_phase,
            'pinion.mass': rig.pinion.mass, 'gear.inertia': rig.gear.inertia,
            'operation.power': rig.operation.power}


def apply_values(p: ModelParameters, values: dict[str, float]) -> ModelParameters:
    """``p`` with the fitted values (fit units) replaced."""
    kw: dict[str, float] = {}
    for key, v in values.items():
        if key == 'model.mesh_damping_ratio':
            kw['zeta_m'] = v
        elif key == 'model.bearing_damping_ratio':
            kw['zeta_b'] = v
        elif key == 'model.mesh_error_amplitude':
            kw['e0'] = v
        elif key == 'model.mesh_error_phase_deg':
            kw['phi_e'] = v
        elif key == 'pinion.mass':
            kw['m_p'] = v
        elif key == 'gear.inertia':
            kw['i_g'] = v
        elif key == 'operation.power':
            kw['torque_p'] = v / p.omega_p
        else:
            raise KeyError(key)
    return replace(p, **kw)


def rig_values(values: dict[str, float]) -> dict[str, float]:
    """Fit-unit values as ``rig.with_values`` keys (phase wrapped to (-180, 180] deg)."""
    out = dict(values)
    if 'model.mesh_error_phase_deg' in out:
        deg = math.degrees(out['model.mesh_error_phase_deg'])
        out['model.mesh_error_phase_deg'] = (deg + 180.0) % 360.0 - 180.0 \
            if (deg + 180.0) % 360.0 != 0.0 else 180.0
    return out


# --------------------------------------------------------------------------- signals


def orders(x: NDArray[np.float64], max_order: int) -> NDArray[np.complex128]:
    """Orders 1..max_order of a measured (chain) revolution (rfft / size)."""
    arr = np.asarray(x, dtype=np.float64)
    return np.fft.rfft(arr)[1:max_order + 1] / arr.size


FIT_STEPS = 7200
"""RK4 steps per revolution of the fast model, as the curves' steady state (7200)."""


def _periodic(t: NDArray[np.float64], grid: NDArray[np.float64], values: NDArray[np.float64],
              period: float) -> NDArray[np.float64]:
    """Linear interpolation of a ``period``-periodic signal sampled on ``grid`` (from 0)."""
    g = np.append(grid, period)
    v = np.append(values, values[0])
    return np.interp(np.mod(t, period), g, v)


def _edge_times(phi: NDArray[np.float64], omega: float, grid: NDArray[np.float64],
                dev: NDArray[np.float64], period: float) -> NDArray[np.float64]:
    """Times at which omega t + dev(t) reaches the angles ``phi`` (fixed point, 4 passes)."""
    t = phi / omega
    for _ in range(4):
        t = (phi - _periodic(t, grid, dev, period)) / omega
    return t


def chain_tsa(response: object, lines: int, te_mode: str) -> NDArray[np.float64]:
    """The eq.-20 TE speed of one steady revolution as the encoders and chain measure it.

    The chain's own arithmetic on noise-free edges, vectorised for one revolution: pinion
    edges where the encoder angle Omega_p t + dev_p(t) reaches k 2 pi / lines, the pinion
    term R_p Delta theta / Delta t_1; gear edges likewise, gear knots Delta theta / Delta t_2
    at their time midpoints, interpolated linearly at the pinion interval midpoints (eq. 20,
    ``te_core``/``te_gear``). The static and dynamic angle deviations thus shift and modulate
    the sample times exactly as in the encoders (a mean pinion deviation of 5e-4 rad alone
    turns the mesh harmonic's phase by 1.2 deg, a 3 % misfit, if it is ignored).

    Args:
        response: A one-revolution :class:`gear_sim.dynamics.Response` (steady state).
        lines: Encoder lines of both shafts.
        te_mode: ``mesh`` or ``kinematic`` (what the encoders replay).

    Returns:
        TE speed [m/s] at the ``lines`` pinion intervals of the revolution (sample i at
        pinion angle (i + 1/2) 2 pi / lines).
    """
    ea = response.encoder_angles(te_mode)  # type: ignore[attr-defined]
    prm = response.params  # type: ignore[attr-defined]
    dth = 2.0 * math.pi / lines
    period = ea.period
    tp = _edge_times(np.arange(lines + 1) * dth, ea.omega_p, ea.t, ea.dev_p, period)
    dt1 = np.diff(tp)
    tm = tp[:-1] + 0.5 * dt1
    lo = (ea.omega_g * tm[0] + ea.dev_g.min()) / dth - 3.0
    hi = (ea.omega_g * tm[-1] + ea.dev_g.max()) / dth + 3.0
    tg = _edge_times(np.arange(math.floor(lo), math.ceil(hi) + 1) * dth, ea.omega_g, ea.t,
                     ea.dev_g, period)
    dt2 = np.diff(tg)
    wg = np.interp(tm, tg[:-1] + 0.5 * dt2, dth / dt2)
    return prm.r_p * dth / dt1 - prm.r_g * wg


def model_tsa(p: ModelParameters, km: NDArray[np.float64], max_order: int,
              te_mode: str, lines: int) -> NDArray[np.complex128]:
    """The noise-free healthy TSA of the model, as orders 1..max_order of the chain.

    Args:
        p: Model parameters (coupling inside).
        km: Healthy K_m on the solver's grid of ``FIT_STEPS`` steps
            (``gear_sim.equations.km_grid(..., FIT_STEPS)``).
        max_order: Highest order.
        te_mode: ``mesh`` or ``kinematic``.
        lines: Encoder lines.

    Raises:
        FloatingPointError: The model has no stable steady state for ``p``.
    """
    from gear_sim.dynamics import steady_state

    steps = km.size // 2
    try:
        with np.errstate(all='raise'):
            r = steady_state(params=replace(p, te_mode=te_mode), km=km, steps_per_rev=steps,
                             store_every=1)
            te = chain_tsa(r, lines, te_mode)
    except (np.linalg.LinAlgError, FloatingPointError, ValueError) as exc:
        raise FloatingPointError(str(exc)) from exc
    return orders(te, max_order)


def to_real(z: NDArray[np.complex128]) -> NDArray[np.float64]:
    """Real and imaginary parts of ``z`` as one real vector (the least-squares residual)."""
    return np.concatenate([z.real, z.imag])

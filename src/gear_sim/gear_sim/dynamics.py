"""Solvers of the 6-DOF helical-pair model (model.md section 4): steady state and RK4.

The model is in three modules below this one:

* :mod:`gear_sim.equations`: the corrected equations of motion (sections 4.3-4.4), their
  parameters (:class:`ModelParameters`) and matrices, the mesh stiffness on the step grid
  (:func:`km_grid`), the natural frequencies (:func:`modes`) and the static equilibrium.
* :mod:`gear_sim.periodic`: the exact periodic RK4 steady state (affine step maps and a
  blocked scan).
* :mod:`gear_sim.response`: the time response (:class:`Response`) and the shaft angles
  an encoder replays (:class:`EncoderAngles`).

This module solves the equations in time and re-exports the names above, so
``from gear_sim.dynamics import ModelParameters, Response`` keeps working.

Steady state, the cheap and exact way (:func:`steady_state`)
------------------------------------------------------------
K_m is evaluated at the nominal pinion angle Omega_p t, so the system is linear and
T_rev-periodic. The rigid-body mode is removed (the reduced 5-DOF system of
:mod:`gear_sim.equations`), so the periodic boundary condition is well posed, and the
T_rev-periodic solution of RK4 time stepping (section 4.6, h = T_rev/S, S = 7200) is
computed directly (:mod:`gear_sim.periodic`). The result is the exact fixed point of RK4
time stepping with the same h: plain time stepping from static equilibrium converges to it
(test_dynamics.py). Storing every second step gives 3600 samples at theta = i * 0.1 deg.

Cost notes
----------
* :func:`steady_state`: O(S) numpy work, independent of any "discarded revolutions"
  (there are none). On the 2-core reference machine about 7 ms per revolution at S = 7200
  plus about 2 ms for K_m at the 2 S angles, 8-12 ms in all against the 0.05 s target
  (``bench/bench_gear_sim.py``). The cost is linear in S: S = 3600 takes about 5 ms but
  moves the mesh TE speed by 2e-3 (zeta = 0.07) to 7e-3 (zeta = 1) rms relative, while
  S = 7200 is within 4e-4 rms of the converged result (test_dynamics.py::test_rk4_step_convergence).
* :func:`simulate`: plain RK4 time stepping, O(revolutions * S) Python-level steps,
  about 0.2 s per revolution; the spec's N_disc + N_avg revolutions (13 for zeta >= 0.07,
  22 for zeta = 0.01) cost 3-5 s, and even one steady revolution needs N_disc + 1 = 4
  (0.85 s, 70-100x the periodic solve). It is the reference for the shortcut and for
  transients.
* K_m evaluation (gear_sim.stiffness.mesh_stiffness) scales linearly with the number of
  angles (2 S per revolution: 1.8 ms for 14 400 with the exact face integration) and,
  for discrete slicing, with the number of slices (67 ms for 200 slices), which is why the
  exact face integration is the default.
* A noise-free steady state is exactly T_rev-periodic, so R revolutions cost the same as
  one. Different operating points (speed, load: ``rig.with_values``) each need their own
  steady state; T_p = P/Omega_p follows the speed at constant power.

SI units inside: m, kg, s, N, rad.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from gear_sim.equations import (
    DEFAULT_STEPS,
    TE_MODES,
    TWO_PI,
    ModelParameters,
    StiffnessFunction,
    first_order_form,
    km_grid,
    modes,
    static_equilibrium,
    stiffness_function,
    system_matrices,
)
from gear_sim.periodic import periodic_states, rk4_affine_maps
from gear_sim.response import EncoderAngles, Response

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_sim.stiffness import CrackSpec

__all__ = [
    "EncoderAngles",
    "ModelParameters",
    "Response",
    "StiffnessFunction",
    "discard_revolutions",
    "km_grid",
    "modes",
    "simulate",
    "static_equilibrium",
    "steady_state",
]


def discard_revolutions(zeta_min: float, f_slow: float = 185.6, period: float = 0.06) -> int:
    """N_disc = max(3, ceil(8 / (zeta_min 2 pi f_slow T_rev))) (section 4.6).

    Args:
        zeta_min: Smallest damping ratio of the model [-], > 0.
        f_slow: Slowest flexible mode [Hz].
        period: Revolution period T_rev [s].
    """
    if zeta_min <= 0.0:
        raise ValueError("zeta_min must be > 0: an undamped model has no steady state")
    return max(3, math.ceil(8.0 / (zeta_min * TWO_PI * f_slow * period)))


def _setup(
    rig: Rig | None, crack: CrackSpec | None, params: ModelParameters | None,
    stiffness: StiffnessFunction | None, km: np.ndarray | None, steps: int,
) -> tuple[ModelParameters, np.ndarray]:
    if steps < 4 or steps % 2:
        raise ValueError("steps_per_rev must be an even number >= 4")
    p = params if params is not None else ModelParameters.from_rig(rig)
    if p.te_mode not in TE_MODES:
        raise ValueError(f"te_mode = {p.te_mode!r} must be 'mesh' or 'kinematic'")
    if km is None:
        km = km_grid(stiffness_function(rig, crack, stiffness), steps)
    km = np.asarray(km, dtype=float)
    if km.shape != (2 * steps,):
        raise ValueError(f"km must have 2 * steps_per_rev = {2 * steps} entries")
    return p, km


def _reduced_to_full(p: ModelParameters, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reduced states [d, y_p, y_g, z_p, z_g, rates] to full deviations (zero-momentum gauge)."""
    cp, cg = p.m_e * p.r_p / p.i_p, -p.m_e * p.r_g / p.i_g
    q = np.column_stack([cp * x[:, 0], cg * x[:, 0], x[:, 1:5]])
    v = np.column_stack([cp * x[:, 5], cg * x[:, 5], x[:, 6:10]])
    return q, v


def steady_state(
    rig: Rig | None = None,
    crack: CrackSpec | None = None,
    *,
    params: ModelParameters | None = None,
    stiffness: StiffnessFunction | None = None,
    km: np.ndarray | None = None,
    steps_per_rev: int = DEFAULT_STEPS,
    store_every: int = 2,
) -> Response:
    """Exact T_rev-periodic RK4 steady state of the 6-DOF model (sections 4.3-4.6).

    Equivalent to RK4 time stepping with h = T_rev/steps_per_rev from static equilibrium
    after the transients have decayed (infinitely many discarded revolutions), at the
    cost of about one revolution of vectorised work; see the module docstring.

    Args:
        rig: Rig description (parameters, te_mode, coupling, damping, e(t)).
        crack: Pinion crack for gear_sim.stiffness.mesh_stiffness; None = healthy.
        params: Overrides the parameters derived from ``rig``.
        stiffness: K_m(theta) [N/m] replacing mesh_stiffness(rig, theta, crack).
        km: K_m at the 2 * steps_per_rev angles of :func:`km_grid` (skips evaluation).
        steps_per_rev: RK4 steps per revolution S (even).
        store_every: Keep every k-th step; 2 gives 3600 samples at i * 0.1 deg.

    Returns:
        A one-revolution :class:`Response` at t = i * store_every * h.
    """
    p, km = _setup(rig, crack, params, stiffness, km, steps_per_rev)
    if steps_per_rev % store_every:
        raise ValueError("store_every must divide steps_per_rev")
    km_mean = float(np.mean(km))
    mx = system_matrices(p, km_mean, reduced=True)
    a0, a1, b0, bv = first_order_form(mx)
    h = p.period / steps_per_rev
    t_half = np.arange(2 * steps_per_rev + 1) * (h / 2)
    e, de = p.mesh_error(t_half)
    k_ext = np.append(km, km[0])
    forcing = k_ext * e + mx.c_m * de
    p_maps, q_maps = rk4_affine_maps(
        a0, a1, b0, bv, k_ext[0:-1:2], k_ext[1::2], k_ext[2::2],
        forcing[0:-1:2], forcing[1::2], forcing[2::2], h)
    x = periodic_states(p_maps, q_maps)[::store_every]
    q, v = _reduced_to_full(p, x)
    n_out = steps_per_rev // store_every
    t = np.arange(n_out) * (h * store_every)
    return Response(params=p, t=t, q=q, v=v, km=km[:: 2 * store_every].copy(),
                    km_mean=km_mean, revolutions=1, samples_per_rev=n_out)


def simulate(
    rig: Rig | None = None,
    revolutions: int = 4,
    crack: CrackSpec | None = None,
    *,
    params: ModelParameters | None = None,
    stiffness: StiffnessFunction | None = None,
    km: np.ndarray | None = None,
    steps_per_rev: int = DEFAULT_STEPS,
    store_every: int = 2,
) -> Response:
    """Plain fixed-step RK4 time stepping of the full 12-state model (section 4.6).

    The full model with its rigid-body mode is integrated (no reduction), in the angle
    deviations u = theta - Omega t: R_p Omega_p = R_g Omega_g makes the nominal rotation
    drop out of Delta_y exactly, and large absolute angles would otherwise cost digits in
    R_p theta_p - R_g theta_g. The start is the static equilibrium with theta_g0 = 0 and
    nominal speeds. This is the reference against which
    :func:`steady_state` is verified, and the tool for transients (e.g. zeta = 0.01 rings for
    more than a revolution). Cost: about 0.2 s per revolution (Python-level steps).

    Args:
        rig: Rig description.
        revolutions: Revolutions to integrate.
        crack: Pinion crack for the default stiffness.
        params: Overrides the parameters derived from ``rig``.
        stiffness: K_m(theta) [N/m].
        km: K_m at the :func:`km_grid` angles.
        steps_per_rev: RK4 steps per revolution.
        store_every: Keep every k-th step.

    Returns:
        A :class:`Response` over ``revolutions`` revolutions (angles as deviations
        theta - Omega t; their momentum gauge is that of the initial condition).
    """
    p, km = _setup(rig, crack, params, stiffness, km, steps_per_rev)
    km_mean = float(np.mean(km))
    mx = system_matrices(p, km_mean, reduced=False)
    a0, a1, b0, bv = first_order_form(mx)
    h = p.period / steps_per_rev
    q_red = static_equilibrium(p, km_mean)
    x = np.zeros(12)
    x[0] = q_red[0] / p.r_p
    x[2:6] = q_red[1:5]
    n_total = revolutions * steps_per_rev
    n_out = n_total // store_every
    out = np.empty((n_out, 12))
    half = h / 2
    for n in range(n_total):
        if n % store_every == 0:
            out[n // store_every] = x
        j = (2 * n) % (2 * steps_per_rev)
        t = n * h
        ka, kb = km[j], km[j + 1]
        kc = km[(j + 2) % (2 * steps_per_rev)]
        ea, dea = p.mesh_error(np.array([t, t + half, t + h]))
        fa = ka * ea[0] + mx.c_m * dea[0]
        fb = kb * ea[1] + mx.c_m * dea[1]
        fc = kc * ea[2] + mx.c_m * dea[2]
        a_a, a_b, a_c = a0 + ka * a1, a0 + kb * a1, a0 + kc * a1
        b_a, b_b, b_c = b0 + fa * bv, b0 + fb * bv, b0 + fc * bv
        k1 = a_a @ x + b_a
        k2 = a_b @ (x + half * k1) + b_b
        k3 = a_b @ (x + half * k2) + b_b
        k4 = a_c @ (x + h * k3) + b_c
        x = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    t_out = np.arange(n_out) * (h * store_every)
    q = out[:, :6].copy()
    v = out[:, 6:].copy()
    km_out = np.tile(km[:: 2 * store_every], revolutions)
    return Response(params=p, t=t_out, q=q, v=v, km=km_out, km_mean=km_mean,
                    revolutions=revolutions, samples_per_rev=steps_per_rev // store_every)

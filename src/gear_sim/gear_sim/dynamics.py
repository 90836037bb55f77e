"""Corrected 6-DOF linear time-periodic helical-pair model (model.md section 4).

The model
---------
Coordinates q = [theta_p, theta_g, y_p, y_g, z_p, z_g] (rad, rad, m, m, m, m); y lies along
the transverse line of action, z is axial. The paper's eqs 1-16 are used in the corrected
form of model.md section 4.3 (signs of eqs 1, 2, 4, 6 fixed; axial bearings K_pz, K_gz):

* Delta_y = y_p + R_p theta_p - y_g - R_g theta_g - e(t)   (eqs 7, 9, 10)
* Delta_z = z_p - z_g
* ``coupling="normal"``: delta_n = Delta_y cos(beta) + Delta_z sin(beta),
  F_n = K_m delta_n + C_m d(delta_n)/dt, F_y = F_n cos(beta), F_z = F_n sin(beta).
* ``coupling="paper"``: F_y = cos^2(beta) (K_m Delta_y + C_m dDelta_y/dt),
  F_z = sin^2(beta) (K_m (Delta_z + tan(beta) Delta_y) + C_m (...)), eqs 11-16 with the
  index of eq 12 corrected; kept for comparison only.
* I_p theta_p'' = T_p - R_p F_y,  I_g theta_g'' = -T_g + R_g F_y       (eqs 1, 2)
* m y'' + c_y y' + K_y y = -/+ F_y,  m z'' + c_z z' + K_z z = -/+ F_z  (eqs 3-6)
* e(t) = e0 sin(omega_m t + phi_e) (section 4.4), T_g = T_p R_g / R_p exactly.
* C_m = 2 zeta_m sqrt(mean(K_m) m_e), m_e = I_p I_g / (I_p R_g^2 + I_g R_p^2); every
  bearing row has c = 2 zeta_b sqrt(K m) (section 4.4).

K_m is evaluated at the nominal pinion angle Omega_p t, so the system is linear and
T_rev-periodic.

Rigid-body mode
---------------
The shafts rotate freely: with theta = Omega t + u, the deviations u enter the forces only
through the relative mesh coordinate d = R_p u_p - R_g u_g [m], and the momentum
combination I_p u_p'/R_p + I_g u_g'/R_g is conserved (it is zero for the nominal mean
speed). The periodic solver therefore integrates the reduced 5-DOF system in
[d, y_p, y_g, z_p, z_g] with m_e d'' = T_p/R_p - F_y; the monodromy matrix has no
eigenvalue 1 and the periodic boundary condition is well posed. Deviations are recovered
in the gauge I_p u_p/R_p + I_g u_g/R_g = 0: u_p = d m_e R_p / I_p, u_g = -d m_e R_g / I_g.

Steady state, the cheap and exact way (:func:`steady_state`)
------------------------------------------------------------
The classical RK4 step (section 4.6, h = T_rev/S, S = 7200) of the linear system
x' = A(t) x + b(t) is affine: x_{n+1} = P_n x_n + q_n. With A(t) = A0 + K_m(t) A1
(A1 is the mesh-stiffness part, and A1 @ A1 = 0) and b(t) = b0 + beta(t) bv
(beta = K_m e + C_m e'), P_n and q_n are polynomials in the K_m values at t_n, t_n + h/2,
t_n + h and in beta. They are assembled for all n at once as one matrix product
(S x n_words) @ (n_words x 100) of coefficient arrays and fixed matrix words. The periodic
state x_0 = Phi x_0 + Q (Phi: monodromy) is found by a blocked scan (about sqrt(S)
sequential batched 10x10 products), and the states of all S steps follow by a batched
forward sweep. The result is the exact fixed point of RK4 time stepping with the same h:
plain time stepping from static equilibrium converges to it (test_dynamics.py). Storing
every second step gives 3600 samples at theta = i * 0.1 deg.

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

from collections.abc import Callable
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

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

TWO_PI = 2.0 * math.pi

#: K_m(theta) [N/m] at nominal pinion angles theta [rad]; must be 2 pi periodic.
StiffnessFunction = Callable[[np.ndarray], np.ndarray]

DEFAULT_STEPS = 7200
TE_MODES = ("mesh", "kinematic")


# --------------------------------------------------------------------------------------
# Parameters and system matrices
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModelParameters:
    """Lumped parameters of the 6-DOF model (model.md sections 1 and 4), SI units.

    Attributes:
        n1: Pinion tooth count N1.
        n2: Gear tooth count N2.
        r_p: Pinion base radius R_p [m].
        r_g: Gear base radius R_g [m].
        i_p: Pinion polar inertia I_p [kg m^2].
        i_g: Gear polar inertia I_g [kg m^2].
        m_p: Pinion mass [kg].
        m_g: Gear mass [kg].
        k_py: Pinion radial bearing stiffness K_py [N/m].
        k_gy: Gear radial bearing stiffness K_gy [N/m].
        k_pz: Pinion axial bearing stiffness K_pz [N/m].
        k_gz: Gear axial bearing stiffness K_gz [N/m].
        beta: Helix angle beta [rad] (force projection, eqs 13-16).
        omega_p: Nominal pinion speed Omega_p [rad/s].
        torque_p: Pinion input torque T_p = P / Omega_p [N m].
        zeta_m: Mesh damping ratio zeta_m [-].
        zeta_b: Bearing damping ratio zeta_b [-].
        e0: Mesh error amplitude e0 [m].
        phi_e: Mesh error phase phi_e [rad].
        coupling: ``"normal"`` (section 4.3) or ``"paper"`` (as printed, corrected index).
        te_mode: Default TE signal, ``"mesh"`` or ``"kinematic"`` (section 4.5).
    """

    n1: int
    n2: int
    r_p: float
    r_g: float
    i_p: float
    i_g: float
    m_p: float
    m_g: float
    k_py: float
    k_gy: float
    k_pz: float
    k_gz: float
    beta: float
    omega_p: float
    torque_p: float
    zeta_m: float
    zeta_b: float
    e0: float
    phi_e: float
    coupling: str = "normal"
    te_mode: str = "mesh"

    @classmethod
    def from_rig(cls, rig: Rig) -> ModelParameters:
        """Collect the model parameters of a rig (base radii from gear_rig.geometry)."""
        from gear_rig.geometry import Geometry

        g = Geometry.from_rig(rig)
        mo = rig.model
        return cls(
            n1=g.N1, n2=g.N2, r_p=g.rb1, r_g=g.rb2,
            i_p=rig.pinion.inertia, i_g=rig.gear.inertia,
            m_p=rig.pinion.mass, m_g=rig.gear.mass,
            k_py=rig.pinion.bearing_radial_stiffness, k_gy=rig.gear.bearing_radial_stiffness,
            k_pz=rig.pinion.bearing_axial_stiffness, k_gz=rig.gear.bearing_axial_stiffness,
            beta=g.beta, omega_p=g.omega_p, torque_p=g.T_p,
            zeta_m=mo.mesh_damping_ratio, zeta_b=mo.bearing_damping_ratio,
            e0=mo.mesh_error_amplitude, phi_e=mo.mesh_error_phase,
            coupling=mo.coupling, te_mode=mo.te_mode,
        )

    @property
    def omega_g(self) -> float:
        """Nominal gear speed Omega_p N1/N2 [rad/s] (equal to Omega_p R_p/R_g)."""
        return self.omega_p * self.n1 / self.n2

    @property
    def omega_m(self) -> float:
        """Mesh angular frequency N1 Omega_p [rad/s]."""
        return self.n1 * self.omega_p

    @property
    def period(self) -> float:
        """Pinion revolution period T_rev = 2 pi / Omega_p [s]."""
        return TWO_PI / self.omega_p

    @property
    def torque_g(self) -> float:
        """Gear load torque T_g = T_p R_g / R_p [N m] (exact: no rigid-body drift)."""
        return self.torque_p * self.r_g / self.r_p

    @property
    def m_e(self) -> float:
        """Equivalent mesh mass m_e = I_p I_g / (I_p R_g^2 + I_g R_p^2) [kg] (section 4.4)."""
        return self.i_p * self.i_g / (self.i_p * self.r_g**2 + self.i_g * self.r_p**2)

    def mesh_damping(self, km_mean: float) -> float:
        """C_m = 2 zeta_m sqrt(mean(K_m) m_e) [N s/m] (section 4.4)."""
        return 2.0 * self.zeta_m * math.sqrt(km_mean * self.m_e)

    def mesh_error(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """e(t) = e0 sin(omega_m t + phi_e) [m] and its rate [m/s] (section 4.4)."""
        ph = self.omega_m * np.asarray(t, dtype=float) + self.phi_e
        return self.e0 * np.sin(ph), self.e0 * self.omega_m * np.cos(ph)


def _coupling_weights(p: ModelParameters) -> np.ndarray:
    """W with [F_y, F_z] = K_m W [Delta_y, Delta_z] (same W for the damping force)."""
    cb, sb = math.cos(p.beta), math.sin(p.beta)
    if p.coupling == "normal":
        return np.array([[cb * cb, sb * cb], [sb * cb, sb * sb]])
    if p.coupling == "paper":
        return np.array([[cb * cb, 0.0], [sb * sb * math.tan(p.beta), sb * sb]])
    raise ValueError(f"coupling = {p.coupling!r} must be 'normal' or 'paper'")


@dataclass(frozen=True)
class _Matrices:
    """Second-order matrices M q'' + C q' + K_b q + K_m(t) G q = f0 + beta(t) v_e."""

    mass: np.ndarray
    damping: np.ndarray      # bearings + C_m G
    k_bearing: np.ndarray
    g_mesh: np.ndarray       # B W B^T
    f0: np.ndarray
    v_e: np.ndarray          # B W [1, 0]^T: K_m e + C_m e' enters along it
    c_m: float


def _matrices(p: ModelParameters, km_mean: float, reduced: bool) -> _Matrices:
    """Assemble the model matrices.

    Args:
        p: Model parameters.
        km_mean: Mean mesh stiffness [N/m], for C_m.
        reduced: True for [d, y_p, y_g, z_p, z_g] (rigid mode removed), False for the
            full [theta_p, theta_g, y_p, y_g, z_p, z_g].
    """
    c_m = p.mesh_damping(km_mean)
    zb = p.zeta_b
    c_py = 2.0 * zb * math.sqrt(p.k_py * p.m_p)
    c_gy = 2.0 * zb * math.sqrt(p.k_gy * p.m_g)
    c_pz = 2.0 * zb * math.sqrt(p.k_pz * p.m_p)
    c_gz = 2.0 * zb * math.sqrt(p.k_gz * p.m_g)
    if reduced:
        g_y = np.array([1.0, 1.0, -1.0, 0.0, 0.0])
        g_z = np.array([0.0, 0.0, 0.0, 1.0, -1.0])
        mass = np.diag([p.m_e, p.m_p, p.m_g, p.m_p, p.m_g])
        kb = np.diag([0.0, p.k_py, p.k_gy, p.k_pz, p.k_gz])
        cb = np.diag([0.0, c_py, c_gy, c_pz, c_gz])
        f0 = np.array([p.torque_p / p.r_p, 0.0, 0.0, 0.0, 0.0])
    else:
        g_y = np.array([p.r_p, -p.r_g, 1.0, -1.0, 0.0, 0.0])
        g_z = np.array([0.0, 0.0, 0.0, 0.0, 1.0, -1.0])
        mass = np.diag([p.i_p, p.i_g, p.m_p, p.m_g, p.m_p, p.m_g])
        kb = np.diag([0.0, 0.0, p.k_py, p.k_gy, p.k_pz, p.k_gz])
        cb = np.diag([0.0, 0.0, c_py, c_gy, c_pz, c_gz])
        f0 = np.array([p.torque_p, -p.torque_g, 0.0, 0.0, 0.0, 0.0])
    b = np.column_stack([g_y, g_z])
    w = _coupling_weights(p)
    g = b @ w @ b.T
    v_e = b @ w[:, 0]
    return _Matrices(mass=mass, damping=cb + c_m * g, k_bearing=kb, g_mesh=g, f0=f0,
                     v_e=v_e, c_m=c_m)


def _first_order(mx: _Matrices) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First-order form x' = (A0 + K_m A1) x + b0 + beta bv, x = [q, q']."""
    n = mx.mass.shape[0]
    minv = np.diag(1.0 / np.diag(mx.mass))
    a0 = np.zeros((2 * n, 2 * n))
    a0[:n, n:] = np.eye(n)
    a0[n:, :n] = -minv @ mx.k_bearing
    a0[n:, n:] = -minv @ mx.damping
    a1 = np.zeros((2 * n, 2 * n))
    a1[n:, :n] = -minv @ mx.g_mesh
    b0 = np.concatenate([np.zeros(n), minv @ mx.f0])
    bv = np.concatenate([np.zeros(n), minv @ mx.v_e])
    return a0, a1, b0, bv


# --------------------------------------------------------------------------------------
# Mesh stiffness on the step grid
# --------------------------------------------------------------------------------------


def _stiffness_function(
    rig: Rig | None, crack: CrackSpec | None, stiffness: StiffnessFunction | None
) -> StiffnessFunction:
    if stiffness is not None:
        return stiffness
    if rig is None:
        raise ValueError("either a rig or a stiffness function is needed")
    from gear_sim.stiffness import mesh_stiffness

    return lambda theta: mesh_stiffness(rig, theta, crack)


def km_grid(stiffness: StiffnessFunction, steps: int = DEFAULT_STEPS) -> np.ndarray:
    """K_m [N/m] at the 2 S step and half-step nominal angles j * 2 pi / (2 S) (section 4.6).

    Args:
        stiffness: K_m(theta) [N/m], theta [rad].
        steps: RK4 steps per revolution S.

    Returns:
        Array of length 2 S; even entries are step angles, odd entries half steps.
    """
    theta = np.arange(2 * steps) * (TWO_PI / (2 * steps))
    km = np.asarray(stiffness(theta), dtype=float)
    if km.shape != theta.shape or not np.all(np.isfinite(km)) or np.any(km <= 0.0):
        raise ValueError("mesh stiffness must be finite and positive at every angle")
    return km


def modes(
    rig: Rig | None = None,
    crack: CrackSpec | None = None,
    *,
    params: ModelParameters | None = None,
    stiffness: StiffnessFunction | None = None,
    km_mean: float | None = None,
) -> np.ndarray:
    """Natural frequencies [Hz] of the undamped 6-DOF model at mean K_m (section 4.4).

    Check 11 of model.md section 8: the slowest flexible mode is 185.6 Hz and a 745 Hz
    (bearing translation) mode exists for the Table 1 rig.

    Args:
        rig: Rig description (parameters and the default stiffness).
        crack: Crack for the default stiffness.
        params: Parameters; overrides those of ``rig``.
        stiffness: K_m(theta) [N/m]; default gear_sim.stiffness.mesh_stiffness.
        km_mean: Mean K_m [N/m]; default: mean over the 14 400 step angles.

    Returns:
        The six frequencies in ascending order; the first is the rigid-body mode (0 Hz).
    """
    p = params if params is not None else ModelParameters.from_rig(rig)
    if km_mean is None:
        km_mean = float(np.mean(km_grid(_stiffness_function(rig, crack, stiffness))))
    mx = _matrices(p, km_mean, reduced=False)
    k = mx.k_bearing + km_mean * mx.g_mesh
    lam = scipy.linalg.eigvals(k, mx.mass)
    lam = np.sort(np.clip(lam.real, 0.0, None))
    return np.sqrt(lam) / TWO_PI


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


# --------------------------------------------------------------------------------------
# Response
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EncoderAngles:
    """Shaft angles as an encoder sees them (model.md section 5), one sample grid.

    phi(t) = omega t + dev(t). ``dev`` is periodic with ``period`` when the response is a
    steady state.

    Attributes:
        t: Sample times [s], uniform from 0.
        dev_p: Pinion angle deviation phi_p - Omega_p t [rad].
        dev_g: Gear angle deviation phi_g - Omega_g t [rad].
        rate_dev_p: d(dev_p)/dt [rad/s].
        rate_dev_g: d(dev_g)/dt [rad/s].
        omega_p: Nominal pinion speed [rad/s].
        omega_g: Nominal gear speed [rad/s].
        period: Pinion revolution period [s].
        mode: ``"mesh"`` or ``"kinematic"``.
    """

    t: np.ndarray
    dev_p: np.ndarray
    dev_g: np.ndarray
    rate_dev_p: np.ndarray
    rate_dev_g: np.ndarray
    omega_p: float
    omega_g: float
    period: float
    mode: str

    @property
    def phi_p(self) -> np.ndarray:
        """Pinion encoder angle [rad]."""
        return self.omega_p * self.t + self.dev_p

    @property
    def phi_g(self) -> np.ndarray:
        """Gear encoder angle [rad]."""
        return self.omega_g * self.t + self.dev_g


@dataclass(frozen=True)
class Response:
    """Time response of the 6-DOF model on a uniform time grid.

    Angles are deviations from the nominal rotation: theta_p = Omega_p t + u_p.
    For a :func:`steady_state` the grid covers one revolution, t = i T_rev / n, i.e.
    nominal pinion angle i * 360/n deg, and the deviations are in the zero-momentum
    gauge I_p u_p/R_p + I_g u_g/R_g = 0. For :func:`simulate` the grid covers
    ``revolutions`` revolutions from static equilibrium.

    Attributes:
        params: Model parameters.
        t: Time [s], shape (n,).
        q: Deviations [u_p, u_g, y_p, y_g, z_p, z_g] [rad, rad, m, m, m, m], shape (n, 6).
        v: Their time derivatives, shape (n, 6).
        km: K_m at the samples [N/m], shape (n,).
        km_mean: Mean K_m over the revolution [N/m] (used for C_m).
        revolutions: Number of revolutions covered.
        samples_per_rev: Samples per revolution.
    """

    params: ModelParameters
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    km: np.ndarray
    km_mean: float
    revolutions: int
    samples_per_rev: int

    @property
    def theta(self) -> np.ndarray:
        """Nominal pinion angle Omega_p t [rad] (the TSA angle grid, mod 2 pi)."""
        return self.params.omega_p * self.t

    @property
    def theta_p(self) -> np.ndarray:
        """Pinion angle deviation u_p [rad]."""
        return self.q[:, 0]

    @property
    def theta_g(self) -> np.ndarray:
        """Gear angle deviation u_g [rad]."""
        return self.q[:, 1]

    @property
    def y_p(self) -> np.ndarray:
        """Pinion line-of-action displacement [m]."""
        return self.q[:, 2]

    @property
    def y_g(self) -> np.ndarray:
        """Gear line-of-action displacement [m]."""
        return self.q[:, 3]

    @property
    def z_p(self) -> np.ndarray:
        """Pinion axial displacement [m]."""
        return self.q[:, 4]

    @property
    def z_g(self) -> np.ndarray:
        """Gear axial displacement [m]."""
        return self.q[:, 5]

    @property
    def mesh_error(self) -> tuple[np.ndarray, np.ndarray]:
        """e(t) [m] and e'(t) [m/s] at the samples."""
        return self.params.mesh_error(self.t)

    @property
    def relative_rotation(self) -> np.ndarray:
        """Relative mesh coordinate d = R_p u_p - R_g u_g [m] (eq 17 TE minus its nominal part)."""
        p = self.params
        return p.r_p * self.q[:, 0] - p.r_g * self.q[:, 1]

    @property
    def mesh_deflection(self) -> np.ndarray:
        """Delta_y = y_p + R_p theta_p - y_g - R_g theta_g - e [m] (eqs 7, 9, 10)."""
        e, _ = self.mesh_error
        return self.relative_rotation + self.q[:, 2] - self.q[:, 3] - e

    def te_speed(self, mode: str | None = None) -> np.ndarray:
        """Simulated TE speed [m/s] (model.md section 4.5).

        Args:
            mode: ``"kinematic"``: R_p theta_p' - R_g theta_g' (eqs 17-18, what ideal shaft
                encoders see); ``"mesh"``: Delta_y', the mesh-deflection rate of eq 7.
                Default: the rig's te_mode.

        Returns:
            TE speed at the samples [m/s].
        """
        mode = mode or self.params.te_mode
        p = self.params
        kin = p.r_p * self.v[:, 0] - p.r_g * self.v[:, 1]
        if mode == "kinematic":
            return kin
        if mode == "mesh":
            _, de = self.mesh_error
            return kin + self.v[:, 2] - self.v[:, 3] - de
        raise ValueError(f"mode = {mode!r} must be 'mesh' or 'kinematic'")

    def encoder_angles(self, mode: str | None = None) -> EncoderAngles:
        """Shaft angles replayed by synthetic encoders (model.md section 5).

        ``kinematic``: phi_p = theta_p, phi_g = theta_g. ``mesh``: phi_p = theta_p + y_p/R_p,
        phi_g = theta_g + (y_g + e)/R_g, so that R_p phi_p' - R_g phi_g' = Delta_y'.

        Args:
            mode: ``"mesh"`` or ``"kinematic"``; default the rig's te_mode.
        """
        mode = mode or self.params.te_mode
        p = self.params
        dev_p, dev_g = self.q[:, 0].copy(), self.q[:, 1].copy()
        rate_p, rate_g = self.v[:, 0].copy(), self.v[:, 1].copy()
        if mode == "mesh":
            e, de = self.mesh_error
            dev_p += self.q[:, 2] / p.r_p
            rate_p += self.v[:, 2] / p.r_p
            dev_g += (self.q[:, 3] + e) / p.r_g
            rate_g += (self.v[:, 3] + de) / p.r_g
        elif mode != "kinematic":
            raise ValueError(f"mode = {mode!r} must be 'mesh' or 'kinematic'")
        return EncoderAngles(t=self.t, dev_p=dev_p, dev_g=dev_g, rate_dev_p=rate_p,
                             rate_dev_g=rate_g, omega_p=p.omega_p, omega_g=p.omega_g,
                             period=p.period, mode=mode)

    def per_revolution(self, signal: np.ndarray) -> np.ndarray:
        """Reshape a sampled signal to (revolutions, samples_per_rev)."""
        return np.asarray(signal).reshape(self.revolutions, self.samples_per_rev)


# --------------------------------------------------------------------------------------
# Affine RK4 maps by word expansion
# --------------------------------------------------------------------------------------

# An operator expression is a dict: word -> coefficient (scalar or array over steps).
# A word is a tuple of letters 0 (A0) and 1 (A1), leftmost factor first; vector words end
# with the terminal "b0" or "bv".


def _lmul(expr: dict, kx: np.ndarray, zero_after_a1: frozenset = frozenset()) -> dict:
    """Left-multiply an expression by A_x = A0 + k_x A1.

    Words whose first factor w satisfies A1 @ w = 0 (listed in ``zero_after_a1`` as the
    first letter, 1 for A1 itself or a vector terminal) get no A1 term.
    """
    out: dict = {}
    for word, c in expr.items():
        terms = [(0, c)]
        if not (word and word[0] in zero_after_a1):
            terms.append((1, c * kx))
        for letter, coef in terms:
            key = (letter, *word)
            out[key] = out[key] + coef if key in out else coef
    return out


def _add(*terms: tuple[float, dict]) -> dict:
    out: dict = {}
    for scale, expr in terms:
        for word, c in expr.items():
            out[word] = out[word] + scale * c if word in out else scale * c
    return out


def _word_value(word: tuple, mats: tuple[np.ndarray, np.ndarray], vecs: dict) -> np.ndarray:
    if word and isinstance(word[-1], str):
        val = vecs[word[-1]]
        letters = word[:-1]
    else:
        val = np.eye(mats[0].shape[0])
        letters = word
    for letter in reversed(letters):
        val = mats[letter] @ val
    return val


def _rk4_affine_maps(
    a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, bv: np.ndarray,
    k_a: np.ndarray, k_b: np.ndarray, k_c: np.ndarray,
    f_a: np.ndarray, f_b: np.ndarray, f_c: np.ndarray, h: float,
) -> tuple[np.ndarray, np.ndarray]:
    """P_n, q_n of x_{n+1} = P_n x_n + q_n for classical RK4 on x' = A(t) x + b(t).

    A(t) = A0 + k(t) A1 and b(t) = b0 + f(t) bv; suffixes a, b, c denote t_n, t_n + h/2,
    t_n + h. Expanded:
    P = I + h/6 (A_a + 4 A_b + A_c) + h^2/6 (A_b A_a + A_b^2 + A_c A_b)
        + h^3/12 (A_b^2 A_a + A_c A_b^2) + h^4/24 A_c A_b^2 A_a,
    q = h/6 [b_a + 4 b_b + b_c + h (A_b b_a + A_b b_b + A_c b_b)
        + h^2/2 (A_b^2 b_a + A_c A_b b_b) + h^3/4 A_c A_b^2 b_a].
    """
    n_steps = k_a.shape[0]
    zero = frozenset(
        name for name, val in ((1, a1 @ a1), ("b0", a1 @ b0), ("bv", a1 @ bv))
        if not np.any(val))

    def lmul(expr: dict, kx: np.ndarray) -> dict:
        return _lmul(expr, kx, zero)

    one = {(): 1.0}
    aa, ab, ac = lmul(one, k_a), lmul(one, k_b), lmul(one, k_c)
    ba, bb = lmul(aa, k_b), lmul(ab, k_b)
    cb = lmul(ab, k_c)
    bba, cbb = lmul(ba, k_b), lmul(bb, k_c)
    cbba = lmul(bba, k_c)
    p_expr = _add((h / 6, aa), (4 * h / 6, ab), (h / 6, ac),
                  (h**2 / 6, ba), (h**2 / 6, bb), (h**2 / 6, cb),
                  (h**3 / 12, bba), (h**3 / 12, cbb), (h**4 / 24, cbba))

    def vec(fx: np.ndarray) -> dict:
        return {("b0",): 1.0, ("bv",): fx}

    va, vb, vc = vec(f_a), vec(f_b), vec(f_c)
    b_va, b_vb = lmul(va, k_b), lmul(vb, k_b)
    c_vb = lmul(vb, k_c)
    bb_va = lmul(b_va, k_b)
    cb_vb = lmul(b_vb, k_c)
    cbb_va = lmul(bb_va, k_c)
    q_expr = _add((h / 6, va), (4 * h / 6, vb), (h / 6, vc),
                  (h**2 / 6, b_va), (h**2 / 6, b_vb), (h**2 / 6, c_vb),
                  (h**3 / 12, bb_va), (h**3 / 12, cb_vb), (h**4 / 24, cbb_va))

    mats = (a0, a1)
    vecs = {"b0": b0, "bv": bv}
    n = a0.shape[0]

    def assemble(expr: dict, size: int) -> np.ndarray:
        words, coefs = [], []
        for word, c in expr.items():
            val = _word_value(word, mats, vecs)
            if not np.any(val):
                continue  # e.g. A1 A1 = 0, A1 b0 = 0
            words.append(val.ravel())
            coefs.append(np.broadcast_to(np.asarray(c, dtype=float), (n_steps,)))
        return np.stack(coefs, axis=1) @ np.stack(words, axis=0)

    p_flat = assemble(p_expr, n * n)
    p_flat += np.eye(n).ravel()
    q = assemble(q_expr, n)
    return p_flat.reshape(n_steps, n, n), q


def _block_length(n_steps: int) -> int:
    """Divisor of n_steps closest to sqrt(n_steps)."""
    root = math.sqrt(n_steps)
    divisors = [d for d in range(1, int(root) + 2) if n_steps % d == 0]
    best = min(divisors, key=lambda d: abs(d - root))
    other = n_steps // best
    return best if abs(best - root) <= abs(other - root) else other


def _periodic_states(p_maps: np.ndarray, q_maps: np.ndarray) -> np.ndarray:
    """States x_0..x_{S-1} of the S-periodic solution of x_{n+1} = P_n x_n + q_n.

    Blocked scan: block maps by L batched compositions, monodromy and block-start states
    by S/L sequential 10x10 steps, then a batched forward sweep inside the blocks.
    """
    n_steps, n, _ = p_maps.shape
    blk = _block_length(n_steps)
    nb = n_steps // blk
    pb = p_maps.reshape(nb, blk, n, n)
    qb = q_maps.reshape(nb, blk, n, 1)
    phi = pb[:, 0].copy()
    off = qb[:, 0].copy()
    for j in range(1, blk):
        off = pb[:, j] @ off + qb[:, j]
        phi = pb[:, j] @ phi
    mono = np.eye(n)
    total = np.zeros((n, 1))
    for b in range(nb):
        mono = phi[b] @ mono
        total = phi[b] @ total + off[b]
    lhs = np.eye(n) - mono
    if np.linalg.cond(lhs) > 1e13:
        raise ValueError("no unique periodic steady state: the monodromy matrix has an "
                         "eigenvalue at 1 (undamped resonance); add damping")
    x0 = np.linalg.solve(lhs, total)
    starts = np.empty((nb, n, 1))
    x = x0
    for b in range(nb):
        starts[b] = x
        x = phi[b] @ x + off[b]
    states = np.empty((nb, blk, n))
    x = starts
    for j in range(blk):
        states[:, j] = x[:, :, 0]
        if j + 1 < blk:
            x = pb[:, j] @ x + qb[:, j]
    return states.reshape(n_steps, n)


# --------------------------------------------------------------------------------------
# Public solvers
# --------------------------------------------------------------------------------------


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
        km = km_grid(_stiffness_function(rig, crack, stiffness), steps)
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
    mx = _matrices(p, km_mean, reduced=True)
    a0, a1, b0, bv = _first_order(mx)
    h = p.period / steps_per_rev
    t_half = np.arange(2 * steps_per_rev + 1) * (h / 2)
    e, de = p.mesh_error(t_half)
    k_ext = np.append(km, km[0])
    forcing = k_ext * e + mx.c_m * de
    p_maps, q_maps = _rk4_affine_maps(
        a0, a1, b0, bv, k_ext[0:-1:2], k_ext[1::2], k_ext[2::2],
        forcing[0:-1:2], forcing[1::2], forcing[2::2], h)
    x = _periodic_states(p_maps, q_maps)[::store_every]
    q, v = _reduced_to_full(p, x)
    n_out = steps_per_rev // store_every
    t = np.arange(n_out) * (h * store_every)
    return Response(params=p, t=t, q=q, v=v, km=km[:: 2 * store_every].copy(),
                    km_mean=km_mean, revolutions=1, samples_per_rev=n_out)


def static_equilibrium(p: ModelParameters, km_mean: float) -> np.ndarray:
    """Static deflection [d, y_p, y_g, z_p, z_g] [m] at mean K_m and e = e(0) (section 4.6).

    Solves (K_b + mean(K_m) G) q = f0 + mean(K_m) e(0) v_e for the reduced coordinates; for
    ``coupling="normal"`` this is the closed form of section 4.6.
    """
    mx = _matrices(p, km_mean, reduced=True)
    e0, _ = p.mesh_error(np.array([0.0]))
    rhs = mx.f0 + km_mean * float(e0[0]) * mx.v_e
    return np.linalg.solve(mx.k_bearing + km_mean * mx.g_mesh, rhs)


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
    mx = _matrices(p, km_mean, reduced=False)
    a0, a1, b0, bv = _first_order(mx)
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

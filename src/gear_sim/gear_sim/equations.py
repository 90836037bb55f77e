"""The corrected 6-DOF linear time-periodic helical-pair equations (model.md section 4).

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

This module holds the parameters, the matrices of these equations in second- and
first-order form, the mesh stiffness on the solver's step grid, the natural frequencies
and the static equilibrium; :mod:`gear_sim.dynamics` solves them in time.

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
    "DEFAULT_STEPS",
    "TE_MODES",
    "TWO_PI",
    "ModelParameters",
    "StiffnessFunction",
    "SystemMatrices",
    "first_order_form",
    "km_grid",
    "modes",
    "static_equilibrium",
    "stiffness_function",
    "system_matrices",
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
        phi_e: Mesh error phase phi_e [rad] relative to the index mark: the rig's
            ``model.mesh_error_phase`` minus N1 theta_off (tooth 1 at theta_off).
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
        """Collect the model parameters of a rig (base radii from its cached geometry)."""
        g = rig.geometry
        mo = rig.model
        return cls(
            n1=g.N1, n2=g.N2, r_p=g.rb1, r_g=g.rb2,
            i_p=rig.pinion.inertia, i_g=rig.gear.inertia,
            m_p=rig.pinion.mass, m_g=rig.gear.mass,
            k_py=rig.pinion.bearing_radial_stiffness, k_gy=rig.gear.bearing_radial_stiffness,
            k_pz=rig.pinion.bearing_axial_stiffness, k_gz=rig.gear.bearing_axial_stiffness,
            beta=g.beta, omega_p=g.omega_p, torque_p=g.T_p,
            zeta_m=mo.mesh_damping_ratio, zeta_b=mo.bearing_damping_ratio,
            # e(t) follows the teeth: with tooth 1 at theta_off from the index (encoder
            # index_offset), the mesh cycle, and so e, starts N1 theta_off later.
            e0=mo.mesh_error_amplitude, phi_e=mo.mesh_error_phase - g.N1 * g.theta_off,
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
class SystemMatrices:
    """Second-order matrices M q'' + C q' + K_b q + K_m(t) G q = f0 + beta(t) v_e."""

    mass: np.ndarray
    damping: np.ndarray      # bearings + C_m G
    k_bearing: np.ndarray
    g_mesh: np.ndarray       # B W B^T
    f0: np.ndarray
    v_e: np.ndarray          # B W [1, 0]^T: K_m e + C_m e' enters along it
    c_m: float


def system_matrices(p: ModelParameters, km_mean: float, reduced: bool) -> SystemMatrices:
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
    return SystemMatrices(mass=mass, damping=cb + c_m * g, k_bearing=kb, g_mesh=g, f0=f0,
                     v_e=v_e, c_m=c_m)


def first_order_form(mx: SystemMatrices) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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
# Mesh stiffness on the step grid, natural frequencies, static equilibrium
# --------------------------------------------------------------------------------------


def stiffness_function(
    rig: Rig | None, crack: CrackSpec | None, stiffness: StiffnessFunction | None
) -> StiffnessFunction:
    """K_m(theta): ``stiffness`` if given, else gear_sim.stiffness.mesh_stiffness of the rig.

    Raises:
        ValueError: When neither a rig nor a stiffness function is given.
    """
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
        km_mean = float(np.mean(km_grid(stiffness_function(rig, crack, stiffness))))
    mx = system_matrices(p, km_mean, reduced=False)
    k = mx.k_bearing + km_mean * mx.g_mesh
    lam = scipy.linalg.eigvals(k, mx.mass)
    lam = np.sort(np.clip(lam.real, 0.0, None))
    return np.sqrt(lam) / TWO_PI


def static_equilibrium(p: ModelParameters, km_mean: float) -> np.ndarray:
    """Static deflection [d, y_p, y_g, z_p, z_g] [m] at mean K_m and e = e(0) (section 4.6).

    Solves (K_b + mean(K_m) G) q = f0 + mean(K_m) e(0) v_e for the reduced coordinates; for
    ``coupling="normal"`` this is the closed form of section 4.6.
    """
    mx = system_matrices(p, km_mean, reduced=True)
    e0, _ = p.mesh_error(np.array([0.0]))
    rhs = mx.f0 + km_mean * float(e0[0]) * mx.v_e
    return np.linalg.solve(mx.k_bearing + km_mean * mx.g_mesh, rhs)

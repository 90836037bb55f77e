"""Derived geometry and operating data of a helical gear pair (model.md section 1).

Everything here follows from a :class:`gear_rig.rig.Rig` by closed-form gear geometry
(standard full-depth involute teeth, no profile shift, standard centre distance). SI units
throughout: m, rad, s, N, N*m. Degrees appear only in names ending in ``_deg``.

Conventions (model.md section 0):

* Subscript ``1``/``p`` is the pinion (driver, N1 teeth), ``2``/``g`` the gear.
* ``theta`` is the pinion rotation angle [rad]. At ``theta = 0`` the leading transverse
  section (z = 0) of pinion tooth 1 is at the start of active contact, point A. Tooth ``k``
  (1-based) enters ``(k - 1) * w`` later, with ``w = 2*pi/N1`` the mesh period angle.
* ``s`` is the position of a contact point on the transverse line of action, measured from
  the pinion base-circle tangency point T1 [m].

The module is pure numpy; it never imports rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gear_rig.rig import Rig

__all__ = [
    "Geometry",
    "contact_zone",
    "contact_zones",
    "in_contact",
    "involute",
    "line_of_action_position",
    "wrap_angle",
]

TWO_PI = 2.0 * math.pi


def involute(x: float) -> float:
    """Involute function inv x = tan x - x (x in rad)."""
    return math.tan(x) - x


def wrap_angle(x: np.ndarray | float) -> np.ndarray | float:
    """Map an angle [rad] to the interval (-pi, pi] (model.md section 3, ``wrap``).

    Angles already in (-pi, pi] are returned exactly as they are; only the others are
    reduced by whole turns, pi - ((pi - x) mod 2 pi).
    """
    y = _wrap_in_place(np.array(x, dtype=float))
    if y.ndim == 0:
        return float(y)
    return y


def _wrap_in_place(y: np.ndarray) -> np.ndarray:
    """:func:`wrap_angle` of a float array the caller owns, overwriting it; returns it.

    The common case (every angle already in range) costs two comparisons, not a modulo.
    """
    out = (y <= -np.pi) | (y > np.pi)
    if out.any():
        y[out] = np.pi - np.mod(np.pi - y[out], TWO_PI)
    return y


@dataclass(frozen=True)
class Geometry:
    """Every derived quantity of model.md section 1 for one rig.

    Build it with :meth:`Geometry.from_rig`. All lengths in m, angles in rad, times in s,
    frequencies in Hz, angular speeds in rad/s, torques in N*m, forces in N.

    Attributes:
        rig: The rig description this geometry was derived from.
        N1: Pinion tooth count.
        N2: Gear tooth count.
        m_n: Normal module [m].
        alpha_n: Normal pressure angle [rad].
        beta: Helix angle on the pitch cylinder [rad].
        b: Face width [m].
        E: Young's modulus [Pa].
        nu: Poisson ratio [-].
        G: Shear modulus E/(2(1+nu)) [Pa].
        m_t: Transverse module m_n/cos(beta) [m].
        alpha_t: Transverse pressure angle atan(tan(alpha_n)/cos(beta)) [rad].
        beta_b: Base helix angle atan(tan(beta) cos(alpha_t)) [rad].
        r1: Pinion pitch radius m_t N1/2 [m].
        r2: Gear pitch radius m_t N2/2 [m].
        rb1: Pinion base radius r1 cos(alpha_t) [m] (the paper's R_p).
        rb2: Gear base radius [m] (R_g).
        ra1: Pinion tip radius r1 + h_a* m_n [m].
        ra2: Gear tip radius [m].
        rf1: Pinion root radius r1 - h_f* m_n [m].
        rf2: Gear root radius [m].
        r_int1: Pinion bore ("internal") radius [m].
        r_int2: Gear bore radius [m].
        alpha2_p: Pinion half base tooth angle pi/(2 N1) + inv(alpha_t) [rad].
        alpha2_g: Gear half base tooth angle [rad].
        alpha_f1: Pressure angle of the involute at the pinion root circle acos(rb1/rf1) [rad].
        alpha_f2: Same for the gear [rad].
        alpha1f_p: Load angle at the pinion fixed end, tan(alpha_f1) - alpha2_p [rad] (section 2).
        alpha1f_g: Load angle at the gear fixed end [rad].
        theta_f_p: Sainsot fillet half angle alpha2_p - inv(alpha_f1) [rad] (section 2).
        theta_f_g: Same for the gear [rad].
        h_fi_p: Sainsot ratio r_f/r_int for the pinion [-].
        h_fi_g: Same for the gear [-].
        a: Centre distance r1 + r2 [m].
        p_bt: Transverse base pitch pi m_t cos(alpha_t) [m].
        T1T2: Length of the transverse line of action between the base tangency points,
            a sin(alpha_t) [m].
        s_A: Start of active contact, T1T2 - sqrt(ra2^2 - rb2^2) [m].
        s_E: End of active contact, sqrt(ra1^2 - rb1^2) [m].
        s_P: Pitch point rb1 tan(alpha_t) [m].
        g_alpha: Length of the path of contact s_E - s_A [m].
        eps_alpha: Transverse contact ratio g_alpha/p_bt [-].
        eps_beta: Overlap ratio b sin(beta)/(pi m_n) [-].
        eps_gamma: Total contact ratio eps_alpha + eps_beta [-].
        w: Mesh period as pinion angle, 2 pi/N1 [rad].
        theta_off: Angle from the pinion encoder's index mark (pinion angle 0) to the reference
            of tooth 1, the rig's ``encoder.index_offset`` (model.md section 1) [rad].
        face_stagger: Angular lag across the face, b tan(beta_b)/rb1 = eps_beta w [rad]
            (section 3).
        contact_span: Length of each tooth's contact zone: eps_gamma w, or the rig's
            ``model.contact_span`` override [rad].
        n_p_rpm: Pinion speed [rpm].
        n_g_rpm: Gear speed n_p N1/N2 [rpm].
        omega_p: Pinion angular speed [rad/s].
        omega_g: Gear angular speed [rad/s].
        f_m: Mesh frequency N1 n_p/60 [Hz].
        omega_m: Mesh angular frequency 2 pi f_m [rad/s].
        T_m: Mesh period 1/f_m [s].
        T_rev: Pinion revolution period [s].
        T_p: Pinion (input) torque P/omega_p [N*m].
        T_g: Gear load torque T_p rb2/rb1 [N*m], exact so the rigid-body mode cannot drift.
        F_y: Transverse line-of-action force T_p/rb1 [N].
        F_n: Normal tooth force F_y/cos(beta) [N] (section 1 "Loads").
    """

    rig: Rig = field(repr=False, compare=False)
    N1: int
    N2: int
    m_n: float
    alpha_n: float
    beta: float
    b: float
    E: float
    nu: float
    G: float
    m_t: float
    alpha_t: float
    beta_b: float
    r1: float
    r2: float
    rb1: float
    rb2: float
    ra1: float
    ra2: float
    rf1: float
    rf2: float
    r_int1: float
    r_int2: float
    alpha2_p: float
    alpha2_g: float
    alpha_f1: float
    alpha_f2: float
    alpha1f_p: float
    alpha1f_g: float
    theta_f_p: float
    theta_f_g: float
    h_fi_p: float
    h_fi_g: float
    a: float
    p_bt: float
    T1T2: float
    s_A: float
    s_E: float
    s_P: float
    g_alpha: float
    eps_alpha: float
    eps_beta: float
    eps_gamma: float
    w: float
    theta_off: float
    face_stagger: float
    contact_span: float
    n_p_rpm: float
    n_g_rpm: float
    omega_p: float
    omega_g: float
    f_m: float
    omega_m: float
    T_m: float
    T_rev: float
    T_p: float
    T_g: float
    F_y: float
    F_n: float

    @classmethod
    def from_rig(cls, rig: Rig) -> Geometry:
        """Derive the geometry of model.md section 1 from a rig description.

        The function does not validate; :func:`gear_rig.rig.rig_from_dict` calls it and
        checks the results (contact ratio, root/base circles, interference).

        Args:
            rig: Rig description.

        Returns:
            The frozen :class:`Geometry`.
        """
        t = rig.tooth
        n1, n2 = rig.pinion.teeth, rig.gear.teeth
        m_n, alpha_n = t.normal_module, t.normal_pressure_angle
        beta, b = t.helix_angle, t.face_width
        m_t = m_n / math.cos(beta)
        alpha_t = math.atan(math.tan(alpha_n) / math.cos(beta))
        beta_b = math.atan(math.tan(beta) * math.cos(alpha_t))
        r1, r2 = m_t * n1 / 2.0, m_t * n2 / 2.0
        rb1, rb2 = r1 * math.cos(alpha_t), r2 * math.cos(alpha_t)
        ra1, ra2 = r1 + t.addendum_coeff * m_n, r2 + t.addendum_coeff * m_n
        rf1, rf2 = r1 - t.dedendum_coeff * m_n, r2 - t.dedendum_coeff * m_n
        inv_t = involute(alpha_t)
        alpha2_p = math.pi / (2.0 * n1) + inv_t
        alpha2_g = math.pi / (2.0 * n2) + inv_t
        # Root-circle pressure angle; NaN when the root circle lies inside the base circle
        # (unsupported, rejected by the rig validation).
        alpha_f1 = math.acos(rb1 / rf1) if rf1 >= rb1 else math.nan
        alpha_f2 = math.acos(rb2 / rf2) if rf2 >= rb2 else math.nan
        alpha1f_p = math.tan(alpha_f1) - alpha2_p
        alpha1f_g = math.tan(alpha_f2) - alpha2_g
        theta_f_p = alpha2_p - (math.tan(alpha_f1) - alpha_f1)
        theta_f_g = alpha2_g - (math.tan(alpha_f2) - alpha_f2)
        a = r1 + r2
        p_bt = math.pi * m_t * math.cos(alpha_t)
        t1t2 = a * math.sin(alpha_t)
        s_a = t1t2 - math.sqrt(max(ra2**2 - rb2**2, 0.0))
        s_e = math.sqrt(max(ra1**2 - rb1**2, 0.0))
        s_p = rb1 * math.tan(alpha_t)
        g_alpha = s_e - s_a
        eps_alpha = g_alpha / p_bt
        eps_beta = b * math.sin(beta) / (math.pi * m_n)
        eps_gamma = eps_alpha + eps_beta
        w = TWO_PI / n1
        span = rig.model.contact_span if rig.model.contact_span is not None else eps_gamma * w
        op = rig.operation
        omega_p = op.pinion_speed_rpm * TWO_PI / 60.0
        omega_g = omega_p * n1 / n2
        f_m = n1 * op.pinion_speed_rpm / 60.0
        t_p = op.power / omega_p
        return cls(
            rig=rig, N1=n1, N2=n2, m_n=m_n, alpha_n=alpha_n, beta=beta, b=b,
            E=rig.material.youngs_modulus, nu=rig.material.poisson_ratio,
            G=rig.material.shear_modulus,
            m_t=m_t, alpha_t=alpha_t, beta_b=beta_b, r1=r1, r2=r2, rb1=rb1, rb2=rb2,
            ra1=ra1, ra2=ra2, rf1=rf1, rf2=rf2,
            r_int1=rig.pinion.bore_radius, r_int2=rig.gear.bore_radius,
            alpha2_p=alpha2_p, alpha2_g=alpha2_g, alpha_f1=alpha_f1, alpha_f2=alpha_f2,
            alpha1f_p=alpha1f_p, alpha1f_g=alpha1f_g, theta_f_p=theta_f_p, theta_f_g=theta_f_g,
            h_fi_p=rf1 / rig.pinion.bore_radius, h_fi_g=rf2 / rig.gear.bore_radius,
            a=a, p_bt=p_bt, T1T2=t1t2, s_A=s_a, s_E=s_e, s_P=s_p, g_alpha=g_alpha,
            eps_alpha=eps_alpha, eps_beta=eps_beta, eps_gamma=eps_gamma, w=w,
            theta_off=rig.encoder.index_offset,
            face_stagger=b * math.tan(beta_b) / rb1, contact_span=span,
            n_p_rpm=op.pinion_speed_rpm, n_g_rpm=op.pinion_speed_rpm * n1 / n2,
            omega_p=omega_p, omega_g=omega_g, f_m=f_m, omega_m=TWO_PI * f_m, T_m=1.0 / f_m,
            T_rev=60.0 / op.pinion_speed_rpm, T_p=t_p, T_g=t_p * rb2 / rb1,
            F_y=t_p / rb1, F_n=t_p / rb1 / math.cos(beta),
        )

    @property
    def centre_distance(self) -> float:
        """Centre distance a = r1 + r2 [m] (alias of :attr:`a`)."""
        return self.a

    @property
    def tan_beta_b(self) -> float:
        """tan(beta_b) [-]: the line-of-action shift per unit face width (section 3)."""
        return math.tan(self.beta_b)

    @property
    def alpha1_range_p(self) -> tuple[float, float]:
        """Pinion load-angle range (alpha1 at s_A, alpha1 at s_E) [rad] (section 2)."""
        return (self.s_A / self.rb1 - self.alpha2_p, self.s_E / self.rb1 - self.alpha2_p)

    @property
    def alpha1_range_g(self) -> tuple[float, float]:
        """Gear load-angle range (alpha1 at s_E, alpha1 at s_A) [rad] (section 2)."""
        return (
            (self.T1T2 - self.s_E) / self.rb2 - self.alpha2_g,
            (self.T1T2 - self.s_A) / self.rb2 - self.alpha2_g,
        )

    def pinion_load_angle(self, s: np.ndarray | float) -> np.ndarray:
        """Pinion load angle alpha1 = s/rb1 - alpha2_p [rad] at contact position s [m]."""
        return np.asarray(s, dtype=float) / self.rb1 - self.alpha2_p

    def gear_load_angle(self, s: np.ndarray | float) -> np.ndarray:
        """Gear load angle alpha1 = (T1T2 - s)/rb2 - alpha2_g [rad] at position s [m]."""
        return (self.T1T2 - np.asarray(s, dtype=float)) / self.rb2 - self.alpha2_g


def line_of_action_position(
    geom: Geometry,
    theta: np.ndarray | float,
    tooth: int | np.ndarray,
    z: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Contact position s_k(theta, z) of pinion tooth ``tooth`` (model.md section 3).

    s_k(theta, z) = s_A + rb1 * wrap(theta - (k-1) w - theta_off) - z tan(beta_b).

    The one home of this formula: the mesh stiffness (gear_sim.stiffness) evaluates it for
    all the teeth in contact at once by passing arrays. The section is in contact iff
    s_A <= s <= s_E (see :func:`in_contact`); a tooth that reached A more than half a turn
    ago wraps to s < s_A.

    Args:
        geom: Pair geometry.
        theta: Pinion angle(s) [rad].
        tooth: 1-based pinion tooth number(s) k, an int or an array broadcast with
            ``theta``.
        z: Axial position(s) of the transverse section, 0 (leading) .. b [m].

    Returns:
        s [m], broadcast over ``theta``, ``tooth`` and ``z``.
    """
    # In place on the one fresh array of the difference: at the mesh stiffness's sizes
    # every further temporary array would cost as much as the arithmetic.
    s = np.asarray(np.asarray(theta, dtype=float) - (tooth - 1) * geom.w)
    if geom.theta_off:
        s -= geom.theta_off
    _wrap_in_place(s)
    s *= geom.rb1
    s += geom.s_A
    if not (np.ndim(z) == 0 and z == 0.0):  # at z = 0: x - 0 tan(beta_b) == x, pass saved
        s = s - np.asarray(z, dtype=float) * geom.tan_beta_b
    return s if s.ndim else s[()]


def in_contact(geom: Geometry, s: np.ndarray | float) -> np.ndarray:
    """Boolean mask s_A <= s <= s_E: the section at line-of-action position s is loaded."""
    s = np.asarray(s, dtype=float)
    return (s >= geom.s_A) & (s <= geom.s_E)


def contact_zones(geom: Geometry) -> np.ndarray:
    """Contact zones Z_k of all pinion teeth (model.md section 1, paper Fig. 10).

    Z_k = [theta_s,k, theta_e,k] with theta_s,k = (k-1) w + theta_off and
    theta_e,k = theta_s,k + span, span = eps_gamma w (or the rig's contact_span override).
    The angles are not wrapped: the last teeth's zones extend past 2 pi.

    Returns:
        Array of shape (N1, 2), row k-1 = (start, end) of tooth k [rad].
    """
    start = np.arange(geom.N1) * geom.w + geom.theta_off
    return np.column_stack([start, start + geom.contact_span])


def contact_zone(geom: Geometry, tooth: int) -> tuple[float, float]:
    """Contact zone Z_k = (start, end) [rad] of 1-based pinion tooth ``tooth``."""
    if not 1 <= tooth <= geom.N1:
        raise ValueError(f"tooth = {tooth} must be in 1..{geom.N1}")
    start = (tooth - 1) * geom.w + geom.theta_off
    return (start, start + geom.contact_span)

"""Slice-pair stiffness of a helical tooth by the potential-energy method (model.md section 2).

Each transverse slice of a tooth pair is a spur pair (Yang & Lin; Tian 2004; Wu, Zuo & Parey
2008). Its compliance per unit width is
1/k' = 1/k_h + sum over pinion and gear of (1/k_b + 1/k_s + 1/k_a + 1/k_f)
(Hertz, bending, shear, axial compression, Sainsot fillet foundation), a function of the
contact position s on the transverse line of action (:func:`slice_compliances`,
:func:`slice_stiffness`). :mod:`gear_sim.stiffness` stacks the slices over the face width
and sums the teeth in contact.

The root crack (section 2, "Crack model", :class:`CrackSpec`) runs straight from the root
point of the loaded pinion flank at the angle upsilon to the centre line. Its depth ratio
rho = q/q_ref in [0, 1], with q_ref = h_f/sin(upsilon) the length at which the tip reaches
the centre line, so that the crack-tip half-thickness is h_q = (1 - rho) h_f. Sections are
weakened by the limit line: h_e = min(h, h_q) ("parallel") or
h_e = min(h, h_q + (h_a - h_q)(y - y_f)/(y_a - y_f)) ("to_tip"). Only the bending, shear
and axial terms of the cracked tooth change.

All quantities are SI: m, rad, Pa, N/m. Stiffness "per unit width" k' is in N/m per m of
face width (N/m^2); compliances per unit width are in m*m/N (i.e. 1/(k')).

Numerics: Gauss-Legendre quadrature with 48 nodes on [alpha1f, alpha1], split at the
limit-line kink alpha_g (better than 1e-8).

Pure numpy; no rclpy import.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np

from gear_rig.geometry import Geometry
from gear_rig.rig import Rig

__all__ = [
    "GAUSS_NODES",
    "SAINSOT_TABLE",
    "CrackSpec",
    "Flank",
    "RigLike",
    "as_geometry",
    "bending_shear_axial_compliances",
    "check_depth",
    "crack_length",
    "crack_tip_half_thickness",
    "fillet_compliance",
    "gear_flank",
    "hertz_compliance",
    "involute_dy",
    "involute_h",
    "involute_y",
    "pinion_flank",
    "sainsot_coefficients",
    "slice_compliances",
    "slice_stiffness",
]

#: What the stiffness functions accept: a rig, or its derived geometry.
RigLike = Rig | Geometry

#: Gauss-Legendre order per integration panel (model.md section 2, "Quadrature").
GAUSS_NODES = 48
_GL_X, _GL_W = np.polynomial.legendre.leggauss(GAUSS_NODES)

#: Sainsot et al. (2004) fillet-foundation coefficients (A, B, C, D, E, F) of
#: X* = A/theta_f^2 + B h_fi^2 + C h_fi/theta_f + D/theta_f + E h_fi + F (model.md section 2).
SAINSOT_TABLE: dict[str, tuple[float, float, float, float, float, float]] = {
    "L": (-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045),
    "M": (60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086),
    "P": (-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236),
    "Q": (-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904),
}


def as_geometry(rig_or_geom: RigLike) -> Geometry:
    """The :class:`Geometry` of a rig (its cached ``rig.geometry``), or the geometry itself.

    Raises:
        TypeError: For anything but a Rig or a Geometry.
    """
    if isinstance(rig_or_geom, Geometry):
        return rig_or_geom
    if isinstance(rig_or_geom, Rig):
        return rig_or_geom.geometry
    raise TypeError(f"expected a Rig or a Geometry, got {type(rig_or_geom).__name__}")


# --------------------------------------------------------------------------------------
# Involute profile in tooth coordinates (model.md section 2, "Profile")
# --------------------------------------------------------------------------------------


def involute_y(alpha: np.ndarray | float, rb: float, alpha2: float) -> np.ndarray:
    """Distance along the tooth centre line from the gear centre, y(alpha) [m].

    y(alpha) = rb[(alpha + alpha2) sin(alpha) + cos(alpha)] (model.md section 2).

    Args:
        alpha: Load angle(s) of the profile point [rad].
        rb: Base radius [m].
        alpha2: Half base tooth angle [rad].
    """
    a = np.asarray(alpha, dtype=float)
    return rb * ((a + alpha2) * np.sin(a) + np.cos(a))


def involute_h(alpha: np.ndarray | float, rb: float, alpha2: float) -> np.ndarray:
    """Half tooth thickness h(alpha) = rb[(alpha + alpha2) cos(alpha) - sin(alpha)] [m]."""
    a = np.asarray(alpha, dtype=float)
    return rb * ((a + alpha2) * np.cos(a) - np.sin(a))


def involute_dy(alpha: np.ndarray | float, rb: float, alpha2: float) -> np.ndarray:
    """dy/dalpha = rb (alpha + alpha2) cos(alpha) [m/rad] (model.md section 2)."""
    a = np.asarray(alpha, dtype=float)
    return rb * (a + alpha2) * np.cos(a)


# --------------------------------------------------------------------------------------
# Tooth flanks and crack geometry
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Flank:
    """The loaded flank of one wheel's tooth, as the PE integrals need it.

    Attributes:
        rb: Base radius [m].
        alpha2: Half base tooth angle [rad].
        alpha1f: Load angle at the fixed end (root circle), tan(alpha_f) - alpha2 [rad].
        alpha1_tip: Load angle at the tip circle [rad].
        rf: Root radius [m].
        h_fi: Sainsot r_f/r_int [-].
        theta_f: Sainsot theta_f = alpha2 - inv(alpha_f) [rad].
    """

    rb: float
    alpha2: float
    alpha1f: float
    alpha1_tip: float
    rf: float
    h_fi: float
    theta_f: float

    @property
    def h_f(self) -> float:
        """Half-thickness at the root point, h(alpha1f) [m] (3.3060 mm for the pinion)."""
        return float(involute_h(self.alpha1f, self.rb, self.alpha2))

    @property
    def h_a(self) -> float:
        """Half-thickness at the tip, h(alpha1_tip) [m] (1.206 mm for the pinion)."""
        return float(involute_h(self.alpha1_tip, self.rb, self.alpha2))

    @property
    def y_f(self) -> float:
        """Centre-line coordinate y of the root point [m]."""
        return float(involute_y(self.alpha1f, self.rb, self.alpha2))

    @property
    def y_a(self) -> float:
        """Centre-line coordinate y of the tip point [m]."""
        return float(involute_y(self.alpha1_tip, self.rb, self.alpha2))


def pinion_flank(geom: Geometry) -> Flank:
    """Loaded pinion flank; alpha1 = s/rb1 - alpha2_p along the line of action."""
    return Flank(rb=geom.rb1, alpha2=geom.alpha2_p, alpha1f=geom.alpha1f_p,
                 alpha1_tip=geom.s_E / geom.rb1 - geom.alpha2_p, rf=geom.rf1,
                 h_fi=geom.h_fi_p, theta_f=geom.theta_f_p)


def gear_flank(geom: Geometry) -> Flank:
    """Loaded gear flank; alpha1 = (T1T2 - s)/rb2 - alpha2_g along the line of action."""
    return Flank(rb=geom.rb2, alpha2=geom.alpha2_g, alpha1f=geom.alpha1f_g,
                 alpha1_tip=(geom.T1T2 - geom.s_A) / geom.rb2 - geom.alpha2_g, rf=geom.rf2,
                 h_fi=geom.h_fi_g, theta_f=geom.theta_f_g)


def crack_tip_half_thickness(geom: Geometry, depth: float) -> float:
    """Crack-tip half-thickness h_q = (1 - rho) h_f [m] of a pinion root crack (section 2).

    Args:
        geom: Pair geometry.
        depth: Crack depth ratio rho = q/q_ref in [0, 1].
    """
    check_depth(depth)
    return (1.0 - depth) * pinion_flank(geom).h_f


def crack_length(geom: Geometry, depth: float) -> float:
    """Crack length q = rho h_f / sin(upsilon) [m] (section 2; 3.740 mm at rho = 0.8)."""
    check_depth(depth)
    return depth * pinion_flank(geom).h_f / math.sin(geom.rig.model.crack_path_angle)


def check_depth(depth: float) -> None:
    """Raise ``ValueError`` unless ``depth`` is a crack depth ratio rho in [0, 1]."""
    if not (isinstance(depth, (int, float, np.floating)) and 0.0 <= float(depth) <= 1.0):
        raise ValueError(f"crack depth ratio {depth!r} must be a number in [0, 1]")


@dataclass(frozen=True)
class CrackSpec:
    """A root crack on one pinion tooth, through the full face width (model.md section 2).

    Attributes:
        tooth: 1-based pinion tooth number (tooth 1 enters contact at theta = 0).
        depth: Crack depth ratio rho = q/q_ref in [0, 1]; either one value (uniform along
            the face) or a tuple of values for equal-width axial segments, the first at the
            leading face end z = 0 ("constant in each slice", the paper).
    """

    tooth: int
    depth: float | tuple[float, ...]

    def __post_init__(self) -> None:
        if isinstance(self.tooth, bool) or not isinstance(self.tooth, (int, np.integer)):
            raise ValueError(f"crack tooth {self.tooth!r} must be an integer")
        if self.tooth < 1:
            raise ValueError(f"crack tooth {self.tooth} must be >= 1 (1-based)")
        if isinstance(self.depth, (Sequence, np.ndarray)) and not isinstance(self.depth, str):
            depths = tuple(float(x) for x in self.depth)
            if not depths:
                raise ValueError("crack depth sequence must not be empty")
            object.__setattr__(self, "depth", depths)
        else:
            depths = (self.depth,)
            object.__setattr__(self, "depth", float(self.depth))
        for d in depths:
            check_depth(d)
        object.__setattr__(self, "tooth", int(self.tooth))

    @property
    def depths(self) -> tuple[float, ...]:
        """Per-segment depth ratios (a 1-tuple for a uniform crack)."""
        return self.depth if isinstance(self.depth, tuple) else (self.depth,)

    @property
    def is_healthy(self) -> bool:
        """True when every segment has depth 0."""
        return all(d == 0.0 for d in self.depths)


# --------------------------------------------------------------------------------------
# Compliances per unit width (model.md section 2)
# --------------------------------------------------------------------------------------


def hertz_compliance(youngs_modulus: float, poisson_ratio: float) -> float:
    """Hertzian contact compliance per unit width 4(1 - nu^2)/(pi E) [m*m/N].

    Same material on both wheels (model.md section 2; Yang & Sun): 1.68e-11 for Table 1.
    """
    return 4.0 * (1.0 - poisson_ratio**2) / (math.pi * youngs_modulus)


def sainsot_coefficients(h_fi: float, theta_f: float) -> tuple[float, float, float, float]:
    """Sainsot et al. (2004) fillet coefficients (L*, M*, P*, Q*) (model.md section 2).

    X* = A/theta_f^2 + B h_fi^2 + C h_fi/theta_f + D/theta_f + E h_fi + F with the
    coefficients of :data:`SAINSOT_TABLE`. Valid for 1.4 <= h_fi <= 7 and
    0.01 <= theta_f <= 0.12 (the rig loader warns outside that range).

    Args:
        h_fi: r_f/r_int [-].
        theta_f: alpha2 - inv(alpha_f) [rad].
    """
    out = []
    for key in ("L", "M", "P", "Q"):
        a, b, c, d, e, f = SAINSOT_TABLE[key]
        out.append(a / theta_f**2 + b * h_fi**2 + c * h_fi / theta_f + d / theta_f
                   + e * h_fi + f)
    return (out[0], out[1], out[2], out[3])


def fillet_compliance(alpha1: np.ndarray | float, flank: Flank,
                      youngs_modulus: float) -> np.ndarray:
    """Sainsot fillet-foundation compliance per unit width [m*m/N] (model.md section 2).

    1/k_f = cos^2(alpha1)/E [L*(u_f/S_f)^2 + M*(u_f/S_f) + P*(1 + Q* tan^2(alpha1))],
    u_f = y_c - h_c tan(alpha1) - r_f, S_f = 2 r_f theta_f.
    """
    a1 = np.asarray(alpha1, dtype=float)
    lc, mc, pc, qc = sainsot_coefficients(flank.h_fi, flank.theta_f)
    y_c = involute_y(a1, flank.rb, flank.alpha2)
    h_c = involute_h(a1, flank.rb, flank.alpha2)
    u = (y_c - h_c * np.tan(a1) - flank.rf) / (2.0 * flank.rf * flank.theta_f)
    return np.cos(a1) ** 2 / youngs_modulus * (lc * u**2 + mc * u + pc * (1.0 + qc * np.tan(a1)**2))


def _limit_line_splits(flank: Flank, h_q: float, limit_line: str) -> list[float]:
    """Load angles where h_e = min(h, limit) has a kink (quadrature split points)."""
    if limit_line == "parallel":
        # h decreases from h_f at the root to h_a at the tip (for alpha >= 0); the kink
        # alpha_g solves h(alpha_g) = h_q and exists when h_a < h_q < h_f.
        lo, hi = max(flank.alpha1f, 0.0), flank.alpha1_tip
        if not involute_h(hi, flank.rb, flank.alpha2) < h_q < involute_h(lo, flank.rb,
                                                                          flank.alpha2):
            return []
        for _ in range(200):  # bisection to machine precision (h monotone on [lo, hi])
            mid = 0.5 * (lo + hi)
            if involute_h(mid, flank.rb, flank.alpha2) > h_q:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-16:
                break
        return [0.5 * (lo + hi)]
    # to_tip: locate sign changes of h - line on a fine grid, refine by bisection.
    a = np.linspace(flank.alpha1f, flank.alpha1_tip, 801)[1:-1]

    def gap(x: np.ndarray | float) -> np.ndarray:
        return involute_h(x, flank.rb, flank.alpha2) - _to_tip_line(x, flank, h_q)

    g = gap(a)
    splits = []
    for i in np.flatnonzero(np.sign(g[:-1]) * np.sign(g[1:]) < 0):
        lo, hi = a[i], a[i + 1]
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            if np.sign(gap(mid)) == np.sign(gap(lo)):
                lo = mid
            else:
                hi = mid
        splits.append(0.5 * (lo + hi))
    return splits


def _to_tip_line(alpha: np.ndarray | float, flank: Flank, h_q: float) -> np.ndarray:
    y = involute_y(alpha, flank.rb, flank.alpha2)
    return h_q + (flank.h_a - h_q) * (y - flank.y_f) / (flank.y_a - flank.y_f)


def bending_shear_axial_compliances(
    alpha1: np.ndarray | float,
    flank: Flank,
    youngs_modulus: float,
    shear_modulus: float,
    h_q: float | None = None,
    limit_line: str = "parallel",
    alpha1f: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bending, shear and axial compliances of one tooth per unit width [m*m/N].

    model.md section 2 (M^2/(2EI) with I = (h + h_e)^3/12 and A = h + h_e per unit width):

    * 1/k_b = int 12 [cos(a1)(y_c - y) - h_c sin(a1)]^2 / (E (h + h_e)^3) y' dalpha
    * 1/k_s = int 1.2 cos^2(a1) / (G (h + h_e)) y' dalpha
    * 1/k_a = int sin^2(a1) / (E (h + h_e)) y' dalpha

    over alpha in [alpha1f, alpha1], by Gauss-Legendre (48 nodes per panel), split at the
    limit-line kink.

    Args:
        alpha1: Load angle(s) of the contact point [rad] (vectorised).
        flank: Loaded flank.
        youngs_modulus: E [Pa].
        shear_modulus: G [Pa].
        h_q: Crack-tip half-thickness [m], or None for a healthy tooth (h_e = h).
        limit_line: ``parallel`` or ``to_tip``.
        alpha1f: Override of the fixed-end load angle [rad]; with ``-alpha2`` (root on the
            base circle) the bending term equals the Tian closed form (test, section 8.5).

    Returns:
        (1/k_b, 1/k_s, 1/k_a), each shaped like ``alpha1``.
    """
    a1 = np.asarray(alpha1, dtype=float).ravel()
    a_f = flank.alpha1f if alpha1f is None else float(alpha1f)
    rb, al2 = flank.rb, flank.alpha2
    splits = [] if h_q is None else [x for x in _limit_line_splits(flank, h_q, limit_line)
                                     if x > a_f]
    edges = [a_f, *splits]
    cb = np.zeros_like(a1)
    cs = np.zeros_like(a1)
    ca = np.zeros_like(a1)
    cos1, sin1 = np.cos(a1), np.sin(a1)
    y_c = involute_y(a1, rb, al2)[:, None]
    h_c = involute_h(a1, rb, al2)[:, None]
    for i, lo_edge in enumerate(edges):
        lo = np.minimum(lo_edge, a1)
        hi = a1 if i + 1 == len(edges) else np.minimum(edges[i + 1], a1)
        half = 0.5 * (hi - lo)
        if not np.any(half > 0):
            continue
        alpha = (0.5 * (hi + lo))[:, None] + half[:, None] * _GL_X[None, :]
        wts = half[:, None] * _GL_W[None, :]
        h = involute_h(alpha, rb, al2)
        if h_q is None:
            h_e = h
        elif limit_line == "parallel":
            h_e = np.minimum(h, h_q)
        else:
            h_e = np.minimum(h, _to_tip_line(alpha, flank, h_q))
        dy = involute_dy(alpha, rb, al2) * wts
        thick = h + h_e
        arm = cos1[:, None] * (y_c - involute_y(alpha, rb, al2)) - h_c * sin1[:, None]
        cb += np.sum(12.0 * arm**2 / thick**3 * dy, axis=1) / youngs_modulus
        inv_thick = np.sum(dy / thick, axis=1)
        cs += 1.2 * cos1**2 * inv_thick / shear_modulus
        ca += sin1**2 * inv_thick / youngs_modulus
    shape = np.shape(alpha1)
    return cb.reshape(shape), cs.reshape(shape), ca.reshape(shape)


def slice_compliances(rig_or_geom: RigLike, s: np.ndarray | float,
                      crack_depth: float = 0.0) -> dict[str, np.ndarray]:
    """Every compliance term of a slice pair per unit width at contact position s [m*m/N].

    Keys: ``hertz``, ``pinion_bending``, ``pinion_shear``, ``pinion_axial``,
    ``pinion_fillet``, ``gear_bending``, ``gear_shear``, ``gear_axial``, ``gear_fillet`` and
    ``total`` (their sum, = 1/k'(s)). The crack (depth ratio ``crack_depth`` on the pinion
    tooth) changes only the pinion bending, shear and axial terms (model.md section 2).

    Args:
        rig_or_geom: Rig or its Geometry.
        s: Contact position(s) on the transverse line of action [m], within [s_A, s_E].
        crack_depth: Pinion crack depth ratio rho in [0, 1].
    """
    geom = as_geometry(rig_or_geom)
    check_depth(crack_depth)
    s_arr = np.asarray(s, dtype=float)
    e, g_mod = geom.E, geom.G
    fp, fg = pinion_flank(geom), gear_flank(geom)
    h_q = None if crack_depth == 0.0 else (1.0 - crack_depth) * fp.h_f
    a_p = geom.pinion_load_angle(s_arr)
    a_g = geom.gear_load_angle(s_arr)
    pb, ps, pa = bending_shear_axial_compliances(a_p, fp, e, g_mod, h_q,
                                                 geom.rig.model.limit_line)
    gb, gs, ga = bending_shear_axial_compliances(a_g, fg, e, g_mod)
    out = {
        "hertz": np.full(s_arr.shape, hertz_compliance(e, geom.nu)),
        "pinion_bending": pb, "pinion_shear": ps, "pinion_axial": pa,
        "pinion_fillet": fillet_compliance(a_p, fp, e),
        "gear_bending": gb, "gear_shear": gs, "gear_axial": ga,
        "gear_fillet": fillet_compliance(a_g, fg, e),
    }
    out["total"] = sum(out.values())
    return out


def slice_stiffness(rig_or_geom: RigLike, s: np.ndarray | float,
                    crack_depth: float = 0.0) -> np.ndarray:
    """Slice-pair stiffness per unit width k'(s) [N/m per m] (model.md section 2).

    1/k' = 1/k_h + sum_{p,g}(1/k_b + 1/k_s + 1/k_a + 1/k_f), computed directly (no table).

    Args:
        rig_or_geom: Rig or its Geometry.
        s: Contact position(s) [m], vectorised.
        crack_depth: Pinion crack depth ratio rho in [0, 1].
    """
    return 1.0 / slice_compliances(rig_or_geom, s, crack_depth)["total"]

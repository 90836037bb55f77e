"""Helical mesh stiffness K_m(theta) with a pinion root crack (model.md section 3).

Method (potential-energy method; slicing after Wan et al. 2015):

1. Each transverse slice of a tooth pair is a spur pair of stiffness per unit width k'(s)
   at contact position s on the transverse line of action, with or without the root crack
   (:mod:`gear_sim.tooth_stiffness`, model.md section 2).
2. The helical tooth is the stack of slices z in [0, b], slice z seeing contact position
   s_k(theta, z) = s_A + rb1 wrap(theta - (k-1) w - theta_off) - z tan(beta_b)
   (:func:`gear_rig.geometry.line_of_action_position`). Integrating over the face width
   exactly (the limit of infinitely many slices):
   K_k(theta) = [C(s_hi) - C(s_lo)] / tan(beta_b),  C(s) = int_{s_A}^{s} k'(u) du,
   with s_hi, s_lo the contact positions of the two face ends clipped to [s_A, s_E]
   (:func:`mesh_stiffness`, :class:`MeshStiffnessModel`).
3. K_m(theta) = sum_k K_k(theta) over the teeth that can be in contact at theta.

Numerics: k'(s) is tabulated once per (rig, crack depth) on a uniform grid of ``n_grid``
points (default 301) and cached in-process; the face integration is exact for the
piecewise-linear interpolant of k'.

Verification against the [ref] figures of model.md sections 2-3 (Table 1 rig, see
test/test_stiffness.py): every figure is reproduced within its printed precision and well
within 1 %: k'(s) at A, 20.18, 23.99, 27.80 mm and E (healthy and rho = 0.8), the compliance
table at s_mid, Sainsot (L*, M*, P*, Q*), mean k' 3.760e9, healthy K_m mean 1.2556e8,
min 1.0766e8 at 0.81 deg, max 1.4691e8 at 4.90 deg, values at 0..8 deg, single-tooth peak
8.30e7, the largest drops 1.26/4.13/8.47/14.34/21.93 % at 128.206 deg and the mean drop of
0.36 %. The only figure that is not matched to all its digits is the cracked tooth's own
largest drop at rho = 0.8: the supremum is 39.31 %, the k'(s_E) drop reached when only a
sliver of the face near the tip is loaded; the [ref] "up to 39.2 %" (0.3 % lower) is
consistent with sampling just short of that end point, and the k' table's own 39.3 %
confirms the supremum.

The slice-level names (:class:`CrackSpec`, :func:`slice_stiffness`, the compliances, ...)
are re-exported here, so ``from gear_sim.stiffness import CrackSpec`` keeps working.

Pure numpy; no rclpy import.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
import threading

import numpy as np

from gear_rig.geometry import line_of_action_position
from gear_sim.tooth_stiffness import (
    GAUSS_NODES,
    SAINSOT_TABLE,
    CrackSpec,
    Flank,
    RigLike,
    as_geometry,
    bending_shear_axial_compliances,
    check_depth,
    crack_length,
    crack_tip_half_thickness,
    fillet_compliance,
    gear_flank,
    hertz_compliance,
    involute_dy,
    involute_h,
    involute_y,
    pinion_flank,
    sainsot_coefficients,
    slice_compliances,
    slice_stiffness,
)

__all__ = [
    "GAUSS_NODES",
    "SAINSOT_TABLE",
    "CrackSpec",
    "Flank",
    "MeshStiffnessModel",
    "StiffnessTable",
    "bending_shear_axial_compliances",
    "crack_length",
    "crack_tip_half_thickness",
    "fillet_compliance",
    "hertz_compliance",
    "involute_dy",
    "involute_h",
    "involute_y",
    "mesh_stiffness",
    "pinion_flank",
    "gear_flank",
    "sainsot_coefficients",
    "slice_compliances",
    "slice_stiffness",
    "stiffness_table",
    "tooth_mesh_stiffness",
]

# --------------------------------------------------------------------------------------
# Tabulated k'(s) and exact face integration (model.md section 3)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StiffnessTable:
    """k'(s) on a uniform grid over [s_A, s_E] and its running integral C(s).

    Attributes:
        s: Grid [m], ``n`` points from s_A to s_E.
        kprime: k'(s) on the grid [N/m^2].
        cumulative: C(s) = int_{s_A}^{s} k' ds (trapezoid; exact for the linear interpolant)
            [N/m].
        depth: Pinion crack depth ratio the table was built for.
    """

    s: np.ndarray
    kprime: np.ndarray
    cumulative: np.ndarray
    depth: float

    @property
    def step(self) -> float:
        """Grid spacing [m]."""
        return float(self.s[1] - self.s[0])

    @property
    def mean(self) -> float:
        """Mean of k' over the path of contact, C(s_E)/(s_E - s_A) [N/m^2]."""
        return float(self.cumulative[-1] / (self.s[-1] - self.s[0]))

    def kprime_at(self, s: np.ndarray) -> np.ndarray:
        """k'(s) by linear interpolation; 0 outside [s_A, s_E] (no contact)."""
        return np.interp(s, self.s, self.kprime, left=0.0, right=0.0)

    def integral(self, s: np.ndarray) -> np.ndarray:
        """C(clip(s, s_A, s_E)), exact for the piecewise-linear interpolant of k' [N/m]."""
        n = self.s.size
        x = (np.asarray(s, dtype=float) - self.s[0]) * (1.0 / self.step)
        np.clip(x, 0.0, n - 1.0, out=x)
        i = x.astype(np.intp)
        np.minimum(i, n - 2, out=i)
        d = x - i
        # C_i + ds d (k_i + d (k_{i+1} - k_i)/2), with d the fraction of cell i.
        return self.cumulative[i] + d * (self._c1[i] + d * self._c2[i])

    @cached_property
    def _c1(self) -> np.ndarray:
        return self.step * self.kprime[:-1]

    @cached_property
    def _c2(self) -> np.ndarray:
        return 0.5 * self.step * np.diff(self.kprime)


_TABLE_CACHE: OrderedDict[tuple[str, float, int], StiffnessTable] = OrderedDict()
_TABLE_CACHE_SIZE = 256
_TABLE_LOCK = threading.Lock()


def stiffness_table(rig_or_geom: RigLike, depth: float = 0.0, n_grid: int = 301
                    ) -> StiffnessTable:
    """Cached :class:`StiffnessTable` for (rig fingerprint, crack depth, grid size).

    Args:
        rig_or_geom: Rig or its Geometry.
        depth: Pinion crack depth ratio rho in [0, 1].
        n_grid: Number of s grid points (model.md: 301 to 401).
    """
    geom = as_geometry(rig_or_geom)
    check_depth(depth)
    if n_grid < 3:
        raise ValueError(f"n_grid = {n_grid} must be >= 3")
    key = (geom.rig.fingerprint(), float(depth), int(n_grid))
    with _TABLE_LOCK:
        table = _TABLE_CACHE.get(key)
        if table is not None:
            _TABLE_CACHE.move_to_end(key)
            return table
    s = np.linspace(geom.s_A, geom.s_E, n_grid)
    k = slice_stiffness(geom, s, float(depth))
    c = np.concatenate([[0.0], np.cumsum(0.5 * (k[1:] + k[:-1]) * np.diff(s))])
    for arr in (s, k, c):
        arr.setflags(write=False)
    table = StiffnessTable(s=s, kprime=k, cumulative=c, depth=float(depth))
    with _TABLE_LOCK:
        _TABLE_CACHE[key] = table
        if len(_TABLE_CACHE) > _TABLE_CACHE_SIZE:
            _TABLE_CACHE.popitem(last=False)
    return table


class MeshStiffnessModel:
    """Precomputed helical mesh stiffness K_m(theta) of one rig with an optional crack.

    Build once, call per revolution: ``K = MeshStiffnessModel(rig, crack)(theta)``. The
    k'(s) tables come from the in-process cache of :func:`stiffness_table`.

    Args:
        rig_or_geom: Rig or its Geometry.
        crack: Optional :class:`CrackSpec` (pinion tooth and depth ratio(s)).
        n_grid: s grid size of the k'(s) tables.
    """

    def __init__(self, rig_or_geom: RigLike, crack: CrackSpec | None = None,
                 n_grid: int = 301) -> None:
        geom = as_geometry(rig_or_geom)
        if crack is not None and not 1 <= crack.tooth <= geom.N1:
            raise ValueError(f"crack tooth {crack.tooth} must be in 1..{geom.N1}")
        self.geometry = geom
        self.crack = None if crack is None or crack.is_healthy else crack
        self.n_grid = int(n_grid)
        self.healthy = stiffness_table(geom, 0.0, n_grid)
        self._tan = geom.tan_beta_b
        self._spur = self._tan < 1e-12
        # Cracked tooth: equal-width axial segments [z_a, z_b] with their own tables.
        self._segments: list[tuple[float, float, StiffnessTable]] = []
        if self.crack is not None:
            depths = self.crack.depths
            width = geom.b / len(depths)
            self._segments = [(i * width, (i + 1) * width, stiffness_table(geom, d, n_grid))
                              for i, d in enumerate(depths)]
        # Teeth that can be in contact at once (window eps_gamma w from the geometry).
        window = (geom.g_alpha + geom.b * self._tan) / geom.rb1
        self._n_window = min(int(window // geom.w) + 1, geom.N1)

    def _face(self, table: StiffnessTable, s0: np.ndarray, z_a: float, z_b: float) -> np.ndarray:
        """Stiffness of the face strip [z_a, z_b] whose leading-section position is s0."""
        if self._spur:
            return (z_b - z_a) * table.kprime_at(s0)
        hi = table.integral(s0 - z_a * self._tan)
        lo = table.integral(s0 - z_b * self._tan)
        return (hi - lo) / self._tan

    def _tooth(self, s0: np.ndarray, cracked: bool) -> np.ndarray:
        if not cracked:
            return self._face(self.healthy, s0, 0.0, self.geometry.b)
        out = np.zeros_like(s0)
        for z_a, z_b, table in self._segments:
            out += self._face(table, s0, z_a, z_b)
        return out

    def _teeth_in_window(self, theta: np.ndarray) -> np.ndarray:
        """Pinion teeth that can be in contact at the angles ``theta`` [rad], (n_window, n).

        Row m holds the 1-based tooth k = ((j0 - m) mod N1) + 1, j0 = floor((theta -
        theta_off)/w): the tooth whose leading section reached A m mesh periods before the
        latest one. A tooth that reached A more than half a turn ago has a negative wrapped
        phase in :func:`~gear_rig.geometry.line_of_action_position` (s < s_A), so it
        contributes no stiffness.
        """
        g = self.geometry
        j0 = np.floor((theta - g.theta_off) / g.w).astype(np.intp) % g.N1
        teeth = j0[None, :] - np.arange(self._n_window)[:, None]
        teeth[teeth < 0] += g.N1  # (j0 - m) mod N1 with j0 in 0..N1-1 and m < N1
        teeth += 1
        return teeth

    def __call__(self, theta: np.ndarray | float) -> np.ndarray:
        """K_m(theta) = sum_k K_k(theta) [N/m] at pinion angle(s) theta [rad] (section 3)."""
        th = np.asarray(theta, dtype=float)
        flat = th.ravel()
        total = np.zeros_like(flat)
        for tooth in self._teeth_in_window(flat):  # one row of angle-sized arrays at a time
            s0 = line_of_action_position(self.geometry, flat, tooth)
            k_t = self._tooth(s0, False)
            if self.crack is not None:
                hit = tooth == self.crack.tooth
                if np.any(hit):
                    k_t[hit] = self._tooth(s0[hit], True)
            total += k_t
        return total.reshape(th.shape) if th.ndim else float(total[0])

    def tooth(self, theta: np.ndarray | float, k: int) -> np.ndarray:
        """Stiffness K_k(theta) of pinion tooth k's contact line alone [N/m] (section 3)."""
        g = self.geometry
        if not 1 <= k <= g.N1:
            raise ValueError(f"tooth {k} must be in 1..{g.N1}")
        th = np.asarray(theta, dtype=float)
        s0 = np.atleast_1d(line_of_action_position(g, th, k))
        cracked = self.crack is not None and self.crack.tooth == k
        out = self._tooth(s0, cracked)
        return out.reshape(th.shape) if th.ndim else out[0]

    def slices(self, theta: np.ndarray | float, n_slices: int = 200) -> np.ndarray:
        """K_m(theta) by N_s discrete slices of width b/N_s at z_j = (j - 1/2) b/N_s [N/m].

        K_m = sum_k sum_j L k'_k(s_k(theta, z_j)) 1[contact] (model.md section 3). Converges
        to :meth:`__call__` as n_slices grows (0.2 % at 200).
        """
        if n_slices < 1:
            raise ValueError(f"n_slices = {n_slices} must be >= 1")
        g = self.geometry
        th = np.asarray(theta, dtype=float)
        width = g.b / n_slices
        z = (np.arange(n_slices) + 0.5) * width
        flat = th.ravel()
        total = np.zeros_like(flat)
        if self.crack is not None:
            seg_width = g.b / len(self._segments)
            seg_of_z = np.minimum((z / seg_width).astype(np.intp), len(self._segments) - 1)
        for tooth in self._teeth_in_window(flat):
            s = line_of_action_position(g, flat[:, None], tooth[:, None], z[None, :])
            k_t = width * np.sum(self.healthy.kprime_at(s), axis=1)
            if self.crack is not None:
                hit = np.flatnonzero(tooth == self.crack.tooth)
                if hit.size:
                    kc = np.zeros((hit.size, n_slices))
                    for i_seg, (_, _, table) in enumerate(self._segments):
                        cols = seg_of_z == i_seg
                        kc[:, cols] = table.kprime_at(s[hit][:, cols])
                    k_t[hit] = width * np.sum(kc, axis=1)
            total += k_t
        return total.reshape(th.shape) if th.ndim else total[0]


def mesh_stiffness(
    rig: RigLike,
    theta: np.ndarray | float,
    crack: CrackSpec | None = None,
    method: str = "exact",
    n_slices: int = 200,
    n_grid: int = 301,
) -> np.ndarray:
    """Helical mesh stiffness K_m(theta) [N/m] at pinion angle(s) theta [rad] (section 3).

    Args:
        rig: Rig (or its Geometry).
        theta: Pinion angle(s) [rad]; theta = 0 puts the leading section of tooth 1 at A.
        crack: Optional pinion root crack.
        method: ``"exact"`` (face integration in closed form, recommended) or
            ``"slices"`` (``n_slices`` discrete slices).
        n_slices: Number of slices for ``method="slices"``.
        n_grid: Size of the s grid on which k'(s) is tabulated.

    Returns:
        K_m shaped like ``theta`` (a float for a scalar theta).
    """
    model = MeshStiffnessModel(rig, crack, n_grid)
    if method == "exact":
        return model(theta)
    if method == "slices":
        return model.slices(theta, n_slices)
    raise ValueError(f"method = {method!r} must be 'exact' or 'slices'")


def tooth_mesh_stiffness(
    rig: RigLike,
    theta: np.ndarray | float,
    tooth: int = 1,
    crack: CrackSpec | None = None,
    n_grid: int = 301,
) -> np.ndarray:
    """Stiffness of one pinion tooth's contact line K_k(theta) [N/m] (section 3).

    K_k(theta) = [C_k(s_hi) - C_k(s_lo)]/tan(beta_b); zero outside the tooth's contact zone.
    The healthy single-tooth peak is 8.30e7 N/m for Table 1.
    """
    return MeshStiffnessModel(rig, crack, n_grid).tooth(theta, tooth)

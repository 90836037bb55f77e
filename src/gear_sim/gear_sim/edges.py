"""Noise-free encoder edge times of a periodic response (model.md section 5, eq 19).

Line k of an encoder with L lines sits at shaft angle k * Delta_theta + eps_k,
Delta_theta = 2 pi / L (eq 19), eps_k an optional fixed graduation error (per line,
seeded). The replayed shaft angle is phi(t) = Omega t + dev(t), with the periodic
deviation dev(t) of a noise-free steady state (:meth:`gear_sim.response.Response.
encoder_angles`; mesh mode phi_p = theta_p + y_p/R_p, phi_g = theta_g + (y_g + e)/R_g).
Edge times solve phi(t_k) = k Delta_theta + eps_k; dev is interpolated by a periodic cubic
Hermite interpolant from (dev, dev') on the model grid and the equation is solved by three
vectorised Newton iterations (:func:`solve_edge_times`).

The steady state repeats every pinion revolution T, so the pinion's L edges of one
revolution are tiled with the offset T. The gear advances N1/N2 of a revolution per
pinion revolution (2684.75 of 3600 lines on the Table 1 rig), so its edges do not align
with pinion revolutions: pinion revolution r holds gear edges
k in [ceil(r L N1/N2), ceil((r+1) L N1/N2)), whose local targets
k Delta_theta - r 2 pi N1/N2 repeat only after P = N2/gcd(N1, N2) pinion revolutions
(59 here, = 44 gear revolutions). :class:`EdgeTables` solves the edges of each of the P
revolutions once, when a stream first reaches it (158 400 gear edges for all P), and
replays them, exactly.

The counter, its noise and the batch stream are in :mod:`gear_sim.encoder`.

SI units: s, rad.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
import math

import numpy as np

from gear_sim.response import EncoderAngles

__all__ = ["EdgeTables", "solve_edge_times"]

TWO_PI = 2.0 * math.pi
SOLVE_CHUNK = 8
"""Revolutions whose gear edges one Newton pass solves (about 21 000 edges, whose
temporaries stay in cache): 9-10 ms for 42 revolutions against 13 ms one by one and 14 ms
all at once on this machine."""


def solve_edge_times(
    t: np.ndarray, dev: np.ndarray, rate: np.ndarray, omega: float, period: float,
    targets: np.ndarray, iterations: int = 3,
) -> np.ndarray:
    """Times tau with omega tau + dev(tau) = target, dev periodic (model.md section 5).

    dev is the periodic cubic Hermite interpolant of the samples (dev_i, rate_i) on the
    uniform grid t_i = i period/n; Newton iterations start from (target - mean dev)/omega.

    Args:
        t: Uniform sample times i * period / n [s] (only the spacing is used).
        dev: Angle deviation samples [rad].
        rate: Their time derivatives [rad/s].
        omega: Nominal angular speed [rad/s], > 0.
        period: Period of dev [s].
        targets: Angles to reach [rad].
        iterations: Newton iterations (3 reach rounding level).

    Returns:
        Times [s], same shape as ``targets``.
    """
    n = dev.shape[0]
    step = period / n
    if t.shape[0] != n or abs(t[1] - t[0] - step) > 1e-9 * step:
        raise ValueError("samples must lie on the uniform grid i * period / n")
    tau = (np.asarray(targets, dtype=float) - float(np.mean(dev))) / omega
    d_diff = None
    for _ in range(iterations):
        u = tau / step
        i = np.floor(u)
        s = u - i
        i0 = i.astype(np.int64) % n
        i1 = (i0 + 1) % n
        d0, d1 = dev[i0], dev[i1]
        r0, r1 = rate[i0] * step, rate[i1] * step
        s2 = s * s
        s3 = s2 * s
        d_diff = d0 - d1
        val = d0 + (2 * s3 - 3 * s2) * d_diff + (s3 - 2 * s2 + s) * r0 + (s3 - s2) * r1
        der = ((6 * s2 - 6 * s) * d_diff + (3 * s2 - 4 * s + 1) * r0 + (3 * s2 - 2 * s) * r1)
        tau = tau - (omega * tau + val - targets) / (omega + der / step)
    return tau


@dataclass(frozen=True)
class EdgeTables:
    """Noise-free edge times of one steady state, exact over any number of revolutions.

    The pinion's L edges are solved at once; the gear edges of each revolution r' of the
    P-revolution super-period are solved when first asked for (:meth:`gear_local`) and
    kept: a finite stream of R < P revolutions (a curve build: 11-42 of the 59) solves only
    the R it replays. Newton's iterations act on each edge alone, so an edge's time is the
    same whether it is solved alone, with its revolution or with the whole super-period.

    Attributes:
        period: Pinion revolution period T [s].
        lines: Encoder lines L (both encoders).
        n1: Pinion teeth N1.
        n2: Gear teeth N2.
        pinion: Local times of pinion edges j = 0..L-1 within a revolution [s].
        gear_offsets: Start of revolution r' (0..P) in :attr:`gear`.
        angles: The steady state's encoder angles the gear edges are solved from.
        graduation_g: Fixed gear line errors [rad], shape (L,), or None.
    """

    period: float
    lines: int
    n1: int
    n2: int
    pinion: np.ndarray
    gear_offsets: np.ndarray
    angles: EncoderAngles
    graduation_g: np.ndarray | None = None
    _gear_revs: dict[int, np.ndarray] = field(default_factory=dict, repr=False,
                                               compare=False)

    @property
    def super_period(self) -> int:
        """P = N2/gcd(N1, N2): revolutions after which the gear edge pattern repeats."""
        return self.n2 // math.gcd(self.n1, self.n2)

    @property
    def gear(self) -> np.ndarray:
        """Local times of the gear edges of the whole super-period, by revolution [s]."""
        return np.concatenate([self.gear_local(r) for r in range(self.super_period)])

    def gear_first_edge(self, rev: int) -> int:
        """First gear edge of pinion revolution ``rev``: ceil(rev L N1 / N2)."""
        return -((-rev * self.lines * self.n1) // self.n2)

    def gear_local(self, rev: int) -> np.ndarray:
        """Local times of the gear edges of pinion revolution ``rev`` [s] (solved once)."""
        rp = rev % self.super_period
        done = self._gear_revs.get(rp)
        if done is None:
            done = self._solve_gear(rp)
            self._gear_revs[rp] = done
        return done

    def _gear_targets(self, rp: int) -> np.ndarray:
        """Angles [rad] of the gear edges k of super-period revolution ``rp``.

        target = k dtheta - rp 2 pi a/c (+ the line's graduation error).
        """
        g = math.gcd(self.n1, self.n2)
        a, c = self.n1 // g, self.n2 // g
        lines = self.lines
        k = np.arange(self.gear_offsets[rp], self.gear_offsets[rp + 1])
        # target = k dtheta - r' 2 pi a/c = (k c - r' L a) 2 pi / (L c)
        targets = (k * c - rp * lines * a) * (TWO_PI / (lines * c))
        if self.graduation_g is not None:
            targets = targets + self.graduation_g[k % lines]
        return targets

    def _solve_gear(self, rp: int) -> np.ndarray:
        """Gear edge times of super-period revolution ``rp`` [s]."""
        ang = self.angles
        return solve_edge_times(ang.t, ang.dev_g, ang.rate_dev_g, ang.omega_g, ang.period,
                                self._gear_targets(rp))

    def solve_gear_revolutions(self, revs: Iterable[int]) -> None:
        """Solve the gear edges of the pinion revolutions ``revs`` not solved yet, in chunks.

        One Newton pass per :data:`SOLVE_CHUNK` revolutions instead of one per revolution
        (a curve build asks for 11-42 revolutions per depth); the times are those
        :meth:`gear_local` gives, since each edge's iterations are its own.
        """
        todo = sorted({int(r) % self.super_period for r in revs} - set(self._gear_revs))
        ang = self.angles
        for i in range(0, len(todo), SOLVE_CHUNK):
            chunk = todo[i:i + SOLVE_CHUNK]
            parts = [self._gear_targets(rp) for rp in chunk]
            times = solve_edge_times(ang.t, ang.dev_g, ang.rate_dev_g, ang.omega_g,
                                     ang.period, np.concatenate(parts))
            ends = np.cumsum([p.shape[0] for p in parts])
            for rp, t in zip(chunk, np.split(times, ends[:-1]), strict=True):
                self._gear_revs[rp] = t

    @classmethod
    def build(
        cls, angles: EncoderAngles, lines: int, n1: int, n2: int,
        graduation_p: np.ndarray | None = None, graduation_g: np.ndarray | None = None,
    ) -> EdgeTables:
        """Solve the pinion's edge times of a periodic response (the gear's on demand).

        Args:
            angles: One revolution of encoder angles (steady state).
            lines: Encoder lines L.
            n1: Pinion teeth.
            n2: Gear teeth.
            graduation_p: Fixed pinion line errors eps_k [rad], shape (L,), or None.
            graduation_g: Fixed gear line errors [rad], shape (L,), or None.
        """
        dtheta = TWO_PI / lines
        g = math.gcd(n1, n2)
        a, c = n1 // g, n2 // g
        targets_p = np.arange(lines) * dtheta
        if graduation_p is not None:
            targets_p = targets_p + graduation_p
        tau_p = solve_edge_times(angles.t, angles.dev_p, angles.rate_dev_p, angles.omega_p,
                                 angles.period, targets_p)
        # Super-period of c pinion revolutions holds lines * a gear edges.
        revs = np.arange(c + 1)
        firsts = -((-revs * lines * a) // c)
        return cls(period=angles.period, lines=lines, n1=n1, n2=n2, pinion=tau_p,
                   gear_offsets=firsts.astype(np.int64), angles=angles,
                   graduation_g=graduation_g)

    def edge_times(self, revolutions: int) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free edge times [s] of both encoders over ``revolutions`` revolutions.

        Pinion edges 0..L R - 1 and the gear edges of pinion revolutions 0..R-1 (edge 0
        first), in model time from the start of revolution 0.
        """
        t_p = (np.arange(revolutions)[:, None] * self.period + self.pinion[None, :]).ravel()
        t_g = np.concatenate([r * self.period + self.gear_local(r) for r in range(revolutions)])
        return t_p, t_g

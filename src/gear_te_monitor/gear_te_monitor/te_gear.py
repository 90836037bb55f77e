"""Gear speed aligned to the pinion interval midpoints (step 2 of the TE speed, eq. 20).

The two encoders run on their own pulse clocks (3600 pinion pulses but 2684.7 gear pulses
per pinion revolution), so the gear term of eq. 20 is aligned to the pinion intervals in
time (model.md s. 5): each gear interval j is stamped at its time midpoint tau_j, where its
mean speed omega_g,j = Delta theta_g / Delta t_2,j is a knot, and omega_g is interpolated
linearly between the two knots around each pinion midpoint t1_i:

    omega_g(t1_i) = omega_j + (omega_(j+1) - omega_j) / (tau_(j+1) - tau_j) * (t1_i - tau_j).

Every bracket [tau_j, tau_(j+1)) carries a status: OK, GAP when gear pulses were lost
between its knots (edge timing was re-anchored in between), BAD when a knot comes from a
bad interval. A sample outside the knots gets NO_GEAR (never extrapolated). For a linear
gear speed the interpolation is exact; otherwise its error is h_g^2/8 max|d^3 theta_g/dt^3|
(plus h_g^2/24 for the interval mean), h_g the longest gear interval.

:class:`GearKnots` holds the knots of one computation; :class:`GearBuffer` collects them
chunk by chunk from the gear :class:`~gear_te_monitor.te_edges.EdgeTrack` and trims those no
pinion sample can need any more. SI units (s, rad/s).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray

from gear_te_monitor.te_common import BAD, GAP, NO_GEAR, OK, concat
from gear_te_monitor.te_edges import EdgeEvent


@dataclass
class GearKnots:
    """Gear speed knots in the pinion time base, with per-bracket slope and status.

    Attributes:
        tau: (n,) gear interval midpoints [s], increasing.
        omega: (n,) gear speeds Delta theta_g / Delta t_2 [rad/s].
        slope: (n-1,) (omega[j+1] - omega[j]) / (tau[j+1] - tau[j]) [rad/s^2].
        code: (n-1,) OK, GAP (lost pulses inside) or BAD per bracket.
    """

    tau: NDArray[np.float64]
    omega: NDArray[np.float64]
    slope: NDArray[np.float64]
    code: NDArray[np.int8]

    @classmethod
    def build(
        cls,
        tau: NDArray[np.float64],
        omega: NDArray[np.float64],
        ok: NDArray[np.bool_],
        run: NDArray[np.int64],
    ) -> GearKnots:
        """Knots with their bracket slopes and codes.

        Args:
            tau: (n,) knot times [s], increasing.
            omega: (n,) knot speeds [rad/s].
            ok: (n,) False where the knot's interval was bad.
            run: (n,) continuity id of the knot's chunk (changes across lost pulses).

        Returns:
            The knots.
        """
        with np.errstate(divide="ignore", invalid="ignore"):  # only across gaps (coded)
            slope = np.diff(omega) / np.diff(tau)
        code = np.where(run[1:] != run[:-1], GAP, np.where(ok[1:] & ok[:-1], OK, BAD))
        return cls(tau, omega, slope, code.astype(np.int8))

    @classmethod
    def empty(cls) -> GearKnots:
        """No knots: every sample has NO_GEAR."""
        empty = np.empty(0)
        return cls(empty, empty, empty, np.empty(0, np.int8))

    def speed_at(
        self, tm: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int8]] | None:
        """Gear speed interpolated linearly to the times tm, with a status per time.

        Args:
            tm: Increasing times (pinion interval midpoints t1_i) in the knots' base [s].

        Returns:
            (omega_g, code): the speed [rad/s] (meaningless where the code is not OK) and a
            new, writeable int8 array of the bracket codes (NO_GEAR outside the knots); or
            None when there are fewer than two knots (every time NO_GEAR).
        """
        n = self.tau.size
        if n < 2:
            return None
        # Search a window of knots only (cache-friendly); tm is increasing.
        lo = max(int(np.searchsorted(self.tau, tm[0], side="right")) - 1, 0)
        hi = min(int(np.searchsorted(self.tau, tm[-1], side="right")) + 1, n)
        j = np.searchsorted(self.tau[lo:hi], tm, side="right") + (lo - 1)
        jc = np.clip(j, 0, n - 2)
        wg = self.omega[jc] + self.slope[jc] * (tm - self.tau[jc])
        code = self.code[jc]
        code[(j < 0) | (j > n - 2)] = NO_GEAR
        return wg, code


class GearBuffer:
    """Gear speed knots collected from the gear edge track, in gear internal time.

    Args:
        lines: Gear encoder lines per revolution (Delta theta_g = 2*pi / lines).
    """

    def __init__(self, lines: int) -> None:
        self._dtheta = 2.0 * math.pi / lines
        self._tau: list[NDArray[np.float64]] = []
        self._w: list[NDArray[np.float64]] = []
        self._ok: list[NDArray[np.bool_]] = []
        self._run: list[NDArray[np.int64]] = []

    @property
    def n_chunks(self) -> int:
        """Chunks buffered since the last trim."""
        return len(self._tau)

    def add(self, events: list[EdgeEvent]) -> None:
        """Turn the accepted gear chunks into knots (ranges without data need no action).

        Args:
            events: Events released by the gear edge track, in pulse order.
        """
        for ev in events:
            ch = ev.chunk
            if ch is not None:
                self._tau.append(ch.t_edges[:-1] + 0.5 * ch.dt)
                self._w.append(self._dtheta / ch.dt)
                self._ok.append(ch.ok)
                self._run.append(np.full(ch.dt.size, ch.run, dtype=np.int64))

    def horizon(self, offset: float | None) -> float | None:
        """Time of the last knot in the pinion time base [s]: samples before it can settle.

        Args:
            offset: Gear internal time minus pinion internal time [s], or None if unknown.

        Returns:
            The time, or None without knots or offset.
        """
        if offset is None or not self._tau:
            return None
        return float(self._tau[-1][-1]) + offset

    def knots(self, offset: float | None) -> GearKnots:
        """All buffered knots shifted into the pinion time base.

        Args:
            offset: Gear internal time minus pinion internal time [s], or None if unknown.

        Returns:
            The knots (none without data or offset).
        """
        if offset is None or not self._tau:
            return GearKnots.empty()
        return GearKnots.build(
            concat(self._tau, np.float64) + offset,
            concat(self._w, np.float64),
            concat(self._ok, np.bool_),
            concat(self._run, np.int64),
        )

    def trim(self, offset: float | None, t_keep: float, cap: int) -> None:
        """Drop knots no pending or future pinion sample can need (bounds memory only).

        Args:
            offset: Gear internal time minus pinion internal time [s], or None if unknown.
            t_keep: Earliest pinion-base time a sample may still need [s] (used with an
                offset).
            cap: Knots kept without an offset (the newest ones).
        """
        if not self._tau:
            return
        tau = concat(self._tau, np.float64)
        if offset is None:
            start = max(0, tau.size - cap)
        else:
            start = int(np.searchsorted(tau + offset, t_keep, side="right")) - 1
            start = max(0, start)
        if start == 0 and len(self._tau) == 1:
            return
        self._tau = [tau[start:]]
        self._w = [concat(self._w, np.float64)[start:]]
        self._ok = [concat(self._ok, np.bool_)[start:]]
        self._run = [concat(self._run, np.int64)[start:]]


__all__ = ["GearBuffer", "GearKnots"]

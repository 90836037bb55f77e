"""Do an encoder's batch stamps agree with its summed intervals? (time-base check, ROS-free).

Within a contiguous run the edge times of an encoder come from its intervals alone (eq. 19,
:mod:`gear_te_monitor.te_edges`); the batch stamps (rig time of each batch's first edge)
are only consulted after lost pulses. If a stretch of intervals is wrong but plausible
(every gear interval 3 % long for 3 s), the summed time runs away from the rig clock and
stays away when the data are clean again: the two encoders' time bases are misaligned for
good (issue 11 item 1: a 0.82 crack then reads 0.20 for minutes). This module watches the
offset between the two clocks of one encoder,

    d_b = (stamp_b - stamp_0) - t_b                                    [s]

for each stamped batch b (t_b: the internal, interval-summed time of its first edge). On
good data d is a straight line: constant when stamps and intervals share one clock (the
counter device stamps with its own timer ticks), with a slope of the clocks' rate
difference (ppm) otherwise. :class:`StampCheck` predicts d from the last batch that agreed
and that slope, and calls a batch *disagreeing* when it misses the prediction by more than

    tolerance = STAMP_TOLERANCE_INTERVALS * dt_mean + RATE_SLACK * (t_b - t_agreed)

One interval is 1/82 of a mesh period of the Table 1 rig (3600 lines, 44 teeth): an offset
that small moves the mesh-frequency content by 4.4 degrees of phase, far below what changes
a diagnosis, and far above the counter's one-tick (12.5 ns) stamp resolution. The slack
term covers an error of the slope estimate of up to 100 ppm between two agreeing batches.

A disagreement is either one wrong stamp (the next batches agree with the old line again:
nothing to do but report it) or wrong intervals (the next batches agree with each other on
a new offset). After :data:`CONFIRM_BATCHES` batches that agree with each other but not
with the old line the offset has moved for good: :attr:`StampCheck.moved_s` says by how
much, and the caller (the pipeline) restarts the time bases and the average.
"""
from __future__ import annotations

import math

STAMP_TOLERANCE_INTERVALS = 1.0
"""Allowed misfit of a stamp, in the batch's mean interval (see the module docstring)."""
RATE_SLACK = 1e-4
"""Allowed error of the stamp-clock slope between two agreeing batches [s/s]."""
CONFIRM_BATCHES = 3
"""Consecutive batches agreeing on a new offset that confirm the time base moved."""
SLOPE_MIN_SPAN_S = 1.0
"""Agreeing data needed before the stamp-clock slope is estimated (0 before) [s]."""


class StampCheck:
    """Watches one encoder's stamp-minus-summed-time offset d (module docstring).

    Feed it every stamped batch with :meth:`observe`; read :attr:`disagreement_s` (the
    newest batch's misfit, 0 when it agreed) and :attr:`moved_s` (set once the offset moved
    for good, until :meth:`clear`).
    """

    def __init__(self) -> None:
        self.clear()
        self.disagreements = 0
        """Stamped batches that missed the prediction (counted over the track's life)."""

    def clear(self) -> None:
        """Forget the line (e.g. after the caller restarted the time bases)."""
        self._first: tuple[float, float] | None = None  # (t, d) of the first agreeing batch
        self._agreed: tuple[float, float] | None = None  # (t, d) of the newest agreeing batch
        self._candidate: list[tuple[float, float, float]] = []  # disagreeing (t, d, tol)
        self.disagreement_s = 0.0
        self.moved_s: float | None = None

    def _slope(self) -> float:
        """Stamp-clock slope dd/dt from the agreeing data (0 before SLOPE_MIN_SPAN_S)."""
        if self._first is None or self._agreed is None:
            return 0.0
        span = self._agreed[0] - self._first[0]
        return (self._agreed[1] - self._first[1]) / span if span > SLOPE_MIN_SPAN_S else 0.0

    def observe(self, stamp_rel_s: float, t_s: float, interval_s: float) -> None:
        """One stamped batch: its stamp (minus the first one) and internal time [s].

        Args:
            stamp_rel_s: stamp_b - stamp_0 [s].
            t_s: Internal (interval-summed) time of the same edge [s].
            interval_s: The batch's mean interval [s] (sets the tolerance).
        """
        d = stamp_rel_s - t_s
        if not (math.isfinite(d) and math.isfinite(interval_s)):
            self.disagreement_s = math.inf
            self.disagreements += 1
            return
        if self._agreed is None:
            self._first = self._agreed = (t_s, d)
            self.disagreement_s = 0.0
            return
        t_a, d_a = self._agreed
        slope = self._slope()
        tol = STAMP_TOLERANCE_INTERVALS * interval_s + RATE_SLACK * abs(t_s - t_a)
        misfit = d - (d_a + slope * (t_s - t_a))
        if abs(misfit) <= tol:
            self._agreed = (t_s, d)
            self._candidate.clear()
            self.disagreement_s = 0.0
            return
        self.disagreement_s = misfit
        self.disagreements += 1
        if self._candidate:
            t_c, d_c, tol_c = self._candidate[-1]
            if abs(d - (d_c + slope * (t_s - t_c))) > tol_c + RATE_SLACK * abs(t_s - t_c):
                self._candidate.clear()  # not one new offset: still moving
        self._candidate.append((t_s, d, tol))
        if len(self._candidate) >= CONFIRM_BATCHES and self.moved_s is None:
            self.moved_s = misfit


__all__ = ['CONFIRM_BATCHES', 'RATE_SLACK', 'STAMP_TOLERANCE_INTERVALS', 'StampCheck']

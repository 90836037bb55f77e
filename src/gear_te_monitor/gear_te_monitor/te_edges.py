"""Edge tracking of one encoder stream: validation, reordering, lost pulses, edge times.

Step 1 of the TE speed (paper eqs. 19-20; see :mod:`gear_te_monitor.te`): each encoder
reports the time between consecutive pulses, Delta theta = 2*pi/lines apart (eq. 19), in
batches that carry the index of their first edge and its rig-time stamp. An
:class:`EdgeTrack` turns one encoder's batches into contiguous, validated chunks of
intervals with their edge times

    t(k0 + i) = t(k0) + dt_k0 + ... + dt_(k0+i-1)      (one sequential cumulative sum)

where t(k0) is the previous batch's last edge (contiguous batch), or the batch stamp (first
batch, and after lost pulses). It also

* holds early batches (ahead of a missing one) in a reorder window, ignores duplicates and
  the repeated head of overlapping batches, drops batches older than a declared gap;
* declares gaps in first_pulse_index (lost pulses) and ranges of bad (non-finite, zero or
  negative) intervals, as :class:`EdgeEvent` ranges without samples;
* bridges a gap with the next batch's stamp, converted to the interval clock with the
  stamp-vs-interval rate estimated from all stamps seen so far (this keeps both encoders on
  one time base even if the stamps and the interval counter disagree by some ppm);
* checks every stamp of a contiguous run against the summed intervals
  (:class:`gear_te_monitor.te_stamps.StampCheck`, :attr:`EdgeTrack.stamps`), so wrong but
  plausible intervals that move the time base for good are seen (issue 11 item 1).

The edge-time cumsum itself is :func:`gear_msgs_py.batch.edge_times` (its single home).
Internal time is seconds since the stamp of the encoder's first accepted batch. SI units.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gear_msgs_py.batch import edge_times
from gear_te_monitor.te_common import BAD, GAP
from gear_te_monitor.te_stamps import StampCheck

# Bounds on the stamp-vs-interval clock-rate estimate used to bridge lost pulses.
_RATE_LIMIT = 1e-3
_RATE_MIN_SPAN_S = 1.0  # 1 ns stamp resolution -> rate error <= 1e-9


@dataclass
class EncoderCounters:
    """Input-quality counters of one encoder stream.

    Attributes:
        batches: Batches accepted (wholly or after trimming an overlap).
        pulses: Intervals accepted.
        gaps: Gaps in first_pulse_index (lost pulses) declared.
        pulses_lost: Intervals never received (sum of the gap lengths).
        duplicate_batches: Batches whose indices had all been received already; ignored.
        overlapping_batches: Batches that partly repeated received indices; the repeated head
            was ignored and the rest used.
        reordered_batches: Batches that arrived early (ahead of a missing one) and were put
            back in order inside the reorder window; the output is unaffected.
        out_of_order_batches: Batches that arrived after their gap had been declared, i.e.
            older than the consumed data; dropped.
        bad_intervals: Non-finite, zero or negative intervals received.
        ppr_mismatch: Batches whose pulses_per_rev differs from the configured lines; dropped
            (an input fault).
        malformed_batches: Batches with a negative index or a non-finite stamp; dropped.
        stamp_faults: Gaps bridged without a usable stamp (stamp not after the last edge);
            the gap was timed with the last interval instead.
    """

    batches: int = 0
    pulses: int = 0
    gaps: int = 0
    pulses_lost: int = 0
    duplicate_batches: int = 0
    overlapping_batches: int = 0
    reordered_batches: int = 0
    out_of_order_batches: int = 0
    bad_intervals: int = 0
    ppr_mismatch: int = 0
    malformed_batches: int = 0
    stamp_faults: int = 0

    @property
    def pulse_loss_fraction(self) -> float:
        """Lost intervals over received plus lost intervals (0 when nothing arrived)."""
        total = self.pulses + self.pulses_lost
        return self.pulses_lost / total if total else 0.0


class IntervalBatch(Protocol):
    """What is read from a batch: the fields of ``gear_msgs_py.batch.EncoderBatch``.

    Any object with these attributes works (``pulses_per_rev`` and ``encoder_id`` are read
    with getattr when present).
    """

    @property
    def first_pulse_index(self) -> int:
        """Index of the batch's first edge, counted from the source's start."""
        ...

    @property
    def stamp_s(self) -> float:
        """Rig time of edge first_pulse_index [s]."""
        ...

    @property
    def intervals(self) -> ArrayLike:
        """intervals[i] = t(edge first + i + 1) - t(edge first + i) [s]."""
        ...


@dataclass
class EdgeChunk:
    """Accepted, validated intervals k0..k0+n-1 of one encoder with their edge times.

    Attributes:
        k0: Pulse index of the first interval (and of its start edge).
        t_edges: (n + 1,) internal times of edges k0..k0+n [s].
        dt: (n,) intervals [s]; bad ones replaced (for timing only) by linear interpolation
            of their good neighbours.
        ok: (n,) False where the received interval was bad.
        run: Continuity id: changes wherever edge timing was re-anchored on a stamp.
        n_bad: Number of False in ok.
    """

    k0: int
    t_edges: NDArray[np.float64]
    dt: NDArray[np.float64]
    ok: NDArray[np.bool_]
    run: int
    n_bad: int = 0


@dataclass
class EdgeEvent:
    """Result of releasing one batch: an accepted chunk and/or a range without samples.

    Attributes:
        chunk: The accepted intervals, or None (duplicate head only, or all bad).
        broken: (lo, hi, code): intervals lo..hi-1 have no data; code GAP (lost pulses) or
            BAD (every interval of a batch bad).
    """

    chunk: EdgeChunk | None = None
    broken: tuple[int, int, int] | None = None


class EdgeTrack:
    """Bookkeeping of one encoder: acceptance, reorder window, gaps and edge times (step 1).

    Within a contiguous run edge times are one sequential cumulative sum of the intervals, so
    they do not depend on how the stream was cut into batches. Lost pulses are bridged with
    the next batch's stamp on the interval clock (see the module docstring).

    Args:
        lines: Encoder lines per revolution (pulses_per_rev of an acceptable batch).
        counters: Counters to update (owned by the caller, e.g. a TeCounters field).
        reorder_window: Early batches held before the gap in front of them is declared.
    """

    def __init__(self, lines: int, counters: EncoderCounters, reorder_window: int) -> None:
        self._lines = lines
        self._c = counters
        self._window = reorder_window
        self._next_k: int | None = None  # index of the next expected interval
        self._first_k = 0
        self._t_last = 0.0  # internal time of edge next_k
        self._stamp0: float | None = None
        self._anchor_s = 0.0  # latest stamp (minus stamp0) with its internal time
        self._anchor_t = 0.0
        self._last_dt = 0.0
        self._unknown = 0  # intervals since t_last whose duration is unknown
        self._run = 0
        self._lost: deque[tuple[int, int]] = deque(maxlen=256)
        self._held: dict[int, tuple[float, NDArray[np.float64]]] = {}
        self.stamps = StampCheck()
        """Stamps vs summed intervals of this encoder (:mod:`gear_te_monitor.te_stamps`)."""

    # -- state read by the composition -----------------------------------------------------

    @property
    def counters(self) -> EncoderCounters:
        """The counters this track updates (the caller's object, not a copy)."""
        return self._c

    @property
    def stamp0(self) -> float | None:
        """Stamp of the first accepted batch [s]: internal time 0; None before it."""
        return self._stamp0

    @property
    def t_last(self) -> float:
        """Internal time of the next expected edge (end of the accepted data) [s]."""
        return self._t_last

    def stamp_clock_ppm(self) -> float | None:
        """Rate of the stamps relative to the interval clock, (ds/dt - 1) * 1e6 [ppm].

        Returns:
            The estimate, or None before 1 s of stamped data.
        """
        if not self._anchor_t > _RATE_MIN_SPAN_S:
            return None
        return (self._anchor_s / self._anchor_t - 1.0) * 1e6

    # -- arrival ---------------------------------------------------------------------------

    def push(
        self,
        first_pulse_index: int,
        stamp_s: float,
        intervals: ArrayLike,
        pulses_per_rev: int | None = None,
    ) -> list[EdgeEvent]:
        """Take one batch; return the events released in pulse order (maybe none).

        Bad input never raises: it is counted (malformed, ppr mismatch, duplicate, ...).

        Args:
            first_pulse_index: Index of the batch's first edge.
            stamp_s: Rig time of that edge [s].
            intervals: Pulse intervals [s].
            pulses_per_rev: Lines declared by the source; None skips the check.

        Returns:
            Released events, oldest first.
        """
        try:
            k0, stamp = int(first_pulse_index), float(stamp_s)
            dt = np.asarray(intervals, dtype=np.float64)
            ppr = None if pulses_per_rev is None else int(pulses_per_rev)
        except (TypeError, ValueError, OverflowError):
            self._c.malformed_batches += 1
            return []
        if ppr is not None and ppr != self._lines:
            self._c.ppr_mismatch += 1
            return []
        dt = dt.reshape(-1)
        if k0 < 0 or not math.isfinite(stamp):
            self._c.malformed_batches += 1
            return []
        if dt.size == 0:
            return []
        if self._next_k is None:
            return self._drain([self._accept(k0, stamp, dt)])
        if k0 + dt.size <= self._next_k or k0 in self._held:
            if k0 < self._first_k or self._was_lost(k0, k0 + dt.size):
                self._c.out_of_order_batches += 1
            else:
                self._c.duplicate_batches += 1
            return []
        if k0 > self._next_k:
            self._held[k0] = (stamp, dt)
            return self._drain([])
        return self._drain([self._accept(k0, stamp, dt)])

    def flush(self) -> list[EdgeEvent]:
        """Release every held batch, declaring the gaps in front of them (end of data).

        Returns:
            Released events, oldest first.
        """
        events: list[EdgeEvent] = []
        while self._held:
            events.extend(self._release_oldest())
        return events

    def _drain(self, events: list[EdgeEvent]) -> list[EdgeEvent]:
        """Release held batches that became contiguous, and the oldest beyond the window."""
        while self._held:
            assert self._next_k is not None
            nearest = min(self._held)
            if nearest <= self._next_k:
                stamp, dt = self._held.pop(nearest)
                if nearest + dt.size <= self._next_k:
                    self._c.duplicate_batches += 1
                    continue
                self._c.reordered_batches += 1
                events.append(self._accept(nearest, stamp, dt))
            elif len(self._held) > self._window:
                events.extend(self._release_oldest())
            else:
                break
        return events

    def _release_oldest(self) -> list[EdgeEvent]:
        """Accept the oldest held batch, declaring the gap in front of it."""
        nearest = min(self._held)
        stamp, dt = self._held.pop(nearest)
        assert self._next_k is not None
        if nearest + dt.size <= self._next_k:
            self._c.duplicate_batches += 1
            return []
        return [self._accept(nearest, stamp, dt)]

    def _was_lost(self, lo: int, hi: int) -> bool:
        """Whether intervals lo..hi-1 overlap a recently declared gap."""
        return any(a < hi and lo < b for a, b in self._lost)

    # -- acceptance ------------------------------------------------------------------------

    def _accept(self, k0: int, stamp: float, dt: NDArray[np.float64]) -> EdgeEvent:
        """Accept a batch that starts at or before next_k (or after it: a declared gap)."""
        event = EdgeEvent()
        use_stamp = True
        if self._next_k is None:
            self._stamp0 = stamp
            self._first_k = k0
            t_start = 0.0
        elif k0 < self._next_k:
            self._c.overlapping_batches += 1
            dt = dt[self._next_k - k0 :]
            k0 = self._next_k
            use_stamp = False  # the stamp belongs to the ignored head
            t_start = self._t_last
        else:
            if k0 > self._next_k:
                lost = k0 - self._next_k
                self._c.gaps += 1
                self._c.pulses_lost += lost
                self._lost.append((self._next_k, k0))
                event.broken = (self._next_k, k0, GAP)
                self._unknown += lost
            if self._unknown:
                t_start = self._bridge(stamp)
                self._run += 1
                self._unknown = 0
            else:
                t_start = self._t_last

        ok = np.isfinite(dt) & (dt > 0.0)
        n_bad = dt.size - int(np.count_nonzero(ok))
        if n_bad:
            self._c.bad_intervals += n_bad
            if n_bad == dt.size:
                # Nothing to time this batch with: treat it like lost pulses, but count it
                # as bad intervals; the next batch is bridged with its stamp.
                self._t_last = t_start
                self._next_k = k0 + dt.size
                self._unknown += dt.size
                if use_stamp and self._last_dt > 0.0:
                    assert self._stamp0 is not None
                    self.stamps.observe(stamp - self._stamp0, t_start, self._last_dt)
                if use_stamp and self.stamps.disagreement_s == 0.0:
                    self._set_anchor(stamp, t_start)
                lo = event.broken[0] if event.broken else k0
                event.broken = (lo, k0 + dt.size, BAD)
                return event
            idx = np.flatnonzero(ok)
            bad = np.flatnonzero(~ok)
            dt = dt.copy()
            dt[bad] = np.interp(bad, idx, dt[idx])
        t_edges = edge_times(dt, t_start)  # sequential: t(k0 + i) = t_start + dt_0 + ...
        if use_stamp:
            assert self._stamp0 is not None
            self.stamps.observe(stamp - self._stamp0, t_start,
                                (float(t_edges[-1]) - t_start) / dt.size)
            if self.stamps.disagreement_s == 0.0:  # a wrong stamp must not time a gap
                self._set_anchor(stamp, t_start)
        self._t_last = float(t_edges[-1])
        self._next_k = k0 + dt.size
        self._last_dt = float(dt[-1])
        self._c.batches += 1
        self._c.pulses += dt.size
        event.chunk = EdgeChunk(k0, t_edges, dt, ok, self._run, n_bad)
        return event

    def _set_anchor(self, stamp: float, t: float) -> None:
        """Remember that rig time ``stamp`` is internal time ``t`` (for the clock rate)."""
        assert self._stamp0 is not None
        self._anchor_s = stamp - self._stamp0
        self._anchor_t = t

    def _bridge(self, stamp: float) -> float:
        """Internal time of a batch's first edge after `unknown` intervals of unknown length."""
        assert self._stamp0 is not None
        rate = 1.0
        if self._anchor_t > _RATE_MIN_SPAN_S and self._anchor_s > 0.0:
            rate = min(
                max(self._anchor_s / self._anchor_t, 1.0 - _RATE_LIMIT), 1.0 + _RATE_LIMIT
            )
        t = self._anchor_t + (stamp - self._stamp0 - self._anchor_s) / rate
        if not t > self._t_last:
            self._c.stamp_faults += 1
            t = self._t_last + self._unknown * self._last_dt
            if not t > self._t_last:
                t = math.nextafter(self._t_last, math.inf)
        return t


__all__ = ["EdgeChunk", "EdgeEvent", "EdgeTrack", "EncoderCounters", "IntervalBatch"]

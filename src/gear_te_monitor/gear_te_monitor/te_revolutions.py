"""Revolution assembly of the TE speed: complete pinion revolutions at the index pulse (step 4).

Samples of eq. 20 (:func:`gear_te_monitor.te_core.te_core`, one per pinion interval) are
grouped into complete pinion revolutions: revolution r holds pinion intervals r*lines ..
(r+1)*lines - 1, sample i at angle (i + 1/2) * 2*pi/lines from the index mark (k = 0 mod
lines). The :class:`RevolutionAssembler` buffers the pinion chunks of the pinion
:class:`~gear_te_monitor.te_edges.EdgeTrack` and settles a revolution once it is complete
and the gear knots extend past its last sample's midpoint time.

Lost and bad pulses make *missing samples*, not missing revolutions: a pinion sample is
missing when its own interval was lost (a gap in first_pulse_index) or bad (non-finite, zero
or negative), or when its gear interpolation would use two knots with lost gear pulses
between them or a bad gear knot. A revolution with at most ``max_missing_fraction`` (default
0.02) of its samples missing is emitted with them set to NaN; one with more is dropped. A
pinion hole (lost or all-bad intervals) gets placeholder samples with edge times interpolated
linearly across it, so start_time_s and mean_speed_rad_s stay defined; only the first and
last revolution a hole touches can survive. Every revolution is counted once in
:class:`~gear_te_monitor.te_results.TeCounters` (emitted, partial, or dropped for one
reason), and settled revolutions come out as a :class:`~gear_te_monitor.te_results.TeResult`.
SI units.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from gear_te_monitor.te_common import BAD, GAP, NO_GEAR, OK, concat
from gear_te_monitor.te_core import te_core
from gear_te_monitor.te_edges import EdgeChunk, EdgeEvent
from gear_te_monitor.te_gear import GearBuffer
from gear_te_monitor.te_results import TeCounters, TeResult

# Revolutions per call of the TE core: keeps its temporaries in cache (results do not depend
# on it, see te_core).
_BLOCK_REVOLUTIONS = 8


class RevolutionAssembler:
    """Pending pinion samples, grouped and settled into complete revolutions (step 4).

    Pinion events go in with :meth:`add`; :meth:`settle` runs eq. 20 on every revolution
    that can be settled and updates the revolution counters. The pending buffer always
    starts at an index pulse and only its last revolution can be incomplete.

    Args:
        lines: Pinion encoder lines per revolution.
        counters: Counters to update (revolution fates) and to snapshot into results.
        pinion_radius: Pinion base radius R_p [m].
        gear_radius: Gear base radius R_g [m].
        max_missing_fraction: Largest fraction of missing samples of an emitted revolution.
        max_pending_revolutions: Complete revolutions held waiting for gear data; beyond it
            the oldest are settled anyway (without gear data: dropped).
    """

    def __init__(
        self,
        lines: int,
        counters: TeCounters,
        pinion_radius: float,
        gear_radius: float,
        max_missing_fraction: float = 0.02,
        max_pending_revolutions: int = 64,
    ) -> None:
        self._lines = lines
        self._c = counters
        # Samples allowed missing per revolution (the tiny slack absorbs f * lines rounding).
        self._max_missing = math.floor(max_missing_fraction * lines + 1e-9)
        self._max_pending = max_pending_revolutions
        self._v_scale = pinion_radius * (2.0 * math.pi / lines)
        self._gear_radius = gear_radius
        self._dead_rev: int | None = None  # highest revolution already counted as lost
        self._p_edge: tuple[int, float] | None = None  # last accepted pinion edge (k, t)
        self._holes: list[tuple[int, int, int]] = []  # pinion ranges without samples yet
        self._pk: list[NDArray[np.int64]] = []
        self._pt: list[NDArray[np.float64]] = []
        self._pdt: list[NDArray[np.float64]] = []
        self._pcode: list[NDArray[np.int8]] = []
        self._zeros = np.zeros(0, dtype=np.int8)

    # -- input -----------------------------------------------------------------------------

    def add(self, events: list[EdgeEvent]) -> None:
        """Take the events of the pinion edge track: chunks and ranges without data.

        Args:
            events: Events released by the pinion edge track, in pulse order.
        """
        for ev in events:
            if ev.broken is not None:
                self._holes.append(ev.broken)
            if ev.chunk is not None:
                if self._holes:
                    self._fill_holes(ev.chunk.k0, float(ev.chunk.t_edges[0]))
                self._add_chunk(ev.chunk)

    def first_pending_midpoint(self) -> float | None:
        """Midpoint time of the oldest pending sample (pinion internal time) [s], or None."""
        if not self._pt:
            return None
        return float(self._pt[0][0] + 0.5 * self._pdt[0][0])

    def _add_chunk(self, ch: EdgeChunk) -> None:
        """Append a chunk's samples, skipping those of revolutions already counted."""
        lines = self._lines
        if self._dead_rev is None:
            if ch.k0 % lines:
                self._c.revolutions_partial += 1
                self._dead_rev = ch.k0 // lines
            else:
                self._dead_rev = ch.k0 // lines - 1
        n = ch.dt.size
        self._p_edge = (ch.k0 + n, float(ch.t_edges[-1]))
        skip = max(0, (self._dead_rev + 1) * lines - ch.k0)
        if skip >= n:
            return
        self._pk.append(np.arange(ch.k0 + skip, ch.k0 + n, dtype=np.int64))
        self._pt.append(ch.t_edges[skip:n])
        self._pdt.append(ch.dt[skip:])
        if ch.n_bad:
            self._pcode.append(np.where(ch.ok[skip:], OK, BAD).astype(np.int8))
        else:
            self._pcode.append(self._ok_codes(n - skip))

    def _ok_codes(self, n: int) -> NDArray[np.int8]:
        """The codes of n good samples: a view of one shared read-only zero array."""
        if self._zeros.size < n:
            self._zeros = np.zeros(max(n, 2 * self._zeros.size), dtype=np.int8)
            self._zeros.flags.writeable = False
        return self._zeros[:n]

    # -- holes: lost and bad pinion pulses ---------------------------------------------------

    def _drop_revolutions(self, r_lo: int, r_hi: int, pieces: list[tuple[int, int, int]]) -> None:
        """Count revolutions r_lo..r_hi (those not counted yet) as dropped; forget their samples.

        A revolution counts as dropped for a bad interval if a BAD piece of ``pieces``
        (lo, hi, code), sorted and contiguous, touches it, else for lost pulses.
        """
        lines = self._lines
        first_new = r_lo if self._dead_rev is None else max(r_lo, self._dead_rev + 1)
        if r_hi >= first_new:
            n_bad, cur = 0, first_new
            for lo, hi, code in pieces:
                if code != BAD:
                    continue
                a, b = max(lo // lines, cur), min((hi - 1) // lines, r_hi)
                if b >= a:
                    n_bad += b - a + 1
                    cur = b + 1
            self._c.revolutions_dropped_bad_interval += n_bad
            self._c.revolutions_dropped_gap += r_hi - first_new + 1 - n_bad
        self._dead_rev = r_hi if self._dead_rev is None else max(self._dead_rev, r_hi)
        # Pending samples of those revolutions (the incomplete tail) can never complete.
        while self._pk and self._pk[-1].size and self._pk[-1][-1] // lines >= r_lo:
            keep = int(np.searchsorted(self._pk[-1] // lines, r_lo, side="left"))
            if keep == 0:
                for buf in (self._pk, self._pt, self._pdt, self._pcode):
                    buf.pop()
            else:
                for buf in (self._pk, self._pt, self._pdt, self._pcode):
                    buf[-1] = buf[-1][:keep]

    def _drop_holes(self) -> None:
        """Drop every revolution touched by the pending holes (no timing around them)."""
        lines = self._lines
        holes, self._holes = self._holes, []
        self._drop_revolutions(holes[0][0] // lines, (holes[-1][1] - 1) // lines, holes)

    def _fill_holes(self, k_b: int, t_b: float) -> None:
        """Pinion intervals holes[0].lo .. k_b-1 have no samples; edge k_b is at time t_b.

        Revolutions that keep at most the allowed number of missing samples get placeholder
        samples (code GAP for lost, BAD for bad intervals; NaN in the output) with edge
        times interpolated linearly between the last edge before the hole and t_b; the
        others are dropped. Only the first and the last revolution touched can survive: any
        revolution in between lies wholly inside the hole.
        """
        lines, limit = self._lines, self._max_missing
        a = self._holes[0][0]
        if self._p_edge is None or self._p_edge[0] != a:  # no edge time before the hole
            self._drop_holes()
            return
        holes, self._holes = self._holes, []
        t_a = self._p_edge[1]
        h = (t_b - t_a) / (k_b - a)
        r_a, r_b = a // lines, (k_b - 1) // lines
        dead = -1 if self._dead_rev is None else self._dead_rev
        head_end = min(k_b, (r_a + 1) * lines)
        if r_a > dead and head_end - a <= limit:
            self._placeholders(a, head_end, a, t_a, h, holes)
        else:
            self._drop_revolutions(r_a, r_a, holes)
        if r_b == r_a:
            return
        if r_b - 1 > r_a:
            self._drop_revolutions(r_a + 1, r_b - 1, holes)
        if k_b - r_b * lines <= limit:
            self._placeholders(r_b * lines, k_b, a, t_a, h, holes)
        else:
            self._drop_revolutions(r_b, r_b, holes)

    def _placeholders(
        self, lo: int, hi: int, a: int, t_a: float, h: float, holes: list[tuple[int, int, int]]
    ) -> None:
        """Append samples lo..hi-1 without data: t0 = t_a + (k - a) h, dt = h, hole codes."""
        k = np.arange(lo, hi, dtype=np.int64)
        code = np.empty(k.size, dtype=np.int8)
        for p_lo, p_hi, p_code in holes:
            code[max(p_lo, lo) - lo : max(min(p_hi, hi) - lo, 0)] = p_code
        self._pk.append(k)
        self._pt.append(t_a + (k - a).astype(np.float64) * h)
        self._pdt.append(np.full(k.size, h))
        self._pcode.append(code)

    # -- settling --------------------------------------------------------------------------

    def _first_revolution_waits(self, gear: GearBuffer, offset: float | None) -> bool:
        """Cheap test (no concatenation): can no pending revolution be settled yet?

        The first pending revolution ends at pending sample lines - 1.
        """
        lines = self._lines
        n_pending = sum(a.size for a in self._pk)
        if n_pending < lines:
            return True
        if n_pending >= (self._max_pending + 1) * lines:
            return False
        horizon = gear.horizon(offset)
        if horizon is None:
            return True
        i = lines - 1
        for t0, dt in zip(self._pt, self._pdt, strict=True):
            if i < t0.size:
                return not float(t0[i] + 0.5 * dt[i]) < horizon
            i -= t0.size
        return True

    def settle(
        self, final: bool, gear: GearBuffer, offset: float | None, stamp0: float | None
    ) -> TeResult | None:
        """Compute and remove every pending revolution that can be settled now.

        Not final: the complete revolutions whose last sample's midpoint precedes the last
        gear knot (a prefix, time increases), and the oldest beyond the pending limit. Final
        (end of data): every complete revolution; holes at the end and incomplete
        revolutions are dropped.

        Args:
            final: End of data.
            gear: The gear knots collected so far.
            offset: Gear internal time minus pinion internal time [s], or None if unknown.
            stamp0: Rig time of pinion internal time 0 [s] (start_time_s origin).

        Returns:
            The settled revolutions (counters snapshot included), or None if none was.
        """
        if final and self._holes:
            # Lost or bad pulses at the end of the data: nothing times them.
            self._drop_holes()
        if not self._pk or (not final and self._first_revolution_waits(gear, offset)):
            return None
        lines = self._lines
        k = concat(self._pk, np.int64)
        t0 = concat(self._pt, np.float64)
        dt = concat(self._pdt, np.float64)
        pcode = concat(self._pcode, np.int8)
        r_first, r_last = int(k[0]) // lines, int(k[-1]) // lines
        if r_last - r_first <= 2 * (k.size // lines + 1):
            # k increases: revolution r starts at the first k >= r * lines (one search per
            # revolution instead of a division and a comparison per sample).
            revs = np.arange(r_first, r_last + 2, dtype=np.int64)
            bounds = np.searchsorted(k, revs * lines)
            occupied = bounds[1:] > bounds[:-1]
            starts, revs = bounds[:-1][occupied], revs[:-1][occupied]
        else:  # sparse (a long gap inside the buffer): per sample
            rev = k // lines
            starts = np.flatnonzero(np.concatenate(([True], rev[1:] != rev[:-1])))
            revs = rev[starts]
        counts = np.diff(np.append(starts, k.size))
        complete = counts == lines
        if final:
            # Incomplete revolutions at the end of the data are simply not finished.
            cut = k.size
            chosen = np.flatnonzero(complete)
        else:
            c_idx = np.flatnonzero(complete)
            ends = starts[c_idx] + lines - 1
            tm_last = t0[ends] + 0.5 * dt[ends]
            horizon = gear.horizon(offset)
            if horizon is None:
                n_ready = 0
            else:
                n_ready = int(np.count_nonzero(tm_last < horizon))  # prefix: time increases
            n_ready = max(n_ready, c_idx.size - self._max_pending)
            chosen = c_idx[:n_ready]
            if n_ready == 0:
                return None
            cut = int(starts[chosen[-1]] + lines)
        assert stamp0 is not None
        result = self._compute(starts[chosen], revs[chosen], t0, dt, pcode, gear, offset, stamp0)
        # Remove the settled samples (and, when final, everything) from the pending buffer.
        for buf, arr in ((self._pk, k), (self._pt, t0), (self._pdt, dt), (self._pcode, pcode)):
            buf.clear()
            if cut < arr.size:
                buf.append(arr[cut:])
        return result

    def _compute(
        self,
        starts: NDArray[np.int64],
        revs: NDArray[np.int64],
        t0: NDArray[np.float64],
        dt: NDArray[np.float64],
        pcode: NDArray[np.int8],
        gear_buffer: GearBuffer,
        offset: float | None,
        stamp0: float,
    ) -> TeResult:
        """Run the TE core on the chosen complete revolutions and update the counters.

        A revolution's fate: dropped for a bad interval (a BAD sample) or lost pulses (else)
        when more than the allowed number of its samples are missing (GAP or BAD); else
        dropped for no gear data if any sample has none; else emitted, missing samples NaN.
        """
        lines = self._lines
        gear = gear_buffer.knots(offset)
        n_rev = starts.size
        te = np.empty((n_rev, lines))
        rev_code = np.zeros(n_rev, dtype=np.int8)
        n_missing = np.zeros(n_rev, dtype=np.int64)
        t_first = np.empty(n_rev)
        t_end = np.empty(n_rev)
        ramp = np.arange(lines, dtype=np.int64)
        for b in range(0, n_rev, _BLOCK_REVOLUTIONS):
            sel = starts[b : b + _BLOCK_REVOLUTIONS]
            nb = sel.size
            if nb == 1 or sel[-1] - sel[0] == (nb - 1) * lines:  # contiguous: plain slice
                sl = slice(int(sel[0]), int(sel[0]) + nb * lines)
                t0s, dts, pcs = t0[sl], dt[sl], pcode[sl]
            else:
                idx = (sel[:, None] + ramp[None, :]).reshape(-1)
                t0s, dts, pcs = t0[idx], dt[idx], pcode[idx]
            te_b, code_b = te_core(t0s, dts, pcs, gear, self._v_scale, self._gear_radius)
            te[b : b + nb] = te_b.reshape(nb, lines)
            if code_b.any():
                code_m = code_b.reshape(nb, lines)
                miss = np.count_nonzero(code_m >= GAP, axis=1)
                over = miss > self._max_missing
                rev_code[b : b + nb] = np.where(
                    over,
                    np.where((code_m == BAD).any(axis=1), BAD, GAP),
                    np.where((code_m == NO_GEAR).any(axis=1), NO_GEAR, OK),
                )
                n_missing[b : b + nb] = miss
            t0m = t0s.reshape(nb, lines)
            t_first[b : b + nb] = t0m[:, 0]
            t_end[b : b + nb] = t0m[:, -1] + dts.reshape(nb, lines)[:, -1]
        good = rev_code == OK
        self._c.revolutions_emitted += int(np.count_nonzero(good))
        self._c.revolutions_with_missing += int(np.count_nonzero(good & (n_missing > 0)))
        self._c.samples_missing += int(n_missing[good].sum())
        self._c.revolutions_dropped_bad_interval += int(np.count_nonzero(rev_code == BAD))
        self._c.revolutions_dropped_gap += int(np.count_nonzero(rev_code == GAP))
        self._c.revolutions_dropped_no_gear += int(np.count_nonzero(rev_code == NO_GEAR))
        return TeResult(
            te_speed=te[good],
            revolution=revs[good],
            start_time_s=(stamp0 + t_first)[good],
            mean_speed_rad_s=(2.0 * math.pi / (t_end - t_first))[good],
            counters=self._c.snapshot(),
            n_missing=n_missing[good],
        )


__all__ = ["RevolutionAssembler"]

"""Transmission-error speed from two shaft-encoder interval streams (paper eqs. 17-20).

The paper's TE speed (eq. 18) is dTE/dt = R_p dtheta_p/dt - R_g dtheta_g/dt with base radii
R_p, R_g. Each encoder reports the time between consecutive pulses, Delta theta = 2*pi/lines
apart (eq. 19), so eq. 20 reads TE' = Delta theta (R_p / Delta t_1 - R_g / Delta t_2). The
two encoders run on their own pulse clocks (3600 pinion pulses but 2684.7 gear pulses per
pinion revolution), so the gear speed is aligned to the pinion intervals in time
(model.md s. 5):

1. Edge times are rebuilt per encoder: t(k0 + i) = t(k0) + cumsum of the intervals, where
   t(k0) is the previous batch's last edge (contiguous batch) or the batch stamp (first
   batch, and after lost pulses: see :class:`TeSpeedStream`).
2. Each interval is stamped at its time midpoint; the gear speed omega_g,j = Delta theta /
   Delta t_2,j is interpolated linearly to the pinion midpoints t1_i.
3. TE'_i = R_p Delta theta / Delta t_1,i - R_g omega_g(t1_i) [m/s] belongs to pinion angle
   (k_i + 1/2) Delta theta, k_i = pinion pulse index mod lines.
4. Samples are grouped into complete pinion revolutions at the index pulse (k = 0 mod lines).

Lost and bad pulses make *missing samples*, not missing revolutions: a pinion sample is
missing when its own interval was lost (a gap in first_pulse_index) or bad (non-finite, zero
or negative), or when its gear interpolation would use two knots with lost gear pulses
between them or a bad gear knot. A revolution with at most ``max_missing_fraction`` (default
0.02) of its samples missing is emitted with them set to NaN; one with more is dropped. Every
other sample keeps its pulse-index angle and its value: after a gap, edge times are
re-anchored on the next batch's stamp, and the gear interpolation away from a gear gap uses
the same two knots as without the loss. :func:`gear_te_monitor.tsa.tsa` then averages each
angle over the revolutions where it is finite.

Because every sample is tied to a pinion pulse index, the output is in the angle domain and
does not depend on speed. A linear speed ramp with a rigid transmission gives TE' = 0 exactly
(mean of a linear speed over an interval is its midpoint value, and linear interpolation is
exact for it); otherwise the alignment error is at most R_g max|d^3 theta_g/dt^3| h_g^2 / 6
(gear interval mean: h^2/24; linear interpolation: h^2/8) + R_p max|d^3 theta_p/dt^3|
h_p^2 / 24 (pinion interval mean), h_g and h_p being the longest gear and pinion intervals.

Two entry points share one implementation: :class:`TeSpeedStream` (batch by batch, as the
``EncoderIntervals`` messages arrive) and :func:`te_speed_revolutions` (a whole recording at
once). Both run the same per-batch bookkeeping (validation, gap handling, edge-time cumsum)
and the same vectorised TE core, so on the same data they give bit-identical revolutions
(NaN positions included).
SI units throughout (s, rad, m, m/s); the module imports no ROS code.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence
import copy
from dataclasses import dataclass, field
import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gear_msgs_py.batch import edge_times

PINION = "pinion"
GEAR = "gear"

# Per-sample codes of the TE core, in increasing priority.
_OK = 0
# _GAP and _BAD samples are missing (NaN); a _NO_GEAR sample drops its revolution.
_NO_GEAR = 1  # no gear data around the sample's time (gear not started yet, or stalled)
_GAP = 2  # pinion interval lost, or gear pulses lost between the two gear knots around it
_BAD = 3  # a non-finite, zero or negative interval (pinion sample or gear knot)

# Bounds on the stamp-vs-interval clock-rate estimate used to bridge lost pulses.
_RATE_LIMIT = 1e-3
_RATE_MIN_SPAN_S = 1.0  # 1 ns stamp resolution -> rate error <= 1e-9

# Gear batches buffered before the streaming path trims knots no pinion sample can need
# (trimming only bounds memory; results do not depend on it).
_GEAR_CHUNKS_BEFORE_TRIM = 8

# Revolutions per call of the TE core: keeps its temporaries in cache (results do not depend
# on it, see _te_core).
_BLOCK_REVOLUTIONS = 8


def sample_angles(lines: int = 3600) -> NDArray[np.float64]:
    """Pinion angles of the TE-speed samples of one revolution, (k + 1/2) * 2*pi/lines [rad].

    Args:
        lines: Pinion encoder lines per revolution.

    Returns:
        Array (lines,) of angles in rad from the pinion index mark.
    """
    return (np.arange(lines, dtype=np.float64) + 0.5) * (2.0 * math.pi / lines)


# --------------------------------------------------------------------------------------------
# Counters
# --------------------------------------------------------------------------------------------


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


@dataclass
class TeCounters:
    """Counters of a TE-speed computation: per-encoder input quality and revolution fates.

    Every complete-or-touched pinion revolution is counted once: emitted (perhaps with
    missing samples), or dropped for the highest-priority reason: too many missing samples
    (bad interval if one is among them, else lost pulses) > no gear data.

    Attributes:
        pinion: Counters of the pinion stream.
        gear: Counters of the gear stream.
        unknown_encoder: Batches with an encoder_id other than "pinion" or "gear"; dropped.
        revolutions_emitted: Complete revolutions of TE speed produced (including those
            with missing samples).
        revolutions_with_missing: Emitted revolutions with at least one missing (NaN) sample:
            a lost or bad pinion interval, or a gear interpolation across lost or bad gear
            intervals (see :class:`TeSpeedStream`).
        samples_missing: NaN samples in the emitted revolutions, in total.
        revolutions_partial: Leading partial revolution (stream started between index
            pulses); expected, not a fault.
        revolutions_dropped_gap: Revolutions with more missing samples than
            max_missing_fraction allows, none of them from a bad interval: lost pinion
            pulses, gear interpolation across lost gear pulses (or across a gear batch
            without any valid interval), lost pulses at the end of the data.
        revolutions_dropped_bad_interval: Revolutions with more missing samples than
            allowed, at least one of them from a non-finite, zero or negative interval on
            either encoder (including a batch without any valid interval).
        revolutions_dropped_no_gear: Complete revolutions without gear data over part of
            their span (gear not started, ended, or stalled beyond the pending limit).
    """

    pinion: EncoderCounters = field(default_factory=EncoderCounters)
    gear: EncoderCounters = field(default_factory=EncoderCounters)
    unknown_encoder: int = 0
    revolutions_emitted: int = 0
    revolutions_with_missing: int = 0
    samples_missing: int = 0
    revolutions_partial: int = 0
    revolutions_dropped_gap: int = 0
    revolutions_dropped_bad_interval: int = 0
    revolutions_dropped_no_gear: int = 0

    @property
    def revolutions_dropped(self) -> int:
        """All dropped revolutions (gap + bad interval + no gear data)."""
        return (
            self.revolutions_dropped_gap
            + self.revolutions_dropped_bad_interval
            + self.revolutions_dropped_no_gear
        )

    @property
    def pulse_loss_fraction(self) -> float:
        """Lost intervals over received plus lost intervals, both encoders together."""
        lost = self.pinion.pulses_lost + self.gear.pulses_lost
        total = self.pinion.pulses + self.gear.pulses + lost
        return lost / total if total else 0.0

    @property
    def faults(self) -> int:
        """Input faults: pulses_per_rev mismatches, malformed batches, unknown encoders."""
        return (
            self.pinion.ppr_mismatch
            + self.gear.ppr_mismatch
            + self.pinion.malformed_batches
            + self.gear.malformed_batches
            + self.unknown_encoder
        )


# --------------------------------------------------------------------------------------------
# Per-encoder bookkeeping: validation, reordering, gaps, edge times
# --------------------------------------------------------------------------------------------


class IntervalBatch(Protocol):
    """What is read from a batch: the fields of ``gear_msgs_py.batch.EncoderBatch``.

    Any object with these attributes works (``pulses_per_rev`` and ``encoder_id`` are read
    with getattr when present); the TE code does not import gear_msgs_py.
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
class _Chunk:
    """Accepted, validated intervals k0..k0+n-1 of one encoder with their edge times."""

    k0: int
    t_edges: NDArray[np.float64]  # (n + 1,) internal times of edges k0..k0+n [s]
    dt: NDArray[np.float64]  # (n,) intervals, bad ones replaced for timing only [s]
    ok: NDArray[np.bool_]  # (n,) False where the received interval was bad
    run: int  # continuity id: changes wherever edge timing was re-anchored
    n_bad: int = 0  # number of False in ok


@dataclass
class _Event:
    """Result of releasing one batch: an accepted chunk and/or a range without samples."""

    chunk: _Chunk | None = None
    broken: tuple[int, int, int] | None = None  # (lo, hi, code): intervals lo..hi-1 missing


class _Track:
    """Bookkeeping of one encoder: acceptance, reorder window, gaps and edge times.

    Internal time is seconds since the stamp of the encoder's first accepted batch. Within a
    contiguous run edge times are one sequential cumulative sum of the intervals, so they do
    not depend on how the stream was cut into batches. Lost pulses are bridged with the next
    batch's stamp, converted to the interval clock with the rate estimated from all stamps
    seen so far (this keeps both encoders on one time base even if the stamps and the
    interval counter disagree by some ppm).
    """

    def __init__(self, lines: int, counters: EncoderCounters, reorder_window: int) -> None:
        self.lines = lines
        self.c = counters
        self.window = reorder_window
        self.next_k: int | None = None  # index of the next expected interval
        self.first_k = 0
        self.t_last = 0.0  # internal time of edge next_k
        self.stamp0: float | None = None
        self.anchor_s = 0.0  # latest stamp (minus stamp0) with its internal time
        self.anchor_t = 0.0
        self.last_dt = 0.0
        self.unknown = 0  # intervals since t_last whose duration is unknown
        self.run = 0
        self.lost: deque[tuple[int, int]] = deque(maxlen=256)
        self.held: dict[int, tuple[float, NDArray[np.float64]]] = {}

    # -- arrival -------------------------------------------------------------------------

    def push(
        self, k0: int, stamp: float, intervals: NDArray[np.float64], ppr: int | None
    ) -> list[_Event]:
        """Take one batch; return the events released in pulse order (maybe none)."""
        if ppr is not None and ppr != self.lines:
            self.c.ppr_mismatch += 1
            return []
        dt = intervals.reshape(-1)
        if k0 < 0 or not math.isfinite(stamp):
            self.c.malformed_batches += 1
            return []
        if dt.size == 0:
            return []
        if self.next_k is None:
            return self._drain([self._accept(k0, stamp, dt)])
        if k0 + dt.size <= self.next_k or k0 in self.held:
            if k0 < self.first_k or self._was_lost(k0, k0 + dt.size):
                self.c.out_of_order_batches += 1
            else:
                self.c.duplicate_batches += 1
            return []
        if k0 > self.next_k:
            self.held[k0] = (stamp, dt)
            return self._drain([])
        return self._drain([self._accept(k0, stamp, dt)])

    def flush(self) -> list[_Event]:
        """Release every held batch, declaring the gaps in front of them (end of data)."""
        events: list[_Event] = []
        while self.held:
            events.extend(self._release_oldest())
        return events

    def _drain(self, events: list[_Event]) -> list[_Event]:
        """Release held batches that became contiguous, and the oldest beyond the window."""
        while self.held:
            assert self.next_k is not None
            nearest = min(self.held)
            if nearest <= self.next_k:
                stamp, dt = self.held.pop(nearest)
                if nearest + dt.size <= self.next_k:
                    self.c.duplicate_batches += 1
                    continue
                self.c.reordered_batches += 1
                events.append(self._accept(nearest, stamp, dt))
            elif len(self.held) > self.window:
                events.extend(self._release_oldest())
            else:
                break
        return events

    def _release_oldest(self) -> list[_Event]:
        nearest = min(self.held)
        stamp, dt = self.held.pop(nearest)
        assert self.next_k is not None
        if nearest + dt.size <= self.next_k:
            self.c.duplicate_batches += 1
            return []
        return [self._accept(nearest, stamp, dt)]

    def _was_lost(self, lo: int, hi: int) -> bool:
        return any(a < hi and lo < b for a, b in self.lost)

    # -- acceptance ----------------------------------------------------------------------

    def _accept(self, k0: int, stamp: float, dt: NDArray[np.float64]) -> _Event:
        """Accept a batch that starts at or before next_k (or after it: a declared gap)."""
        event = _Event()
        use_stamp = True
        if self.next_k is None:
            self.stamp0 = stamp
            self.first_k = k0
            t_start = 0.0
        elif k0 < self.next_k:
            self.c.overlapping_batches += 1
            dt = dt[self.next_k - k0 :]
            k0 = self.next_k
            use_stamp = False  # the stamp belongs to the ignored head
            t_start = self.t_last
        else:
            if k0 > self.next_k:
                lost = k0 - self.next_k
                self.c.gaps += 1
                self.c.pulses_lost += lost
                self.lost.append((self.next_k, k0))
                event.broken = (self.next_k, k0, _GAP)
                self.unknown += lost
            if self.unknown:
                t_start = self._bridge(stamp)
                self.run += 1
                self.unknown = 0
            else:
                t_start = self.t_last

        ok = np.isfinite(dt) & (dt > 0.0)
        n_bad = dt.size - int(np.count_nonzero(ok))
        if n_bad:
            self.c.bad_intervals += n_bad
            if n_bad == dt.size:
                # Nothing to time this batch with: treat it like lost pulses, but count it
                # as bad intervals; the next batch is bridged with its stamp.
                self.t_last = t_start
                self.next_k = k0 + dt.size
                self.unknown += dt.size
                if use_stamp:
                    self._set_anchor(stamp, t_start)
                lo = event.broken[0] if event.broken else k0
                event.broken = (lo, k0 + dt.size, _BAD)
                return event
            idx = np.flatnonzero(ok)
            bad = np.flatnonzero(~ok)
            dt = dt.copy()
            dt[bad] = np.interp(bad, idx, dt[idx])
        t_edges = edge_times(dt, t_start)  # sequential: t(k0 + i) = t_start + dt_0 + ... (step 1)
        if use_stamp:
            self._set_anchor(stamp, t_start)
        self.t_last = float(t_edges[-1])
        self.next_k = k0 + dt.size
        self.last_dt = float(dt[-1])
        self.c.batches += 1
        self.c.pulses += dt.size
        event.chunk = _Chunk(k0, t_edges, dt, ok, self.run, n_bad)
        return event

    def _set_anchor(self, stamp: float, t: float) -> None:
        assert self.stamp0 is not None
        self.anchor_s = stamp - self.stamp0
        self.anchor_t = t

    def _bridge(self, stamp: float) -> float:
        """Internal time of a batch's first edge after `unknown` intervals of unknown length."""
        assert self.stamp0 is not None
        rate = 1.0
        if self.anchor_t > _RATE_MIN_SPAN_S and self.anchor_s > 0.0:
            rate = min(max(self.anchor_s / self.anchor_t, 1.0 - _RATE_LIMIT), 1.0 + _RATE_LIMIT)
        t = self.anchor_t + (stamp - self.stamp0 - self.anchor_s) / rate
        if not t > self.t_last:
            self.c.stamp_faults += 1
            t = self.t_last + self.unknown * self.last_dt
            if not t > self.t_last:
                t = math.nextafter(self.t_last, math.inf)
        return t


# --------------------------------------------------------------------------------------------
# Vectorised TE core (shared by the streaming and the offline path)
# --------------------------------------------------------------------------------------------


def _concat(parts: list[NDArray], dtype: type) -> NDArray:
    if not parts:
        return np.empty(0, dtype=dtype)
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


@dataclass
class _GearKnots:
    """Gear speed knots in the pinion time base, with per-bracket slope and status."""

    tau: NDArray[np.float64]  # (n,) gear interval midpoints [s], increasing
    omega: NDArray[np.float64]  # (n,) gear speeds Delta theta_g / Delta t_2 [rad/s]
    slope: NDArray[np.float64]  # (n-1,) (omega[j+1] - omega[j]) / (tau[j+1] - tau[j])
    code: NDArray[np.int8]  # (n-1,) _OK, _GAP (lost pulses inside) or _BAD per bracket

    @classmethod
    def build(
        cls,
        tau: NDArray[np.float64],
        omega: NDArray[np.float64],
        ok: NDArray[np.bool_],
        run: NDArray[np.int64],
    ) -> _GearKnots:
        with np.errstate(divide="ignore", invalid="ignore"):  # only across gaps (coded)
            slope = np.diff(omega) / np.diff(tau)
        code = np.where(run[1:] != run[:-1], _GAP, np.where(ok[1:] & ok[:-1], _OK, _BAD))
        return cls(tau, omega, slope, code.astype(np.int8))


def _te_core(
    t0: NDArray[np.float64],
    dt: NDArray[np.float64],
    pcode: NDArray[np.int8],
    gear: _GearKnots,
    v_scale: float,
    gear_radius: float,
) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """TE speed (eq. 20 with model.md s. 5 alignment) and a status code per pinion interval.

    TE'_i = R_p Delta theta_p / dt_i - R_g omega_g(tm_i), tm_i = t0_i + dt_i / 2, omega_g
    linear between the gear knots around tm_i. Every output element depends only on its own
    pinion interval and those two knots, so any partition of the data gives the same bits.
    Samples whose code is not _OK are NaN.

    Args:
        t0: Pinion interval start times (internal pinion time) [s], increasing.
        dt: Pinion intervals [s].
        pcode: Pinion sample status: _OK, _GAP (interval lost, placeholder timing) or _BAD
            (interval received non-finite, zero or negative).
        gear: Gear knots in the pinion time base.
        v_scale: R_p * Delta theta_p [m*rad].
        gear_radius: R_g [m].

    Returns:
        (te, code): TE speed [m/s] and the per-sample code (_OK, _NO_GEAR, _GAP, _BAD). A
        non-_OK pinion code overrides the gear's, so a missing pinion sample's code does not
        depend on which gear knots are held.
    """
    tm = t0 + 0.5 * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        vp = v_scale / dt
    n = gear.tau.size
    if n < 2:
        code = np.where(pcode != _OK, pcode, _NO_GEAR).astype(np.int8)
        vp[:] = np.nan
        return vp, code
    # Search a window of knots only (cache-friendly); tm is increasing.
    lo = max(int(np.searchsorted(gear.tau, tm[0], side="right")) - 1, 0)
    hi = min(int(np.searchsorted(gear.tau, tm[-1], side="right")) + 1, n)
    j = np.searchsorted(gear.tau[lo:hi], tm, side="right") + (lo - 1)
    jc = np.clip(j, 0, n - 2)
    wg = gear.omega[jc] + gear.slope[jc] * (tm - gear.tau[jc])
    te = vp - gear_radius * wg
    code = gear.code[jc]
    code[(j < 0) | (j > n - 2)] = _NO_GEAR
    if pcode.any():
        missing = pcode != _OK
        code[missing] = pcode[missing]
    if code.any():
        te[code != _OK] = np.nan
    return te, code


@dataclass(frozen=True)
class TeRevolution:
    """One complete pinion revolution of TE speed (paper eq. 20, Fig. 5).

    Attributes:
        revolution: Pinion revolution number, first_pulse_index // lines of its first pulse.
        start_time_s: Rig time of its index pulse (edge revolution * lines) [s]. If that
            edge itself was lost, its time is interpolated linearly across the gap.
        mean_speed_rad_s: Mean pinion speed over the revolution, 2*pi / duration [rad/s].
        te_speed: TE speed [m/s], shape (lines,), sample i at pinion angle (i + 1/2) *
            2*pi/lines rad from the index mark (see :func:`sample_angles`). Missing samples
            (lost or bad pinion interval, gear interpolation across lost or bad gear
            intervals) are NaN; there are at most max_missing_fraction * lines of them.
        n_missing: Number of NaN samples in te_speed.
    """

    revolution: int
    start_time_s: float
    mean_speed_rad_s: float
    te_speed: NDArray[np.float64]
    n_missing: int = 0


def _no_missing() -> NDArray[np.int64]:
    return np.empty(0, dtype=np.int64)


@dataclass
class TeResult:
    """Revolutions of TE speed from a whole recording (see :func:`te_speed_revolutions`).

    Attributes:
        te_speed: (R, lines) TE speed [m/s]; row r at pinion angles :func:`sample_angles`;
            missing samples are NaN (see :class:`TeRevolution`).
        revolution: (R,) pinion revolution numbers, increasing.
        start_time_s: (R,) rig time of each revolution's index pulse [s].
        mean_speed_rad_s: (R,) mean pinion speed of each revolution [rad/s].
        counters: Input-quality and revolution counters.
        n_missing: (R,) NaN samples per revolution.
    """

    te_speed: NDArray[np.float64]
    revolution: NDArray[np.int64]
    start_time_s: NDArray[np.float64]
    mean_speed_rad_s: NDArray[np.float64]
    counters: TeCounters
    n_missing: NDArray[np.int64] = field(default_factory=_no_missing)

    def revolutions(self) -> list[TeRevolution]:
        """The same revolutions as :class:`TeRevolution` objects, in order."""
        missing = self.n_missing
        if missing.size != self.revolution.size:
            missing = np.count_nonzero(np.isnan(self.te_speed), axis=1)
        return [
            TeRevolution(int(r), float(t), float(w), self.te_speed[i], int(missing[i]))
            for i, (r, t, w) in enumerate(
                zip(self.revolution, self.start_time_s, self.mean_speed_rad_s, strict=True)
            )
        ]


# --------------------------------------------------------------------------------------------
# Streaming
# --------------------------------------------------------------------------------------------


class TeSpeedStream:
    """Streaming TE speed (paper eq. 20) from pinion and gear EncoderIntervals batches.

    Call :meth:`feed` with each batch as it arrives (either encoder, any interleaving); it
    returns the pinion revolutions completed by that batch. A revolution is emitted once all
    ``lines_pinion`` of its intervals have arrived *and* gear data extend past its last
    sample's midpoint time (pinion data are held until then). Bad input never raises; it is
    counted in :attr:`counters`:

    * missing samples: a pinion sample is missing when its own interval was lost (a gap in
      first_pulse_index) or bad (non-finite, zero or negative), or when its gear
      interpolation would use two knots with lost gear pulses between them or a bad gear
      knot. A revolution with at most ``max_missing_fraction * lines_pinion`` missing
      samples is emitted with those samples NaN (counted in ``revolutions_with_missing``
      and ``samples_missing``); one with more is dropped (``revolutions_dropped_bad_interval``
      if a bad interval is among them, else ``revolutions_dropped_gap``). Every other
      sample is computed exactly as without the loss: the gear interpolation elsewhere is
      unchanged, and edge timing is re-anchored on the next batch's index and stamp, so
      samples keep their angular registration (the angle comes from the pulse index alone).
      Edge times inside a pinion gap (used only for start_time_s and mean_speed_rad_s when
      the revolution's first or last edge was lost) are interpolated linearly across it.
    * early batches (ahead of a missing one) wait in a reorder window of ``reorder_window``
      batches per encoder; if the missing batch arrives in time the output is unaffected.
    * duplicates are ignored; batches older than a declared gap are dropped.
    * pulses_per_rev different from the configured lines: the batch is dropped (a fault).

    Samples are never extrapolated: a pinion sample needs gear knots on both sides of its
    midpoint time. When both encoders start at the same instant, the first pinion midpoints
    precede the first gear midpoint and that first revolution is dropped (no gear data).
    Stamps must be on the intervals' clock (contract: both rig time); they are only used to
    place the first batch of each encoder and to bridge lost pulses.

    :func:`te_speed_revolutions` runs the same code over a whole recording; after
    :meth:`finish` the two give bit-identical revolutions and counters.

    Args:
        pinion_radius: Pinion base radius R_p [m].
        gear_radius: Gear base radius R_g [m].
        lines_pinion: Pinion encoder lines per revolution.
        lines_gear: Gear encoder lines per revolution.
        reorder_window: Early batches held per encoder before a gap is declared.
        max_pending_revolutions: Complete pinion revolutions held waiting for gear data;
            beyond it the oldest is dropped (counted as no gear data).
        max_missing_fraction: Largest fraction of a revolution's samples that may be missing
            (NaN) for it to be emitted, in [0, 1); 0 drops every revolution with a missing
            sample. The default 0.02 (72 of 3600 samples) is about 7 times the mean
            number missing at 0.1 % random pulse loss on both encoders (3.6 pinion + 2684.7
            gear pulses per revolution, each lost gear pulse costing about 2.7 samples).
    """

    def __init__(
        self,
        pinion_radius: float,
        gear_radius: float,
        lines_pinion: int = 3600,
        lines_gear: int = 3600,
        reorder_window: int = 4,
        max_pending_revolutions: int = 64,
        max_missing_fraction: float = 0.02,
    ) -> None:
        if not (pinion_radius > 0.0 and gear_radius > 0.0):
            raise ValueError("base radii must be positive")
        if lines_pinion < 1 or lines_gear < 1:
            raise ValueError("encoder lines must be >= 1")
        if reorder_window < 0 or max_pending_revolutions < 1:
            raise ValueError("reorder_window must be >= 0 and max_pending_revolutions >= 1")
        if not 0.0 <= max_missing_fraction < 1.0:
            raise ValueError("max_missing_fraction must be in [0, 1)")
        self.pinion_radius = float(pinion_radius)
        self.gear_radius = float(gear_radius)
        self.lines_pinion = int(lines_pinion)
        self.lines_gear = int(lines_gear)
        self._reorder_window = int(reorder_window)
        self.max_pending_revolutions = int(max_pending_revolutions)
        self.max_missing_fraction = float(max_missing_fraction)
        # Samples allowed missing per revolution (the tiny slack absorbs f * lines rounding).
        self._max_missing = math.floor(self.max_missing_fraction * self.lines_pinion + 1e-9)
        self._v_scale = self.pinion_radius * (2.0 * math.pi / self.lines_pinion)
        self._dtheta_g = 2.0 * math.pi / self.lines_gear
        self._deferred = False
        self.reset()

    def reset(self) -> None:
        """Forget all data and counters (e.g. after the encoder source restarted)."""
        self._c = TeCounters()
        self._p = _Track(self.lines_pinion, self._c.pinion, self._reorder_window)
        self._g = _Track(self.lines_gear, self._c.gear, self._reorder_window)
        self._dead_rev: int | None = None  # highest revolution already counted as lost
        self._p_edge: tuple[int, float] | None = None  # last accepted pinion edge (k, t)
        self._holes: list[tuple[int, int, int]] = []  # pinion ranges without samples yet
        self._pk: list[NDArray[np.int64]] = []
        self._pt: list[NDArray[np.float64]] = []
        self._pdt: list[NDArray[np.float64]] = []
        self._pcode: list[NDArray[np.int8]] = []
        self._zeros = np.zeros(0, dtype=np.int8)
        self._gtau: list[NDArray[np.float64]] = []
        self._gw: list[NDArray[np.float64]] = []
        self._gok: list[NDArray[np.bool_]] = []
        self._grun: list[NDArray[np.int64]] = []

    # -- public API ----------------------------------------------------------------------

    @property
    def counters(self) -> TeCounters:
        """A snapshot (independent copy) of the counters."""
        # Every field is an int except the two EncoderCounters: three shallow copies make a
        # deep one, 4x faster than copy.deepcopy (this runs once per settle).
        out = copy.copy(self._c)
        out.pinion = copy.copy(self._c.pinion)
        out.gear = copy.copy(self._c.gear)
        return out

    @property
    def pulse_loss_fraction(self) -> float:
        """Lost over received-plus-lost intervals, both encoders together."""
        return self._c.pulse_loss_fraction

    def stamp_clock_ppm(self, encoder_id: str) -> float | None:
        """Rate of the stamps relative to the interval clock, (ds/dt - 1) * 1e6 [ppm].

        Zero when stamps and interval sums agree (as the contract intends); a non-zero value
        means the stamps run on another clock than the intervals. Lost pulses are bridged
        with this rate, but the start offset between the encoders carries an error of
        rate * (first gear stamp - first pinion stamp).

        Args:
            encoder_id: "pinion" or "gear".

        Returns:
            The estimate, or None before 1 s of data or for an unknown encoder.
        """
        track = {PINION: self._p, GEAR: self._g}.get(encoder_id)
        if track is None or not track.anchor_t > _RATE_MIN_SPAN_S:
            return None
        return (track.anchor_s / track.anchor_t - 1.0) * 1e6

    def feed(
        self,
        encoder_id: str,
        first_pulse_index: int,
        stamp_s: float,
        intervals: ArrayLike,
        pulses_per_rev: int | None = None,
    ) -> list[TeRevolution]:
        """Process one EncoderIntervals batch.

        Args:
            encoder_id: "pinion" or "gear"; anything else is counted and ignored.
            first_pulse_index: Index of the batch's first edge (from the source's start).
            stamp_s: Rig time of that edge [s]. Use a session-relative time: float64
                seconds since 1970 resolve only 0.24 us.
            intervals: Pulse intervals [s], intervals[i] = t(edge first+i+1) - t(edge
                first+i).
            pulses_per_rev: Lines declared by the source; None skips the check.

        Returns:
            The pinion revolutions completed by this batch, oldest first (often empty).
        """
        if encoder_id == PINION:
            track = self._p
        elif encoder_id == GEAR:
            track = self._g
        else:
            self._c.unknown_encoder += 1
            return []
        try:
            k0, stamp = int(first_pulse_index), float(stamp_s)
            dt = np.asarray(intervals, dtype=np.float64)
            ppr = None if pulses_per_rev is None else int(pulses_per_rev)
        except (TypeError, ValueError, OverflowError):
            track.c.malformed_batches += 1
            return []
        events = track.push(k0, stamp, dt, ppr)
        self._absorb(track, events)
        if self._deferred:
            return []
        return self._flush(final=False)

    def feed_batch(self, batch: IntervalBatch) -> list[TeRevolution]:
        """:meth:`feed` with the fields of an EncoderBatch-like object (encoder_id included).

        Args:
            batch: Object with encoder_id, first_pulse_index, stamp_s, intervals and
                optionally pulses_per_rev (e.g. ``gear_msgs_py.batch.EncoderBatch``).

        Returns:
            The pinion revolutions completed by this batch, oldest first.
        """
        return self.feed(
            str(getattr(batch, "encoder_id", "")),
            int(batch.first_pulse_index),
            float(batch.stamp_s),
            batch.intervals,
            getattr(batch, "pulses_per_rev", None),
        )

    def finish(self) -> list[TeRevolution]:
        """End of data: release held batches and settle every complete revolution.

        Revolutions not covered by gear data are dropped (no gear data). The stream can keep
        being fed afterwards.

        Returns:
            The revolutions completed by the remaining data, oldest first.
        """
        self._absorb(self._p, self._p.flush())
        self._absorb(self._g, self._g.flush())
        return self._flush(final=True)

    # -- bookkeeping ---------------------------------------------------------------------

    def _absorb(self, track: _Track, events: list[_Event]) -> None:
        for ev in events:
            if track is self._p:
                if ev.broken is not None:
                    self._holes.append(ev.broken)
                if ev.chunk is not None:
                    if self._holes:
                        self._fill_holes(ev.chunk.k0, float(ev.chunk.t_edges[0]))
                    self._pinion_chunk(ev.chunk)
            elif ev.chunk is not None:
                ch = ev.chunk
                self._gtau.append(ch.t_edges[:-1] + 0.5 * ch.dt)
                self._gw.append(self._dtheta_g / ch.dt)
                self._gok.append(ch.ok)
                self._grun.append(np.full(ch.dt.size, ch.run, dtype=np.int64))
        if not self._deferred and len(self._gtau) > _GEAR_CHUNKS_BEFORE_TRIM:
            self._trim_gear()

    def _drop_revolutions(self, r_lo: int, r_hi: int, pieces: list[tuple[int, int, int]]) -> None:
        """Count revolutions r_lo..r_hi (those not counted yet) as dropped; forget their samples.

        A revolution counts as dropped for a bad interval if a _BAD piece of ``pieces``
        (lo, hi, code), sorted and contiguous, touches it, else for lost pulses.
        """
        lines = self.lines_pinion
        first_new = r_lo if self._dead_rev is None else max(r_lo, self._dead_rev + 1)
        if r_hi >= first_new:
            n_bad, cur = 0, first_new
            for lo, hi, code in pieces:
                if code != _BAD:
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
        lines = self.lines_pinion
        holes, self._holes = self._holes, []
        self._drop_revolutions(holes[0][0] // lines, (holes[-1][1] - 1) // lines, holes)

    def _fill_holes(self, k_b: int, t_b: float) -> None:
        """Pinion intervals holes[0].lo .. k_b-1 have no samples; edge k_b is at time t_b.

        Revolutions that keep at most the allowed number of missing samples get placeholder
        samples (code _GAP for lost, _BAD for bad intervals; NaN in the output) with edge
        times interpolated linearly between the last edge before the hole and t_b; the
        others are dropped. Only the first and the last revolution touched can survive: any
        revolution in between lies wholly inside the hole.
        """
        lines, limit = self.lines_pinion, self._max_missing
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

    def _pinion_chunk(self, ch: _Chunk) -> None:
        lines = self.lines_pinion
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
            self._pcode.append(np.where(ch.ok[skip:], _OK, _BAD).astype(np.int8))
        else:
            self._pcode.append(self._ok_codes(n - skip))

    def _ok_codes(self, n: int) -> NDArray[np.int8]:
        """The codes of n good samples: a view of one shared read-only zero array."""
        if self._zeros.size < n:
            self._zeros = np.zeros(max(n, 2 * self._zeros.size), dtype=np.int8)
            self._zeros.flags.writeable = False
        return self._zeros[:n]

    def _gear_time_offset(self) -> float | None:
        if self._p.stamp0 is None or self._g.stamp0 is None:
            return None
        return self._g.stamp0 - self._p.stamp0

    def _trim_gear(self) -> None:
        """Drop gear knots no pending or future pinion sample can need (streaming only)."""
        if not self._gtau:
            return
        offset = self._gear_time_offset()
        tau = _concat(self._gtau, np.float64)
        if offset is None:
            cap = (self.max_pending_revolutions + 2) * self.lines_gear
            start = max(0, tau.size - cap)
        else:
            if self._pt:
                t_keep = float(self._pt[0][0] + 0.5 * self._pdt[0][0])
            else:
                t_keep = self._p.t_last
            start = int(np.searchsorted(tau + offset, t_keep, side="right")) - 1
            start = max(0, start)
        if start == 0 and len(self._gtau) == 1:
            return
        self._gtau = [tau[start:]]
        self._gw = [_concat(self._gw, np.float64)[start:]]
        self._gok = [_concat(self._gok, np.bool_)[start:]]
        self._grun = [_concat(self._grun, np.int64)[start:]]

    # -- settling ------------------------------------------------------------------------

    def _flush(self, final: bool) -> list[TeRevolution]:
        result = self._settle(final)
        if result is None:
            return []
        return result.revolutions()

    def _first_revolution_waits(self) -> bool:
        """Cheap test (no concatenation): can no pending revolution be settled yet?

        The pending buffer always starts at an index pulse and only its last revolution can
        be incomplete, so the first revolution ends at pending sample lines - 1.
        """
        lines = self.lines_pinion
        n_pending = sum(a.size for a in self._pk)
        if n_pending < lines:
            return True
        if n_pending >= (self.max_pending_revolutions + 1) * lines:
            return False
        offset = self._gear_time_offset()
        if offset is None or not self._gtau:
            return True
        i = lines - 1
        for t0, dt in zip(self._pt, self._pdt, strict=True):
            if i < t0.size:
                return not float(t0[i] + 0.5 * dt[i]) < float(self._gtau[-1][-1]) + offset
            i -= t0.size
        return True

    def _settle(self, final: bool) -> TeResult | None:
        """Compute and remove every pending revolution that can be settled now."""
        if final and self._holes:
            # Lost or bad pulses at the end of the data: nothing times them.
            self._drop_holes()
        if not self._pk or (not final and self._first_revolution_waits()):
            return None
        lines = self.lines_pinion
        k = _concat(self._pk, np.int64)
        t0 = _concat(self._pt, np.float64)
        dt = _concat(self._pdt, np.float64)
        pcode = _concat(self._pcode, np.int8)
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
            offset = self._gear_time_offset()
            c_idx = np.flatnonzero(complete)
            ends = starts[c_idx] + lines - 1
            tm_last = t0[ends] + 0.5 * dt[ends]
            if offset is None or not self._gtau:
                n_ready = 0
            else:
                horizon = float(self._gtau[-1][-1]) + offset
                n_ready = int(np.count_nonzero(tm_last < horizon))  # prefix: time increases
            n_ready = max(n_ready, c_idx.size - self.max_pending_revolutions)
            chosen = c_idx[:n_ready]
            if n_ready == 0:
                return None
            cut = int(starts[chosen[-1]] + lines)
        result = self._compute(starts[chosen], revs[chosen], t0, dt, pcode)
        # Remove the settled samples (and, when final, everything) from the pending buffer.
        for buf, arr in ((self._pk, k), (self._pt, t0), (self._pdt, dt), (self._pcode, pcode)):
            buf.clear()
            if cut < arr.size:
                buf.append(arr[cut:])
        if not self._deferred:
            self._trim_gear()
        return result

    def _compute(
        self,
        starts: NDArray[np.int64],
        revs: NDArray[np.int64],
        t0: NDArray[np.float64],
        dt: NDArray[np.float64],
        pcode: NDArray[np.int8],
    ) -> TeResult:
        """Run the TE core on the chosen complete revolutions and update the counters.

        A revolution's fate: dropped for a bad interval (a _BAD sample) or lost pulses (else)
        when more than the allowed number of its samples are missing (_GAP or _BAD); else
        dropped for no gear data if any sample has none; else emitted, missing samples NaN.
        """
        lines = self.lines_pinion
        offset = self._gear_time_offset()
        if offset is None or not self._gtau:
            empty = np.empty(0)
            gear = _GearKnots(empty, empty, empty, np.empty(0, np.int8))
        else:
            gear = _GearKnots.build(
                _concat(self._gtau, np.float64) + offset,
                _concat(self._gw, np.float64),
                _concat(self._gok, np.bool_),
                _concat(self._grun, np.int64),
            )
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
            te_b, code_b = _te_core(t0s, dts, pcs, gear, self._v_scale, self.gear_radius)
            te[b : b + nb] = te_b.reshape(nb, lines)
            if code_b.any():
                code_m = code_b.reshape(nb, lines)
                miss = np.count_nonzero(code_m >= _GAP, axis=1)
                over = miss > self._max_missing
                rev_code[b : b + nb] = np.where(
                    over,
                    np.where((code_m == _BAD).any(axis=1), _BAD, _GAP),
                    np.where((code_m == _NO_GEAR).any(axis=1), _NO_GEAR, _OK),
                )
                n_missing[b : b + nb] = miss
            t0m = t0s.reshape(nb, lines)
            t_first[b : b + nb] = t0m[:, 0]
            t_end[b : b + nb] = t0m[:, -1] + dts.reshape(nb, lines)[:, -1]
        good = rev_code == _OK
        self._c.revolutions_emitted += int(np.count_nonzero(good))
        self._c.revolutions_with_missing += int(np.count_nonzero(good & (n_missing > 0)))
        self._c.samples_missing += int(n_missing[good].sum())
        self._c.revolutions_dropped_bad_interval += int(np.count_nonzero(rev_code == _BAD))
        self._c.revolutions_dropped_gap += int(np.count_nonzero(rev_code == _GAP))
        self._c.revolutions_dropped_no_gear += int(np.count_nonzero(rev_code == _NO_GEAR))
        assert self._p.stamp0 is not None
        return TeResult(
            te_speed=te[good],
            revolution=revs[good],
            start_time_s=(self._p.stamp0 + t_first)[good],
            mean_speed_rad_s=(2.0 * math.pi / (t_end - t_first))[good],
            counters=self.counters,
            n_missing=n_missing[good],
        )


# --------------------------------------------------------------------------------------------
# Offline
# --------------------------------------------------------------------------------------------


def _batch_fields(batch: IntervalBatch | Sequence) -> tuple[int, float, ArrayLike, int | None]:
    if isinstance(batch, Sequence) and not isinstance(batch, (str, bytes)):
        if len(batch) == 3:
            return int(batch[0]), float(batch[1]), batch[2], None
        return int(batch[0]), float(batch[1]), batch[2], batch[3]
    return (
        int(batch.first_pulse_index),
        float(batch.stamp_s),
        batch.intervals,
        getattr(batch, "pulses_per_rev", None),
    )


def te_speed_revolutions(
    pinion_batches: Iterable[IntervalBatch | Sequence],
    gear_batches: Iterable[IntervalBatch | Sequence],
    pinion_radius: float,
    gear_radius: float,
    lines_pinion: int = 3600,
    lines_gear: int = 3600,
    reorder_window: int = 4,
    max_missing_fraction: float = 0.02,
) -> TeResult:
    """TE speed (paper eq. 20) of a whole recording, vectorised over all its pulses.

    Runs the bookkeeping of :class:`TeSpeedStream` batch by batch (validation, reordering,
    gaps, edge-time cumsum) and then the TE core once over every pulse, so it gives exactly
    the revolutions and counters that feeding the same batches to a stream and calling
    :meth:`TeSpeedStream.finish` gives.

    Args:
        pinion_batches: Pinion batches in arrival order: EncoderBatch-like objects (see
            :class:`IntervalBatch`) or tuples (first_pulse_index, stamp_s, intervals[,
            pulses_per_rev]).
        gear_batches: Gear batches in arrival order, same form.
        pinion_radius: Pinion base radius R_p [m].
        gear_radius: Gear base radius R_g [m].
        lines_pinion: Pinion encoder lines.
        lines_gear: Gear encoder lines.
        reorder_window: Early batches held per encoder before a gap is declared.
        max_missing_fraction: Largest fraction of missing (NaN) samples of an emitted
            revolution (see :class:`TeSpeedStream`).

    Returns:
        The complete revolutions as arrays (missing samples NaN), with the counters.
    """
    stream = TeSpeedStream(
        pinion_radius,
        gear_radius,
        lines_pinion,
        lines_gear,
        reorder_window=reorder_window,
        max_missing_fraction=max_missing_fraction,
    )
    stream._deferred = True
    for encoder_id, batches in ((PINION, pinion_batches), (GEAR, gear_batches)):
        for batch in batches:
            k0, stamp, intervals, ppr = _batch_fields(batch)
            stream.feed(encoder_id, k0, stamp, intervals, ppr)
    stream._absorb(stream._p, stream._p.flush())
    stream._absorb(stream._g, stream._g.flush())
    result = stream._settle(final=True)
    if result is None:
        empty = np.empty(0)
        return TeResult(
            np.empty((0, lines_pinion)),
            np.empty(0, np.int64),
            empty,
            empty,
            stream.counters,
            np.empty(0, np.int64),
        )
    return result


def te_speed_from_intervals(
    pinion_intervals: ArrayLike,
    gear_intervals: ArrayLike,
    pinion_radius: float,
    gear_radius: float,
    pinion_first_index: int = 0,
    gear_first_index: int = 0,
    pinion_stamp_s: float = 0.0,
    gear_stamp_s: float = 0.0,
    lines_pinion: int = 3600,
    lines_gear: int = 3600,
    max_missing_fraction: float = 0.02,
) -> TeResult:
    """TE speed (eq. 20) from two gap-free interval arrays, e.g. a DAQ file.

    Args:
        pinion_intervals: Consecutive pinion intervals [s].
        gear_intervals: Consecutive gear intervals [s].
        pinion_radius: Pinion base radius R_p [m].
        gear_radius: Gear base radius R_g [m].
        pinion_first_index: Pulse index of the first pinion edge.
        gear_first_index: Pulse index of the first gear edge.
        pinion_stamp_s: Rig time of the first pinion edge [s].
        gear_stamp_s: Rig time of the first gear edge [s].
        lines_pinion: Pinion encoder lines.
        lines_gear: Gear encoder lines.
        max_missing_fraction: Largest fraction of missing samples (from bad intervals) of
            an emitted revolution (see :class:`TeSpeedStream`).

    Returns:
        The complete revolutions as arrays, with the counters.
    """
    return te_speed_revolutions(
        [(pinion_first_index, pinion_stamp_s, pinion_intervals)],
        [(gear_first_index, gear_stamp_s, gear_intervals)],
        pinion_radius,
        gear_radius,
        lines_pinion,
        lines_gear,
        max_missing_fraction=max_missing_fraction,
    )


__all__ = [
    "GEAR",
    "PINION",
    "EncoderCounters",
    "IntervalBatch",
    "TeCounters",
    "TeResult",
    "TeRevolution",
    "TeSpeedStream",
    "sample_angles",
    "te_speed_from_intervals",
    "te_speed_revolutions",
]


"""Transmission-error speed from two shaft-encoder interval streams (paper eqs. 17-20).

The paper's TE speed (eq. 18) is dTE/dt = R_p dtheta_p/dt - R_g dtheta_g/dt with base radii
R_p, R_g. Each encoder reports the time between consecutive pulses, Delta theta = 2*pi/lines
apart (eq. 19), so eq. 20 reads TE' = Delta theta (R_p / Delta t_1 - R_g / Delta t_2). The
two encoders run on their own pulse clocks (3600 pinion pulses but 2684.7 gear pulses per
pinion revolution), so the gear speed is aligned to the pinion intervals in time
(model.md s. 5). This module is the public face; the steps live in one module each:

1. :mod:`gear_te_monitor.te_edges`: edge times are rebuilt per encoder, t(k0 + i) = t(k0) +
   cumsum of the intervals, with validation, reordering, lost pulses and stamp anchoring.
2. :mod:`gear_te_monitor.te_gear`: each interval is stamped at its time midpoint; the gear
   speed omega_g,j = Delta theta / Delta t_2,j is interpolated linearly to the pinion
   midpoints t1_i.
3. :mod:`gear_te_monitor.te_core`: TE'_i = R_p Delta theta / Delta t_1,i - R_g
   omega_g(t1_i) [m/s] belongs to pinion angle (k_i + 1/2) Delta theta, k_i = pinion pulse
   index mod lines.
4. :mod:`gear_te_monitor.te_revolutions`: samples are grouped into complete pinion
   revolutions at the index pulse (k = 0 mod lines); lost and bad pulses make missing (NaN)
   samples, and a revolution with too many of them is dropped.

Two entry points compose the same parts (two :class:`~gear_te_monitor.te_edges.EdgeTrack`,
a :class:`~gear_te_monitor.te_gear.GearBuffer`, a
:class:`~gear_te_monitor.te_revolutions.RevolutionAssembler`): :class:`TeSpeedStream`
(batch by batch, as the ``EncoderIntervals`` messages arrive, settling revolutions as soon
as gear data cover them) and :func:`te_speed_revolutions` (a whole recording at once,
settled in one call of the vectorised core). On the same data they give bit-identical
revolutions (NaN positions included) and counters. :func:`gear_te_monitor.tsa.tsa` then
averages each angle over the revolutions where it is finite.
SI units throughout (s, rad, m, m/s); the module imports no ROS code.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import math

from numpy.typing import ArrayLike

from gear_te_monitor.te_core import sample_angles
from gear_te_monitor.te_edges import EdgeTrack, EncoderCounters, IntervalBatch
from gear_te_monitor.te_gear import GearBuffer
from gear_te_monitor.te_results import TeCounters, TeResult, TeRevolution
from gear_te_monitor.te_revolutions import RevolutionAssembler

PINION = "pinion"
GEAR = "gear"

# Gear batches buffered before the streaming path trims knots no pinion sample can need
# (trimming only bounds memory; results do not depend on it).
_GEAR_CHUNKS_BEFORE_TRIM = 8
_MAX_PENDING_REVOLUTIONS = 64  # default of TeSpeedStream


@dataclass(frozen=True)
class TeConfig:
    """What the TE computation runs with, validated once (both entry points use it).

    Attributes:
        pinion_radius: Pinion base radius R_p [m] (eq. 20).
        gear_radius: Gear base radius R_g [m] (eq. 20).
        lines_pinion: Pinion encoder lines per revolution.
        lines_gear: Gear encoder lines per revolution.
        reorder_window: Batches held back per encoder to put late ones in order.
        max_pending_revolutions: Revolutions the stream may hold while the gear lags.
        max_missing_fraction: Largest fraction of missing samples a revolution may have.

    Raises:
        ValueError: For a configuration the TE computation cannot run with.
    """

    pinion_radius: float
    gear_radius: float
    lines_pinion: int = 3600
    lines_gear: int = 3600
    reorder_window: int = 4
    max_pending_revolutions: int = _MAX_PENDING_REVOLUTIONS
    max_missing_fraction: float = 0.02

    def __post_init__(self) -> None:
        if not (self.pinion_radius > 0.0 and self.gear_radius > 0.0):
            raise ValueError("base radii must be positive")
        if self.lines_pinion < 1 or self.lines_gear < 1:
            raise ValueError("encoder lines must be >= 1")
        if self.reorder_window < 0 or self.max_pending_revolutions < 1:
            raise ValueError("reorder_window must be >= 0 and max_pending_revolutions >= 1")
        if not 0.0 <= self.max_missing_fraction < 1.0:
            raise ValueError("max_missing_fraction must be in [0, 1)")
        for name, kind in (("pinion_radius", float), ("gear_radius", float),
                           ("lines_pinion", int), ("lines_gear", int),
                           ("reorder_window", int), ("max_pending_revolutions", int),
                           ("max_missing_fraction", float)):
            object.__setattr__(self, name, kind(getattr(self, name)))

    def parts(self) -> tuple[TeCounters, EdgeTrack, EdgeTrack, GearBuffer, RevolutionAssembler]:
        """The parts both entry points compose, sharing one set of counters.

        Returns:
            (counters, pinion edge track, gear edge track, gear knot buffer, revolution
            assembler).
        """
        counters = TeCounters()
        pinion = EdgeTrack(self.lines_pinion, counters.pinion, self.reorder_window)
        gear = EdgeTrack(self.lines_gear, counters.gear, self.reorder_window)
        assembler = RevolutionAssembler(
            self.lines_pinion,
            counters,
            self.pinion_radius,
            self.gear_radius,
            max_missing_fraction=self.max_missing_fraction,
            max_pending_revolutions=self.max_pending_revolutions,
        )
        return counters, pinion, gear, GearBuffer(self.lines_gear), assembler


def _gear_offset(pinion: EdgeTrack, gear: EdgeTrack) -> float | None:
    """Gear internal time minus pinion internal time [s] (their first stamps), or None."""
    if pinion.stamp0 is None or gear.stamp0 is None:
        return None
    return gear.stamp0 - pinion.stamp0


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
    Stamps must be on the intervals' clock (contract: both rig time); they place the first
    batch of each encoder, bridge lost pulses, and are checked against the summed intervals
    (:meth:`stamp_disagreement_s`, :meth:`time_base_moved`; the caller decides).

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
        max_pending_revolutions: int = _MAX_PENDING_REVOLUTIONS,
        max_missing_fraction: float = 0.02,
    ) -> None:
        self._config = TeConfig(pinion_radius, gear_radius, lines_pinion, lines_gear,
                                reorder_window, max_pending_revolutions, max_missing_fraction)
        self.reset()

    @property
    def config(self) -> TeConfig:
        """The validated configuration (base radii [m], lines, windows)."""
        return self._config

    @property
    def pinion_radius(self) -> float:
        """Pinion base radius R_p [m]."""
        return self._config.pinion_radius

    @property
    def gear_radius(self) -> float:
        """Gear base radius R_g [m]."""
        return self._config.gear_radius

    @property
    def lines_pinion(self) -> int:
        """Pinion encoder lines."""
        return self._config.lines_pinion

    @property
    def lines_gear(self) -> int:
        """Gear encoder lines."""
        return self._config.lines_gear

    @property
    def max_pending_revolutions(self) -> int:
        """Revolutions held while the gear lags."""
        return self._config.max_pending_revolutions

    @property
    def max_missing_fraction(self) -> float:
        """Largest fraction of missing samples a revolution may have."""
        return self._config.max_missing_fraction

    def reset(self) -> None:
        """Forget all data and counters (e.g. after the encoder source restarted)."""
        self._c, self._p, self._g, self._gear, self._revs = self._config.parts()
        self._offset: float | None = None  # gear minus pinion internal time [s]

    # -- public API ----------------------------------------------------------------------

    @property
    def counters(self) -> TeCounters:
        """A snapshot (independent copy) of the counters."""
        return self._c.snapshot()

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
        return None if track is None else track.stamp_clock_ppm()

    def stamp_disagreement_s(self, encoder_id: str) -> float:
        """How far the encoder's newest stamp missed its summed intervals [s] (0: agreed).

        See :class:`gear_te_monitor.te_stamps.StampCheck`; NaN for an unknown encoder.
        """
        track = {PINION: self._p, GEAR: self._g}.get(encoder_id)
        return math.nan if track is None else track.stamps.disagreement_s

    def time_base_moved(self) -> tuple[str, float] | None:
        """(encoder, offset [s]) once an encoder's summed time left its stamps for good.

        The stream's time bases are then misaligned and stay so (issue 11 item 1); the
        caller restarts them (a new stream). None while both agree.
        """
        for name, track in ((PINION, self._p), (GEAR, self._g)):
            if track.stamps.moved_s is not None:
                return name, track.stamps.moved_s
        return None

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
            self._revs.add(self._p.push(first_pulse_index, stamp_s, intervals, pulses_per_rev))
        elif encoder_id == GEAR:
            self._gear.add(self._g.push(first_pulse_index, stamp_s, intervals, pulses_per_rev))
        else:
            self._c.unknown_encoder += 1
            return []
        self._absorbed()
        return self._settle(final=False)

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
        self._revs.add(self._p.flush())
        self._absorbed()
        self._gear.add(self._g.flush())
        self._absorbed()
        return self._settle(final=True)

    # -- composition -----------------------------------------------------------------------

    def _absorbed(self) -> None:
        """After a track's events were handed on: learn the offset, bound the gear knots."""
        if self._offset is None:  # fixed once both encoders have a first batch
            self._offset = _gear_offset(self._p, self._g)
        if self._gear.n_chunks > _GEAR_CHUNKS_BEFORE_TRIM:
            self._trim_gear()

    def _trim_gear(self) -> None:
        """Drop gear knots no pending or future pinion sample can need (bounds memory)."""
        t_keep = self._revs.first_pending_midpoint()
        if t_keep is None:
            t_keep = self._p.t_last
        cap = (self.max_pending_revolutions + 2) * self.lines_gear
        self._gear.trim(self._offset, t_keep, cap)

    def _settle(self, final: bool) -> list[TeRevolution]:
        """Settle what can be settled now; trim the gear knots after a settlement."""
        result = self._revs.settle(final, self._gear, self._offset, self._p.stamp0)
        if result is None:
            return []
        self._trim_gear()
        return result.revolutions()


# --------------------------------------------------------------------------------------------
# Offline
# --------------------------------------------------------------------------------------------


def _batch_fields(batch: IntervalBatch | Sequence) -> tuple[int, float, ArrayLike, int | None]:
    """(first_pulse_index, stamp_s, intervals, pulses_per_rev) of a batch object or tuple."""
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

    Composes the parts of :class:`TeSpeedStream`: the edge tracks take the batches one by
    one (validation, reordering, gaps, edge-time cumsum), then the revolution assembler
    settles every revolution in one pass of the TE core, so it gives exactly the revolutions
    and counters that feeding the same batches to a stream and calling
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
    config = TeConfig(  # max_pending_revolutions unused: the final settlement takes all
        pinion_radius, gear_radius, lines_pinion, lines_gear, reorder_window,
        max_missing_fraction=max_missing_fraction)
    counters, pinion_track, gear_track, gear_knots, revolutions = config.parts()
    for batch in pinion_batches:
        revolutions.add(pinion_track.push(*_batch_fields(batch)))
    for batch in gear_batches:
        gear_knots.add(gear_track.push(*_batch_fields(batch)))
    revolutions.add(pinion_track.flush())
    gear_knots.add(gear_track.flush())
    offset = _gear_offset(pinion_track, gear_track)
    result = revolutions.settle(True, gear_knots, offset, pinion_track.stamp0)
    return TeResult.empty(int(lines_pinion), counters.snapshot()) if result is None else result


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

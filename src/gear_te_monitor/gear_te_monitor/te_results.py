"""Results of the TE-speed computation: revolutions of eq. 20 and the counters (step 4 output).

A :class:`TeRevolution` is one complete pinion revolution of TE speed (paper eq. 20, Fig. 5),
sample i at pinion angle (i + 1/2) * 2*pi/lines from the index mark; a :class:`TeResult`
holds many as arrays. :class:`TeCounters` accounts for the input quality of both encoders
(:class:`~gear_te_monitor.te_edges.EncoderCounters`) and for the fate of every revolution
(:mod:`gear_te_monitor.te_revolutions`). SI units (s, rad/s, m/s).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from gear_te_monitor.te_edges import EncoderCounters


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
            intervals (see :class:`~gear_te_monitor.te.TeSpeedStream`).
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

    def snapshot(self) -> TeCounters:
        """An independent copy of the counters."""
        # Every field is an int except the two EncoderCounters: three shallow copies make a
        # deep one, 4x faster than copy.deepcopy (this runs once per settle).
        out = copy.copy(self)
        out.pinion = copy.copy(self.pinion)
        out.gear = copy.copy(self.gear)
        return out


@dataclass(frozen=True)
class TeRevolution:
    """One complete pinion revolution of TE speed (paper eq. 20, Fig. 5).

    Attributes:
        revolution: Pinion revolution number, first_pulse_index // lines of its first pulse.
        start_time_s: Rig time of its index pulse (edge revolution * lines) [s]. If that
            edge itself was lost, its time is interpolated linearly across the gap.
        mean_speed_rad_s: Mean pinion speed over the revolution, 2*pi / duration [rad/s].
        te_speed: TE speed [m/s], shape (lines,), sample i at pinion angle (i + 1/2) *
            2*pi/lines rad from the index mark (see
            :func:`~gear_te_monitor.te_core.sample_angles`). Missing samples (lost or bad
            pinion interval, gear interpolation across lost or bad gear intervals) are NaN;
            there are at most max_missing_fraction * lines of them.
        n_missing: Number of NaN samples in te_speed.
    """

    revolution: int
    start_time_s: float
    mean_speed_rad_s: float
    te_speed: NDArray[np.float64]
    n_missing: int = 0


def _no_missing() -> NDArray[np.int64]:
    """Default TeResult.n_missing: no revolutions."""
    return np.empty(0, dtype=np.int64)


@dataclass
class TeResult:
    """Revolutions of TE speed from a whole recording (see ``te.te_speed_revolutions``).

    Attributes:
        te_speed: (R, lines) TE speed [m/s]; row r at pinion angles
            :func:`~gear_te_monitor.te_core.sample_angles`; missing samples are NaN (see
            :class:`TeRevolution`).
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

    @classmethod
    def empty(cls, lines: int, counters: TeCounters) -> TeResult:
        """No revolutions (shape (0, lines)), with the given counters."""
        empty = np.empty(0)
        return cls(
            np.empty((0, lines)),
            np.empty(0, np.int64),
            empty,
            empty,
            counters,
            np.empty(0, np.int64),
        )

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


__all__ = ["TeCounters", "TeResult", "TeRevolution"]

"""The ``te_tsa`` stage: encoder batches to TE speed, the TSA and its statistics, ROS-free.

``encoder batches -> TE speed (eq. 20, te) -> TSA over the last N revolutions (tsa)``, with
the noise the diagnosis needs (the TSA's per-order noise power,
``tooth_scores.order_noise_power``; the long detection average's statistics,
``detection.long_statistics``), the input's faults (lines per revolution, speed ratio,
persistent pulse loss) and the restarts of the average (implausible batches, stamps that
disagree with the summed intervals, a speed step: :mod:`gear_te_monitor.restarts`). Each
update is one :class:`~gear_msgs_py.tsa_snapshot.TsaSnapshot`, a sufficient statistic: the
diagnoser stage (:mod:`gear_te_monitor.diagnoser_stage`) needs nothing else.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

import numpy as np

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.tsa_snapshot import (
    STATUS_COLLECTING,
    STATUS_FAULT,
    STATUS_OK,
    TsaSnapshot,
)
from gear_te_monitor.analysis import MonitorSettings
from gear_te_monitor.depth_average import long_revolutions, rig_timing_noise, window_mean
from gear_te_monitor.detection import (
    OrderAccumulator,
    long_average_revolutions,
    long_statistics,
)
from gear_te_monitor.operating_point import resolve_power
from gear_te_monitor.restarts import RestartState, implausible_reason, speed_changed
from gear_te_monitor.speed_ratio import RatioWindow
from gear_te_monitor.te import TeRevolution, TeSpeedStream, sample_angles
from gear_te_monitor.tooth_scores import order_noise_power, spectral_noise_power
from gear_te_monitor.tooth_template import template_order
from gear_te_monitor.tsa import TsaAccumulator

if TYPE_CHECKING:
    from gear_rig.rig import Rig

LOSS_WINDOW_BATCHES = 200
"""Batches over which pulse loss counts as persistent (about 3.6 s at 1800 per batch)."""
RESTART_REVOLUTIONS = 10
"""A pulse index this many revolutions behind the delivered data means a source restart."""


@dataclass
class InputHealth:
    """What the pipeline knows about its input, for FAULT decisions and reporting."""

    lines_mismatch: str = ''
    speed_ratio: float = math.nan
    recent_pulse_loss: float = 0.0
    bad_messages: int = 0


class TeTsaStage:
    """Streaming TE speed and TSA from EncoderIntervals batches, with the input's faults.

    The ``te_tsa`` node's half of the chain: it feeds the batches (:meth:`feed`), restarts
    the average on implausible or mixed data (:mod:`gear_te_monitor.restarts`), watches the
    input (lines, speed ratio, pulse loss, :meth:`fault_reason`) and reduces each update to
    a :class:`~gear_msgs_py.tsa_snapshot.TsaSnapshot` (:meth:`snapshot`): the TSA, its
    noise and the long detection statistics, everything the diagnosis needs.

    Args:
        rig: Rig description (gear_rig.rig.Rig): teeth, base radii, encoder lines, zones.
        settings: Chain settings (the TSA's: revolutions, update_every, band, detection
            revolutions, input fault limits).
    """

    def __init__(self, rig: Rig, settings: MonitorSettings = MonitorSettings()  # noqa: B008 (frozen)
                 ) -> None:
        from gear_rig.geometry import contact_zones

        geom = rig.geometry
        self.rig = rig
        self.settings = settings
        self.n_teeth = geom.N1
        self.ratio_nominal = geom.N2 / geom.N1
        self.lines = rig.encoder.lines
        self.zones = contact_zones(geom)
        self.angles = sample_angles(self.lines)
        self._radii = (geom.rb1, geom.rb2)
        self.reset()

    def reset(self) -> None:
        """Restart the averaging and forget the input history (e.g. after a gear change)."""
        self.te = TeSpeedStream(*self._radii, self.lines, self.lines)
        self.accumulator = TsaAccumulator(self.settings.revolutions, self.lines)
        self.detector = OrderAccumulator(  # two hunting periods behind a baseline
            max(long_average_revolutions(self.settings.detect_revolutions, self.rig), 1),
            np.arange(self.settings.max_order(self.n_teeth) + 1))
        self._speeds: deque = deque(maxlen=self.settings.revolutions)
        self._held: TeRevolution | None = None  # newest revolution, averaged after the next
        self._since_update = 0
        self._ratio = RatioWindow()  # the speed ratio over the last second of edges
        # (received, lost) pulse totals after each of the last LOSS_WINDOW_BATCHES batches.
        self._loss_history: deque = deque(maxlen=LOSS_WINDOW_BATCHES)
        self.health = InputHealth()
        self.last_revolution: TeRevolution | None = None
        self._metrics: dict | None = None
        self._metrics_age = 0
        self._ends: dict = {'pinion': None, 'gear': None}
        self.source_restarts = getattr(self, 'source_restarts', 0)
        # issue 11 items 1, 4, 5 (gear_te_monitor.restarts): counts kept, reason cleared
        self.restarts = getattr(self, 'restarts', None) or RestartState()
        self.restarts.full_again()

    # -- restarts of the average (issue 11 items 1, 4, 5; gear_te_monitor.restarts) -------

    def _implausible(self, batch: EncoderBatch) -> str | None:
        """Why ``batch`` cannot come from the rig (a lines mismatch is reported apart)."""
        reason = implausible_reason(batch, self.rig) if batch.pulses_per_rev == self.lines \
            else None
        self.restarts.implausible_batches += bool(reason)
        return reason

    def _refuse(self, batch: EncoderBatch, reason: str) -> None:
        """Refuse an implausible batch: its intervals count as bad, the next is bridged."""
        end = self._ends.get(batch.encoder_id)
        if end is not None and abs(batch.first_pulse_index - end) <= RESTART_REVOLUTIONS \
                * self.lines:
            self.te.feed(batch.encoder_id, batch.first_pulse_index, batch.stamp_s,
                         np.full(len(batch.intervals), math.nan), batch.pulses_per_rev)
        self._restart_average(reason)

    def _time_base_fault(self, encoder_id: str) -> bool:
        """Restart the average on a disagreeing stamp, also the TE on a moved time base."""
        moved, miss = self.te.time_base_moved(), self.te.stamp_disagreement_s(encoder_id)
        if moved is not None:  # new time bases from the next batches' stamps
            self.te, self._ratio = TeSpeedStream(*self._radii, self.lines, self.lines), \
                RatioWindow()
            self._restart_average(self.restarts.time_base_moved(*moved))
        elif miss != 0.0:
            self._restart_average(self.restarts.stamp_disagreed(encoder_id, miss))
        return moved is not None or miss != 0.0

    def _restart_average(self, reason: str = '') -> None:
        """Start a new TSA; with a ``reason``, FAULT with it until the TSA is full again."""
        self.accumulator = TsaAccumulator(self.settings.revolutions, self.lines)
        self.detector.reset()  # the long detection average holds the same revolutions
        self._speeds.clear()
        self._held = None
        self._since_update = max(self._since_update, 1)  # the news is due
        if reason:
            self.restarts.fault(reason)

    def _restart_on_speed_change(self, rev: TeRevolution, held: TeRevolution | None) -> bool:
        """Start a new average if ``rev``'s speed leaves the average's operating point.

        Reference: the average's mean speed, else the ``held`` revolution's. True when it
        restarted: ``rev`` and ``held`` both touch the change and are left out.
        """
        to_rpm = 60.0 / (2.0 * math.pi)
        ref = self.speed_rpm if self._speeds or held is None else held.mean_speed_rad_s * to_rpm
        rpm = rev.mean_speed_rad_s * to_rpm
        if not speed_changed(ref, rpm, self.power_w):
            return False
        self._restart_average()
        self.restarts.speed_step(ref, rpm)
        return True

    # -- input ---------------------------------------------------------------------------

    def feed(self, batch: EncoderBatch) -> list[TeRevolution]:
        """Process one batch; returns the pinion revolutions it completed (oldest first).

        A batch whose pulse index lies more than ``RESTART_REVOLUTIONS`` revolutions behind
        what its encoder already delivered means the source restarted (a bridge or sim came
        back and counts from 0 again): the averaging restarts with it, and it is counted.
        """
        implausible = self._implausible(batch)  # issue 11 item 5
        if implausible:
            self._refuse(batch, implausible)
            return []
        end = self._ends.get(batch.encoder_id)
        if end is not None and batch.first_pulse_index + RESTART_REVOLUTIONS * self.lines < end:
            restarts = self.source_restarts + 1
            self.reset()
            self.source_restarts = restarts
        if batch.encoder_id in self._ends:
            self._ends[batch.encoder_id] = max(self._ends[batch.encoder_id] or 0,
                                               batch.end_pulse_index)
        if batch.pulses_per_rev != self.lines:
            self.health.lines_mismatch = (
                f'{batch.encoder_id} encoder reports {batch.pulses_per_rev} lines per '
                f'revolution, the rig has {self.lines}')
        revs = self.te.feed(batch.encoder_id, batch.first_pulse_index, batch.stamp_s,
                            batch.intervals, batch.pulses_per_rev)
        if self._time_base_fault(batch.encoder_id):  # issue 11 item 1
            return []
        self._ratio.record(batch)
        c = self.te.counters
        self._loss_history.append((c.pinion.pulses + c.gear.pulses,
                                   c.pinion.pulses_lost + c.gear.pulses_lost))
        for rev in revs:  # issue 11 item 4: a revolution is averaged once its successor
            held, self._held = self._held, rev  # shows no speed change
            if self._restart_on_speed_change(rev, held):
                self._held = None
            elif held is not None:
                self._average(held)
        return revs

    def _average(self, rev: TeRevolution) -> None:
        """Add one revolution to the TSA."""
        self.accumulator.add(rev.te_speed)
        if self.settings.detect_revolutions > 0:
            self.detector.add(rev.te_speed, rev.mean_speed_rad_s)
        self._speeds.append(rev.mean_speed_rad_s)
        self._since_update, self.last_revolution = self._since_update + 1, rev

    def recent_speed_ratio(self) -> float:
        """Pinion/gear speed ratio over the last second of edges (NaN: too little).

        :meth:`gear_te_monitor.speed_ratio.RatioWindow.ratio`.
        """
        return self._ratio.ratio()

    def count_bad_message(self) -> None:
        """Count a message that could not be used at all (wrong type, wrong encoder id)."""
        self.health.bad_messages += 1

    # -- state ---------------------------------------------------------------------------

    @property
    def update_due(self) -> bool:
        """True when ``update_every`` revolutions arrived since the last diagnosis."""
        return self._since_update >= self.settings.update_every

    @property
    def speed_rpm(self) -> float:
        """Mean pinion speed over the averaged revolutions [rpm] (NaN before any)."""
        return float(np.mean(self._speeds)) * 60.0 / (2.0 * math.pi) if self._speeds \
            else math.nan

    @property
    def power_w(self) -> float:
        """The load the depth curves must be simulated at [W].

        ``settings.power_w``, or the rig's ``operation.power`` when that is <= 0.
        """
        return resolve_power(self.rig, self.settings.power_w)

    def fault_reason(self) -> str:
        """Why the input is broken, or '' when it is usable.

        Lines per revolution, unknown encoder ids, the speed ratio over the recent window
        (:meth:`recent_speed_ratio`, so an error shows whatever came before) and
        persistent pulse loss.
        """
        h = self.health
        if h.lines_mismatch:
            return h.lines_mismatch
        c = self.te.counters
        if c.unknown_encoder and c.unknown_encoder >= c.pinion.batches:
            return f'{c.unknown_encoder} batches with an unknown encoder_id'
        ratio = self.recent_speed_ratio()
        if math.isfinite(ratio):
            h.speed_ratio = ratio
            if abs(ratio / self.ratio_nominal - 1.0) > self.settings.speed_ratio_tolerance:
                return (f'speed ratio pinion/gear {ratio:.4f} contradicts the teeth counts '
                        f'({self.rig.gear.teeth}/{self.rig.pinion.teeth} = '
                        f'{self.ratio_nominal:.4f})')
        if self._loss_history:
            g0, l0 = self._loss_history[0]
            got, lost = self._loss_history[-1]
            span = (got - g0) + (lost - l0)
            if span >= 2 * self.lines:
                h.recent_pulse_loss = (lost - l0) / span
            if span >= 2 * self.lines and h.recent_pulse_loss > self.settings.max_pulse_loss:
                return (f'persistent pulse loss {100 * h.recent_pulse_loss:.2f} % '
                        f'(limit {100 * self.settings.max_pulse_loss:g} %)')
        return ''

    def counters(self) -> dict:
        """Input counters for the diagnosis KeyValues."""
        c = self.te.counters
        return {
            'lost_pulses': c.pinion.pulses_lost + c.gear.pulses_lost,
            'pulse_loss_fraction': c.pulse_loss_fraction,
            'revolutions_emitted': c.revolutions_emitted,
            'revolutions_with_missing': c.revolutions_with_missing,
            'samples_missing': c.samples_missing,
            'dropped_revolutions': c.revolutions_dropped,
            'bad_intervals': c.pinion.bad_intervals + c.gear.bad_intervals,
            'duplicate_batches': c.pinion.duplicate_batches + c.gear.duplicate_batches,
            'out_of_order_batches': c.pinion.out_of_order_batches + c.gear.out_of_order_batches,
            'bad_messages': self.health.bad_messages + c.faults,
            'speed_ratio': self.health.speed_ratio,
            'source_restarts': self.source_restarts,
            **self.restarts.counters(),
        }

    def snapshot(self, stamp_s: float = 0.0, final: bool = True) -> TsaSnapshot:
        """The update now: FAULT, COLLECTING, or the usable TSA with its statistics.

        The newest revolution enters the TSA only once the next one shows no speed change
        (:meth:`_restart_on_speed_change`); ``final`` (the data end here, as in
        ``diagnose``) averages it now, and the live node passes False. A FAULT's reason
        is the diagnosis line ("input fault: <reason>"); while the TSA refills after a
        restart with a reason, FAULT until it is full again.
        """
        if final:
            self.finish()
        self._since_update = 0
        n, need = self.accumulator.count, self.settings.revolutions
        reason = self.fault_reason()
        if reason:
            return self.fault_snapshot(reason, stamp_s)
        if n >= need:
            self.restarts.full_again()
        elif self.restarts.reason:  # issue 11 items 1, 5: FAULT until the TSA is full again
            return self.fault_snapshot(
                f'{self.restarts.reason}; average restarted, {n}/{need} revolutions', stamp_s)
        if n < need:
            note = f'{self.restarts.speed_note}, ' if self.restarts.speed_note else ''
            return self._snapshot(STATUS_COLLECTING, f'{note}collecting {n}/{need} revolutions',
                                  stamp_s)
        snap = self._snapshot(STATUS_OK, '', stamp_s)
        snap.tsa = np.array(self.accumulator.mean, dtype=np.float64)
        top = template_order(self.settings.max_order(self.n_teeth), self.lines)
        # The long average holds the same revolutions' spectra (both are fed in _average):
        # no revolution is transformed twice; without them, the TSA's own revolutions.
        spectra = self.detector.newest(n, top)
        snap.noise_power = (order_noise_power(self.accumulator.revolutions, self.n_teeth, top)
                            if spectra is None else
                            spectral_noise_power(spectra, self.n_teeth, top))
        snap.detection = long_statistics(self.detector, self.rig,
                                         self.settings.max_order(self.n_teeth), self.lines)
        snap.held_revolutions = self.held_revolutions
        n_long = long_revolutions(snap.speed_rpm, n, snap.held_revolutions,
                                  self.settings.max_order(self.n_teeth), self.lines,
                                  rig_timing_noise(self.rig))
        if n_long > n:  # the depth's rule wants more than the TSA (depth_average)
            snap.depth_revolutions = n_long
            snap.depth_window = window_mean(self.detector, n_long)
        return snap

    def finish(self) -> None:
        """The data end here: average the held newest revolution now.

        What ``snapshot(final=True)`` does first; an offline caller that asks for the
        curves (``MonitorPipeline.operating_point``) before the snapshot calls it first, so
        the curves are those of the revolutions the diagnosis averages.
        """
        if self._held is not None:
            self._average(self._held)
            self._held = None

    @property
    def held_revolutions(self) -> int:
        """Revolutions the long detection average holds (0 when it is off)."""
        return int(self.detector.count) if self.settings.detect_revolutions > 0 else 0

    def fault_snapshot(self, reason: str, stamp_s: float = 0.0,
                       prefix: str = 'input fault') -> TsaSnapshot:
        """A FAULT update with its one-line reason ("<prefix>: <reason>"); never raises.

        For the stage's own input faults and for faults the node learns otherwise (one
        encoder silent, an internal error); a broken state gives NaN speed, 0 revolutions
        and no counters.
        """
        try:
            return self._snapshot(STATUS_FAULT, f'{prefix}: {reason}', stamp_s)
        except Exception:  # noqa: BLE001 - the FAULT must be reportable whatever broke
            return TsaSnapshot(stamp_s=stamp_s, status=STATUS_FAULT,
                               reason=f'{prefix}: {reason}', **self._identity())

    def _identity(self) -> dict:
        """The snapshot fields that identify the rig and the statistics."""
        return {'rig_id': self.rig.rig_id, 'lines': int(self.lines),
                'pinion_teeth': int(self.rig.pinion.teeth), 'gear_teeth': int(self.rig.gear.teeth),
                'max_order': int(self.settings.max_order(self.n_teeth)),
                'revolutions_target': int(self.settings.revolutions)}

    def _snapshot(self, status: int, reason: str, stamp_s: float) -> TsaSnapshot:
        """A snapshot without TSA: state, speed, counters and the newest revolution."""
        rev = self.last_revolution
        end = math.nan if rev is None else rev.start_time_s + 2.0 * math.pi \
            / rev.mean_speed_rad_s
        return TsaSnapshot(stamp_s=stamp_s, status=status, reason=reason,
                           revolutions=int(self.accumulator.count),
                           speed_rpm=float(self.speed_rpm),
                           last_revolution=-1 if rev is None else int(rev.revolution),
                           last_revolution_end_s=float(end),
                           recent_pulse_loss=float(self.health.recent_pulse_loss),
                           counters=self.counters(), **self._identity())

"""The monitor's signal chain from encoder batches to a diagnosis, ROS-free.

``encoder batches -> TE speed (eq. 20, te) -> TSA over the last N revolutions (tsa) ->
moving average, crack zone (eqs. 21-23, localiser) and tooth (matched model signature,
tooth_scores) -> indicators (eqs. 24-28) -> depth by inversion of the curves (estimator)``.

:func:`gear_te_monitor.analysis.analyse` turns one TSA into a diagnosis; :class:`MonitorPipeline`
feeds it from a stream of batches, as the ``monitor`` node and the offline ``diagnose`` CLI
both do, and watches the input for faults (lines per revolution, speed ratio, persistent
pulse loss).
It restarts the average rather than diagnose mixed data (implausible batches, stamps that
disagree with the summed intervals, a speed step: :mod:`gear_te_monitor.restarts`).
When the live monitor diagnoses and publishes (rate limit, heartbeat, stale input, one
encoder silent, internal errors) is :mod:`gear_te_monitor.update_policy`'s.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

import numpy as np

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.estimate import (
    COLLECTING,
    FAULT,
    CrackEstimate,
)
from gear_te_monitor.analysis import (  # re-exported: the chain's one-TSA step
    FLAG_CODES,
    POOR_CALIBRATION_FLAG,
    Analysis,
    MonitorSettings,
    analyse,
    calibration_code,
    depth_note,
    fill_depth,
    with_calibration,
)
from gear_te_monitor.depth_average import (
    TSA,
    DepthAverage,
    depth_average,
    depth_tsa,
    healthy_model_tsa,
)
from gear_te_monitor.detection import (
    OrderAccumulator,
    long_detection,
)
from gear_te_monitor.estimator import IndicatorCurves
from gear_te_monitor.operating_point import (
    OperatingPoint,
    choose_operating_point,
    keeps_curves,
    nominal_operating_point,
    resolve_power,
    speed_problem,
)
from gear_te_monitor.restarts import RestartState, implausible_reason, speed_changed
from gear_te_monitor.speed_ratio import RatioWindow
from gear_te_monitor.te import TeRevolution, TeSpeedStream, sample_angles
from gear_te_monitor.tooth_scores import order_noise_power
from gear_te_monitor.tsa import TsaAccumulator

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_te_monitor.tooth_scores import SignatureTemplate

__all__ = ['FLAG_CODES', 'POOR_CALIBRATION_FLAG', 'Analysis', 'InputHealth', 'MonitorPipeline',
           'MonitorSettings', 'analyse', 'calibration_code', 'depth_note', 'fill_depth',
           'with_calibration']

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


class MonitorPipeline:
    """Streaming chain from EncoderIntervals batches to diagnoses (node and CLI share it).

    Depth curves are valid at one operating point only (:mod:`gear_te_monitor.operating_point`):
    the pipeline inverts them only while the measured speed (:attr:`speed_rpm`) and the load
    (``settings.power_w``) are those the curves were simulated for
    (:func:`~gear_te_monitor.operating_point.keeps_curves`); otherwise the diagnosis has no
    depth and its message says which curves are missing ("depth: curves for 1500 rpm not
    ready yet"). :meth:`operating_point` is the operating point whose curves it needs;
    :meth:`set_curves` hands them over.

    Args:
        rig: Rig description (gear_rig.rig.Rig): teeth, base radii, encoder lines, zones.
        settings: Chain settings.
        curves: Indicator curves for the depth estimate (may be set later).
        curves_op: The operating point ``curves`` were simulated at; None = the rig file's
            speed at the settings' load (curves built for ``rig`` as given).
    """

    def __init__(self, rig: Rig, settings: MonitorSettings = MonitorSettings(),  # noqa: B008 (frozen)
                 curves: IndicatorCurves | None = None,
                 curves_op: OperatingPoint | None = None) -> None:
        from gear_rig.geometry import contact_zones

        geom = rig.geometry
        self.rig = rig
        self.settings = settings
        if curves is not None and curves_op is None:
            curves_op = OperatingPoint(nominal_operating_point(rig).pinion_speed_rpm,
                                       self.power_w)
        # One attribute, replaced whole: a loader thread's set_curves never pairs the
        # curves of one operating point with another's.
        self._curves: tuple[IndicatorCurves | None, OperatingPoint | None] = (curves, curves_op)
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
        self.detector = OrderAccumulator(max(self.settings.detect_revolutions, 1),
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

    def operating_point(self, reference: OperatingPoint | None = None
                        ) -> OperatingPoint | None:
        """The operating point whose curves the current TSA needs; None before any revolution.

        The measured speed's bin at :attr:`power_w`, or ``reference`` (default: the curves in
        use) while that still serves the speed
        (:func:`~gear_te_monitor.operating_point.choose_operating_point`). The speed may lie
        outside the model's range (:func:`~gear_te_monitor.operating_point.speed_problem`).
        """
        speed = self.speed_rpm
        if not math.isfinite(speed):
            return None
        curves, curves_op = self._curves
        ref = curves_op if reference is None and curves is not None else reference
        return choose_operating_point(ref, speed, self.power_w).with_average(
            *self._curves_average())

    def depth_average(self) -> DepthAverage:
        """Which TSA the depth inverts now, and its curves' average (``depth_average``)."""
        return depth_average(self.rig, self.speed_rpm, self.settings.revolutions,
                             self.detector if self.settings.detect_revolutions > 0 else None,
                             self.settings.max_order(self.n_teeth), self.lines)

    def _curves_average(self) -> tuple[int, bool]:
        """``OperatingPoint.average`` of the curves the depth needs now."""
        avg = self.depth_average()
        return (0 if avg.method == TSA else avg.curves_revolutions), avg.corrected

    @property
    def curves(self) -> IndicatorCurves | None:
        """The depth curves in use (None: none yet)."""
        return self._curves[0]

    @property
    def curves_op(self) -> OperatingPoint | None:
        """The operating point :attr:`curves` were simulated at."""
        return self._curves[1]

    def set_curves(self, curves: IndicatorCurves | None, op: OperatingPoint | None) -> None:
        """Use ``curves``, simulated at ``op``, from the next diagnosis on (thread-safe)."""
        self._curves = (curves, op)

    def depth_curves(self) -> tuple[IndicatorCurves | None, OperatingPoint | None, str]:
        """The curves to invert now and their operating point, or None, None and why not.

        Never curves of another operating point than the measured one. The note is the
        message's ``depth:`` text ("curves for 1500 rpm not ready yet").
        """
        speed = self.speed_rpm
        curves, curves_op = self._curves
        if curves is not None and keeps_curves(curves_op, speed, self.power_w) \
                and curves_op.average == self._curves_average():
            return curves, curves_op, ''
        if not math.isfinite(speed):
            return None, None, 'curves not ready yet'
        op = self.operating_point()
        problem = speed_problem(op.pinion_speed_rpm)
        if problem:
            return None, None, f'no curves: {problem}'
        load = '' if op.power_w == self.rig.operation.power else f', {op.power_w:g} W'
        return None, None, f'curves for {op.pinion_speed_rpm:g} rpm{load} not ready yet'

    def tooth_template(self) -> SignatureTemplate | None:
        """The model's crack signature at the measured operating point (model.md 6.1)."""
        from gear_te_monitor.tooth_template import template_at

        order = self.settings.max_order(self.n_teeth)
        return template_at(self.rig, self.operating_point(),
                           order if 0 < order < self.lines // 2 else self.lines // 2 - 1)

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

    def evaluate(self, stamp_s: float = 0.0, final: bool = True) -> Analysis:
        """The diagnosis now: FAULT, COLLECTING, or the analysis of the current TSA.

        The estimate carries the rig's calibration state (:func:`with_calibration`).
        The newest revolution enters the TSA only once the next one shows no speed change
        (:meth:`_restart_on_speed_change`); ``final`` (the data end here, as in ``diagnose``)
        averages it now, and the live monitor passes False.
        """
        if final:
            self.finish()
        return with_calibration(self._evaluate(stamp_s), self.rig)

    def finish(self) -> None:
        """The data end here: average the held newest revolution now.

        What ``evaluate(final=True)`` does first; an offline caller that asks for the
        curves (:meth:`operating_point`) before evaluating calls it first, so the curves
        are those of the revolutions the diagnosis averages.
        """
        if self._held is not None:
            self._average(self._held)
            self._held = None

    def fault_analysis(self, reason: str, stamp_s: float = 0.0,
                       prefix: str = 'input fault') -> Analysis:
        """A FAULT diagnosis with its one-line ``reason`` ("input fault: <reason>").

        Used for the pipeline's own input faults and by the node for faults it learns
        otherwise (one encoder silent, an internal error); it never raises on a broken
        pipeline state (speed and revolutions are then NaN and 0).
        """
        try:
            n, speed = int(self.accumulator.count), float(self.speed_rpm)
        except Exception:  # noqa: BLE001 - the FAULT must be reportable whatever broke
            n, speed = 0, math.nan
        est = CrackEstimate(state=FAULT, revolutions=n, pinion_speed_rpm=speed,
                            stamp_s=stamp_s)
        return with_calibration(Analysis(est, f'{prefix}: {reason}'), self.rig)

    def _evaluate(self, stamp_s: float) -> Analysis:
        """:meth:`evaluate` before the calibration state is added."""
        self._since_update = 0
        n, need = self.accumulator.count, self.settings.revolutions
        reason = self.fault_reason()
        if reason:
            return self.fault_analysis(reason, stamp_s)
        if n >= need:
            self.restarts.full_again()
        elif self.restarts.reason:  # issue 11 items 1, 5: FAULT until the TSA is full again
            return self.fault_analysis(
                f'{self.restarts.reason}; average restarted, {n}/{need} revolutions', stamp_s)
        if n < need:
            est = CrackEstimate(state=COLLECTING, revolutions=n,
                                pinion_speed_rpm=self.speed_rpm, stamp_s=stamp_s)
            note = f'{self.restarts.speed_note}, ' if self.restarts.speed_note else ''
            return Analysis(est, f'{note}collecting {n}/{need} revolutions')
        reuse = None
        if self._metrics is not None and self._metrics_age < self.settings.metrics_every - 1:
            reuse, self._metrics_age = self._metrics, self._metrics_age + 1
        curves, curves_op, note = self.depth_curves()
        power = curves_op.power_w if curves_op is not None else self.power_w
        template = self.tooth_template()
        noise = (order_noise_power(self.accumulator.revolutions, self.n_teeth,
                                   template.max_order) if template is not None else None)
        detection, long_tsa = long_detection(self.detector, self.rig, template,
                                             self.settings.max_order(self.n_teeth),
                                             self.lines, self.settings.detect_false_alarm)
        avg = self.depth_average()
        depth_x = None
        if avg.method != TSA and curves is not None:
            model0 = healthy_model_tsa(self.rig, curves_op) if avg.corrected else None
            depth_x = depth_tsa(avg, self.detector, self.rig, self.lines, model0)
        a = analyse(self.accumulator.mean, self.n_teeth, self.zones, self.settings,
                    curves, n, self.speed_rpm, stamp_s, metrics=reuse, missing_depth=note,
                    power_w=power, template=template, noise_power=noise,
                    detection=detection, locate_x=long_tsa, depth_x=depth_x)
        a.depth_average = avg
        if reuse is None:
            self._metrics, self._metrics_age = a.metrics, 0
        return a

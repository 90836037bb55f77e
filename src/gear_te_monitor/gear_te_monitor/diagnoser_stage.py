"""The diagnoser stage: one TSA snapshot to one diagnosis, ROS-free.

``TsaSnapshot (te_tsa_stage) -> curves at the operating point, tooth template, detection
decision (detection.long_decision) -> analysis.analyse (zone eqs. 21-23, tooth, indicators
eqs. 24-28, depth by inversion of the curves)``, with the rig's calibration state
(:func:`~gear_te_monitor.analysis.with_calibration`). It owns the depth curves and the
calibration; the ``diagnoser`` node, the composed ``monitor`` and ``diagnose`` on a
recording of ``gear/tsa`` all diagnose through it. A snapshot from another rig (rig id,
lines, teeth), taken with another band or TSA length than this stage's curves, or
malformed, is a FAULT with that reason and no depth (:meth:`DiagnoserStage.mismatch`).
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gear_msgs_py.estimate import COLLECTING, FAULT, CrackEstimate
from gear_msgs_py.tsa_snapshot import (
    STATUS_COLLECTING,
    STATUS_FAULT,
    STATUS_OK,
    TsaSnapshot,
)
from gear_te_monitor.analysis import Analysis, MonitorSettings, analyse, with_calibration
from gear_te_monitor.depth_average import (
    PERIOD,
    TSA,
    DepthAverage,
    depth_average,
    depth_tsa,
    healthy_model_tsa,
)
from gear_te_monitor.detection import long_decision
from gear_te_monitor.operating_point import (
    OperatingPoint,
    choose_operating_point,
    keeps_curves,
    nominal_operating_point,
    resolve_power,
    speed_problem,
)
from gear_te_monitor.tooth_template import template_order

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_te_monitor.estimator import IndicatorCurves
    from gear_te_monitor.tooth_scores import SignatureTemplate


KEPT_CURVES = 3
"""Curve sets of one speed bin and load a stage keeps (its depth's averages: the short one,
the whole-period one, one more while a setting changes)."""


class DiagnoserStage:
    """Snapshot to diagnosis; holds the depth curves of one operating point at a time.

    Depth curves are valid at one operating point only (:mod:`gear_te_monitor.operating_point`):
    they are inverted only while the snapshot's speed and the load (``settings.power_w``)
    are those the curves were simulated for
    (:func:`~gear_te_monitor.operating_point.keeps_curves`); otherwise the diagnosis has no
    depth and its message says which curves are missing ("depth: curves for 1500 rpm not
    ready yet"). :meth:`operating_point` is the operating point whose curves it needs;
    :meth:`set_curves` hands them over (thread-safe).

    Args:
        rig: Rig description (teeth, lines, contact zones, calibration).
        settings: Chain settings (the diagnoser's: thresholds, load, false alarm; the band
            and TSA length must match the snapshots').
        curves: Indicator curves for the depth estimate (may be set later).
        curves_op: The operating point ``curves`` were simulated at; None = the rig file's
            speed at the settings' load.
    """

    def __init__(self, rig: Rig, settings: MonitorSettings = MonitorSettings(),  # noqa: B008 (frozen)
                 curves: IndicatorCurves | None = None,
                 curves_op: OperatingPoint | None = None) -> None:
        from gear_rig.geometry import contact_zones

        self.rig = rig
        self.settings = settings
        self.n_teeth = rig.geometry.N1
        self.lines = rig.encoder.lines
        self.zones = contact_zones(rig.geometry)
        if curves is not None and curves_op is None:
            curves_op = OperatingPoint(nominal_operating_point(rig).pinion_speed_rpm,
                                       self.power_w)
        # One attribute, replaced whole: a loader thread's set_curves never pairs the
        # curves of one operating point with another's.
        self._curves: tuple[IndicatorCurves | None, OperatingPoint | None] = (curves, curves_op)
        # The newest sets handed over, newest first (also replaced whole): the short
        # average's curves stay usable while the whole-period ones are built.
        self._kept: tuple[tuple[IndicatorCurves, OperatingPoint], ...] = (
            ((curves, curves_op),) if curves is not None and curves_op is not None else ())
        self.speed_rpm = math.nan
        """Speed of the last snapshot diagnosed [rpm] (NaN before any)."""
        self.last: TsaSnapshot | None = None
        """The last snapshot diagnosed."""
        self.reset()

    def reset(self) -> None:
        """Forget the metrics kept between diagnoses (a new TSA stream)."""
        self._metrics: dict | None = None
        self._metrics_age = 0

    # -- operating point and curves -------------------------------------------------------

    @property
    def power_w(self) -> float:
        """The load the depth curves are simulated at [W]: ``settings.power_w`` or the rig's."""
        return resolve_power(self.rig, self.settings.power_w)

    def operating_point(self, reference: OperatingPoint | None = None,
                        speed_rpm: float | None = None,
                        held: int | None = None) -> OperatingPoint | None:
        """The operating point whose curves a TSA at ``speed_rpm`` needs; None without speed.

        ``speed_rpm`` None = the last snapshot's. The speed's bin at :attr:`power_w`, or
        ``reference`` (default: the curves in use) while that still serves the speed
        (:func:`~gear_te_monitor.operating_point.choose_operating_point`), with the
        average the depth's curves need (:meth:`depth_average`; ``held``: revolutions the
        long average holds, None = the last snapshot's).
        """
        speed = self.speed_rpm if speed_rpm is None else speed_rpm
        if not math.isfinite(speed):
            return None
        curves, curves_op = self._curves
        ref = curves_op if reference is None and curves is not None else reference
        return choose_operating_point(ref, speed, self.power_w).with_average(
            *self._curves_average(speed, held))

    def depth_average(self, speed_rpm: float | None = None,
                      held: int | None = None) -> DepthAverage:
        """Which TSA the depth inverts at ``speed_rpm`` and its curves' average.

        :func:`gear_te_monitor.depth_average.depth_average` with the long average's
        ``held`` revolutions (None: the last snapshot's) and the rig's calibration.
        """
        speed = self.speed_rpm if speed_rpm is None else speed_rpm
        if held is None:
            held = self.last.held_revolutions if self.last is not None else 0
        return depth_average(self.rig, speed, self.settings.revolutions, held,
                             self.settings.max_order(self.n_teeth), self.lines,
                             whole_periods=self._detection_window_held(held))

    def _detection_window_held(self, held: int) -> bool:
        """The long average holds the whole hunting period a whole-period depth needs.

        Only for a long average of one period (the default 60 revolutions): one that holds
        two or more (a calibrated rig's 118, model.md 6) would step the depth's curves from
        one period to two as it fills, each set costing more (59 revolutions: 3.4 times the first).
        """
        from gear_te_monitor.detection import hunting_period, long_average_revolutions

        period = hunting_period(self.rig.geometry.N1, self.rig.geometry.N2)
        capacity = long_average_revolutions(self.settings.detect_revolutions, self.rig)
        return capacity // period == 1 and int(held) >= period

    def short_average(self, speed_rpm: float | None = None,
                      held: int | None = None) -> DepthAverage:
        """The average the depth uses while the whole-period curves are not ready."""
        speed = self.speed_rpm if speed_rpm is None else speed_rpm
        if held is None:
            held = self.last.held_revolutions if self.last is not None else 0
        return depth_average(self.rig, speed, self.settings.revolutions, held,
                             self.settings.max_order(self.n_teeth), self.lines,
                             whole_periods=False)

    def _curves_average(self, speed_rpm: float | None = None,
                        held: int | None = None) -> tuple[int, bool]:
        """``OperatingPoint.average`` of the curves the depth needs."""
        avg = self.depth_average(speed_rpm, held)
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
        """Use ``curves``, simulated at ``op``, from the next diagnosis on (thread-safe).

        The sets handed over before at the same speed bin and load stay available for the
        other averages of the depth (:data:`KEPT_CURVES` at most): the short average's
        curves while the whole-period ones are built. None forgets them all.
        """
        if curves is None or op is None:
            self._kept = ()
        else:
            older = tuple((c, o) for c, o in self._kept
                          if o != op and o.pinion_speed_rpm == op.pinion_speed_rpm
                          and o.power_w == op.power_w)
            self._kept = ((curves, op),) + older[:KEPT_CURVES - 1]
        self._curves = (curves, op)

    def _curves_for(self, avg: DepthAverage, speed: float
                    ) -> tuple[IndicatorCurves | None, OperatingPoint | None]:
        """Curves handed over that serve ``speed`` with the average ``avg`` (newest first)."""
        want = (0 if avg.method == TSA else avg.curves_revolutions), avg.corrected
        for curves, op in self._kept:
            if keeps_curves(op, speed, self.power_w) and op.average == want:
                return curves, op
        return None, None

    def depth_choice(self, speed_rpm: float | None = None, held: int | None = None,
                     snap: TsaSnapshot | None = None
                     ) -> tuple[IndicatorCurves | None, OperatingPoint | None, DepthAverage, str]:
        """The curves, their operating point and the average the depth uses, or why none.

        The depth's average (:meth:`depth_average`) when its curves are here; a
        whole-period average (:data:`~gear_te_monitor.depth_average.PERIOD`) whose curves
        are still being built, or that ``snap`` cannot carry (no detection window of that
        length: a TSA recording of an earlier release), falls back to the short average
        (:meth:`short_average`). The note is the message's ``depth:`` text when there are
        no curves.
        """
        speed = self.speed_rpm if speed_rpm is None else speed_rpm
        avg = self.depth_average(speed, held)
        if avg.method == PERIOD and snap is not None and (
                snap.detection is None or snap.detection.revolutions != avg.revolutions):
            avg = self.short_average(speed, held)
            curves, curves_op = self._curves_for(avg, speed)
            if curves is not None:
                return curves, curves_op, avg, ''
            return None, None, avg, self._own_curves(speed, held)[2]
        curves, curves_op, note = self._own_curves(speed, held)
        if curves is None and avg.method == PERIOD and math.isfinite(speed):
            short = self.short_average(speed, held)
            got, got_op = self._curves_for(short, speed)
            if got is not None:
                return got, got_op, short, ''
        return curves, curves_op, avg, note

    def depth_curves(self, speed_rpm: float | None = None, held: int | None = None
                     ) -> tuple[IndicatorCurves | None, OperatingPoint | None, str]:
        """The curves the depth inverts at ``speed_rpm`` (None: the last snapshot's), or why none.

        :meth:`depth_choice` without the average: the depth's own curves, or the short
        average's while the whole-period ones are built. Never curves of another operating
        point, or of another average than the TSA inverted on them. The note is the
        message's ``depth:`` text ("curves for 1500 rpm not ready yet").
        """
        curves, curves_op, _, note = self.depth_choice(speed_rpm, held)
        return curves, curves_op, note

    def _own_curves(self, speed_rpm: float | None = None, held: int | None = None
                    ) -> tuple[IndicatorCurves | None, OperatingPoint | None, str]:
        """The curves of the depth's own average (:meth:`depth_average`), or why none."""
        speed = self.speed_rpm if speed_rpm is None else speed_rpm
        if math.isfinite(speed):
            curves, curves_op = self._curves_for(self.depth_average(speed, held), speed)
            if curves is not None:
                return curves, curves_op, ''
        if not math.isfinite(speed):
            return None, None, 'curves not ready yet'
        op = self.operating_point(speed_rpm=speed, held=held)
        problem = speed_problem(op.pinion_speed_rpm)
        if problem:
            return None, None, f'no curves: {problem}'
        load = '' if op.power_w == self.rig.operation.power else f', {op.power_w:g} W'
        return None, None, f'curves for {op.pinion_speed_rpm:g} rpm{load} not ready yet'

    def tooth_template(self, speed_rpm: float | None = None) -> SignatureTemplate | None:
        """The model's crack signature at the measured operating point (model.md 6.1)."""
        from gear_te_monitor.tooth_template import template_at

        return template_at(self.rig, self.operating_point(speed_rpm=speed_rpm),
                           template_order(self.settings.max_order(self.n_teeth), self.lines))

    # -- diagnosis ------------------------------------------------------------------------

    def mismatch(self, snap: TsaSnapshot) -> str:
        """Why ``snap`` cannot be diagnosed with this stage's rig and curves ('' if it can).

        Rig id, lines, teeth, the band and the TSA length the curves are built for, and
        arrays that do not fit them (a malformed message).
        """
        rig = self.rig
        if snap.rig_id != rig.rig_id:
            return f"TSA from rig {snap.rig_id or '(none)'}, this diagnoser's rig is {rig.rig_id}"
        if snap.lines != self.lines:
            return (f'TSA of {snap.lines} lines per revolution, this diagnoser\'s rig has '
                    f'{self.lines}')
        if (snap.pinion_teeth, snap.gear_teeth) != (rig.pinion.teeth, rig.gear.teeth):
            return (f'TSA of a {snap.pinion_teeth}/{snap.gear_teeth} teeth pair, this '
                    f"diagnoser's rig is {rig.pinion.teeth}/{rig.gear.teeth}")
        order = self.settings.max_order(self.n_teeth)
        if snap.max_order != order:
            return f"TSA statistics up to order {snap.max_order}, this diagnoser's band is {order}"
        if snap.revolutions_target != self.settings.revolutions:
            return (f'TSA of {snap.revolutions_target} revolutions, this diagnoser\'s curves '
                    f'are for {self.settings.revolutions}')
        if snap.status == STATUS_OK:
            if snap.tsa.size != self.lines:
                return f'TSA of {snap.tsa.size} samples, the rig needs {self.lines}'
            want = template_order(order, self.lines) + 1
            if snap.noise_power.size not in (0, want):
                return f'TSA noise power of {snap.noise_power.size} orders, expected {want}'
        return ''

    def fault_analysis(self, message: str, stamp_s: float = 0.0, revolutions: int = 0,
                       speed_rpm: float = math.nan) -> Analysis:
        """A FAULT diagnosis with its one-line ``message``, with the calibration state."""
        est = CrackEstimate(state=FAULT, revolutions=int(revolutions),
                            pinion_speed_rpm=float(speed_rpm), stamp_s=stamp_s)
        return with_calibration(Analysis(est, message), self.rig)

    def diagnose(self, snap: TsaSnapshot, stamp_s: float | None = None) -> Analysis:
        """The diagnosis of one snapshot (stamped ``stamp_s``, default the snapshot's).

        FAULT for a snapshot flagged so (its reason) or one this stage cannot use
        (:meth:`mismatch`); COLLECTING with the snapshot's note; else the analysis of its
        TSA. A STALE snapshot is not a diagnosis: the caller republishes the last one.
        """
        stamp = snap.stamp_s if stamp_s is None else stamp_s
        problem = self.mismatch(snap)
        if problem:
            return self.fault_analysis(problem, stamp, snap.revolutions, snap.speed_rpm)
        self.last, self.speed_rpm = snap, snap.speed_rpm
        if snap.status == STATUS_FAULT:
            return self.fault_analysis(snap.reason, stamp, snap.revolutions, snap.speed_rpm)
        if snap.status == STATUS_COLLECTING:
            est = CrackEstimate(state=COLLECTING, revolutions=snap.revolutions,
                                pinion_speed_rpm=snap.speed_rpm, stamp_s=stamp)
            return with_calibration(Analysis(est, snap.reason), self.rig)
        if snap.status != STATUS_OK:
            return self.fault_analysis(f'TSA of state {snap.status_name} cannot be diagnosed',
                                       stamp, snap.revolutions, snap.speed_rpm)
        return with_calibration(self._analyse(snap, stamp), self.rig)

    def _analyse(self, snap: TsaSnapshot, stamp_s: float) -> Analysis:
        """The analysis of a usable snapshot (before the calibration state is added)."""
        s = self.settings
        reuse = None
        if self._metrics is not None and self._metrics_age < s.metrics_every - 1:
            reuse, self._metrics_age = self._metrics, self._metrics_age + 1
        curves, curves_op, avg, note = self.depth_choice(snap.speed_rpm, snap.held_revolutions,
                                                         snap)
        power = curves_op.power_w if curves_op is not None else self.power_w
        template = self.tooth_template(snap.speed_rpm)
        noise = None
        if template is not None and snap.noise_power.size == template.max_order + 1:
            noise = snap.noise_power
        detection, long_tsa = long_decision(snap.detection, self.rig, template,
                                            s.max_order(self.n_teeth), self.lines,
                                            s.detect_false_alarm)
        depth_x = None
        if avg.method != TSA and curves is not None:
            depth_x = self._depth_tsa(avg, snap, curves_op)
        a = analyse(snap.tsa, self.n_teeth, self.zones, s, curves, snap.revolutions,
                    snap.speed_rpm, stamp_s, metrics=reuse, missing_depth=note,
                    power_w=power, template=template, noise_power=noise,
                    detection=detection, locate_x=long_tsa, depth_x=depth_x)
        a.depth_average = avg
        if reuse is None:
            self._metrics, self._metrics_age = a.metrics, 0
        return a

    def _depth_tsa(self, avg: DepthAverage, snap: TsaSnapshot,
                   curves_op: OperatingPoint) -> NDArray[np.float64]:
        """The TSA the depth inverts for ``avg`` from the snapshot's windows (depth_average).

        :data:`~gear_te_monitor.depth_average.LONG`: the snapshot's depth window;
        :data:`~gear_te_monitor.depth_average.PERIOD`: the long detection window (whole
        hunting periods);
        :data:`~gear_te_monitor.depth_average.CORRECTED`: that window less the baseline,
        plus the model's healthy TSA.

        Raises:
            ValueError: The snapshot does not hold the window ``avg`` names (a TSA stage
                of other settings); the update path makes that a FAULT.
        """
        if avg.from_detection_window:
            det = snap.detection
            if det is None or det.revolutions != avg.revolutions:
                raise ValueError(f'the TSA carries no {avg.revolutions}-revolution long window '
                                 f'for the {avg.method} depth')
            return depth_tsa(avg, det.window_mean, self.rig, self.lines,
                             healthy_model_tsa(self.rig, curves_op) if avg.corrected else None)
        if snap.depth_revolutions != avg.revolutions or snap.depth_window.size == 0:
            raise ValueError(f'the TSA carries a {snap.depth_revolutions}-revolution depth '
                             f'window, the depth needs {avg.revolutions}')
        return depth_tsa(avg, snap.depth_window, self.rig, self.lines)

"""The monitor's signal chain from encoder batches to a diagnosis, ROS-free.

``encoder batches -> TE speed (eq. 20, te) -> TSA over the last N revolutions (tsa) ->
moving average, crack zone and tooth (eqs. 21-23, localiser) -> indicators (eqs. 24-28)
-> depth by inversion of the simulated curves (estimator)``.

:func:`analyse` turns one TSA into a diagnosis; :class:`MonitorPipeline` feeds it from a
stream of batches, as the ``monitor`` node and the offline ``diagnose`` CLI both do, and
watches the input for faults (lines per revolution, speed ratio, persistent pulse loss).
It restarts the average rather than diagnose mixed data (implausible batches, stamps that
disagree with the summed intervals, a speed step: :mod:`gear_te_monitor.restarts`).
When the live monitor diagnoses and publishes (rate limit, heartbeat, stale input, one
encoder silent, internal errors) is :mod:`gear_te_monitor.update_policy`'s.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING

import numpy as np

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.estimate import (
    CALIBRATION_NONE,
    CALIBRATION_OK,
    CALIBRATION_POOR,
    COLLECTING,
    CRACK,
    FAULT,
    FLAG_NAMES,
    HEALTHY,
    CrackEstimate,
)
from gear_te_monitor.estimator import RATIO_KEYS, DepthEstimate, IndicatorCurves, estimate_depth
from gear_te_monitor.indicators import INDICATOR_KEYS, indicators
from gear_te_monitor.localiser import (
    DETECT_REL,
    DETECT_SIGMA,
    THRESH_REL,
    THRESH_SIGMA,
    LocaliserResult,
    localise,
)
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
from gear_te_monitor.tsa import TsaAccumulator, band_limit, condition_metrics

if TYPE_CHECKING:
    from gear_rig.rig import Rig

LOSS_WINDOW_BATCHES = 200
"""Batches over which pulse loss counts as persistent (about 3.6 s at 1800 per batch)."""
FLAG_CODES = {name: code for code, name in FLAG_NAMES.items()}
"""Depth flag name (estimator) to CrackEstimate ``FLAG_*`` code."""
RESTART_REVOLUTIONS = 10
"""A pulse index this many revolutions behind the delivered data means a source restart."""


@dataclass(frozen=True)
class MonitorSettings:
    """Tunable settings of the chain (the ``monitor`` node's parameters).

    Attributes:
        revolutions: Revolutions averaged in the TSA (the paper: 10).
        update_every: Revolutions between diagnoses.
        indicator_max_order: Shaft orders kept for the indicators and the moving average
            (:func:`gear_te_monitor.tsa.band_limit`); 0 = the raw TSA; None = 4 N1.
        detect_sigma: Detection threshold in MAD spreads (model.md 6).
        detect_rel: Detection threshold relative to the baseline.
        thresh_sigma: Zone threshold in MAD spreads.
        thresh_rel: Zone threshold relative to the peak.
        max_pulse_loss: Pulse-loss fraction above which the input is a FAULT.
        speed_ratio_tolerance: Allowed relative deviation of the pinion/gear speed ratio
            from N2/N1 before the input is a FAULT.
        metrics_every: Diagnoses between two computations of the gear condition metrics
            (FM0, FM4, NA4, M6A, M8A, kurtosis, RMS; reported, not used for the estimate).
        power_w: Transmitted power [W] the depth curves are simulated at; <= 0 = the rig's
            ``operation.power`` (:func:`gear_te_monitor.operating_point.resolve_power`).
    """

    revolutions: int = 10
    update_every: int = 1
    indicator_max_order: int | None = None
    detect_sigma: float = DETECT_SIGMA
    detect_rel: float = DETECT_REL
    thresh_sigma: float = THRESH_SIGMA
    thresh_rel: float = THRESH_REL
    max_pulse_loss: float = 0.01
    speed_ratio_tolerance: float = 0.01
    metrics_every: int = 10
    power_w: float = 0.0

    def max_order(self, n_teeth: int) -> int:
        """The band limit in shaft orders for a pinion of ``n_teeth``."""
        return 4 * n_teeth if self.indicator_max_order is None else int(self.indicator_max_order)


@dataclass
class Analysis:
    """One diagnosis: the typed estimate plus the signals and details behind it."""

    estimate: CrackEstimate
    message: str
    tsa: np.ndarray | None = None
    analysed: np.ndarray | None = None
    localiser: LocaliserResult | None = None
    indicators: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    depth: DepthEstimate | None = None


def analyse(tsa_x: np.ndarray, n_teeth: int, contact_zones: np.ndarray,
            settings: MonitorSettings, curves: IndicatorCurves | None, revolutions: int,
            speed_rpm: float, stamp_s: float = 0.0, metrics: dict | None = None,
            missing_depth: str = 'curves not ready yet',
            power_w: float = math.nan) -> Analysis:
    """Diagnose one TSA of TE speed [m/s] (sample i at pinion angle (i + 1/2) 2 pi / M).

    Args:
        tsa_x: TSA of the TE speed over ``revolutions`` revolutions [m/s].
        n_teeth: Pinion teeth N1.
        contact_zones: (N1, 2) tooth contact zones [rad] (gear_rig.geometry.contact_zones).
        settings: Chain settings.
        curves: Indicator curves for the depth; None = no depth estimate.
        revolutions: Revolutions behind the TSA (reported).
        speed_rpm: Mean pinion speed over them (reported).
        stamp_s: Time of the diagnosis.
        metrics: Gear condition metrics to report instead of computing them (they are
            reported beside the paper's indicators, never used for the estimate, so the
            live monitor refreshes them less often); None computes them.
        missing_depth: Why there is no depth when ``curves`` is None (the message says
            ``depth: <note>``).
        power_w: Load of the curves' operating point [W] (``CrackEstimate.power_w``).
    """
    x = band_limit(tsa_x, settings.max_order(n_teeth))
    step = 2.0 * math.pi / x.size
    loc = localise(x, n_teeth, contact_zones, angle_start=0.5 * step,
                   detect_sigma=settings.detect_sigma, detect_rel=settings.detect_rel,
                   thresh_sigma=settings.thresh_sigma, thresh_rel=settings.thresh_rel)
    try:
        ind = indicators(x)
        metrics = condition_metrics(tsa_x, n_teeth) if metrics is None else metrics
        degenerate = False
    except ValueError:  # a degenerate TSA (all zero: a perfectly rigid, error-free pair)
        ind = {k: math.nan for k in INDICATOR_KEYS}
        metrics, degenerate = {}, True
    est = CrackEstimate(revolutions=int(revolutions), pinion_speed_rpm=float(speed_rpm),
                        stamp_s=stamp_s, power_w=float(power_w),
                        **{k: float(ind[k]) for k in INDICATOR_KEYS})
    depth = estimate_depth(curves, ind) if curves is not None and not degenerate else None
    if loc.detected and loc.tooth_id > 0:
        est.state = CRACK
        est.tooth_id = int(loc.tooth_id)
        est.zone_start_deg = math.degrees(float(loc.zone[0]))
        est.zone_end_deg = math.degrees(float(loc.zone[1]))
        extra = '' if depth is not None else f'depth: {missing_depth}'
        if depth is not None:
            fill_depth(est, depth)
            extra = depth_note(depth)
        from gear_msgs_py.diagnosis import summary_line

        message = summary_line(est, extra)
    else:
        est.state = HEALTHY
        message = f'healthy: no localised fault over {revolutions} revolutions'
    return Analysis(est, message, tsa_x, x, loc, ind, metrics, depth)


def fill_depth(est: CrackEstimate, depth: DepthEstimate) -> None:
    """Copy a depth estimate into the CrackEstimate's depth fields (contract names).

    ``depth_ratio`` and the 90 % interval ``depth_low`` / ``depth_high`` (below the
    resolution: NaN and [0, resolution]; beyond the curves: NaN and [end, NaN]), the
    per-indicator depths and ``FLAG_*`` codes, and the five-indicator mean.
    """
    est.depth_ratio = float(depth.depth_ratio)
    est.depth_low = float(depth.depth_low)
    est.depth_high = float(depth.depth_high)
    est.depth_mean_all = float(depth.depth_mean_all)
    for k in INDICATOR_KEYS:
        setattr(est, 'depth_' + k, float(depth.depth[k]))
        setattr(est, 'depth_flag_' + k, FLAG_CODES[depth.flags[k]])


def depth_note(depth: DepthEstimate) -> str:
    """What the message adds to the depth's number and interval ('' if nothing).

    The CF/IF/CLF family at the deep end of the curves (the depth is then a lower bound),
    or no usable indicator.
    """
    if depth.status == 'none':
        return 'depth: no usable indicator'
    if depth.status == 'estimate' and all(depth.flags[k] == 'high' for k in RATIO_KEYS):
        return 'CF/IF/CLF at the deep end of the model curves (depth a lower bound)'
    return ''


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

    def __init__(self, rig: Rig, settings: MonitorSettings = MonitorSettings(),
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
        return choose_operating_point(ref, speed, self.power_w)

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
        if curves is not None and keeps_curves(curves_op, speed, self.power_w):
            return curves, curves_op, ''
        if not math.isfinite(speed):
            return None, None, 'curves not ready yet'
        op = self.operating_point()
        problem = speed_problem(op.pinion_speed_rpm)
        if problem:
            return None, None, f'no curves: {problem}'
        load = '' if op.power_w == self.rig.operation.power else f', {op.power_w:g} W'
        return None, None, f'curves for {op.pinion_speed_rpm:g} rpm{load} not ready yet'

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
        if final and self._held is not None:
            self._average(self._held)
            self._held = None
        return with_calibration(self._evaluate(stamp_s), self.rig)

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
        a = analyse(self.accumulator.mean, self.n_teeth, self.zones, self.settings,
                    curves, n, self.speed_rpm, stamp_s, metrics=reuse, missing_depth=note,
                    power_w=power)
        if reuse is None:
            self._metrics, self._metrics_age = a.metrics, 0
        return a


POOR_CALIBRATION_FLAG = 'calibration poor: depth uncertain'
"""Added to the message of a crack diagnosed with a poorly calibrated rig."""


def calibration_code(rig: Rig) -> int:
    """CALIBRATION_NONE / OK / POOR of a rig (``rig.calibration.status``)."""
    cal = getattr(rig, 'calibration', None)
    if cal is None:
        return CALIBRATION_NONE
    return CALIBRATION_OK if cal.status == 'ok' else CALIBRATION_POOR


def with_calibration(a: Analysis, rig: Rig) -> Analysis:
    """``a`` with ``estimate.calibration`` set from the rig.

    A poor calibration flags the message of a crack (:data:`POOR_CALIBRATION_FLAG`), so it
    never passes for ok.
    """
    a.estimate.calibration = calibration_code(rig)
    if a.estimate.calibration == CALIBRATION_POOR and a.estimate.state == CRACK \
            and POOR_CALIBRATION_FLAG not in a.message:
        a.message = f'{a.message}; {POOR_CALIBRATION_FLAG}'
    return a

"""``monitor`` node: live crack location and depth from the two shaft encoders.

Subscribes ``/gear/encoder/pinion`` and ``/gear/encoder/gear``; publishes
``/gear/te_speed`` (one per revolution), ``/gear/tsa``, ``/gear/moving_average``,
``/gear/crack`` and the ``DiagnosticArray`` on ``/gear/diagnosis`` (every KeyValue, each
update and at least once a second) and on ``/diagnostics`` (the same status with the
essential KeyValues, once a second: diagnostic_updater's rate). The topic names are
relative (gear_msgs_py.topics), so ``-r __ns:=/rig_a`` moves the whole monitor; its status
name then ends in ``(/rig_a)``. All the processing is
:class:`gear_te_monitor.pipeline.MonitorPipeline`, when to diagnose and publish is
:class:`gear_te_monitor.update_policy.UpdatePolicy` and the depth curves come from
:class:`gear_te_monitor.curves.CurvesLoader` (all ROS-free); this node only declares and
validates parameters, converts messages, calls those and publishes.

Operating point: the depth curves are simulated at the measured pinion speed (its bin,
:mod:`gear_te_monitor.operating_point`) and at the load ``power_w`` (<= 0: the rig's
``operation.power``). At start the rig file's speed is requested; whenever the measured
speed leaves the bin of the curves requested last (or ``power_w`` changes), curves for the
new operating point are requested in the background, and until they are ready the diagnosis
has no depth and says so ("depth: curves for 1500 rpm not ready yet"). Curves of another
operating point are never inverted.

States: COLLECTING ("collecting k/N revolutions", level OK) until the TSA is full; HEALTHY
or CRACK; FAULT with a reason for broken input, also when one encoder is silent for
``stale_timeout_s`` while the other runs ("gear encoder silent"); STALE when both are
silent for ``stale_timeout_s``. The node keeps running in every case; bad messages are
counted and reported, and an exception in the update path is logged once and published as
FAULT "internal error: <reason>".

History (issue 13 item 4): every diagnosis goes to
:class:`gear_te_monitor.history.HistoryRecorder` (an SQLite file, parameter ``history_db``;
'' = off), which puts the onset time and the growth rate of the timeline's rules (model.md
7.1) on ``/gear/crack``; a restarted monitor reloads them. A file it cannot use (another
writer, another rig, corrupt) is one log line and history off, never the node's end.
"""
from __future__ import annotations

from collections import deque
import time

from diagnostic_msgs.msg import DiagnosticArray
from gear_msgs.msg import AngleSignal, EncoderIntervals
from gear_msgs.msg import CrackEstimate as CrackEstimateMsg
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from gear_msgs_py.codecs import angle_signal_msg, encoder_batch_from_msg
from gear_msgs_py.diagnosis import STALE, diagnosis_array, diagnosis_status, essential_status
from gear_msgs_py.estimate import COLLECTING, CrackEstimate, crack_estimate_msg
from gear_msgs_py.topics import (
    CRACK_QOS,
    CRACK_TOPIC,
    DIAGNOSIS_QOS,
    DIAGNOSIS_TOPIC,
    DIAGNOSTICS_TOPIC,
    ENCODER_QOS,
    ENCODER_TOPICS,
    MOVING_AVERAGE_QOS,
    MOVING_AVERAGE_TOPIC,
    TE_SPEED_QOS,
    TE_SPEED_TOPIC,
    TSA_QOS,
    TSA_TOPIC,
)
from gear_rig.rig import RigError, load_rig
from gear_runtime.feedback import ConsumerFeedback
from gear_runtime.node_main import Parameters, declare_all, descriptor, run_node
from gear_te_monitor.curves import CurvesLoader, spec_at
from gear_te_monitor.estimator import IndicatorCurves
from gear_te_monitor.history import HistoryRecorder
from gear_te_monitor.localiser_levels import moving_average_levels
from gear_te_monitor.operating_point import (
    MAX_POWER_W,
    CurvesFollower,
    OperatingPoint,
    resolve_power,
)
from gear_te_monitor.pipeline import Analysis, MonitorPipeline, MonitorSettings
from gear_te_monitor.update_policy import HEARTBEAT_S, ErrorBoundary, UpdatePolicy

MM_PER_M = 1e3
DIAGNOSTICS_PERIOD_S = 1.0
"""``/diagnostics`` period [s] (diagnostic_updater's default, ``diagnostic_updater.period``)."""
SETTING_PARAMETERS = ('revolutions', 'update_every', 'indicator_max_order', 'detect_sigma',
                      'detect_rel', 'thresh_sigma', 'thresh_rel', 'max_pulse_loss',
                      'speed_ratio_tolerance', 'power_w', 'detect_revolutions',
                      'detect_false_alarm')
POLICY_PARAMETERS = ('max_update_hz', 'stale_timeout_s')


def _float(desc: str, lo: float, hi: float, read_only: bool = False) -> ParameterDescriptor:
    """Descriptor of a float parameter in [lo, hi]."""
    return descriptor(desc, read_only=read_only, float_range=(lo, hi))


def _int(desc: str, lo: int, hi: int, read_only: bool = False) -> ParameterDescriptor:
    """Descriptor of an integer parameter in [lo, hi]."""
    return descriptor(desc, read_only=read_only, int_range=(lo, hi))


def monitor_parameters() -> Parameters:
    """The monitor's parameters: name -> (default, descriptor), declared in this order."""
    d = MonitorSettings()
    return {
        'rig': ('', ParameterDescriptor(
            description="rig YAML file; '' = the paper's Table 1 rig", read_only=True)),
        'revolutions': (d.revolutions, _int(
            'revolutions averaged in the TSA (the paper: 10); a change restarts averaging',
            1, 1000)),
        'update_every': (d.update_every, _int(
            'revolutions between diagnoses', 1, 1000)),
        'indicator_max_order': (-1, _int(
            'shaft orders kept for indicators and moving average; -1 = 4 N1, 0 = raw TSA',
            -1, 100000)),
        'detect_sigma': (d.detect_sigma, _float(
            'crack detection threshold in MAD spreads of the moving average', 0.5, 100)),
        'detect_rel': (d.detect_rel, _float(
            'crack detection threshold relative to the moving-average baseline', 0.0, 10)),
        'thresh_sigma': (d.thresh_sigma, _float(
            'zone threshold in MAD spreads', 0.0, 100)),
        'thresh_rel': (d.thresh_rel, _float(
            'zone threshold relative to the peak height', 0.0, 1.0)),
        'max_pulse_loss': (d.max_pulse_loss, _float(
            'pulse-loss fraction above which the input is a FAULT', 0.0, 1.0)),
        'speed_ratio_tolerance': (d.speed_ratio_tolerance, _float(
            'allowed relative deviation of the speed ratio from N2/N1', 1e-4, 1.0)),
        'power_w': (d.power_w, _float(
            "transmitted power the depth curves are simulated at [W]; <= 0 = the rig's "
            'operation.power; a change requests curves for the new load', -1.0, MAX_POWER_W)),
        'detect_revolutions': (d.detect_revolutions, _int(
            'revolutions of the long detection average (restarted on a speed change); '
            '0 = the moving-average peak rule decides', 0, 1000)),
        'detect_false_alarm': (d.detect_false_alarm, _float(
            'false-alarm probability of one detection window', 1e-12, 0.1)),
        'max_update_hz': (20.0, _float(
            'at most this many diagnoses a second (a replay faster than real time would '
            'otherwise ask for one per revolution); 0 = no limit', 0.0, 1000.0)),
        'stale_timeout_s': (1.0, _float(
            'encoders silent this long -> STALE', 0.05, 3600)),
        'curves_cache': ('', ParameterDescriptor(
            description="directory of cached depth curves; '' = ~/.cache/gear_te_monitor",
            read_only=True)),
        'build_curves': (True, ParameterDescriptor(
            description='simulate the depth curves in the background when not cached',
            read_only=True)),
        'history_db': ('default', ParameterDescriptor(
            description="SQLite diagnosis history (onset and trend survive a restart); "
                        "'default' = $XDG_STATE_HOME (~/.local/state)/gear_te_monitor/"
                        "history.sqlite, '' = off", read_only=True)),
    }


class MonitorNode(Node):
    """Thin ROS face of :class:`MonitorPipeline`."""

    def __init__(self, **node_kwargs: object) -> None:
        """Declare the parameters, build pipeline and policy, create the ROS interfaces.

        ``node_kwargs`` go to ``rclpy.node.Node`` (a test's context and parameter
        overrides); the executable passes none.
        """
        super().__init__('monitor', **node_kwargs)
        declare_all(self, monitor_parameters())
        self.rig = load_rig(self.get_parameter('rig').value or None)
        self.settings = self._settings_from({})
        self.pipeline = MonitorPipeline(self.rig, self.settings)
        self.policy = UpdatePolicy(**{n: self.get_parameter(n).value for n in POLICY_PARAMETERS})
        self.errors = ErrorBoundary()
        self.curves_loader = CurvesLoader()
        self.curves_follower = CurvesFollower(self.curves_loader, self._load_curves, self._log)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self.pub_te = self.create_publisher(AngleSignal, TE_SPEED_TOPIC, TE_SPEED_QOS)
        self.pub_tsa = self.create_publisher(AngleSignal, TSA_TOPIC, TSA_QOS)
        self.pub_ma = self.create_publisher(AngleSignal, MOVING_AVERAGE_TOPIC, MOVING_AVERAGE_QOS)
        self.pub_crack = self.create_publisher(CrackEstimateMsg, CRACK_TOPIC, CRACK_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSIS_TOPIC, DIAGNOSIS_QOS)
        self.pub_diags = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSIS_QOS)
        for enc_id, topic in ENCODER_TOPICS.items():
            self.create_subscription(EncoderIntervals, topic,
                                     lambda m, e=enc_id: self._on_batch(m, e), ENCODER_QOS)
        # Tells a replay at rate 0 how far it has got, so it is never overrun (no loss).
        self.feedback = ConsumerFeedback(self)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_timer(0.05, self._on_timer)
        self._last_status = None
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)

        self._analysis = None
        self._message = f'collecting 0/{self.settings.revolutions} revolutions'
        self._proc_ms: deque = deque(maxlen=200)
        self._follow_operating_point()
        self.history = HistoryRecorder(self.get_parameter('history_db').value, self.rig,
                                       self._log)
        self.get_logger().info(
            f'monitor: {self.rig.gearbox_name}, averaging {self.settings.revolutions} '
            f'revolutions, update every {self.settings.update_every}')

    # -- parameters ----------------------------------------------------------------------

    def _settings_from(self, overrides: dict) -> MonitorSettings:
        """The chain settings from the parameters, ``overrides`` (name -> value) applied."""
        v = {n: overrides.get(n, self.get_parameter(n).value) for n in SETTING_PARAMETERS}
        order = v.pop('indicator_max_order')
        return MonitorSettings(indicator_max_order=None if order < 0 else order, **v)

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Reject parameter values that make invalid settings (before they are set)."""
        try:
            new = self._settings_from(
                {p.name: p.value for p in params if p.name in SETTING_PARAMETERS})
            resolve_power(self.rig, new.power_w)
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """Apply set parameters: policy values, settings (restart averaging if needed)."""
        names = {p.name for p in params}
        for name in names & set(POLICY_PARAMETERS):
            setattr(self.policy, name, self.get_parameter(name).value)
        if names & set(SETTING_PARAMETERS):
            new = self._settings_from({})
            restart = (new.revolutions != self.settings.revolutions
                       or new.detect_revolutions != self.settings.detect_revolutions
                       or new.max_order(self.pipeline.n_teeth)
                       != self.settings.max_order(self.pipeline.n_teeth))
            self.settings = new
            self.pipeline.settings = new
            if restart:
                self.pipeline = MonitorPipeline(self.rig, new)
                self.get_logger().info('averaging restarted with the new settings')
            self._follow_operating_point(force=restart)

    # -- curves --------------------------------------------------------------------------

    def _load_curves(self, op: OperatingPoint) -> IndicatorCurves:
        """The curves at ``op`` from the cache, simulated on a miss (the loader's thread)."""
        return spec_at(self.rig, op, self.settings.max_order(self.pipeline.n_teeth),
                       self.get_parameter('curves_cache').value or None,
                       self.settings.revolutions).get(  # a superseded build stops
                           lambda _done, _total: self.curves_loader.check_cancelled()).curves

    def _log(self, level: str, text: str) -> None:
        """The follower's log lines."""
        logger = self.get_logger()
        if level == 'error':  # one call site per severity: rclpy refuses a change at one
            logger.error(text)
        else:
            logger.info(text)

    def _follow_operating_point(self, force: bool = False) -> None:
        """Request curves when the measured operating point left that of the last request."""
        if self.get_parameter('build_curves').value:
            self.curves_follower.follow(self.pipeline, force)

    # -- data ----------------------------------------------------------------------------

    def _on_batch(self, msg: EncoderIntervals, topic_encoder: str) -> None:
        """Subscription callback: process one batch; no input may stop the node."""
        try:
            self._process(msg, topic_encoder)
        except Exception as exc:  # noqa: BLE001 - the monitor must outlive any bad input
            self.pipeline.count_bad_message()
            self.get_logger().error(f'batch not processed: {type(exc).__name__}: {exc}',
                                    throttle_duration_sec=5.0)

    def _process(self, msg: EncoderIntervals, topic_encoder: str) -> None:
        """Feed one batch, publish its revolutions, diagnose when the policy says so.

        The arrival counts for the input and, when the message's id matches its topic, for
        that encoder's own silence timer.
        """
        if msg.encoder_id != topic_encoder:
            self.policy.data_received(time.monotonic())
            self.pipeline.count_bad_message()
            return
        self.policy.data_received(time.monotonic(), topic_encoder)
        t0 = time.perf_counter()
        revs = self.pipeline.feed(encoder_batch_from_msg(msg))
        now = self._now_s()
        for rev in revs:
            self.pub_te.publish(angle_signal_msg(  # NaN where pulses were lost
                'te_speed', 'mm/s', rev.te_speed * MM_PER_M, 0.5 * self._step_deg,
                self._step_deg, 1, now, allow_nan=True))
        if self.policy.update_after_batch(time.monotonic(), len(revs), self.pipeline.update_due,
                                          bool(self.pipeline.health.lines_mismatch)):
            self._update(now)
        if revs:
            self._proc_ms.append((time.perf_counter() - t0) * 1e3 / len(revs))
        self.feedback.taken(msg.encoder_id, msg.first_pulse_index + len(msg.intervals))

    @property
    def _step_deg(self) -> float:
        """Pinion angle between two samples [deg]."""
        return 360.0 / self.pipeline.lines

    def _now_s(self) -> float:
        """The node clock [s] (message stamps)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def _update(self, now: float) -> None:
        """Diagnose now and publish; an exception becomes a FAULT (:meth:`_failed`)."""
        try:
            self._diagnose(now)
            self.errors.succeeded()
        except Exception as exc:  # noqa: BLE001 - the monitor must outlive its own bugs
            self._failed(exc, now)

    def _failed(self, exc: Exception, now: float) -> None:
        """Log ``exc`` once per reason and publish FAULT "internal error: <reason>".

        Published at once for a new reason, then at the heartbeat (a pipeline failing on
        every 50 ms tick does not flood the diagnosis).
        """
        a, new = self.errors.failed(exc, self.pipeline, now)
        if new:
            self.get_logger().error(f'update failed ({self.errors.errors} so far), the '
                                    f'monitor keeps running: {self.errors.reason}')
        if new or time.monotonic() - self.policy.last_published_s >= HEARTBEAT_S:
            self._publish_fault(a, now)

    def _publish_fault(self, a: Analysis, now: float) -> None:
        """Publish the FAULT analysis ``a`` as crack estimate and diagnosis."""
        self._analysis, self._message = a, a.message
        try:
            self.pub_crack.publish(crack_estimate_msg(a.estimate))
            self._publish_diagnosis(now)
        except Exception as exc:  # noqa: BLE001 - a failing publication must not kill it
            self.get_logger().error(f'FAULT not published: {type(exc).__name__}: {exc}',
                                    throttle_duration_sec=5.0)

    def _diagnose(self, now: float) -> None:
        """Diagnose now and publish TSA, moving average, crack estimate and diagnosis.

        While one encoder is silent (the policy's per-encoder timers) the diagnosis is
        that FAULT, not the pipeline's (whose last TSA is old).
        """
        self.policy.updated(time.monotonic())
        silent = self.policy.silent_encoder(time.monotonic())
        if silent:
            self._publish_fault(self.pipeline.fault_analysis(silent, now), now)
            return
        self._follow_operating_point()
        a = self.pipeline.evaluate(now, final=False)  # issue 11 item 4: held revolution
        self.history.record_analysis(a, self.pipeline)  # onset and trend (model.md 7.1)
        self._analysis, self._message = a, a.message
        if a.tsa is not None:
            n = a.estimate.revolutions
            self.pub_tsa.publish(angle_signal_msg('tsa', 'mm/s', a.tsa * MM_PER_M,
                                                  0.5 * self._step_deg, self._step_deg, n, now))
            self.pub_ma.publish(angle_signal_msg(
                'moving_average', 'mm/s', a.localiser.moving_average * MM_PER_M,
                0.5 * self._step_deg, self._step_deg, n, now))
        self.pub_crack.publish(crack_estimate_msg(a.estimate))
        self._publish_diagnosis(now)

    def _publish_diagnosis(self, now: float, level: int | None = None,
                           message: str | None = None) -> None:
        """Publish the last diagnosis (``level``/``message`` override its own).

        Counters a broken pipeline cannot give are left out, so its FAULT still goes out.
        """
        est = self._analysis.estimate if self._analysis else CrackEstimate(state=COLLECTING)
        try:  # the counters of a broken pipeline must not stop its FAULT going out
            extra = self.pipeline.counters()
            if self._analysis is not None:
                extra.update(self._analysis.metrics)
                extra.update(moving_average_levels(self._analysis.localiser, self.settings))
            if self._proc_ms:
                extra['processing_ms_median'] = float(np.median(self._proc_ms))
                extra['processing_ms_p95'] = float(np.percentile(self._proc_ms, 95))
            extra['curves_ready'] = int(self.pipeline.depth_curves()[0] is not None)
            op = self.pipeline.curves_op
            extra['curves_speed_rpm'] = op.pinion_speed_rpm if op is not None else float('nan')
        except Exception:  # noqa: BLE001
            extra = {}
        status = diagnosis_status(est, self.rig.gearbox_name, self.rig.rig_id,
                                  message or self._message, level=level, extra=extra,
                                  namespace=self.get_namespace())
        self.pub_diag.publish(diagnosis_array([status], now))
        self._last_status = status
        self.policy.published(time.monotonic())

    def _publish_diagnostics(self) -> None:
        """Once a second: the last status, its essential KeyValues only, on /diagnostics."""
        if self._last_status is None:
            return
        try:
            self.pub_diags.publish(diagnosis_array([essential_status(self._last_status)],
                                                   self._now_s()))
        except Exception as exc:  # noqa: BLE001 - a failing publication must not kill it
            self.get_logger().error(f'/diagnostics not published: {type(exc).__name__}: '
                                    f'{exc}', throttle_duration_sec=5.0)

    def _on_timer(self) -> None:
        """Every 50 ms: what the policy says (update, FAULT, STALE or heartbeat).

        A held-back update, the one-encoder-silent FAULT, the STALE republication or the
        heartbeat; an exception becomes a FAULT, never the node's end.
        """
        now = self._now_s()
        try:
            action = self.policy.on_timer(time.monotonic(), self.pipeline.update_due)
            if action.kind == 'update':
                self._update(now)
            elif action.kind == 'fault':
                self._publish_fault(self.pipeline.fault_analysis(action.message, now), now)
            elif action.kind == 'stale':
                self._publish_diagnosis(now, level=STALE, message=action.message)
        except Exception as exc:  # noqa: BLE001 - the monitor must outlive its own bugs
            self._failed(exc, now)

    def _on_reset(self, request: Trigger.Request,
                  response: Trigger.Response) -> Trigger.Response:
        """``~/reset`` service: restart the averaging."""
        self.pipeline.reset()
        self._analysis = None
        self._message = f'collecting 0/{self.settings.revolutions} revolutions (reset)'
        self._publish_diagnosis(self._now_s())
        response.success = True
        response.message = 'averaging restarted'
        self.get_logger().info('reset: averaging restarted')
        return response


def main(args: list[str] | None = None) -> int:
    """Run the monitor until Ctrl-C (Jazzy idiom, :mod:`gear_runtime.node_main`)."""
    return run_node(MonitorNode, 'monitor', (RigError, OSError), args, events=True,
                    parameters=monitor_parameters, summary=__doc__.split('\n\n')[0])

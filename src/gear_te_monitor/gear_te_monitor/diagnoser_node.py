"""``diagnoser`` node: crack location and depth from ``/gear/tsa`` (a ``te_tsa`` upstream).

Subscribes ``/gear/tsa`` (gear_msgs/AngleSignal with its ``context``: reliable, transient
local, so a restarted diagnoser gets the latest TSA at once); publishes
``/gear/moving_average``, ``/gear/crack``, the ``DiagnosticArray`` on ``/gear/diagnosis``
(every KeyValue, each TSA and at least once a second) and its status on ``/diagnostics``;
``/gear/moving_average`` only while someone subscribes (``publish_unsubscribed``: always).
It owns the depth curves (simulated in the background at the TSA's operating point,
:class:`gear_te_monitor.operating_point.CurvesFollower`), the calibration (the rig file's)
and the history (``history_db``, onset and trend survive a restart). All the processing is
:class:`gear_te_monitor.diagnoser_stage.DiagnoserStage` (ROS-free).

States: "waiting for gear/tsa" (level OK) until the first TSA; then the TSA's own state
(COLLECTING, FAULT with the te_tsa's reason, STALE with it when the encoders are silent) or
the diagnosis (HEALTHY, CRACK; a diagnoser started while the encoders are silent diagnoses
the STALE TSA's last usable TSA, published STALE); STALE "gear/tsa silent" when no TSA came for
``stale_timeout_s`` beyond the te_tsa's heartbeat; FAULT "TSA from rig X, this diagnoser's
rig is Y" (or lines, teeth, band, TSA length) with no depth for a TSA it cannot use.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from functools import partial
import time

from diagnostic_msgs.msg import DiagnosticArray
from gear_msgs.msg import AngleSignal
from gear_msgs.msg import CrackEstimate as CrackEstimateMsg
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from gear_msgs_py.codecs import angle_signal_msg
from gear_msgs_py.diagnosis import STALE, diagnosis_array, diagnosis_status, essential_status
from gear_msgs_py.estimate import COLLECTING, CrackEstimate, crack_estimate_msg
from gear_msgs_py.topics import (
    CRACK_QOS,
    CRACK_TOPIC,
    DIAGNOSIS_QOS,
    DIAGNOSIS_TOPIC,
    DIAGNOSTICS_TOPIC,
    MOVING_AVERAGE_QOS,
    MOVING_AVERAGE_TOPIC,
    TSA_QOS,
    TSA_TOPIC,
)
from gear_msgs_py.tsa_snapshot import (
    STATUS_OK,
    STATUS_STALE,
    TsaSnapshot,
    tsa_snapshot_from_msg,
)
from gear_rig.rig import RigError, load_rig
from gear_runtime.node_main import declare_all, run_node
from gear_te_monitor.analysis import Analysis, MonitorSettings
from gear_te_monitor.curves import CurvesLoader, curves_of, spec_at
from gear_te_monitor.diagnoser_stage import DiagnoserStage
from gear_te_monitor.estimator import IndicatorCurves
from gear_te_monitor.history import HistoryRecorder
from gear_te_monitor.localiser_levels import moving_average_levels
from gear_te_monitor.node_parameters import (
    DIAGNOSER_SETTINGS,
    DIAGNOSTICS_PERIOD_S,
    MM_PER_M,
    diagnoser_parameters,
    owner,
    settings_from,
)
from gear_te_monitor.operating_point import CurvesFollower, OperatingPoint, resolve_power
from gear_te_monitor.processing_time import SortedWindow, WarmFreeze
from gear_te_monitor.update_policy import HEARTBEAT_S, ErrorBoundary

WAITING = 'waiting for gear/tsa'


class DiagnoserNode(Node):
    """Thin ROS face of :class:`DiagnoserStage`.

    Args:
        name: Node name (``diagnoser``).
        subscribe: Subscribe ``gear/tsa`` and watch its silence ("waiting for gear/tsa",
            STALE "gear/tsa silent"); the composed monitor's diagnoser is called by its
            te_tsa in the same process instead (:meth:`on_tsa`).
        node_kwargs: To ``rclpy.node.Node`` (a test's context and parameter overrides).
    """

    def __init__(self, name: str = 'diagnoser', subscribe: bool = True,
                 **node_kwargs: object) -> None:
        super().__init__(name, **node_kwargs)
        declare_all(self, diagnoser_parameters())
        self.rig = load_rig(self.get_parameter('rig').value or None)
        self.settings = self._settings_from({})
        self.stage = DiagnoserStage(self.rig, self.settings)
        self.errors = ErrorBoundary()
        self.curves_loader = CurvesLoader(processes=True)  # a build holds another GIL
        self.curves_follower = CurvesFollower(self.curves_loader, None, self._log,
                                              job_for=self._curves_job)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.pub_ma = self.create_publisher(AngleSignal, MOVING_AVERAGE_TOPIC, MOVING_AVERAGE_QOS)
        self.pub_crack = self.create_publisher(CrackEstimateMsg, CRACK_TOPIC, CRACK_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSIS_TOPIC, DIAGNOSIS_QOS)
        self.pub_diags = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSIS_QOS)
        if subscribe:
            self.create_subscription(AngleSignal, TSA_TOPIC, self.on_tsa, TSA_QOS)
            self.create_timer(0.1, self._on_timer)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self._analysis: Analysis | None = None
        self._message = WAITING
        self._counters: dict = {}
        self._last_tsa_s: float | None = None
        self._last_published_s = -float('inf')
        self._last_status = None
        self._proc_ms = SortedWindow()  # [ms] per diagnosis, the last KEEP
        self._freeze = WarmFreeze()  # gc.freeze once warmed up and at new curves
        self.publish_unsubscribed = bool(self.get_parameter('publish_unsubscribed').value)
        self._follow()
        self.history = HistoryRecorder(self.get_parameter('history_db').value, self.rig,
                                       self._log)
        self.get_logger().info(f'diagnoser: {self.rig.gearbox_name}, {WAITING}')

    # -- parameters ----------------------------------------------------------------------

    @staticmethod
    def parameter_owner(name: str) -> str:
        """Which node declares ``name`` (for run_node's line on ignored overrides)."""
        return owner(name)

    def _settings_from(self, overrides: dict) -> MonitorSettings:
        return settings_from({n: overrides.get(n, self.get_parameter(n).value)
                              for n in DIAGNOSER_SETTINGS})

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            new = self._settings_from(
                {p.name: p.value for p in params if p.name in DIAGNOSER_SETTINGS})
            resolve_power(self.rig, new.power_w)
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        if 'publish_unsubscribed' in {p.name for p in params}:
            self.publish_unsubscribed = bool(self.get_parameter('publish_unsubscribed').value)
        if {p.name for p in params} & set(DIAGNOSER_SETTINGS):
            new = self._settings_from({})
            n1 = self.stage.n_teeth
            force = (new.revolutions != self.settings.revolutions
                     or new.max_order(n1) != self.settings.max_order(n1))
            self.settings = self.stage.settings = new
            self._follow(force=force)

    # -- curves --------------------------------------------------------------------------

    def _curves_job(self, op: OperatingPoint) -> Callable[[], IndicatorCurves]:
        """The loader's job: the curves at ``op`` from the cache, simulated on a miss."""
        return partial(curves_of, spec_at(self.rig, op,
                                          self.settings.max_order(self.stage.n_teeth),
                                          self.get_parameter('curves_cache').value or None,
                                          self.settings.revolutions))

    def _log(self, level: str, text: str) -> None:
        logger = self.get_logger()
        if level == 'error':
            logger.error(text)
        else:
            logger.info(text)

    def _follow(self, force: bool = False) -> None:
        if self.get_parameter('build_curves').value:
            self.curves_follower.follow(self.stage, force)

    # -- data ----------------------------------------------------------------------------

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_tsa(self, msg: AngleSignal) -> None:
        """Diagnose one ``gear/tsa`` message; nothing in it may stop the node."""
        self._receive(msg, None)

    def on_snapshot(self, snap: TsaSnapshot) -> None:
        """Diagnose one TSA update handed over in this process (the composed monitor).

        The snapshot the ``gear/tsa`` message would carry, without encoding and decoding
        it: the same diagnosis (``tsa_snapshot_from_msg`` gives back every field the
        diagnosis reads exactly; test_monitor_handoff). ``snap`` is not modified.
        """
        self._receive(None, snap)

    def _receive(self, msg: AngleSignal | None, snap: TsaSnapshot | None) -> None:
        """Diagnose ``snap``, or the snapshot ``msg`` carries; nothing may stop the node."""
        self._last_tsa_s = time.monotonic()
        now = self._now_s()
        try:
            t0 = time.perf_counter()
            self._diagnose(tsa_snapshot_from_msg(msg) if snap is None else snap, now)
            self._proc_ms.append((time.perf_counter() - t0) * 1e3)
            self.errors.succeeded()
        except Exception as exc:  # noqa: BLE001 - the diagnoser must outlive its own bugs
            reason, new = self.errors.record(exc)
            if new:
                self.get_logger().error(f'diagnosis failed ({self.errors.errors} so far), '
                                        f'the diagnoser keeps running: {reason}')
            self._publish_analysis(self.stage.fault_analysis(f'internal error: {reason}', now),
                                   now)

    def _diagnose(self, snap: TsaSnapshot | None, now: float) -> None:
        if snap is None:
            self._publish_analysis(self.stage.fault_analysis(
                'gear/tsa without context (a te_tsa of an earlier release?)', now), now)
            return
        self._counters = dict(snap.counters)
        if snap.status == STATUS_STALE and not self.stage.mismatch(snap):
            if self._analysis is None and snap.tsa.size:  # started while the input is
                a = self.stage.diagnose(replace(snap, status=STATUS_OK), now)  # silent
                self._analysis, self._message = a, a.message
                self.pub_crack.publish(crack_estimate_msg(a.estimate))
            self._publish_diagnosis(now, level=STALE, message=snap.reason)
            return
        a = self.stage.diagnose(snap, now)
        self._follow()
        if snap.status == STATUS_OK:  # warmed up: what it holds out of the collector's way
            self._freeze.settle(id(self.stage.curves))
        self.history.record_snapshot_analysis(a, snap.last_revolution_end_s,
                                              snap.last_revolution, snap.recent_pulse_loss)
        if a.tsa is not None and snap.status == STATUS_OK and (
                self.publish_unsubscribed or self.pub_ma.get_subscription_count() > 0):
            step = 360.0 / self.stage.lines
            self.pub_ma.publish(angle_signal_msg(
                'moving_average', 'mm/s', a.localiser.moving_average * MM_PER_M,
                0.5 * step, step, a.estimate.revolutions, now))
        self._publish_analysis(a, now)

    def _publish_analysis(self, a: Analysis, now: float) -> None:
        self._analysis, self._message = a, a.message
        self.pub_crack.publish(crack_estimate_msg(a.estimate))
        self._publish_diagnosis(now)

    def _publish_diagnosis(self, now: float, level: int | None = None,
                           message: str | None = None) -> None:
        """Publish the last diagnosis (``level``/``message`` override its own)."""
        est = self._analysis.estimate if self._analysis else CrackEstimate(state=COLLECTING)
        try:
            extra = dict(self._counters)
            if self._analysis is not None:
                extra.update(self._analysis.metrics)
                extra.update(moving_average_levels(self._analysis.localiser, self.settings))
            if self._proc_ms:  # its own time per TSA (processing_ms_*: the te_tsa's)
                extra['diagnosis_ms_median'] = self._proc_ms.quantile(0.5)
                extra['diagnosis_ms_p95'] = self._proc_ms.quantile(0.95)
            extra['curves_ready'] = int(self.stage.depth_curves()[0] is not None)
            op = self.stage.curves_op
            extra['curves_speed_rpm'] = op.pinion_speed_rpm if op is not None else float('nan')
        except Exception:  # noqa: BLE001 - the counters must not stop the diagnosis
            extra = {}
        status = diagnosis_status(est, self.rig.gearbox_name, self.rig.rig_id,
                                  message or self._message, level=level, extra=extra,
                                  namespace=self.get_namespace())
        self.pub_diag.publish(diagnosis_array([status], now))
        self._last_status = status
        self._last_published_s = time.monotonic()

    def _on_timer(self) -> None:
        """Every 100 ms: waiting / silent gear/tsa at the heartbeat."""
        t = time.monotonic()
        if t - self._last_published_s < HEARTBEAT_S:
            return
        now = self._now_s()
        if self._last_tsa_s is None:
            self._publish_diagnosis(now, message=WAITING)
            return
        silent = t - self._last_tsa_s
        # te_tsa publishes at least every HEARTBEAT_S: silence beyond that plus the timeout
        if silent > self.get_parameter('stale_timeout_s').value + HEARTBEAT_S:
            self._publish_diagnosis(now, level=STALE,
                                    message=f'gear/tsa silent: no TSA for {silent:.1f} s')

    def _publish_diagnostics(self) -> None:
        if self._last_status is None:
            return
        try:
            self.pub_diags.publish(diagnosis_array([essential_status(self._last_status)],
                                                   self._now_s()))
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f'/diagnostics not published: {type(exc).__name__}: '
                                    f'{exc}', throttle_duration_sec=5.0)

    def _on_reset(self, request: Trigger.Request,
                  response: Trigger.Response) -> Trigger.Response:
        """``~/reset`` service: forget the last diagnosis (the te_tsa's reset restarts the TSA)."""
        self.stage.reset()
        self._analysis, self._message = None, WAITING
        self._publish_diagnosis(self._now_s())
        response.success, response.message = True, 'diagnosis reset'
        return response

    def stop(self) -> None:
        """Close the history and end a curves build (run_node's shutdown)."""
        self.curves_loader.close()
        self.history.close()


def main(args: list[str] | None = None) -> int:
    """Run the diagnoser until Ctrl-C (Jazzy idiom, :mod:`gear_runtime.node_main`)."""
    return run_node(DiagnoserNode, 'diagnoser', (RigError, OSError), args, events=True,
                    parameters=diagnoser_parameters, summary=__doc__.split('\n\n')[0])

"""``te_tsa`` node: TE speed and the TSA from the two shaft encoders, for a ``diagnoser``.

Subscribes ``/gear/encoder/pinion`` and ``/gear/encoder/gear``; publishes ``/gear/te_speed``
(one per revolution) and ``/gear/tsa`` each update and at least once a second: the TSA
[mm/s] in ``values`` and, in ``context``, everything the diagnosis needs
(:class:`gear_msgs_py.tsa_snapshot.TsaSnapshot`: noise, long detection statistics, speed,
input state and counters, rig identity). While COLLECTING, FAULT (lines, speed ratio,
pulse loss, one encoder silent) or STALE (both silent) the message carries that state and
its reason and no values, so the ``diagnoser`` knows the TSA is unusable. Its own status
goes to ``/diagnostics`` once a second. ``/gear/te_speed`` is built and published only while
someone subscribes (parameter ``publish_unsubscribed``: always). All the processing is
:class:`gear_te_monitor.te_tsa_stage.TeTsaStage`, when to publish
:class:`gear_te_monitor.update_policy.UpdatePolicy` (both ROS-free).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from gear_msgs.msg import AngleSignal, EncoderIntervals
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from gear_msgs_py.codecs import angle_signal_msg, encoder_batch_from_msg
from gear_msgs_py.diagnosis import ERROR, OK, STALE, diagnosis_array, number_string, status_name
from gear_msgs_py.topics import (
    DIAGNOSIS_QOS,
    DIAGNOSTICS_TOPIC,
    ENCODER_QOS,
    ENCODER_TOPICS,
    TE_SPEED_QOS,
    TE_SPEED_TOPIC,
    TSA_QOS,
    TSA_TOPIC,
)
from gear_msgs_py.tsa_snapshot import (
    STATUS_FAULT,
    STATUS_OK,
    STATUS_STALE,
    TsaSnapshot,
    tsa_signal_msg,
)
from gear_rig.rig import RigError, load_rig
from gear_runtime.feedback import ConsumerFeedback
from gear_runtime.node_main import Parameters, declare_all, run_node
from gear_te_monitor.analysis import MonitorSettings  # noqa: TC001 (annotation)
from gear_te_monitor.node_parameters import (
    DIAGNOSTICS_PERIOD_S,
    MM_PER_M,
    TE_TSA_POLICY,
    TE_TSA_SETTINGS,
    owner,
    settings_from,
    te_tsa_parameters,
)
from gear_te_monitor.processing_time import GcPauses, RevolutionCost
from gear_te_monitor.te_tsa_stage import TeTsaStage
from gear_te_monitor.update_policy import HEARTBEAT_S, ErrorBoundary, UpdatePolicy

STATUS_PREFIX = 'gear_te_monitor te_tsa: '


class TeTsaNode(Node):
    """Thin ROS face of :class:`TeTsaStage`.

    Args:
        name: Node name (``te_tsa``).
        parameters: The table to declare (default :func:`te_tsa_parameters`; the composed
            monitor declares today's whole table and routes the diagnoser's rows).
        sink: Called with every update's :class:`TsaSnapshot` (the composed monitor's
            diagnoser, in the same process and executor): the snapshot itself, which the
            ``gear/tsa`` message would carry (no encode and decode in between); ``gear/tsa``
            is then published only for a subscriber (:meth:`signal_wanted`).
        diagnostics: Publish the TSA stage's own status on ``/diagnostics``.
        node_kwargs: To ``rclpy.node.Node`` (a test's context and parameter overrides).
    """

    def __init__(self, name: str = 'te_tsa', parameters: Parameters | None = None,
                 sink: Callable[[TsaSnapshot], None] | None = None, diagnostics: bool = True,
                 **node_kwargs: object) -> None:
        super().__init__(name, **node_kwargs)
        declare_all(self, parameters if parameters is not None else te_tsa_parameters())
        self.sink = sink
        self.rig = load_rig(self.get_parameter('rig').value or None)
        self.settings = self._settings_from({})
        self.stage = TeTsaStage(self.rig, self.settings)
        self.policy = UpdatePolicy(**{n: self.get_parameter(n).value for n in TE_TSA_POLICY})
        self.publish_unsubscribed = bool(self.get_parameter('publish_unsubscribed').value)
        self.errors = ErrorBoundary()
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.pub_te = self.create_publisher(AngleSignal, TE_SPEED_TOPIC, TE_SPEED_QOS)
        self.pub_tsa = self.create_publisher(AngleSignal, TSA_TOPIC, TSA_QOS)
        self.pub_diags = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSIS_QOS)
        for enc_id, topic in ENCODER_TOPICS.items():
            self.create_subscription(EncoderIntervals, topic,
                                     lambda m, e=enc_id: self._on_batch(m, e), ENCODER_QOS)
        self.feedback = ConsumerFeedback(self)  # a replay at rate 0 never overruns it
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_timer(0.05, self._on_timer)
        if diagnostics:
            self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self._last: TsaSnapshot | None = None
        self._last_usable: TsaSnapshot | None = None
        # Per revolution: its batches plus the update it triggered (in the composed monitor
        # that update includes the diagnosis: the diagnoser runs in its callback).
        self._cost = RevolutionCost()
        self._gc = GcPauses()  # the collector's own pauses, for the gc_* KeyValues
        self.get_logger().info(f'te_tsa: {self.rig.gearbox_name}, averaging '
                               f'{self.settings.revolutions} revolutions')

    # -- parameters ----------------------------------------------------------------------

    @staticmethod
    def parameter_owner(name: str) -> str:
        """Which node declares ``name`` (for run_node's line on ignored overrides)."""
        return owner(name)

    def _settings_from(self, overrides: dict) -> MonitorSettings:
        return settings_from({n: overrides.get(n, self.get_parameter(n).value)
                              for n in TE_TSA_SETTINGS})

    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        try:
            self._settings_from({p.name: p.value for p in params if p.name in TE_TSA_SETTINGS})
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        if 'publish_unsubscribed' in names:
            self.publish_unsubscribed = bool(self.get_parameter('publish_unsubscribed').value)
        for name in names & set(TE_TSA_POLICY):
            setattr(self.policy, name, self.get_parameter(name).value)
        if names & set(TE_TSA_SETTINGS):
            new = self._settings_from({})
            n1 = self.stage.n_teeth
            restart = (new.revolutions != self.settings.revolutions
                       or new.detect_revolutions != self.settings.detect_revolutions
                       or new.max_order(n1) != self.settings.max_order(n1))
            self.settings = self.stage.settings = new
            if restart:
                self.stage = TeTsaStage(self.rig, new)
                self.get_logger().info('averaging restarted with the new settings')

    # -- data ----------------------------------------------------------------------------

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_batch(self, msg: EncoderIntervals, topic_encoder: str) -> None:
        """Subscription callback: process one batch; no input may stop the node."""
        try:
            self._process(msg, topic_encoder)
        except Exception as exc:  # noqa: BLE001 - the node must outlive any bad input
            self.stage.count_bad_message()
            self.get_logger().error(f'batch not processed: {type(exc).__name__}: {exc}',
                                    throttle_duration_sec=5.0)

    def _process(self, msg: EncoderIntervals, topic_encoder: str) -> None:
        if msg.encoder_id != topic_encoder:
            self.policy.data_received(time.monotonic())
            self.stage.count_bad_message()
            return
        self.policy.data_received(time.monotonic(), topic_encoder)
        t0, c0 = time.perf_counter(), time.thread_time()
        batch = encoder_batch_from_msg(msg)
        # Its last edge in rig time: a backlog's late batches are not an encoder's silence.
        self.policy.rig_time(topic_encoder, batch.stamp_s + float(np.nansum(batch.intervals)))
        revs = self.stage.feed(batch)
        now = self._now_s()
        if revs and self.signal_wanted(self.pub_te):
            self._publish_te_speed(revs, now)
        self._cost.batch(time.perf_counter() - t0, time.thread_time() - c0, len(revs))
        if self.policy.update_after_batch(time.monotonic(), len(revs), self.stage.update_due,
                                          bool(self.stage.health.lines_mismatch)):
            self._update(now)
        self.feedback.taken(msg.encoder_id, msg.first_pulse_index + len(msg.intervals))

    def signal_wanted(self, publisher: object) -> bool:
        """Build and publish a big signal on ``publisher`` now? (a subscriber, or always).

        ``/gear/te_speed`` (and, in the composed monitor, ``/gear/tsa``) are built only while
        a subscriber is matched, unless ``publish_unsubscribed``: nobody reads them
        otherwise, and building them is a fair part of a revolution's cost (issue 10).
        """
        return self.publish_unsubscribed or publisher.get_subscription_count() > 0

    def _publish_te_speed(self, revs: list, now: float) -> None:
        """One ``/gear/te_speed`` message [mm/s] per completed revolution."""
        step = 360.0 / self.stage.lines
        for rev in revs:
            self.pub_te.publish(angle_signal_msg('te_speed', 'mm/s', rev.te_speed * MM_PER_M,
                                                 0.5 * step, step, 1, now, allow_nan=True))

    def _update(self, now: float) -> None:
        """Publish the update now; an exception becomes a FAULT update, logged once."""
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            self.policy.updated(time.monotonic())
            silent = self.policy.silent_encoder(time.monotonic())
            snap = (self.stage.fault_snapshot(silent, now) if silent
                    else self.stage.snapshot(now, final=False))
            self._publish(snap)
            self.errors.succeeded()
        except Exception as exc:  # noqa: BLE001 - the node must outlive its own bugs
            self._failed(exc, now)
        self._cost.diagnosis(time.perf_counter() - t0, time.thread_time() - c0)

    def _failed(self, exc: Exception, now: float) -> None:
        """Log ``exc`` once per reason; publish FAULT "internal error: <reason>".

        At once for a new reason, then at the heartbeat.
        """
        reason, new = self.errors.record(exc)
        if new:
            self.get_logger().error(f'update failed ({self.errors.errors} so far), '
                                    f'{self.get_name()} keeps running: {reason}')
        if new or time.monotonic() - self.policy.last_published_s >= HEARTBEAT_S:
            self._publish(self.stage.fault_snapshot(reason, now, prefix='internal error'))

    def _stale_snapshot(self, reason: str, now: float) -> TsaSnapshot:
        """STALE: the last usable TSA (old, still the latest) with the silence's reason."""
        last = self._last_usable
        snap = replace(last) if last is not None else self.stage.fault_snapshot(reason, now)
        snap.stamp_s, snap.status, snap.reason = now, STATUS_STALE, reason
        return snap

    def _publish(self, snap: TsaSnapshot) -> None:
        # processing_ms_*: per revolution, its batches and the update they triggered
        # (gear_te_monitor.processing_time); diagnosis_ms_* is the diagnoser's own.
        figures = self._cost.figures()
        figures.pop('diagnosis_ms_median', None)
        figures.pop('diagnosis_ms_p95', None)
        snap.counters.update(figures)
        snap.counters.update(self._gc.figures())
        self._last = snap
        if snap.status == STATUS_OK:
            self._last_usable = snap
        # The two-process te_tsa always publishes (its diagnoser may join at any time and
        # gets the latest at once: transient local); the composed monitor hands the
        # snapshot over and publishes for a subscriber only.
        if self.sink is None or self.signal_wanted(self.pub_tsa):
            self.pub_tsa.publish(tsa_signal_msg(snap))
        self.policy.published(time.monotonic())
        if self.sink is not None:
            self.sink(snap)

    def _on_timer(self) -> None:
        """Every 50 ms: what the policy says (update, FAULT, STALE or heartbeat)."""
        now = self._now_s()
        try:
            action = self.policy.on_timer(time.monotonic(), self.stage.update_due)
            if action.kind == 'update':
                self._update(now)
            elif action.kind == 'fault':
                self._publish(self.stage.fault_snapshot(action.message, now))
            elif action.kind == 'stale':
                self._publish(self._stale_snapshot(action.message, now))
        except Exception as exc:  # noqa: BLE001 - the node must outlive its own bugs
            self._failed(exc, now)

    def _publish_diagnostics(self) -> None:
        """Once a second: the input's state on /diagnostics (level, reason, counters)."""
        snap = self._last
        if snap is None:
            return
        try:
            level = {STATUS_FAULT: ERROR, STATUS_STALE: STALE}.get(snap.status, OK)
            st = DiagnosticStatus(name=status_name(self.rig.gearbox_name, self.get_namespace(),
                                                   STATUS_PREFIX),
                                  hardware_id=self.rig.rig_id,
                                  message=snap.reason or f'TSA of {snap.revolutions} '
                                  f'revolutions at {snap.speed_rpm:.1f} rpm')
            st.level = bytes([level])
            numbers = {'revolutions': snap.revolutions, 'pinion_speed_rpm': snap.speed_rpm,
                       **snap.counters}
            st.values = [KeyValue(key=k, value=number_string(v)) for k, v in numbers.items()]
            self.pub_diags.publish(diagnosis_array([st], self._now_s()))
        except Exception as exc:  # noqa: BLE001 - a failing publication must not kill it
            self.get_logger().error(f'/diagnostics not published: {type(exc).__name__}: '
                                    f'{exc}', throttle_duration_sec=5.0)

    def _on_reset(self, request: Trigger.Request,
                  response: Trigger.Response) -> Trigger.Response:
        """``~/reset`` service: restart the averaging."""
        self.stage.reset()
        self._last_usable = None
        self._update(self._now_s())
        response.success, response.message = True, 'averaging restarted'
        self.get_logger().info('reset: averaging restarted')
        return response


def main(args: list[str] | None = None) -> int:
    """Run the te_tsa node until Ctrl-C (Jazzy idiom, :mod:`gear_runtime.node_main`)."""
    return run_node(TeTsaNode, 'te_tsa', (RigError, OSError), args, events=True,
                    parameters=te_tsa_parameters, summary=__doc__.split('\n\n')[0])

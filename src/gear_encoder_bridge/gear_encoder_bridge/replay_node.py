"""The ``replay`` node: publishes the encoder topics from a recording.

Usage (``ros2 run`` on a Jazzy install, ``scripts/ros2run`` here)::

    ros2 run gear_encoder_bridge replay --ros-args -p bag:=bags/tooth15_d08 -p rate:=10.0 \
        [-p loop:=true] [-p start_offset_s:=1.0] [-p end_offset_s:=5.0] \
        [-r /gear/encoder/pinion:=/rig2/encoder/pinion]

Sources are read through :func:`gear_io.sources.open_recording`; the timeline (offsets, loop
seams) and the policy of when to publish what (pacing, the consumer and acknowledgement
windows below: :class:`gear_encoder_bridge.playback.Player`) are
:mod:`gear_encoder_bridge.playback`. This file only declares parameters, publishes, runs the
player in a thread and logs.

No loss, at every rate
----------------------
Topics use the contract QoS (reliable, keep last 100). With keep-last, a writer that gets
more than ``depth`` messages ahead of a reader's acknowledgements overwrites samples the
reader has not received. The node therefore never has more than ``max_outstanding``
(default 25, at most the depth) unacknowledged messages per publisher: after that many it
blocks in ``Publisher.wait_for_all_acked`` until every matched reliable subscription has
acknowledged all of them. It also waits, before the first message, until each topic has
``wait_for_subscribers`` matched subscriptions (default 1), and at the end until everything
published is acknowledged, so nothing is lost to discovery or to the writer going away.
At ``rate`` 0 this acknowledgement window is the only limit: the replay runs as fast as the
transport delivers into the subscribers. At ``rate`` > 0 it is paced by the rig stamps and
the window only slows it if a subscriber falls behind.

DDS acknowledges a sample once it is in the subscriber's history, not once the application
has taken it, so acknowledgements alone cannot stop a subscriber whose callbacks are slower
than the transport from overflowing its own keep-last history (depth >= 50 by contract).
That needs the consumer's word: a consumer that reports the pulses it has taken on
``/gear/encoder/consumed`` (:class:`gear_runtime.feedback.ConsumerFeedback`, two
lines in a node) is never more than ``consumer_window`` (default 40) batches per topic behind
what the replay has published, so nothing can be lost at any processing speed. A consumer
that does not report is protected by the acknowledgement window only; give it a ``rate`` it
can follow. A reporting consumer that falls silent for ``consumer_timeout_s`` while it holds
playback is dropped from the window, with a warning.

A recording of ``gear/tsa`` alone (``gear_io.tsa_reader``: no encoder topic, an AngleSignal
topic ending in ``gear/tsa``, as ``ros2 bag record`` of a te_tsa writes it) is played as it
is onto ``gear/tsa`` (reliable, transient local) for a ``diagnoser``: at ``rate`` times the
recorded spacing, or at rate 0 each message once the previous one is acknowledged; the
encoder parameters are then unused.

Exit codes: 0 at the end of the recording (or on Ctrl-C), 2 for a bad recording or bad
parameters (one ERROR line, nothing published), 1 on an unexpected failure while playing.
"""
from __future__ import annotations

import math
import sys
import threading
from typing import Any

from gear_msgs.msg import ConsumerProgress, EncoderIntervals
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from gear_encoder_bridge.playback import Player, PlayItem, plan_loop, playback
from gear_io.sources import RecordingError, open_recording, scan
from gear_msgs_py.codecs import encoder_intervals_msg
from gear_msgs_py.topics import (
    ENCODER_CONSUMED_QOS,
    ENCODER_CONSUMED_TOPIC,
    ENCODER_QOS,
    ENCODER_TOPICS,
)
from gear_runtime.feedback import parse_feedback
from gear_runtime.node_main import descriptor as _descriptor
from gear_runtime.node_main import run_node

MAX_RATE = 1000.0
MATCH_SETTLE_S = 0.5
"""Playback starts this long after every wanted subscription matched [s]."""


class ReplayError(ValueError):
    """Bad parameters for a replay (one line)."""


PARAMETERS = {
    'bag': ('', _descriptor(
        'Recording to play: a rosbag2 directory (mcap or sqlite3), a .mcap file, or a DAQ '
        'file (.csv with encoder,interval_s or encoder,counts rows; .npz with pinion and gear '
        'interval arrays)', read_only=True)),
    'rate': (1.0, _descriptor(
        'Playback speed: 1.0 = recorded speed (rig stamps), N = N times faster, 0 = as '
        'fast as the subscribers acknowledge, without loss', float_range=(0.0, MAX_RATE))),
    'loop': (False, _descriptor(
        'Replay the window endlessly; the window is cut to whole pinion revolutions so '
        'first_pulse_index continues without a gap across loops', read_only=True)),
    'start_offset_s': (0.0, _descriptor(
        'Skip batches stamped less than this after the first batch [s]', read_only=True,
        float_range=(0.0, 1e9))),
    'end_offset_s': (0.0, _descriptor(
        'Stop before batches stamped this long after the first batch [s]; 0 = to the end',
        read_only=True, float_range=(0.0, 1e9))),
    'topics': (Parameter.Type.STRING_ARRAY, _descriptor(
        'Bags only: EncoderIntervals topics to read (empty = all)', read_only=True)),
    'batch_size': (3600, _descriptor(
        'DAQ files only: intervals per published batch', read_only=True,
        int_range=(1, 1_000_000))),
    'clock_hz': (0.0, _descriptor(
        'CSV counts only: timer clock [Hz]; 0 = from the "# clock_hz:" line of the file',
        read_only=True, float_range=(0.0, 1e12))),
    'pulses_per_rev': (0, _descriptor(
        'DAQ files only: encoder lines; 0 = from the file, else 3600', read_only=True,
        int_range=(0, 2**31 - 1))),
    'wait_for_subscribers': (1, _descriptor(
        'Matched subscriptions each encoder topic needs before playback starts (0 = start '
        'at once)', int_range=(0, 100))),
    'max_outstanding': (25, _descriptor(
        'Unacknowledged messages per topic before the replay waits for acknowledgements '
        '(at most the topic depth, so the writer never overwrites an undelivered message)',
        int_range=(1, ENCODER_QOS.depth))),
    'consumer_window': (40, _descriptor(
        'Batches per topic the replay may run ahead of the slowest consumer that reports its '
        'progress on /gear/encoder/consumed (below the subscribers\' depth, >= 50)',
        int_range=(1, ENCODER_QOS.depth - 1))),
    'consumer_timeout_s': (5.0, _descriptor(
        'A reporting consumer silent this long while it holds playback is dropped [s]',
        float_range=(0.1, 3600.0))),
    'progress_period_s': (2.0, _descriptor(
        'Seconds between progress log lines', float_range=(0.1, 3600.0))),
}


class ReplayNode(Node):
    """Publishes ``/gear/encoder/{pinion,gear}`` from a recording (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('replay', **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._coerce_integer_overrides()
        for name, (default, descriptor) in PARAMETERS.items():
            self.declare_parameter(name, default, descriptor)
        p = {name: self._value(name) for name in PARAMETERS}
        if not p['bag']:
            raise ReplayError('parameter bag is required (-p bag:=PATH)')
        self.tsa = self._tsa_recording(p['bag'])
        if self.tsa is not None:  # a recording of gear/tsa alone: play it to a diagnoser
            self._init_tsa(p['rate'])
            return
        self.recording = open_recording(
            p['bag'], topics=list(p['topics'] or []) or None, batch_size=p['batch_size'],
            clock_hz=p['clock_hz'] or None, pulses_per_rev=p['pulses_per_rev'] or None)
        self.start_offset_s, self.end_offset_s = p['start_offset_s'], p['end_offset_s']
        # Read everything once before publishing anything: a corrupt record later in the
        # file is then an error now, not after half the recording has gone out.
        self.stats = scan(self.recording, self.start_offset_s, self.end_offset_s)
        if not self.stats.batches:
            raise RecordingError(f'{self.recording.info.path}: no batches in the window '
                                 f'[{self.start_offset_s}, {self.end_offset_s or "end"}) s')
        self.loop = p['loop']
        self.plan = plan_loop(self.recording, self.start_offset_s, self.end_offset_s,
                              self.stats) if self.loop else None
        self.publishers_ = {e: self.create_publisher(EncoderIntervals, ENCODER_TOPICS[e],
                                                     ENCODER_QOS)
                            for e in self.stats.encoders}
        self._thread: threading.Thread | None = None
        self._matched_at: float | None = None
        self.player = Player(
            {e: pub.topic_name for e, pub in self.publishers_.items()}, self._publish,
            rate=p['rate'], consumer_window=p['consumer_window'],
            consumer_timeout_s=p['consumer_timeout_s'], consumers=self._consumers,
            acked=self._acked, max_outstanding=p['max_outstanding'],
            ready=self._subscribers_missing, log=self._log, on_progress=self._log_progress,
            progress_period_s=p['progress_period_s'])
        self._feedback = self.create_subscription(
            ConsumerProgress, ENCODER_CONSUMED_TOPIC, self._on_feedback, ENCODER_CONSUMED_QOS)
        self.exit_code: int | None = None
        info = self.recording.info
        self.get_logger().info(
            f'{info.summary()}; playing {self.stats.batches} batches, {self.stats.pulses} '
            f'pulses, {self.stats.span_s:.3f} s of rig time at rate {p["rate"]:g}'
            + (' (0: as fast as subscribers acknowledge)' if p['rate'] == 0 else '')
            + ''.join(f'; {e} -> {pub.topic_name}' for e, pub in self.publishers_.items()))
        if self.plan is not None:
            pl = self.plan
            self.get_logger().info(
                f'loop: period {pl.period_s:.4f} s = {pl.revolutions} whole {pl.reference} '
                f'revolutions; pulses per loop '
                + ', '.join(f'{e} {pl.span[e]}' for e in pl.span)
                + '; tail not looped: ' + ', '.join(f'{e} {pl.dropped[e]}' for e in pl.dropped))

    # ------------------------------------------------------------------ parameters
    def _coerce_integer_overrides(self) -> None:
        """Accept ``-p rate:=10`` for double parameters, as users type it."""
        overrides = getattr(self, '_parameter_overrides', {})
        for name, (default, _) in PARAMETERS.items():
            given = overrides.get(name)
            if isinstance(default, float) and given is not None \
                    and given.type_ == Parameter.Type.INTEGER:
                overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(given.value))

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        values = {p.name: p.value for p in params}
        for name in ('rate', 'start_offset_s', 'end_offset_s', 'clock_hz', 'progress_period_s'):
            v = values.get(name)
            if v is not None and not math.isfinite(v):
                return SetParametersResult(successful=False, reason=f'{name} must be finite')
        start = values.get('start_offset_s', self._current('start_offset_s', 0.0))
        end = values.get('end_offset_s', self._current('end_offset_s', 0.0))
        if end and end <= start:
            return SetParametersResult(
                successful=False,
                reason=f'end_offset_s ({end}) must exceed start_offset_s ({start}), or be 0')
        if 'rate' in values and hasattr(self, 'player'):
            self.player.set_rate(values['rate'])
            self.get_logger().info(f'rate set to {values["rate"]:g}')
        return SetParametersResult(successful=True)

    def _value(self, name: str) -> Any:
        try:
            return self.get_parameter(name).value
        except ParameterUninitializedException:
            return None

    def _current(self, name: str, default: Any) -> Any:
        return self.get_parameter(name).value if self.has_parameter(name) else default

    # ------------------------------------------------------------------ gear/tsa
    @staticmethod
    def _tsa_recording(bag: str) -> Any:
        """The bag's gear/tsa messages if it holds them and no encoder topic, else None."""
        from gear_io.tsa_reader import read_tsa_recording

        try:
            return read_tsa_recording(bag)
        except Exception:  # noqa: BLE001 - not a TSA recording: open_recording reports
            return None

    def _init_tsa(self, rate: float) -> None:
        """Set up the TSA mode: one ``gear/tsa`` publisher (contract QoS), no player."""
        from gear_msgs.msg import AngleSignal

        from gear_msgs_py.topics import TSA_QOS, TSA_TOPIC

        self.pub_tsa = self.create_publisher(AngleSignal, TSA_TOPIC, TSA_QOS)
        self._tsa_stop = threading.Event()
        self._tsa_rate = rate
        self._thread = None
        self.exit_code = None
        self.get_logger().info(
            f'{self.tsa.path}: {len(self.tsa.raw)} {self.tsa.topic} messages (a TSA '
            f'recording) -> {self.pub_tsa.topic_name} at rate {rate:g}')

    def _play_tsa(self) -> int:
        """Publish the recorded TSAs at ``rate`` times their recorded spacing.

        Rate 0: each message as soon as the subscribers acknowledged the previous one (the
        topic keeps the last message only, so a diagnoser slower than that sees the latest).
        """
        import time

        need = self.get_parameter('wait_for_subscribers').value
        while self.pub_tsa.get_subscription_count() < need:
            if self._tsa_stop.wait(0.05):
                return 0
        t_wall, t_rec = time.monotonic(), self.tsa.stamps_ns[0] if self.tsa.stamps_ns else 0
        for t, raw in zip(self.tsa.stamps_ns, self.tsa.raw):
            rate = self.get_parameter('rate').value
            if rate > 0:
                due = t_wall + (t - t_rec) * 1e-9 / rate
                if self._tsa_stop.wait(max(0.0, due - time.monotonic())):
                    break
            elif self._tsa_stop.is_set():
                break
            self.pub_tsa.publish(raw)
            if rate <= 0:
                self.pub_tsa.wait_for_all_acked(Duration(seconds=5.0))
        self.pub_tsa.wait_for_all_acked(Duration(seconds=5.0))
        self.get_logger().info(f'done: {len(self.tsa.raw)} TSA messages in '
                               f'{time.monotonic() - t_wall:.2f} s')
        return 0

    # ------------------------------------------------------------------ consumers
    def _on_feedback(self, msg: ConsumerProgress) -> None:
        try:
            name, taken = parse_feedback(msg)
        except ValueError as err:
            self.get_logger().warning(str(err), throttle_duration_sec=5.0)
            return
        self.player.report(name, taken)

    # ------------------------------------------------------------------ playing
    def start(self) -> None:
        """Start publishing in a worker thread (the executor keeps serving parameters)."""
        self._thread = threading.Thread(target=self._run, name='replay', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Ask the worker to stop and wait for it."""
        if self.tsa is not None:
            self._tsa_stop.set()
        else:
            self.player.stop()
        if self._thread is not None:
            self._thread.join(timeout=10.0)

    @property
    def done(self) -> bool:
        """True once the worker has finished (see :attr:`exit_code`)."""
        return self.exit_code is not None

    def _run(self) -> None:
        try:
            self.exit_code = self._play()
        except Exception as exc:  # noqa: BLE001 - report, never leave the process hanging
            if not self.context.ok():
                self.exit_code = 0     # the context was shut down under us: nothing to report
                return
            self.get_logger().error(f'replay failed: {type(exc).__name__}: {exc}')
            self.exit_code = 1

    def _play(self) -> int:
        if self.tsa is not None:
            return self._play_tsa()
        # Not read-only: the values set by the time playback starts apply.
        self.player.max_outstanding = self.get_parameter('max_outstanding').value
        self.player.progress_period_s = self.get_parameter('progress_period_s').value
        items = playback(self.recording, self.start_offset_s, self.end_offset_s, self.loop,
                         self.plan, keep_looping=lambda: not self.player.stopped)
        finished = self.player.run(items)
        if self.player.started:
            self._log_summary(stopped=not finished)
        return 0

    def _publish(self, item: PlayItem) -> None:
        # header.stamp: this node's clock (wall or sim time); rig_stamp: the recorded time.
        self.publishers_[item.encoder_id].publish(encoder_intervals_msg(
            item.batch, self.get_clock().now().nanoseconds * 1e-9))

    def _acked(self, encoder_id: str, timeout_s: float) -> bool:
        return self.publishers_[encoder_id].wait_for_all_acked(Duration(seconds=timeout_s))

    def _subscribers_missing(self) -> str:
        """What playback still waits for: subscribers, then :data:`MATCH_SETTLE_S` of them.

        This writer sees a subscription matched as soon as it has discovered the reader;
        the reader may not have discovered this writer yet and would then drop the first
        messages, so playback starts only once all were matched for a moment.
        """
        import time

        need = self.get_parameter('wait_for_subscribers').value
        short = [p.topic_name for p in self.publishers_.values()
                 if p.get_subscription_count() < need]
        if short:
            self._matched_at = None
            return f'{need} subscriber(s) on {", ".join(short)}'
        if need and self._matched_at is None:
            self._matched_at = time.monotonic()
        if need and time.monotonic() - self._matched_at < MATCH_SETTLE_S:
            return 'the subscribers to discover this replay'
        return ''

    def _consumers(self) -> int:
        return self.count_publishers(self._feedback.topic_name)

    def _log(self, level: str, text: str) -> None:
        getattr(self.get_logger(), level)(text)

    def _log_progress(self, item: PlayItem) -> None:
        st = self.player.stats
        sent, total = st.batches, self.stats.batches
        done = f'{sent}/{total} batches ({100.0 * sent / total:.0f} %)' \
            if not self.loop else f'loop {item.loop}, {sent} batches'
        self.get_logger().info(
            f'{done}, rig time {st.play_time_s:.2f} s, '
            f'{st.play_time_s / max(self.player.elapsed_s(), 1e-9):.1f}x real time')

    def _log_summary(self, stopped: bool) -> None:
        st = self.player.stats
        wall = self.player.elapsed_s()
        self.get_logger().info(
            f'{"stopped" if stopped else "done"}: {st.batches} batches, {st.pulses} pulses ('
            + ', '.join(f'{e} {n}' for e, n in st.published.items())
            + f' batches), {st.play_time_s:.3f} s of rig time in {wall:.2f} s '
            f'({st.play_time_s / max(wall, 1e-9):.1f}x real time)')


def main(args: list[str] | None = None) -> int:
    """Run the replay node (Jazzy idiom, see :mod:`node_main`); returns the exit code."""
    return run_node(ReplayNode, 'replay', (RecordingError, ReplayError), args, fast_acks=True,
                    parameters=lambda: PARAMETERS, summary=__doc__.split('\n\n')[0])


if __name__ == '__main__':
    sys.exit(main())

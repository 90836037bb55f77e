"""The ``live`` node: publishes the encoder topics from a counter device (UDP or serial).

Usage::

    ros2 run gear_encoder_bridge live --ros-args -p transport:=udp -p port:=47800
    ros2 run gear_encoder_bridge live --ros-args -p transport:=serial \
        -p device:=/dev/ttyUSB0 -p baud:=921600

The frame format is in the package README (:mod:`gear_io.frame`); validation,
loss detection and counting are :class:`gear_encoder_bridge.live.FrameTracker`. A reader
thread receives (UDP: a non-blocking socket polled with ``select``; serial: pyserial with a
short timeout, reopened with exponential backoff when the port disappears) and publishes;
a timer logs the counters every ``report_period_s`` when something changed.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
import copy
from functools import partial
import ipaddress
import math
import select
import socket
import sys
import threading
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from gear_msgs.msg import EncoderIntervals
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from gear_encoder_bridge.live import FrameTracker, link_health
from gear_io.frame import MAX_COUNTS, MAX_FRAME_BYTES
from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.codecs import encoder_intervals_msg
from gear_msgs_py.diagnosis import number_string, status_name
from gear_msgs_py.topics import DIAGNOSIS_QOS, DIAGNOSTICS_TOPIC, ENCODER_QOS, ENCODER_TOPICS
from gear_runtime.node_main import descriptor, run_node

DEFAULT_PORT = 47800
POLL_S = 0.1


class LiveError(ValueError):
    """Bad live-node configuration (one line)."""




# The live node's parameters are read-only unless said otherwise (a device link is set once).
_descriptor = partial(descriptor, read_only=True)

PARAMETERS = {
    'transport': ('udp', _descriptor('Device link: udp or serial')),
    'bind': ('127.0.0.1', _descriptor(
        'UDP: local address to listen on (an IP literal; default loopback only)')),
    'port': (DEFAULT_PORT, _descriptor('UDP: port to listen on', int_range=(1, 65535))),
    'device': ('/dev/ttyUSB0', _descriptor('Serial: device path (or a pyserial URL)')),
    'baud': (921600, _descriptor('Serial: baud rate', int_range=(50, 20_000_000))),
    'max_counts': (MAX_COUNTS, _descriptor(
        f'Largest frame accepted, in counts (frames above are rejected as oversize; the '
        f'format allows {MAX_COUNTS})', int_range=(1, MAX_COUNTS))),
    'pulses_per_rev': (3600, _descriptor(
        'Encoder lines, published in every batch', int_range=(1, 2**31 - 1))),
    'udp_buffer_bytes': (4 * 1024 * 1024, _descriptor(
        'UDP: socket receive buffer requested from the kernel', int_range=(65536, 2**30))),
    'reconnect_max_s': (10.0, _descriptor(
        'Serial: longest wait between attempts to reopen a lost port [s]',
        float_range=(0.1, 3600.0))),
    'report_period_s': (5.0, _descriptor(
        'Seconds between counter log lines (only when something changed)', read_only=False,
        float_range=(0.1, 3600.0))),
}


class LiveNode(Node):
    """Publishes ``/gear/encoder/{pinion,gear}`` from device frames (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('live', **kwargs)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        for name, (default, desc) in PARAMETERS.items():
            self.declare_parameter(name, default, desc)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.params = p
        self.tracker = FrameTracker(p['pulses_per_rev'], p['max_counts'])
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.exit_code: int | None = None
        self._sock = self._open_udp() if p['transport'] == 'udp' else None
        self.publishers_ = {e: self.create_publisher(EncoderIntervals, t, ENCODER_QOS)
                            for e, t in ENCODER_TOPICS.items()}
        self._reported = self.tracker.counters.line()   # log only once something happens
        self._timer = self.create_timer(p['report_period_s'], self._report)
        # Link health on /diagnostics at 1 Hz (rqt_robot_monitor): ERROR for rejected frames.
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSIS_QOS)
        self._diag_before = copy.deepcopy(self.tracker.counters)
        self.create_timer(1.0, self._publish_health)
        where = (f'udp {self._sock.getsockname()[0]}:{self._sock.getsockname()[1]}'
                 if self._sock else f'serial {p["device"]} at {p["baud"]} baud')
        self._where = where
        self.get_logger().info(
            f'listening on {where}; frames up to {p["max_counts"]} counts; '
            + ', '.join(f'{e} -> {pub.topic_name}' for e, pub in self.publishers_.items()))

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for prm in params:
            if prm.name == 'transport' and prm.value not in ('udp', 'serial'):
                return SetParametersResult(
                    successful=False, reason=f'transport {prm.value!r} is not udp or serial')
            if prm.name == 'bind':
                try:
                    ipaddress.ip_address(prm.value)
                except ValueError:
                    return SetParametersResult(
                        successful=False, reason=f'bind {prm.value!r} is not an IP address')
            if prm.name == 'device' and not prm.value:
                return SetParametersResult(successful=False, reason='device is empty')
            if prm.name == 'report_period_s':
                if not math.isfinite(prm.value):
                    return SetParametersResult(successful=False,
                                               reason='report_period_s must be finite')
                if hasattr(self, '_timer'):
                    self._timer.cancel()
                    self.destroy_timer(self._timer)
                    self._timer = self.create_timer(prm.value, self._report)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ lifecycle
    def _open_udp(self) -> socket.socket:
        p = self.params
        family = socket.AF_INET6 if ':' in p['bind'] else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, p['udp_buffer_bytes'])
            sock.bind((p['bind'], p['port']))
        except OSError as err:
            sock.close()
            raise LiveError(f'cannot listen on udp {p["bind"]}:{p["port"]}: '
                            f'{err.strerror or err}') from None
        sock.setblocking(False)
        return sock

    def start(self) -> None:
        """Start the reader thread."""
        target = self._udp_loop if self._sock else self._serial_loop
        self._thread = threading.Thread(target=self._guard(target), name='live', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the reader thread, log the final counters, close the socket."""
        first = not self._stop.is_set()
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if first and self.context.ok():
            self._report(final=True)
        if self._sock is not None:
            self._sock.close()

    @property
    def done(self) -> bool:
        """True if the reader thread ended by itself (it only does on failure)."""
        return self.exit_code is not None

    def _guard(self, target: Callable[[], None]) -> Callable[[], None]:
        def run() -> None:
            try:
                target()
            except Exception as exc:  # noqa: BLE001 - report, then end the process
                if not self._stop.is_set() and self.context.ok():
                    self.get_logger().error(f'reader failed: {type(exc).__name__}: {exc}')
                    self.exit_code = 1
        return run

    # ------------------------------------------------------------------ reading
    def _publish(self, batches: Iterable[EncoderBatch]) -> None:
        for b in batches:
            # header.stamp: this node's clock; rig_stamp: the counter's time of the batch.
            self.publishers_[b.encoder_id].publish(encoder_intervals_msg(
                b, self.get_clock().now().nanoseconds * 1e-9))
        events = self.tracker.pop_events()
        for line in events:
            if line.split(': ', 1)[-1].startswith('first frame'):
                self.get_logger().info(line)
            else:
                self.get_logger().warning(line)

    def _udp_loop(self) -> None:
        buf = bytearray(MAX_FRAME_BYTES + 1)
        view = memoryview(buf)
        sock = self._sock
        while not self._stop.is_set():
            ready, _, _ = select.select([sock], [], [], POLL_S)
            if not ready:
                continue
            while True:
                try:
                    n = sock.recv_into(buf)
                except BlockingIOError:
                    break
                if n > MAX_FRAME_BYTES:      # too big for any frame; the rest was cut off
                    with self._lock:
                        self.tracker.datagram(bytes(view[:n]))
                    continue
                with self._lock:
                    batches = self.tracker.datagram(bytes(view[:n]))
                self._publish(batches)

    def _serial_loop(self) -> None:
        import serial

        p = self.params
        backoff = 0.5
        failures = 0
        while not self._stop.is_set():
            try:
                port = serial.serial_for_url(p['device'], baudrate=p['baud'], timeout=POLL_S)
            except (serial.SerialException, OSError, ValueError) as err:
                failures += 1
                if failures == 1 or failures % 10 == 0:
                    self.get_logger().warning(
                        f'serial {p["device"]}: cannot open ({_short(err)}); retrying every '
                        f'<= {p["reconnect_max_s"]:g} s (attempt {failures})')
                self._stop.wait(backoff)
                backoff = min(backoff * 2.0, p['reconnect_max_s'])
                continue
            self.get_logger().info(f'serial {p["device"]} open at {p["baud"]} baud'
                                   + (f' after {failures} failed attempts' if failures else ''))
            failures, backoff = 0, 0.5
            with self._lock:
                self.tracker.reset_stream()
            try:
                while not self._stop.is_set():
                    data = port.read(max(1, port.in_waiting))
                    if data:
                        with self._lock:
                            batches = self.tracker.stream(data)
                        self._publish(batches)
            except (serial.SerialException, OSError) as err:
                self.get_logger().warning(f'serial {p["device"]}: port lost ({_short(err)}); '
                                          'reopening')
            finally:
                port.close()

    # ------------------------------------------------------------------ reporting
    def _publish_health(self) -> None:
        with self._lock:
            now = copy.deepcopy(self.tracker.counters)
        level, message, values = link_health(now, self._diag_before, 1.0)
        self._diag_before = now
        status = DiagnosticStatus(name=status_name(self.get_name(), self.get_namespace(),
                                                   'gear_encoder_bridge: '),
                                  hardware_id=self._where, message=message)
        status.level = bytes([level])
        status.values = [KeyValue(key=k, value=number_string(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)

    def _report(self, final: bool = False) -> None:
        with self._lock:
            c = self.tracker.counters
            line = c.line()
            tracks = ', '.join(f'{e} {t.frames} frames' for e, t in self.tracker.tracks.items())
        if line != self._reported or final:
            self._reported = line
            self.get_logger().info(('final: ' if final else '') + line
                                   + (f' ({tracks})' if tracks else ''))


def _short(err: BaseException) -> str:
    return ' '.join(str(err).split())[:200]


def main(args: list[str] | None = None) -> int:
    """Run the live node (Jazzy idiom, see :mod:`node_main`); returns the exit code."""
    return run_node(LiveNode, 'live', (LiveError,), args, parameters=lambda: PARAMETERS,
                    summary=__doc__.split('\n\n')[0])


if __name__ == '__main__':
    sys.exit(main())


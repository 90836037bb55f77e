"""``diagnose --mcap-out FILE``: the monitor's outputs over time as a bare ``.mcap`` file.

Every timeline diagnosis is written as the live monitor publishes it: ``/gear/crack``
(gear_msgs/CrackEstimate), ``/gear/diagnosis`` (diagnostic_msgs/DiagnosticArray, one status
with every number as a KeyValue, :mod:`gear_msgs_py.diagnosis`), and, when there is a TSA,
``/gear/tsa`` and ``/gear/moving_average`` (gear_msgs/AngleSignal, mm/s). Messages are ROS 2
CDR with ``ros2msg`` schemas (the full message definitions from the rosbags typestore), log
time = the diagnosis's rig time, so Foxglove, rosbags' ``AnyReader`` and the mcap ros2
decoder read it. No rclpy messages: rosbags builds and serialises them, ``mcap`` writes them.

The file is written beside its destination and moved into place when complete; an existing
file is replaced only when asked (``force``).
"""
from __future__ import annotations

import math
import os
from pathlib import Path
import tempfile
from typing import TYPE_CHECKING, Any

from gear_msgs_py.diagnosis import STATE_LEVEL, number_string, status_name
from gear_msgs_py.estimate import INT_KEYS, NUMBER_KEYS
from gear_msgs_py.topics import (
    CRACK_TOPIC,
    DIAGNOSIS_TOPIC,
    MOVING_AVERAGE_TOPIC,
    TSA_TOPIC,
    resolved,
)
from gear_msgs_py.typestore import gear_typestore

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_te_monitor.pipeline import Analysis

MM_PER_M = 1e3
CRACK = 'gear_msgs/msg/CrackEstimate'
ANGLE = 'gear_msgs/msg/AngleSignal'
DIAG = 'diagnostic_msgs/msg/DiagnosticArray'
TOPICS = {resolved(CRACK_TOPIC): CRACK, resolved(DIAGNOSIS_TOPIC): DIAG,
          resolved(TSA_TOPIC): ANGLE, resolved(MOVING_AVERAGE_TOPIC): ANGLE}
"""The topics written and their types."""


class McapOutput:
    """Writes diagnoses to ``path`` (a temporary file until :meth:`commit`).

    Args:
        path: Destination ``.mcap`` file.
        rig: The rig (gearbox name and rig id of the diagnosis status).
        lines: Pinion encoder lines (the TSA's angle grid).
    """

    def __init__(self, path: Path, rig: Rig, lines: int) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = path
        self.rig = rig
        self.step_deg = 360.0 / lines
        self.store = gear_typestore()
        fd, tmp = tempfile.mkstemp(prefix=f'.{path.name}.', suffix='.part', dir=path.parent)
        self._tmp = Path(tmp)
        self._file = os.fdopen(fd, 'wb')
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library='gear_te_monitor diagnose')
        self._channels: dict[str, int] = {}
        self.counts: dict[str, int] = dict.fromkeys(TOPICS, 0)
        schemas: dict[str, int] = {}
        for topic, typename in TOPICS.items():
            if typename not in schemas:
                text, _ = self.store.generate_msgdef(typename, ros_version=2)
                schemas[typename] = self._writer.register_schema(
                    typename, 'ros2msg', text.encode())
            self._channels[topic] = self._writer.register_channel(
                topic, 'cdr', schemas[typename])

    def _write(self, topic: str, msg: Any, stamp_s: float) -> None:
        ns = max(int(round(stamp_s * 1e9)), 0)
        data = self.store.serialize_cdr(msg, TOPICS[topic])
        self._writer.add_message(self._channels[topic], log_time=ns, data=bytes(data),
                                 publish_time=ns, sequence=self.counts[topic])
        self.counts[topic] += 1

    def _header(self, stamp_s: float, frame_id: str = 'pinion') -> Any:
        t = self.store.types['builtin_interfaces/msg/Time']
        sec = math.floor(max(stamp_s, 0.0))
        nsec = min(int(round((max(stamp_s, 0.0) - sec) * 1e9)), 999_999_999)
        return self.store.types['std_msgs/msg/Header'](stamp=t(sec=sec, nanosec=nsec),
                                                       frame_id=frame_id)

    def _angle(self, name: str, values: Any, revolutions: int, stamp_s: float) -> Any:
        import numpy as np

        from gear_msgs_py.typestore import tsa_context_record

        return self.store.types[ANGLE](
            header=self._header(stamp_s), name=name, unit='mm/s',
            angle_start_deg=0.5 * self.step_deg, angle_step_deg=self.step_deg,
            revolutions=int(revolutions),
            values=np.ascontiguousarray(np.asarray(values, dtype=np.float64) * MM_PER_M),
            context=tsa_context_record(self.store))

    def add(self, a: Analysis, stamp_s: float, extra: dict | None = None) -> None:
        """Write one diagnosis (crack, diagnosis, and TSA + moving average when present)."""
        est = a.estimate
        if a.tsa is not None:
            self._write(resolved(TSA_TOPIC), self._angle('tsa', a.tsa, est.revolutions,
                                                         stamp_s), stamp_s)
            if a.localiser is not None:
                self._write(resolved(MOVING_AVERAGE_TOPIC), self._angle(
                    'moving_average', a.localiser.moving_average, est.revolutions, stamp_s),
                    stamp_s)
        values = {k: (int(getattr(est, k)) if k in INT_KEYS else float(getattr(est, k)))
                  for k in NUMBER_KEYS}
        self._write(resolved(CRACK_TOPIC), self.store.types[CRACK](
            header=self._header(stamp_s), **values), stamp_s)
        kv = self.store.types['diagnostic_msgs/msg/KeyValue']
        numbers = est.numbers()
        numbers.update(extra or {})
        status = self.store.types['diagnostic_msgs/msg/DiagnosticStatus'](
            level=STATE_LEVEL[est.state], name=status_name(self.rig.gearbox_name),
            message=a.message, hardware_id=self.rig.rig_id,
            values=[kv(key=k, value=number_string(v)) for k, v in numbers.items()])
        self._write(resolved(DIAGNOSIS_TOPIC), self.store.types[DIAG](
            header=self._header(stamp_s, ''), status=[status]), stamp_s)

    def commit(self) -> Path:
        """Finish the file and move it into place; returns its path."""
        self._writer.finish()
        self._file.close()
        os.chmod(self._tmp, 0o666 & ~_umask())
        os.replace(self._tmp, self.path)
        return self.path

    def discard(self) -> None:
        """Drop the temporary file (nothing is put in place)."""
        try:
            self._file.close()
        finally:
            self._tmp.unlink(missing_ok=True)


def _umask() -> int:
    """The process umask."""
    from gear_te_monitor.cli import umask

    return umask()

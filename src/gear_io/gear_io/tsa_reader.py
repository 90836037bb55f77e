"""Recordings of ``gear/tsa`` alone (the te_tsa's output), read for an offline diagnosis.

A rosbag2 directory (mcap or sqlite3, rosbags' ``AnyReader``) or a bare ``.mcap`` file that
holds a ``gear_msgs/msg/AngleSignal`` topic named ``.../gear/tsa`` and no encoder topic.
The messages are returned as raw CDR (decode them with
``gear_msgs_py.typestore.deserialize_angle_signal``: rosbags cannot read every Fast CDR
TSA). Imports no ROS code.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from gear_msgs_py.topics import TSA_TOPIC
from gear_msgs_py.typestore import ANGLE_SIGNAL, ENCODER_INTERVALS, gear_typestore


@dataclass
class TsaRecording:
    """The ``gear/tsa`` messages of a recording, in recorded order.

    Attributes:
        path: The recording.
        topic: The TSA topic's full name.
        raw: CDR bytes of each message.
        stamps_ns: Each message's log time [ns].
    """

    path: Path
    topic: str
    raw: list = field(default_factory=list)
    stamps_ns: list = field(default_factory=list)


def _is_tsa(topic: str, msgtype: str) -> bool:
    return msgtype == ANGLE_SIGNAL and topic.rstrip('/').endswith(TSA_TOPIC)


def read_tsa_recording(path: str | Path) -> TsaRecording | None:
    """The TSA messages of ``path``; None when it holds an encoder topic or no gear/tsa.

    Raises:
        OSError, ValueError: an unreadable container (the caller reports one line).
    """
    p = Path(path).expanduser()
    if p.is_file() and p.name == 'metadata.yaml':
        p = p.parent
    if p.is_dir():
        from rosbags.highlevel import AnyReader

        with AnyReader([p], default_typestore=gear_typestore()) as reader:
            types = {c.topic: c.msgtype for c in reader.connections}
            if ENCODER_INTERVALS in types.values():
                return None
            tsa = [c for c in reader.connections if _is_tsa(c.topic, c.msgtype)]
            if not tsa:
                return None
            rec = TsaRecording(p, tsa[0].topic)
            for _, t, raw in reader.messages(connections=[tsa[0]]):
                rec.raw.append(bytes(raw))
                rec.stamps_ns.append(int(t))
            return rec
    if p.is_file() and p.suffix.lower() == '.mcap':
        from mcap.reader import make_reader

        with p.open('rb') as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                raise ValueError(f'{p}: mcap file without a summary section')
            names = {ch.topic: (summary.schemas[ch.schema_id].name
                                if ch.schema_id in summary.schemas else '')
                     for ch in summary.channels.values()}
            if ENCODER_INTERVALS in names.values():
                return None
            topics = [t for t, n in names.items() if _is_tsa(t, n)]
            if not topics:
                return None
            rec = TsaRecording(p, topics[0])
            for _, _, msg in reader.iter_messages(topics=[topics[0]], log_time_order=True):
                rec.raw.append(bytes(msg.data))
                rec.stamps_ns.append(int(msg.log_time))
            return rec
    return None

"""Bags as recordings (ROS-free): rosbag2 directories and bare ``.mcap`` files.

* :class:`Rosbag2Recording`: a rosbag2 directory (mcap or sqlite3 storage) read with rosbags'
  ``AnyReader``.
* :class:`McapRecording`: a bare ``.mcap`` file (as ``ros2 bag record`` or the mcap_ros2
  writer produce it) read with the ``mcap`` library.

Both share :class:`_BagRecording`: each EncoderIntervals topic is checked (its recorded
definition against gear_msgs' own, its first record decoded, one topic per encoder) when the
bag is opened, and every record is decoded strictly with the gear typestore when read. The
decoding is bulk: the intervals of a record are a ``numpy.frombuffer`` view of the CDR bytes
(rosbags' deserializer). Only the container access differs between the two.
"""
from __future__ import annotations

from abc import abstractmethod
from collections.abc import Iterable, Iterator
from contextlib import closing
import io
from pathlib import Path
from typing import Any

import numpy as np

from gear_io.recording import (
    ENCODER_IDS,
    RecordingBase,
    RecordingError,
    RecordingInfo,
    Window,
    fail,
    one_line,
)
from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.typestore import (
    ENCODER_INTERVALS,
    deserialize_encoder_intervals,
    first_release_text,
    gear_typestore,
    msg_definitions,
)

MCAP_MAGIC = b'\x89MCAP0\r\n'


def _normalise_msgdef(text: str) -> list[tuple[str, str]]:
    """(type, name) of the fields of a ``.msg`` text's main block, comments and spacing gone."""
    fields = []
    for line in text.split('\n=')[0].splitlines():
        line = line.split('#', 1)[0].strip()
        if not line or line.startswith('='):
            continue
        parts = line.split()
        if len(parts) >= 2:
            fields.append((parts[0].replace('/msg/', '/'), parts[1]))
    return fields


def _check_msgdef(path: Path, topic: str, text: str | None) -> bool | None:
    """Which EncoderIntervals definition a topic was recorded with; reject any other.

    Returns:
        False: gear_msgs' own; True: its first release (no ``rig_stamp``, rig time in
        ``header.stamp``, :func:`gear_msgs_py.typestore.first_release_text`); None: the
        recording holds no definition (each record is then decoded as either).
    """
    if not text or not text.strip():
        return None
    current = msg_definitions()[ENCODER_INTERVALS]
    ours = _normalise_msgdef(current)
    theirs = _normalise_msgdef(text)
    if theirs == ours:
        return False
    if theirs == _normalise_msgdef(first_release_text(current)):
        return True
    raise fail(path, f'{topic}: the recorded {ENCODER_INTERVALS} definition differs from '
                      f'gear_msgs ({theirs} != {ours})')


def _topics_line(topics: dict[str, str]) -> str:
    """The topics of a container for an error line: ``name (type), ...``."""
    return ', '.join(f'{t} ({ty})' for t, ty in sorted(topics.items())) or 'none'


def _decode(path: Path, topic: str, expected_id: str | None, index: int, raw: bytes,
            store: Any, first_release: bool | None = False) -> EncoderBatch:
    """Decode one record strictly: readable CDR, a known encoder id, valid intervals.

    ``first_release`` as :func:`_check_msgdef` found it: False the current definition, True
    the first release's, None unknown (the current one, then the first release's).
    """
    try:
        try:
            batch = deserialize_encoder_intervals(raw, store, bool(first_release))
        except Exception:  # noqa: BLE001
            if first_release is not None:
                raise
            batch = deserialize_encoder_intervals(raw, store, True)
    except Exception as exc:  # noqa: BLE001 - any decoder failure is a corrupt record
        raise fail(path, f'{topic} message {index}: cannot decode {ENCODER_INTERVALS} '
                          f'({one_line(exc)})') from None
    if batch.encoder_id not in ENCODER_IDS:
        raise fail(path, f'{topic} message {index}: encoder_id {batch.encoder_id!r} is not '
                          f'"pinion" or "gear"')
    if expected_id is not None and batch.encoder_id != expected_id:
        raise fail(path, f'{topic} message {index}: encoder_id {batch.encoder_id!r} differs '
                          f'from the topic\'s {expected_id!r}')
    iv = batch.intervals
    if iv.size and not ((iv > 0.0) & (iv < np.inf)).all():
        bad = int(np.argmin((iv > 0.0) & (iv < np.inf)))
        raise fail(path, f'{topic} message {index}: intervals[{bad}] = {iv[bad]!r} is not a '
                          'finite interval > 0 s')
    if batch.pulses_per_rev <= 0:
        raise fail(path, f'{topic} message {index}: pulses_per_rev is 0')
    return batch


class _BagRecording(RecordingBase):
    """A container of EncoderIntervals records; subclasses supply the container access.

    Args:
        path: The bag.
        topics: EncoderIntervals topics to read (default: all of them).
    """

    kind = ''
    unreadable = 'unreadable bag'
    """Start of the error line when the bag cannot be opened."""
    corrupt = 'corrupt bag'
    """Start of the error line when a record cannot be read."""

    def __init__(self, path: Path, topics: Iterable[str] | None = None) -> None:
        self.path = path
        self._store = gear_typestore()
        self._wanted = set(topics) if topics else None
        self._topic_ids: dict[str, str] = {}      # topic -> encoder id
        self._first_release: dict[str, bool | None] = {}  # topic -> _check_msgdef's answer
        self._counts: dict[str, int] = {}         # encoder id -> records
        self._firsts: list[float] = []            # stamps of each topic's first record
        try:
            self._setup()
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - container, decompression, storage errors
            raise fail(path, f'{self.unreadable} ({one_line(exc)})') from None

    @abstractmethod
    def _setup(self) -> None:
        """Find the encoder topics (:meth:`_add_topic` each) and set ``info`` (:meth:`_info`)."""

    @abstractmethod
    def _records(self) -> Iterator[tuple[str, bytes]]:
        """``(topic, CDR bytes)`` of every record of the selected topics, in log-time order."""

    def _select(self, topic: str, msgtype: str) -> bool:
        """True for a topic to read: EncoderIntervals, and selected (or no selection)."""
        return msgtype == ENCODER_INTERVALS and (self._wanted is None or topic in self._wanted)

    def _add_topic(self, topic: str, first: bytes | None, count: int) -> None:
        """Register an encoder topic from its first record (None: no records) and count."""
        if first is None:
            return
        batch = _decode(self.path, topic, None, 0, first, self._store,
                        self._first_release.get(topic, False))
        other = [t for t, e in self._topic_ids.items() if e == batch.encoder_id]
        if other:
            raise fail(self.path, f'topics {other[0]} and {topic} both carry encoder '
                                  f'{batch.encoder_id!r}; select one (topics=...)')
        self._topic_ids[topic] = batch.encoder_id
        self._counts[batch.encoder_id] = count
        self._firsts.append(batch.stamp_s)

    def _no_encoder_topics(self, all_topics: dict[str, str], what: str) -> RecordingError:
        """The error for a bag without selected EncoderIntervals topics."""
        return fail(self.path, f'no {ENCODER_INTERVALS} topics{what}'
                               f'{" among the selected" if self._wanted else ""}; '
                               f'topics: {_topics_line(all_topics)}')

    def _info(self, all_topics: dict[str, str], storage: str,
              duration_s: float) -> RecordingInfo:
        """What the bag holds, once every encoder topic is registered."""
        if not self._topic_ids:
            raise fail(self.path, f'the encoder topics hold no messages; topics: '
                                  f'{_topics_line(all_topics)}')
        return RecordingInfo(
            path=self.path, kind=self.kind, storage=storage, topics=all_topics,
            encoder_topics={e: t for t, e in self._topic_ids.items()},
            message_counts=self._counts, start_s=min(self._firsts), duration_s=duration_s)

    def batches(self, start_offset_s: float = 0.0,
                end_offset_s: float = 0.0) -> Iterator[tuple[str, EncoderBatch]]:
        """Yield ``(encoder_id, batch)`` in log-time order (see :class:`Recording`)."""
        window = Window(self.info, start_offset_s, end_offset_s)
        seen = dict.fromkeys(self._topic_ids, 0)
        try:
            with closing(self._records()) as records:
                for topic, raw in records:
                    eid = self._topic_ids[topic]
                    batch = _decode(self.path, topic, eid, seen[topic], raw, self._store,
                                    self._first_release.get(topic, False))
                    seen[topic] += 1
                    if batch.stamp_s in window:
                        yield eid, batch
                    elif window.past(topic, batch.stamp_s):
                        break
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - storage, record, CRC errors mid-stream
            raise fail(self.path, f'{self.corrupt} after {sum(seen.values())} messages '
                                  f'({one_line(exc)})') from None


# ------------------------------------------------------------------------------- rosbag2
def _storage_identifier(path: Path) -> str:
    """The ``storage_identifier`` of a rosbag2 directory's ``metadata.yaml``."""
    import yaml

    meta = yaml.safe_load((path / 'metadata.yaml').read_text())
    return str(meta['rosbag2_bagfile_information']['storage_identifier'])


class Rosbag2Recording(_BagRecording):
    """A rosbag2 directory (mcap or sqlite3 storage), read with rosbags' ``AnyReader``."""

    kind = 'rosbag2'
    unreadable = 'corrupt or unreadable rosbag2 bag'
    corrupt = 'corrupt rosbag2 bag'

    def _setup(self) -> None:
        from rosbags.highlevel import AnyReader

        with AnyReader([self.path], default_typestore=self._store) as reader:
            all_topics = {c.topic: c.msgtype for c in reader.connections}
            conns = [c for c in reader.connections if self._select(c.topic, c.msgtype)]
            if not conns:
                raise self._no_encoder_topics(all_topics, '')
            storage = _storage_identifier(self.path)
            for conn in conns:
                self._first_release[conn.topic] = _check_msgdef(
                    self.path, conn.topic, conn.msgdef.data if conn.msgdef else None)
                first = next(iter(reader.messages(connections=[conn])), None)
                self._add_topic(conn.topic, None if first is None else first[2], conn.msgcount)
            self.info = self._info(all_topics, storage,
                                   max(0, reader.end_time - reader.start_time) * 1e-9)

    def _records(self) -> Iterator[tuple[str, bytes]]:
        from rosbags.highlevel import AnyReader

        with AnyReader([self.path], default_typestore=self._store) as reader:
            conns = [c for c in reader.connections if c.topic in self._topic_ids
                     and c.msgtype == ENCODER_INTERVALS]
            for conn, _, raw in reader.messages(connections=conns):
                yield conn.topic, raw


# ---------------------------------------------------------------------------- bare mcap
class McapRecording(_BagRecording):
    """A bare ``.mcap`` file of ROS 2 CDR messages, read with the ``mcap`` library."""

    kind = 'mcap'
    unreadable = corrupt = 'corrupt mcap file'

    def _setup(self) -> None:
        from mcap.reader import make_reader

        path = self.path
        with path.open('rb') as f:
            head = f.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                raise fail(path, 'not an mcap file (bad magic)')
            f.seek(0, io.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - len(MCAP_MAGIC)))
            if size < 2 * len(MCAP_MAGIC) or f.read() != MCAP_MAGIC:
                raise fail(path, f'truncated mcap file ({size} bytes, no closing magic)')
            f.seek(0)
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise fail(path, 'mcap file without a summary section (not finished by its '
                                 'writer?)')
            schemas = summary.schemas
            channels = summary.channels
            all_topics = {ch.topic: (schemas[ch.schema_id].name if ch.schema_id in schemas
                                     else '') for ch in channels.values()}
            enc = [ch for ch in channels.values()
                   if ch.schema_id in schemas and ch.message_encoding == 'cdr'
                   and self._select(ch.topic, schemas[ch.schema_id].name)]
            if not enc:
                raise self._no_encoder_topics(all_topics, ' (cdr)')
            for ch in enc:
                schema = schemas[ch.schema_id]
                self._first_release[ch.topic] = (
                    _check_msgdef(path, ch.topic, schema.data.decode('utf-8', 'replace'))
                    if schema.encoding == 'ros2msg' else None)
            stats = summary.statistics
            for ch in enc:
                first = next(iter(reader.iter_messages(topics=[ch.topic])), None)
                self._add_topic(ch.topic, None if first is None else first[2].data,
                                int(stats.channel_message_counts.get(ch.id, 0)))
        self.info = self._info(all_topics, '', max(0, stats.message_end_time
                                                   - stats.message_start_time) * 1e-9)

    def _records(self) -> Iterator[tuple[str, bytes]]:
        from mcap.reader import make_reader

        with self.path.open('rb') as f:
            reader = make_reader(f, validate_crcs=True)
            for _, ch, msg in reader.iter_messages(topics=list(self._topic_ids),
                                                   log_time_order=True):
                yield ch.topic, msg.data

"""Recorded encoder sources behind one small interface (ROS-free).

One call opens any recording the suite reads::

    from gear_io.sources import open_recording

    rec = open_recording('bags/tooth15_d08')          # rosbag2 dir, .mcap, .csv or .npz
    print(rec.info.summary())
    for encoder_id, batch in rec.batches():            # recorded time order
        ...                                            # batch: gear_msgs_py EncoderBatch

Implementations, one per format, all satisfying :class:`Recording`:

* :class:`Rosbag2Recording`: a rosbag2 directory (mcap or sqlite3 storage) read with rosbags'
  ``AnyReader``; EncoderIntervals records are decoded with the gear typestore.
* :class:`McapRecording`: a bare ``.mcap`` file (as ``ros2 bag record`` or the mcap_ros2
  writer produce it) read with the ``mcap`` library; CDR decoded with the gear typestore.
* :class:`CsvRecording`: a DAQ export, header ``encoder,interval_s`` or ``encoder,counts``,
  one edge interval per row (counts are timer ticks, converted with ``clock_hz``).
* :class:`NpzRecording`: ``numpy.savez`` of two interval arrays ``pinion`` and ``gear`` [s],
  optionally ``pulses_per_rev``.

DAQ files hold no batches: their intervals are cut into batches of ``batch_size`` with
continuous ``first_pulse_index`` and stamps from the cumulative time of each stream (both
streams start at rig time 0).

Every failure to read is a :class:`RecordingError` (a ``ValueError``) with one line: the path
and what is wrong with it. A bag is only partly checked by :func:`open_recording` (container
structure, topics, first message of each topic); :func:`scan` reads every record, so a caller
that must not act on a partly readable file (the replay node) scans first.

Decoding is bulk: the intervals of a record are a ``numpy.frombuffer`` view of the CDR bytes
(rosbags' deserializer), and CSV files are parsed by ``numpy.loadtxt`` with a slow per-line
pass only to name the bad rows.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
import io
import math
from pathlib import Path
import re
from typing import Protocol, runtime_checkable

import numpy as np

from gear_msgs_py.batch import EncoderBatch, edge_times
from gear_msgs_py.typestore import (
    ENCODER_INTERVALS,
    deserialize_encoder_intervals,
    gear_typestore,
    msg_definitions,
)

ENCODER_IDS = ('pinion', 'gear')
"""The encoder ids of the contract (``gear_msgs_py.topics.ENCODER_IDS``, which needs rclpy)."""
DEFAULT_BATCH_SIZE = 3600
"""Intervals per batch when a DAQ file is cut into batches (one revolution on Table 1)."""
DEFAULT_PULSES_PER_REV = 3600
"""Encoder lines assumed for a DAQ file that does not state them (Table 1 rig)."""
MCAP_MAGIC = b'\x89MCAP0\r\n'
MAX_LISTED_ERRORS = 8
"""Bad CSV rows named in the error line; the rest are counted."""


class RecordingError(ValueError):
    """A recording cannot be read; the message is one line naming the path and the problem."""


@dataclass(frozen=True)
class RecordingInfo:
    """What a recording holds, known after :func:`open_recording` (before reading it all).

    Attributes:
        path: The recording's path.
        kind: ``rosbag2``, ``mcap``, ``csv`` or ``npz``.
        storage: rosbag2 storage plugin (``mcap`` or ``sqlite3``); ``''`` for the others.
        topics: Every topic of the container and its message type (for DAQ files, the
            encoder streams as ``daq:<encoder_id>``).
        encoder_topics: Encoder id -> the topic (or DAQ stream) that carries it.
        message_counts: Encoder id -> number of batches.
        start_s: Header stamp of the earliest batch [s] (offsets count from here).
        duration_s: Time span of the recording [s]: container log times for bags, the
            stream length for DAQ files.
    """

    path: Path
    kind: str
    storage: str
    topics: dict[str, str]
    encoder_topics: dict[str, str]
    message_counts: dict[str, int]
    start_s: float
    duration_s: float

    @property
    def message_count(self) -> int:
        """Batches over all encoders."""
        return sum(self.message_counts.values())

    def summary(self) -> str:
        """One line for logs: kind, encoders with their batch counts, duration."""
        enc = ', '.join(f'{e} {self.message_counts[e]} batches on {self.encoder_topics[e]}'
                        for e in self.encoder_topics)
        store = f' ({self.storage})' if self.storage else ''
        return f'{self.path}: {self.kind}{store}, {enc}, {self.duration_s:.3f} s'


@runtime_checkable
class Recording(Protocol):
    """A recorded source of encoder batches (one implementation per file format)."""

    info: RecordingInfo

    def batches(self, start_offset_s: float = 0.0,
                end_offset_s: float = 0.0) -> Iterator[tuple[str, EncoderBatch]]:
        """Yield ``(encoder_id, batch)`` in recorded time order.

        Args:
            start_offset_s: Skip batches stamped earlier than ``info.start_s`` plus this.
            end_offset_s: Stop before batches stamped at ``info.start_s`` plus this or later;
                0 plays to the end.

        Raises:
            RecordingError: On a record that cannot be read or decoded.
        """
        ...

    def __iter__(self) -> Iterator[tuple[str, EncoderBatch]]:
        """All batches, as ``batches()``."""
        ...


@dataclass
class EncoderStats:
    """What :func:`scan` found for one encoder."""

    batches: int = 0
    pulses: int = 0
    first_pulse_index: int = -1
    end_pulse_index: int = -1
    first_stamp_s: float = math.nan
    end_time_s: float = math.nan
    gaps: int = 0
    lost_pulses: int = 0
    pulses_per_rev: int = 0


@dataclass
class ScanResult:
    """Result of reading a whole recording (or its offset window) once."""

    encoders: dict[str, EncoderStats] = field(default_factory=dict)

    @property
    def batches(self) -> int:
        """Batches over all encoders."""
        return sum(s.batches for s in self.encoders.values())

    @property
    def pulses(self) -> int:
        """Intervals over all encoders."""
        return sum(s.pulses for s in self.encoders.values())

    @property
    def span_s(self) -> float:
        """Rig time from the earliest first edge to the latest last edge [s]."""
        if not self.encoders:
            return 0.0
        return (max(s.end_time_s for s in self.encoders.values())
                - min(s.first_stamp_s for s in self.encoders.values()))


def scan(recording: Recording, start_offset_s: float = 0.0,
         end_offset_s: float = 0.0) -> ScanResult:
    """Read and decode every batch of a recording's window once, collecting statistics.

    Raises:
        RecordingError: If any record cannot be read or decoded, or a batch's pulses per
            revolution change within a stream.
    """
    result = ScanResult()
    for eid, b in recording.batches(start_offset_s, end_offset_s):
        s = result.encoders.setdefault(eid, EncoderStats(pulses_per_rev=b.pulses_per_rev))
        if s.pulses_per_rev != b.pulses_per_rev:
            raise RecordingError(
                f'{recording.info.path}: {eid} pulses_per_rev changes from {s.pulses_per_rev} '
                f'to {b.pulses_per_rev} at pulse {b.first_pulse_index}')
        if s.batches == 0:
            s.first_pulse_index, s.first_stamp_s = b.first_pulse_index, b.stamp_s
        elif b.first_pulse_index != s.end_pulse_index:
            s.gaps += 1
            s.lost_pulses += b.first_pulse_index - s.end_pulse_index
        s.batches += 1
        s.pulses += len(b.intervals)
        s.end_pulse_index = b.end_pulse_index
        s.end_time_s = b.stamp_s + float(b.intervals.sum())
    return result


# --------------------------------------------------------------------------------- helpers
def _fail(path: Path, what: str) -> RecordingError:
    return RecordingError(f'{path}: {what}')


def _one_line(exc: BaseException) -> str:
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text if len(text) < 200 else text[:197] + '...'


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


def _check_msgdef(path: Path, topic: str, text: str | None) -> None:
    """Reject a recorded EncoderIntervals definition that differs from gear_msgs' own."""
    if not text or not text.strip():
        return
    ours = _normalise_msgdef(msg_definitions()[ENCODER_INTERVALS])
    theirs = _normalise_msgdef(text)
    if theirs != ours:
        raise _fail(path, f'{topic}: the recorded {ENCODER_INTERVALS} definition differs from '
                          f'gear_msgs ({theirs} != {ours})')


def _topics_line(topics: dict[str, str]) -> str:
    return ', '.join(f'{t} ({ty})' for t, ty in sorted(topics.items())) or 'none'


def _decode(path: Path, topic: str, expected_id: str | None, index: int, raw: bytes,
            store) -> EncoderBatch:
    """Decode one record strictly: readable CDR, a known encoder id, valid intervals."""
    try:
        batch = deserialize_encoder_intervals(raw, store)
    except Exception as exc:  # noqa: BLE001 - any decoder failure is a corrupt record
        raise _fail(path, f'{topic} message {index}: cannot decode {ENCODER_INTERVALS} '
                          f'({_one_line(exc)})') from None
    if batch.encoder_id not in ENCODER_IDS:
        raise _fail(path, f'{topic} message {index}: encoder_id {batch.encoder_id!r} is not '
                          f'"pinion" or "gear"')
    if expected_id is not None and batch.encoder_id != expected_id:
        raise _fail(path, f'{topic} message {index}: encoder_id {batch.encoder_id!r} differs '
                          f'from the topic\'s {expected_id!r}')
    iv = batch.intervals
    if iv.size and not ((iv > 0.0) & (iv < np.inf)).all():
        bad = int(np.argmin((iv > 0.0) & (iv < np.inf)))
        raise _fail(path, f'{topic} message {index}: intervals[{bad}] = {iv[bad]!r} is not a '
                          'finite interval > 0 s')
    if batch.pulses_per_rev <= 0:
        raise _fail(path, f'{topic} message {index}: pulses_per_rev is 0')
    return batch


class _Window:
    """Header-stamp window [start_s + start_offset, start_s + end_offset)."""

    def __init__(self, info: RecordingInfo, start_offset_s: float, end_offset_s: float):
        if not (math.isfinite(start_offset_s) and start_offset_s >= 0.0):
            raise ValueError(f'start_offset_s: {start_offset_s!r} must be finite and >= 0')
        if not (math.isfinite(end_offset_s) and end_offset_s >= 0.0):
            raise ValueError(f'end_offset_s: {end_offset_s!r} must be finite and >= 0')
        if end_offset_s and end_offset_s <= start_offset_s:
            raise ValueError(f'end_offset_s {end_offset_s} must exceed start_offset_s '
                             f'{start_offset_s} (or be 0: to the end)')
        self.lo = info.start_s + start_offset_s
        self.hi = info.start_s + end_offset_s if end_offset_s else math.inf
        self.full = start_offset_s == 0.0 and not end_offset_s

        self.n_topics = len(info.encoder_topics)
        self._past: set[str] = set()

    def __contains__(self, stamp_s: float) -> bool:
        return self.full or self.lo <= stamp_s < self.hi

    def past(self, topic: str, stamp_s: float) -> bool:
        """Note a stamp beyond the window; True once every topic has passed its end."""
        if stamp_s >= self.hi:
            self._past.add(topic)
        return len(self._past) >= self.n_topics


class _Base(ABC):
    """Shared iteration protocol of the implementations."""

    info: RecordingInfo

    @abstractmethod
    def batches(self, start_offset_s: float = 0.0,
                end_offset_s: float = 0.0) -> Iterator[tuple[str, EncoderBatch]]:
        """The batches of the window, in recorded order (each implementation's own)."""

    def __iter__(self) -> Iterator[tuple[str, EncoderBatch]]:
        return self.batches()


# ------------------------------------------------------------------------------- rosbag2
def _storage_identifier(path: Path) -> str:
    """The ``storage_identifier`` of a rosbag2 directory's ``metadata.yaml``."""
    import yaml

    meta = yaml.safe_load((path / 'metadata.yaml').read_text())
    return str(meta['rosbag2_bagfile_information']['storage_identifier'])


class Rosbag2Recording(_Base):
    """A rosbag2 directory (mcap or sqlite3 storage), read with rosbags' ``AnyReader``."""

    def __init__(self, path: Path, topics: Iterable[str] | None = None):
        from rosbags.highlevel import AnyReader

        self.path = path
        self._store = gear_typestore()
        self._wanted = set(topics) if topics else None
        try:
            with AnyReader([path], default_typestore=self._store) as reader:
                self._setup(reader)
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - rosbags, sqlite3, yaml, zstd errors
            raise _fail(path, f'corrupt or unreadable rosbag2 bag ({_one_line(exc)})') from None

    def _setup(self, reader) -> None:
        path = self.path
        all_topics = {c.topic: c.msgtype for c in reader.connections}
        conns = [c for c in reader.connections if c.msgtype == ENCODER_INTERVALS
                 and (self._wanted is None or c.topic in self._wanted)]
        if not conns:
            raise _fail(path, f'no {ENCODER_INTERVALS} topics'
                              f'{" among the selected" if self._wanted else ""}; '
                              f'topics: {_topics_line(all_topics)}')
        storage = _storage_identifier(path)
        self._topic_ids: dict[str, str] = {}
        counts: dict[str, int] = {}
        firsts = []
        for conn in conns:
            msgdef = conn.msgdef.data if conn.msgdef else None
            _check_msgdef(path, conn.topic, msgdef)
            first = next(iter(reader.messages(connections=[conn])), None)
            if first is None:
                continue
            batch = _decode(path, conn.topic, None, 0, first[2], self._store)
            other = [t for t, e in self._topic_ids.items() if e == batch.encoder_id]
            if other:
                raise _fail(path, f'topics {other[0]} and {conn.topic} both carry encoder '
                                  f'{batch.encoder_id!r}; select one (topics=...)')
            self._topic_ids[conn.topic] = batch.encoder_id
            counts[batch.encoder_id] = conn.msgcount
            firsts.append(batch.stamp_s)
        if not self._topic_ids:
            raise _fail(path, f'the encoder topics hold no messages; topics: '
                              f'{_topics_line(all_topics)}')
        self._conns = [c for c in conns if c.topic in self._topic_ids]
        self.info = RecordingInfo(
            path=path, kind='rosbag2', storage=str(storage), topics=all_topics,
            encoder_topics={e: t for t, e in self._topic_ids.items()},
            message_counts=counts, start_s=min(firsts),
            duration_s=max(0, reader.end_time - reader.start_time) * 1e-9)

    def batches(self, start_offset_s: float = 0.0,
                end_offset_s: float = 0.0) -> Iterator[tuple[str, EncoderBatch]]:
        """Yield ``(encoder_id, batch)`` in log-time order (see :class:`Recording`)."""
        from rosbags.highlevel import AnyReader

        window = _Window(self.info, start_offset_s, end_offset_s)
        seen = dict.fromkeys(self._topic_ids, 0)
        try:
            with AnyReader([self.path], default_typestore=self._store) as reader:
                conns = [c for c in reader.connections if c.topic in self._topic_ids
                         and c.msgtype == ENCODER_INTERVALS]
                for conn, _, raw in reader.messages(connections=conns):
                    eid = self._topic_ids[conn.topic]
                    batch = _decode(self.path, conn.topic, eid, seen[conn.topic], raw,
                                    self._store)
                    seen[conn.topic] += 1
                    if batch.stamp_s in window:
                        yield eid, batch
                    elif window.past(conn.topic, batch.stamp_s):
                        break
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - storage errors mid-stream
            raise _fail(self.path, f'corrupt rosbag2 bag after {sum(seen.values())} '
                                   f'messages ({_one_line(exc)})') from None


# ---------------------------------------------------------------------------- bare mcap
class McapRecording(_Base):
    """A bare ``.mcap`` file of ROS 2 CDR messages, read with the ``mcap`` library."""

    def __init__(self, path: Path, topics: Iterable[str] | None = None):
        self.path = path
        self._store = gear_typestore()
        self._wanted = set(topics) if topics else None
        try:
            self._setup()
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - mcap record/decompression errors
            raise _fail(path, f'corrupt mcap file ({_one_line(exc)})') from None

    def _setup(self) -> None:
        from mcap.reader import make_reader

        path = self.path
        with path.open('rb') as f:
            head = f.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                raise _fail(path, 'not an mcap file (bad magic)')
            f.seek(0, io.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - len(MCAP_MAGIC)))
            if size < 2 * len(MCAP_MAGIC) or f.read() != MCAP_MAGIC:
                raise _fail(path, f'truncated mcap file ({size} bytes, no closing magic)')
            f.seek(0)
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise _fail(path, 'mcap file without a summary section (not finished by its '
                                  'writer?)')
            schemas = summary.schemas
            channels = summary.channels
            all_topics = {ch.topic: (schemas[ch.schema_id].name if ch.schema_id in schemas
                                     else '') for ch in channels.values()}
            enc = {cid: ch for cid, ch in channels.items()
                   if ch.schema_id in schemas and schemas[ch.schema_id].name == ENCODER_INTERVALS
                   and ch.message_encoding == 'cdr'
                   and (self._wanted is None or ch.topic in self._wanted)}
            if not enc:
                raise _fail(path, f'no {ENCODER_INTERVALS} topics (cdr)'
                                  f'{" among the selected" if self._wanted else ""}; '
                                  f'topics: {_topics_line(all_topics)}')
            for ch in enc.values():
                schema = schemas[ch.schema_id]
                if schema.encoding == 'ros2msg':
                    _check_msgdef(path, ch.topic, schema.data.decode('utf-8', 'replace'))
            stats = summary.statistics
            self._topic_ids: dict[str, str] = {}
            counts: dict[str, int] = {}
            firsts = []
            for ch in enc.values():
                first = next(iter(reader.iter_messages(topics=[ch.topic])), None)
                if first is None:
                    continue
                batch = _decode(path, ch.topic, None, 0, first[2].data, self._store)
                other = [t for t, e in self._topic_ids.items() if e == batch.encoder_id]
                if other:
                    raise _fail(path, f'topics {other[0]} and {ch.topic} both carry encoder '
                                      f'{batch.encoder_id!r}; select one (topics=...)')
                self._topic_ids[ch.topic] = batch.encoder_id
                counts[batch.encoder_id] = int(stats.channel_message_counts.get(ch.id, 0))
                firsts.append(batch.stamp_s)
        if not self._topic_ids:
            raise _fail(path, f'the encoder topics hold no messages; topics: '
                              f'{_topics_line(all_topics)}')
        self.info = RecordingInfo(
            path=path, kind='mcap', storage='', topics=all_topics,
            encoder_topics={e: t for t, e in self._topic_ids.items()}, message_counts=counts,
            start_s=min(firsts),
            duration_s=max(0, stats.message_end_time - stats.message_start_time) * 1e-9)

    def batches(self, start_offset_s: float = 0.0,
                end_offset_s: float = 0.0) -> Iterator[tuple[str, EncoderBatch]]:
        """Yield ``(encoder_id, batch)`` in log-time order (see :class:`Recording`)."""
        from mcap.reader import make_reader

        window = _Window(self.info, start_offset_s, end_offset_s)
        seen = dict.fromkeys(self._topic_ids, 0)
        try:
            with self.path.open('rb') as f:
                reader = make_reader(f, validate_crcs=True)
                for _, ch, msg in reader.iter_messages(topics=list(self._topic_ids),
                                                       log_time_order=True):
                    eid = self._topic_ids[ch.topic]
                    batch = _decode(self.path, ch.topic, eid, seen[ch.topic], msg.data,
                                    self._store)
                    seen[ch.topic] += 1
                    if batch.stamp_s in window:
                        yield eid, batch
                    elif window.past(ch.topic, batch.stamp_s):
                        break
        except RecordingError:
            raise
        except Exception as exc:  # noqa: BLE001 - mcap record/decompression/CRC errors
            raise _fail(self.path, f'corrupt mcap file after {sum(seen.values())} messages '
                                   f'({_one_line(exc)})') from None


# ----------------------------------------------------------------------------- DAQ files
class _DaqRecording(_Base):
    """Interval streams held in memory, cut into batches of ``batch_size``."""

    kind = ''

    def _init_streams(self, path: Path, streams: dict[str, np.ndarray], pulses_per_rev: int,
                      batch_size: int) -> None:
        if not (isinstance(batch_size, int) and batch_size >= 1):
            raise ValueError(f'batch_size: {batch_size!r} must be an integer >= 1')
        if not (isinstance(pulses_per_rev, int) and 1 <= pulses_per_rev < 2**32):
            raise _fail(path, f'pulses_per_rev {pulses_per_rev!r} must be in 1..2^32-1')
        streams = {e: iv for e, iv in streams.items() if iv.size}
        if not streams:
            raise _fail(path, 'no intervals for encoder "pinion" or "gear"')
        self.path = path
        self.pulses_per_rev = pulses_per_rev
        self.batch_size = batch_size
        self._streams = {e: np.ascontiguousarray(streams[e], dtype=np.float64)
                         for e in ENCODER_IDS if e in streams}
        # Edge times from the cumulative sum: t[k] is the time of edge k (t[0] = 0).
        self._times = {e: edge_times(iv) for e, iv in self._streams.items()}
        self.info = RecordingInfo(
            path=path, kind=self.kind, storage='',
            topics={f'daq:{e}': f'{self.kind} intervals' for e in self._streams},
            encoder_topics={e: f'daq:{e}' for e in self._streams},
            message_counts={e: -(-iv.size // batch_size) for e, iv in self._streams.items()},
            start_s=0.0, duration_s=max(float(t[-1]) for t in self._times.values()))

    def batches(self, start_offset_s: float = 0.0,
                end_offset_s: float = 0.0) -> Iterator[tuple[str, EncoderBatch]]:
        """Yield ``(encoder_id, batch)`` ordered by stamp (see :class:`Recording`)."""
        window = _Window(self.info, start_offset_s, end_offset_s)
        order = []
        for e, iv in self._streams.items():
            firsts = np.arange(0, iv.size, self.batch_size)
            order += [(float(self._times[e][k]), ENCODER_IDS.index(e), int(k)) for k in firsts]
        order.sort()
        for stamp, ei, k in order:
            if stamp not in window:
                continue
            e = ENCODER_IDS[ei]
            yield e, EncoderBatch(
                encoder_id=e, pulses_per_rev=self.pulses_per_rev, first_pulse_index=k,
                stamp_s=stamp, intervals=self._streams[e][k:k + self.batch_size],
                frame_id=f'{e}_encoder')


class NpzRecording(_DaqRecording):
    """An NPZ of interval arrays ``pinion`` and ``gear`` [s], optional ``pulses_per_rev``."""

    kind = 'npz'

    def __init__(self, path: Path, batch_size: int = DEFAULT_BATCH_SIZE,
                 pulses_per_rev: int | None = None):
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except Exception as exc:  # noqa: BLE001 - zip/format errors
            raise _fail(path, f'unreadable npz file ({_one_line(exc)})') from None
        streams = {}
        for e in ENCODER_IDS:
            if e not in arrays:
                continue
            iv = arrays[e]
            if iv.ndim != 1 or iv.dtype.kind != 'f':
                raise _fail(path, f'{e}: expected a 1-D float array of intervals [s], got '
                                  f'{iv.dtype} of shape {iv.shape}')
            ok = (iv > 0.0) & (iv < np.inf)
            if not ok.all():
                i = int(np.argmin(ok))
                raise _fail(path, f'{e}[{i}] = {iv[i]!r} is not a finite interval > 0 s')
            streams[e] = iv.astype(np.float64, copy=False)
        if not streams:
            raise _fail(path, f'no "pinion" or "gear" array; arrays: '
                              f'{", ".join(sorted(arrays)) or "none"}')
        ppr = pulses_per_rev
        if 'pulses_per_rev' in arrays:
            stored = arrays['pulses_per_rev']
            if stored.size != 1 or stored.dtype.kind not in 'iuf' or stored.item() != int(
                    stored.item()):
                raise _fail(path, f'pulses_per_rev {stored!r} is not one integer')
            stored = int(stored.item())
            if ppr is not None and ppr != stored:
                raise _fail(path, f'pulses_per_rev {ppr} given, but the file says {stored}')
            ppr = stored
        self._init_streams(path, streams, DEFAULT_PULSES_PER_REV if ppr is None else ppr,
                           batch_size)


_META_RE = re.compile(r'^#\s*(clock_hz|pulses_per_rev)\s*[:=]\s*(\S+)\s*$')


class CsvRecording(_DaqRecording):
    """A CSV DAQ export: ``encoder,interval_s`` or ``encoder,counts`` rows after a header.

    Lines starting with ``#`` are comments; ``# clock_hz: 80e6`` and ``# pulses_per_rev:
    3600`` there state the timer clock and encoder lines. Every bad row is reported with its
    line number in one error.
    """

    kind = 'csv'

    def __init__(self, path: Path, batch_size: int = DEFAULT_BATCH_SIZE,
                 clock_hz: float | None = None, pulses_per_rev: int | None = None):
        try:
            text = path.read_text(encoding='utf-8')
        except (OSError, UnicodeDecodeError) as exc:
            raise _fail(path, f'unreadable csv file ({_one_line(exc)})') from None
        lines = text.splitlines()
        meta: dict[str, str] = {}
        header_at = None
        for i, line in enumerate(lines):
            s = line.strip()
            if not s:
                continue
            if s.startswith('#'):
                m = _META_RE.match(s)
                if m:
                    meta[m.group(1)] = m.group(2)
                continue
            header_at = i
            break
        if header_at is None:
            raise _fail(path, 'empty csv file (expected a header "encoder,interval_s" or '
                              '"encoder,counts")')
        header = [h.strip().lower() for h in lines[header_at].split(',')]
        if header not in (['encoder', 'interval_s'], ['encoder', 'counts']):
            raise _fail(path, f'line {header_at + 1}: header {lines[header_at].strip()!r} is '
                              'not "encoder,interval_s" or "encoder,counts"')
        counts = header[1] == 'counts'
        clock = self._meta_number(path, 'clock_hz', meta, clock_hz)
        if counts and clock is None:
            raise _fail(path, 'counts need a timer clock: pass clock_hz or add a line '
                              '"# clock_hz: <Hz>"')
        if clock is not None and not (math.isfinite(clock) and clock > 0):
            raise _fail(path, f'clock_hz {clock!r} must be finite and > 0')
        ppr = self._meta_number(path, 'pulses_per_rev', meta, pulses_per_rev)
        if ppr is not None and ppr != int(ppr):
            raise _fail(path, f'pulses_per_rev {ppr!r} is not an integer')
        codes, values = self._parse(path, lines, header_at + 1, counts)
        if counts:
            values = values / clock
        streams = {e: values[codes == i] for i, e in enumerate(ENCODER_IDS)}
        self.clock_hz = clock
        self._init_streams(path, streams,
                           DEFAULT_PULSES_PER_REV if ppr is None else int(ppr), batch_size)

    @staticmethod
    def _meta_number(path: Path, key: str, meta: dict[str, str],
                     given: float | None) -> float | None:
        stated = None
        if key in meta:
            try:
                stated = float(meta[key])
            except ValueError:
                raise _fail(path, f'# {key}: {meta[key]!r} is not a number') from None
        if given is not None and stated is not None and float(given) != stated:
            raise _fail(path, f'{key} {float(given):g} given, but the file says {stated:g}')
        return float(given) if given is not None else stated

    @staticmethod
    def _parse(path: Path, lines: list[str], first: int,
               counts: bool) -> tuple[np.ndarray, np.ndarray]:
        """Rows -> (encoder code 0/1, value); fast numpy pass, then a per-line pass on error."""
        body = '\n'.join(lines[first:])
        fast = body.replace('pinion,', '0,').replace('gear,', '1,')
        try:
            table = np.loadtxt(io.StringIO(fast), delimiter=',', comments='#',
                               dtype=np.float64, ndmin=2)
        except ValueError:
            table = None
        if table is not None and table.size and table.shape[1] == 2:
            codes, values = table[:, 0], table[:, 1]
            ok = ((codes == 0) | (codes == 1)) & (values > 0) & (values < np.inf)
            if counts:
                ok &= (values == np.floor(values)) & (values < 2**32)
            if ok.all():
                return codes.astype(np.int8), values
        elif table is not None and table.size == 0:
            raise _fail(path, 'no data rows after the header')
        return CsvRecording._parse_slow(path, lines, first, counts)

    @staticmethod
    def _parse_slow(path: Path, lines: list[str], first: int,
                    counts: bool) -> tuple[np.ndarray, np.ndarray]:
        codes, values, errors = [], [], []
        unit = 'counts' if counts else 'interval_s'
        for i in range(first, len(lines)):
            s = lines[i].strip()
            if not s or s.startswith('#'):
                continue
            parts = [p.strip() for p in s.split(',')]
            if len(parts) != 2:
                errors.append(f'line {i + 1} ({len(parts)} fields, expected 2)')
                continue
            enc, val = parts
            if enc not in ENCODER_IDS:
                errors.append(f'line {i + 1} (unknown encoder {enc!r})')
                continue
            try:
                v = int(val) if counts else float(val)
            except ValueError:
                errors.append(f'line {i + 1} ({unit} {val!r} is not '
                              f'{"an integer" if counts else "a number"})')
                continue
            if not (0 < v < (2**32 if counts else math.inf)):
                errors.append(f'line {i + 1} ({unit} {val} must be '
                              f'{"in 1..2^32-1" if counts else "finite and > 0"})')
                continue
            codes.append(ENCODER_IDS.index(enc))
            values.append(v)
        if errors:
            more = len(errors) - MAX_LISTED_ERRORS
            listed = ', '.join(errors[:MAX_LISTED_ERRORS]) + (
                f' and {more} more' if more > 0 else '')
            raise _fail(path, f'{len(errors)} bad row{"s" if len(errors) > 1 else ""}: {listed}')
        if not values:
            raise _fail(path, 'no data rows after the header')
        return np.asarray(codes, np.int8), np.asarray(values, np.float64)


# ---------------------------------------------------------------------------- entry point
def open_recording(path: str | Path, *, topics: Iterable[str] | None = None,
                   batch_size: int = DEFAULT_BATCH_SIZE, clock_hz: float | None = None,
                   pulses_per_rev: int | None = None) -> Recording:
    """Open a recording of encoder batches, picking the implementation from the path.

    Args:
        path: A rosbag2 directory (or its ``metadata.yaml``), a ``.mcap`` file, a ``.csv``
            or an ``.npz`` DAQ export.
        topics: Bags only: the EncoderIntervals topics to read (default: all of them).
        batch_size: DAQ files only: intervals per batch (default 3600).
        clock_hz: CSV only: timer clock for ``counts`` rows (or ``# clock_hz:`` in the file).
        pulses_per_rev: DAQ files only: encoder lines, if the file does not say (3600).

    Returns:
        A :class:`Recording`; iterate it (or call ``batches(start, end)``) for
        ``(encoder_id, EncoderBatch)`` in recorded time order, ``info`` for what it holds.

    Raises:
        RecordingError: One line: missing path, unknown format, corrupt or truncated
            container, no encoder topics (listing the topics found), bad DAQ rows.
    """
    p = Path(path).expanduser()
    if not p.exists():
        raise _fail(p, 'no such file or directory')
    if p.is_file() and p.name == 'metadata.yaml':
        p = p.parent
    if p.is_dir():
        if not (p / 'metadata.yaml').is_file():
            raise _fail(p, 'not a rosbag2 directory (no metadata.yaml)')
        return Rosbag2Recording(p, topics)
    suffix = p.suffix.lower()
    if suffix == '.mcap':
        return McapRecording(p, topics)
    if suffix == '.csv':
        return CsvRecording(p, batch_size, clock_hz, pulses_per_rev)
    if suffix == '.npz':
        return NpzRecording(p, batch_size, pulses_per_rev)
    raise _fail(p, 'unknown recording type (expected a rosbag2 directory, .mcap, .csv or '
                   '.npz)')

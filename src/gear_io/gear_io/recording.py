"""What every recording reader shares (ROS-free): the interface, the window, errors, scan.

The readers (:mod:`gear_io.bag_reader`, :mod:`gear_io.daq_reader`) implement
:class:`Recording` on top of :class:`RecordingBase`; callers open them through
:func:`gear_io.sources.open_recording`, which re-exports everything public here.

Every failure to read is a :class:`RecordingError` (a ``ValueError``) with one line: the path
and what is wrong with it (:func:`fail`).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Protocol, runtime_checkable

from gear_msgs_py.batch import EncoderBatch
from gear_rig.text import one_line as bounded_line

ENCODER_IDS = ('pinion', 'gear')
"""The encoder ids of the contract (``gear_msgs_py.topics.ENCODER_IDS``, which needs rclpy)."""
DEFAULT_BATCH_SIZE = 3600
"""Intervals per batch when a DAQ file is cut into batches (one revolution on Table 1)."""
DEFAULT_PULSES_PER_REV = 3600
"""Encoder lines assumed for a DAQ file that does not state them (Table 1 rig)."""


class RecordingError(ValueError):
    """A recording cannot be read; the message is one line naming the path and the problem.

    The message is kept as one line of a readable length (:func:`gear_rig.text.one_line`).
    """

    def __init__(self, message: object = '') -> None:
        """Keep ``message`` as one bounded line."""
        super().__init__(bounded_line(message))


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
        start_s: Rig stamp of the earliest batch [s] (offsets count from here).
        duration_s: Time span of the recording [s]: container log times for bags, the
            stream length for DAQ files.
        interval_dtype: The numpy type the intervals were stored in (``float64`` for bags
            and CSV; an NPZ's own, e.g. ``float16``). Readers convert to float64; this says
            what precision the source could carry.
    """

    path: Path
    kind: str
    storage: str
    topics: dict[str, str]
    encoder_topics: dict[str, str]
    message_counts: dict[str, int]
    start_s: float
    duration_s: float
    interval_dtype: str = 'float64'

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


def fail(path: Path, what: str) -> RecordingError:
    """The error for ``path``: one line, the path and what is wrong with it."""
    return RecordingError(f'{path}: {what}')


def one_line(exc: BaseException) -> str:
    """An underlying library's error as one short line (for the end of a RecordingError)."""
    return bounded_line(exc, 200) or type(exc).__name__


class Window:
    """Rig-stamp window [start_s + start_offset, start_s + end_offset)."""

    def __init__(self, info: RecordingInfo, start_offset_s: float,
                 end_offset_s: float) -> None:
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


class RecordingBase(ABC):
    """Shared iteration protocol of the implementations."""

    info: RecordingInfo

    @abstractmethod
    def batches(self, start_offset_s: float = 0.0,
                end_offset_s: float = 0.0) -> Iterator[tuple[str, EncoderBatch]]:
        """The batches of the window, in recorded order (each implementation's own)."""

    def __iter__(self) -> Iterator[tuple[str, EncoderBatch]]:
        """All batches, as ``batches()``."""
        return self.batches()


"""The counter device's binary frame, version 1 (ROS-free; layout in the package README).

All fields little-endian::

    off  size  field
      0     4  magic              b'GENC'
      4     1  version            1
      5     1  encoder            0 = pinion, 1 = gear
      6     2  reserved           0
      8     4  sequence           uint32, +1 per frame of this encoder (wraps at 2^32)
     12     4  clock_hz           uint32, the counter's timer clock [Hz], > 0
     16     8  first_pulse_index  uint64, index of the edge that opens counts[0]
     24     8  first_edge_ticks   uint64, timer value at that edge (free-running, shared by
                                  both encoders of a device)
     32     4  count              uint32, number of counts, 1..MAX_COUNTS
     36  4*n   counts[n]          uint32 timer ticks between consecutive edges, each > 0
  36+4n     4  crc32              zlib.crc32 of bytes [0, 36+4n)

A frame is ``40 + 4 * count`` bytes, at most :data:`MAX_FRAME_BYTES`. On a byte stream
(serial) frames are delimited by the magic and the length implied by ``count``;
:class:`FrameStream` resynchronises on the next magic after garbage or a bad frame.
"""
from __future__ import annotations

from dataclasses import dataclass
import struct
import zlib

import numpy as np

MAGIC = b'GENC'
VERSION = 1
ENCODER_CODES = {'pinion': 0, 'gear': 1}
ENCODER_NAMES = {v: k for k, v in ENCODER_CODES.items()}
HEADER = struct.Struct('<4sBBHIIQQI')
HEADER_BYTES = HEADER.size          # 36
CRC_BYTES = 4
MIN_FRAME_BYTES = HEADER_BYTES + 4 + CRC_BYTES   # one count
MAX_COUNTS = 8192
"""Most counts one frame may carry (2.3 pinion revolutions at 3600 lines)."""
MAX_FRAME_BYTES = HEADER_BYTES + 4 * MAX_COUNTS + CRC_BYTES   # 32808, fits one UDP datagram
_COUNT_OFFSET = 32

REASONS = ('short', 'magic', 'version', 'oversize', 'length', 'crc', 'encoder', 'malformed')
"""Why a frame is rejected (:attr:`FrameError.reason`): too short for a header, bad magic,
unknown version, count above the maximum, length not matching count, CRC mismatch, unknown
encoder code, or a field out of range (reserved bits, zero clock or zero count)."""


def counts_to_seconds(counts: np.ndarray, clock_hz: float) -> np.ndarray:
    """Timer counts as intervals: ``counts / clock_hz`` [s] (float64).

    The one conversion of the device's counts, for frames (:attr:`Frame.intervals_s`) and
    for DAQ exports of the same counts (``encoder,counts`` CSV files).

    Args:
        counts: Timer ticks between consecutive edges.
        clock_hz: The timer clock [Hz], > 0.
    """
    return np.asarray(counts, dtype=np.float64) / float(clock_hz)


class FrameError(ValueError):
    """A frame that must be rejected; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f'{reason}: {detail}')
        self.reason = reason


@dataclass(frozen=True)
class Frame:
    """One decoded frame.

    Attributes:
        encoder_id: ``pinion`` or ``gear``.
        sequence: Frame sequence number of this encoder.
        clock_hz: Timer clock [Hz].
        first_pulse_index: Index of the edge opening ``counts[0]``.
        first_edge_ticks: Timer value at that edge.
        counts: uint32 timer ticks between consecutive edges.
    """

    encoder_id: str
    sequence: int
    clock_hz: int
    first_pulse_index: int
    first_edge_ticks: int
    counts: np.ndarray

    @property
    def stamp_s(self) -> float:
        """Timer time of edge ``first_pulse_index`` [s]."""
        return self.first_edge_ticks / self.clock_hz

    @property
    def intervals_s(self) -> np.ndarray:
        """The counts converted to seconds (float64, :func:`counts_to_seconds`)."""
        return counts_to_seconds(self.counts, self.clock_hz)

    @property
    def end_pulse_index(self) -> int:
        """Index of the edge that closes the last count."""
        return self.first_pulse_index + len(self.counts)


def pack_frame(frame: Frame) -> bytes:
    """Encode a frame (strict: every field must be in range).

    Raises:
        FrameError: With the reason the receiver would give, if a field is out of range.
    """
    counts = np.asarray(frame.counts)
    if frame.encoder_id not in ENCODER_CODES:
        raise FrameError('encoder', f'unknown encoder {frame.encoder_id!r}')
    if counts.ndim != 1 or not 1 <= counts.size <= MAX_COUNTS:
        raise FrameError('oversize', f'{counts.size} counts (1..{MAX_COUNTS})')
    if counts.dtype.kind not in 'iu' or counts.min() < 1 or counts.max() >= 2**32:
        raise FrameError('malformed', 'counts must be integers in 1..2^32-1')
    if not 0 < frame.clock_hz < 2**32:
        raise FrameError('malformed', f'clock_hz {frame.clock_hz} not in 1..2^32-1')
    if not 0 <= frame.sequence < 2**32:
        raise FrameError('malformed', f'sequence {frame.sequence} not in 0..2^32-1')
    if not (0 <= frame.first_pulse_index < 2**64 and 0 <= frame.first_edge_ticks < 2**64):
        raise FrameError('malformed', 'first_pulse_index and first_edge_ticks are uint64')
    body = HEADER.pack(MAGIC, VERSION, ENCODER_CODES[frame.encoder_id], 0, frame.sequence,
                       frame.clock_hz, frame.first_pulse_index, frame.first_edge_ticks,
                       counts.size) + counts.astype('<u4').tobytes()
    return body + struct.pack('<I', zlib.crc32(body))


def frame_length(header: bytes, max_counts: int = MAX_COUNTS) -> int:
    """Total frame length announced by a header (its first 36 bytes).

    Raises:
        FrameError: ``oversize`` if the count exceeds ``max_counts``, ``malformed`` if 0.
    """
    (count,) = struct.unpack_from('<I', header, _COUNT_OFFSET)
    if count > max_counts:
        raise FrameError('oversize', f'count {count} exceeds the maximum {max_counts}')
    if count == 0:
        raise FrameError('malformed', 'count is 0')
    return HEADER_BYTES + 4 * count + CRC_BYTES


def unpack_frame(data: bytes | bytearray | memoryview, max_counts: int = MAX_COUNTS) -> Frame:
    """Decode and validate one frame (exactly one: trailing bytes are a length error).

    Checks, in order: length of a header, magic, version, count against ``max_counts``,
    length against count, CRC32, encoder code, reserved field, clock and counts > 0.

    Raises:
        FrameError: The first check that fails, as its reason and a detail.
    """
    data = memoryview(data).cast('B')
    n = len(data)
    if n < MIN_FRAME_BYTES:
        raise FrameError('short', f'{n} bytes, a frame has at least {MIN_FRAME_BYTES}')
    magic, version, code, reserved, seq, clock, first, ticks, count = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise FrameError('magic', f'magic {bytes(magic)!r} is not {MAGIC!r}')
    if version != VERSION:
        raise FrameError('version', f'version {version} (this receiver reads {VERSION})')
    if count > max_counts:
        raise FrameError('oversize', f'count {count} exceeds the maximum {max_counts}')
    expected = HEADER_BYTES + 4 * count + CRC_BYTES
    if n != expected:
        raise FrameError('length', f'{n} bytes, count {count} needs {expected}')
    (crc,) = struct.unpack_from('<I', data, n - CRC_BYTES)
    actual = zlib.crc32(data[:n - CRC_BYTES])
    if crc != actual:
        raise FrameError('crc', f'crc32 {crc:#010x}, computed {actual:#010x}')
    if code not in ENCODER_NAMES:
        raise FrameError('encoder', f'unknown encoder code {code}')
    if reserved != 0:
        raise FrameError('malformed', f'reserved field is {reserved:#06x}, not 0')
    if clock == 0 or count == 0:
        raise FrameError('malformed', 'clock_hz and count must be > 0')
    counts = np.frombuffer(data, dtype='<u4', count=count, offset=HEADER_BYTES).copy()
    if not counts.all():
        raise FrameError('malformed', f'counts[{int(np.argmin(counts))}] is 0')
    return Frame(ENCODER_NAMES[code], seq, clock, first, ticks, counts)


class FrameStream:
    """Cuts frames out of a byte stream (serial), resynchronising on the magic.

    Garbage between frames is skipped and counted in :attr:`garbage_bytes`. A candidate that
    fails validation is reported and the search resumes one byte after its magic, so a
    corrupted frame never swallows the valid frame that follows it.
    """

    def __init__(self, max_counts: int = MAX_COUNTS) -> None:
        self.max_counts = max_counts
        self.garbage_bytes = 0
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[Frame | FrameError]:
        """Add received bytes; return the frames (and rejected candidates) now complete."""
        self._buf += data
        out: list[Frame | FrameError] = []
        buf = self._buf
        while True:
            i = buf.find(MAGIC)
            if i < 0:
                keep = len(MAGIC) - 1   # a magic may straddle two reads
                drop = max(0, len(buf) - keep)
                self.garbage_bytes += drop
                del buf[:drop]
                return out
            if i:
                self.garbage_bytes += i
                del buf[:i]
            if len(buf) < HEADER_BYTES:
                return out
            try:
                size = frame_length(buf[:HEADER_BYTES], self.max_counts)
            except FrameError as err:
                out.append(err)
                self.garbage_bytes += 1
                del buf[:1]
                continue
            if len(buf) < size:
                return out
            try:
                out.append(unpack_frame(buf[:size], self.max_counts))
            except FrameError as err:
                out.append(err)
                self.garbage_bytes += 1
                del buf[:1]
                continue
            del buf[:size]

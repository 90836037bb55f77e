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

The bag readers are :mod:`gear_io.bag_reader`, the DAQ readers :mod:`gear_io.daq_reader`,
what they share (interface, offset window, errors, :func:`scan`) :mod:`gear_io.recording`;
this module is the entry point and names them all.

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

from collections.abc import Iterable
import os
from pathlib import Path
import stat

from gear_io.bag_reader import McapRecording, Rosbag2Recording
from gear_io.daq_reader import CsvRecording, NpzRecording
from gear_io.recording import (
    DEFAULT_BATCH_SIZE,
    DEFAULT_PULSES_PER_REV,
    ENCODER_IDS,
    EncoderStats,
    Recording,
    RecordingError,
    RecordingInfo,
    ScanResult,
    fail,
    scan,
)

__all__ = [
    'DEFAULT_BATCH_SIZE', 'DEFAULT_PULSES_PER_REV', 'ENCODER_IDS', 'CsvRecording',
    'EncoderStats', 'McapRecording', 'NpzRecording', 'Recording', 'RecordingError',
    'RecordingInfo', 'Rosbag2Recording', 'ScanResult', 'open_recording', 'scan',
]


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
        raise fail(p, 'no such file or directory')
    if p.is_file() and p.name == 'metadata.yaml':
        p = p.parent
    if p.is_dir():
        if not (p / 'metadata.yaml').is_file():
            raise fail(p, 'not a rosbag2 directory (no metadata.yaml)')
        for name in _storage_files(p):
            _require_regular(p / name)
        return Rosbag2Recording(p, topics)
    _require_regular(p)
    suffix = p.suffix.lower()
    if suffix == '.mcap':
        return McapRecording(p, topics)
    if suffix == '.csv':
        return CsvRecording(p, batch_size, clock_hz, pulses_per_rev)
    if suffix == '.npz':
        return NpzRecording(p, batch_size, pulses_per_rev)
    raise fail(p, 'unknown recording type (expected a rosbag2 directory, .mcap, .csv or '
                   '.npz)')


def _require_regular(p: Path) -> None:
    """Refuse a path that exists but is no regular file (a FIFO, socket or device).

    Opening a FIFO blocks until someone writes to it, and a device may never end; a
    recording is a file.

    Raises:
        RecordingError: ``p`` exists and is not a regular file (after symlinks).
    """
    try:
        mode = os.stat(p).st_mode
    except FileNotFoundError:
        return  # the reader names the missing file
    except OSError as exc:
        raise fail(p, f'cannot read it ({exc.strerror or type(exc).__name__})') from None
    if not stat.S_ISREG(mode):
        raise fail(p, 'not a regular file (a FIFO, socket or device is not a recording)')


def _storage_files(bag: Path) -> list[str]:
    """The ``relative_file_paths`` of a rosbag2 ``metadata.yaml``; [] if it cannot say.

    Only a pre-check: a metadata file that does not parse is reported by the bag reader.
    """
    import yaml

    meta = bag / 'metadata.yaml'
    _require_regular(meta)
    try:
        info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
        return [str(f) for f in info['relative_file_paths']]
    except Exception:  # noqa: BLE001 - any malformed metadata: the reader names it
        return []

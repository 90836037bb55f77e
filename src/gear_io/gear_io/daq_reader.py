"""DAQ exports as recordings (ROS-free): CSV and NPZ interval streams.

* :class:`CsvRecording`: a DAQ export, header ``encoder,interval_s`` or ``encoder,counts``,
  one edge interval per row (counts are timer ticks, converted with ``clock_hz`` by
  :func:`gear_io.frame.counts_to_seconds`, the device's own conversion).
* :class:`NpzRecording`: ``numpy.savez`` of two interval arrays ``pinion`` and ``gear`` [s],
  optionally ``pulses_per_rev``.

DAQ files hold no batches: their intervals are cut into batches of ``batch_size`` with
continuous ``first_pulse_index`` and stamps from the cumulative time of each stream (both
streams start at rig time 0). CSV files are parsed by ``numpy.loadtxt`` with a slow per-line
pass only to name the bad rows.
"""
from __future__ import annotations

from collections.abc import Iterator
import io
import math
from pathlib import Path
import re
import warnings

import numpy as np

from gear_io.frame import counts_to_seconds
from gear_io.recording import (
    DEFAULT_BATCH_SIZE,
    DEFAULT_PULSES_PER_REV,
    ENCODER_IDS,
    RecordingBase,
    RecordingInfo,
    Window,
    fail,
    one_line,
)
from gear_msgs_py.batch import EncoderBatch, edge_times
from gear_rig.text import echo

MAX_LISTED_ERRORS = 8
"""Bad CSV rows named in the error line; the rest are counted."""


class _DaqRecording(RecordingBase):
    """Interval streams held in memory, cut into batches of ``batch_size``."""

    kind = ''

    def _init_streams(self, path: Path, streams: dict[str, np.ndarray], pulses_per_rev: int,
                      batch_size: int, stored_dtype: str = 'float64') -> None:
        if not (isinstance(batch_size, int) and batch_size >= 1):
            raise ValueError(f'batch_size: {batch_size!r} must be an integer >= 1')
        if not (isinstance(pulses_per_rev, int) and 1 <= pulses_per_rev < 2**32):
            raise fail(path, f'pulses_per_rev {pulses_per_rev!r} must be in 1..2^32-1')
        streams = {e: iv for e, iv in streams.items() if iv.size}
        if not streams:
            raise fail(path, 'no intervals for encoder "pinion" or "gear"')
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
            start_s=0.0, duration_s=max(float(t[-1]) for t in self._times.values()),
            interval_dtype=stored_dtype)

    def batches(self, start_offset_s: float = 0.0,
                end_offset_s: float = 0.0) -> Iterator[tuple[str, EncoderBatch]]:
        """Yield ``(encoder_id, batch)`` ordered by stamp (see :class:`Recording`)."""
        window = Window(self.info, start_offset_s, end_offset_s)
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
                 pulses_per_rev: int | None = None) -> None:
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except Exception as exc:  # noqa: BLE001 - zip/format errors
            raise fail(path, f'unreadable npz file ({one_line(exc)})') from None
        streams = {}
        stored = np.dtype(np.float64)
        for e in ENCODER_IDS:
            if e not in arrays:
                continue
            iv = arrays[e]
            if iv.ndim != 1 or iv.dtype.kind != 'f':
                raise fail(path, f'{e}: expected a 1-D float array of intervals [s], got '
                                  f'{iv.dtype} of shape {iv.shape}')
            ok = (iv > 0.0) & (iv < np.inf)
            if not ok.all():
                i = int(np.argmin(ok))
                raise fail(path, f'{e}[{i}] = {iv[i]!r} is not a finite interval > 0 s')
            streams[e] = iv.astype(np.float64, copy=False)
            if np.finfo(iv.dtype).eps > np.finfo(stored).eps:  # the coarser of the two
                stored = iv.dtype
        if not streams:
            raise fail(path, f'no "pinion" or "gear" array; arrays: '
                              f'{", ".join(sorted(arrays)) or "none"}')
        ppr = pulses_per_rev
        if 'pulses_per_rev' in arrays:
            lines = arrays['pulses_per_rev']
            if lines.size != 1 or lines.dtype.kind not in 'iuf' or not (
                    math.isfinite(lines.item()) and lines.item() == int(lines.item())):
                raise fail(path, f'pulses_per_rev {echo(lines)} is not one integer')
            lines = int(lines.item())
            if ppr is not None and ppr != lines:
                raise fail(path, f'pulses_per_rev {ppr} given, but the file says {lines}')
            ppr = lines
        self._init_streams(path, streams, DEFAULT_PULSES_PER_REV if ppr is None else ppr,
                           batch_size, stored.name)


_META_RE = re.compile(r'^#\s*(clock_hz|pulses_per_rev)\s*[:=]\s*(\S+)\s*$')


class CsvRecording(_DaqRecording):
    """A CSV DAQ export: ``encoder,interval_s`` or ``encoder,counts`` rows after a header.

    Lines starting with ``#`` are comments; ``# clock_hz: 80e6`` and ``# pulses_per_rev:
    3600`` there state the timer clock and encoder lines. Every bad row is reported with its
    line number in one error.
    """

    kind = 'csv'

    def __init__(self, path: Path, batch_size: int = DEFAULT_BATCH_SIZE,
                 clock_hz: float | None = None, pulses_per_rev: int | None = None) -> None:
        try:
            text = path.read_text(encoding='utf-8')
        except (OSError, UnicodeDecodeError) as exc:
            raise fail(path, f'unreadable csv file ({one_line(exc)})') from None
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
            raise fail(path, 'empty csv file (expected a header "encoder,interval_s" or '
                              '"encoder,counts")')
        header = [h.strip().lower() for h in lines[header_at].split(',')]
        if header not in (['encoder', 'interval_s'], ['encoder', 'counts']):
            raise fail(path, f'line {header_at + 1}: header {echo(lines[header_at].strip())} is '
                              'not "encoder,interval_s" or "encoder,counts"')
        counts = header[1] == 'counts'
        clock = self._meta_number(path, 'clock_hz', meta, clock_hz)
        if counts and clock is None:
            raise fail(path, 'counts need a timer clock: pass clock_hz or add a line '
                              '"# clock_hz: <Hz>"')
        if clock is not None and not (math.isfinite(clock) and clock > 0):
            raise fail(path, f'clock_hz {clock!r} must be finite and > 0')
        ppr = self._meta_number(path, 'pulses_per_rev', meta, pulses_per_rev)
        if ppr is not None and not (math.isfinite(ppr) and ppr == int(ppr)):
            raise fail(path, f'pulses_per_rev {ppr!r} is not an integer')
        codes, values = self._parse(path, lines, header_at + 1, counts)
        if counts:
            values = counts_to_seconds(values, clock)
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
                raise fail(path, f'# {key}: {echo(meta[key])} is not a number') from None
        if given is not None and stated is not None and float(given) != stated:
            raise fail(path, f'{key} {float(given):g} given, but the file says {stated:g}')
        return float(given) if given is not None else stated

    @staticmethod
    def _parse(path: Path, lines: list[str], first: int,
               counts: bool) -> tuple[np.ndarray, np.ndarray]:
        """Rows -> (encoder code 0/1, value); fast numpy pass, then a per-line pass on error."""
        body = '\n'.join(lines[first:])
        fast = body.replace('pinion,', '0,').replace('gear,', '1,')
        try:
            with warnings.catch_warnings():  # no data rows: our error below, not numpy's
                warnings.simplefilter('ignore', UserWarning)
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
            raise fail(path, 'no data rows after the header')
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
                errors.append(f'line {i + 1} (unknown encoder {echo(enc)})')
                continue
            try:
                v = int(val) if counts else float(val)
            except ValueError:
                errors.append(f'line {i + 1} ({unit} {echo(val)} is not '
                              f'{"an integer" if counts else "a number"})')
                continue
            if not (0 < v < (2**32 if counts else math.inf)):
                errors.append(f'line {i + 1} ({unit} {echo(val, quote=False)} must be '
                              f'{"in 1..2^32-1" if counts else "finite and > 0"})')
                continue
            codes.append(ENCODER_IDS.index(enc))
            values.append(v)
        if errors:
            more = len(errors) - MAX_LISTED_ERRORS
            listed = ', '.join(errors[:MAX_LISTED_ERRORS]) + (
                f' and {more} more' if more > 0 else '')
            raise fail(path, f'{len(errors)} bad row{"s" if len(errors) > 1 else ""}: {listed}')
        if not values:
            raise fail(path, 'no data rows after the header')
        return np.asarray(codes, np.int8), np.asarray(values, np.float64)

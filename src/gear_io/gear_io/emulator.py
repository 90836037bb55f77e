"""A counter-device emulator: streams frames over UDP to this machine (tests, demo).

Usage::

    python -m gear_io.emulator --port 47800 --from-npz rec.npz [--rate 1]

``--from-npz`` takes the interval arrays ``pinion`` and ``gear`` [s] of an NPZ DAQ file. The
frames of the gear model (``--synthetic``) come from :mod:`gear_sim.emulator`, which uses the
same options and :func:`serve`, so this module needs no simulator.
Intervals are turned into timer ticks by a free-running counter of ``--clock-hz`` shared by
both encoders (edge times are floored to ticks, so the counts never drift from the edge
times), cut into frames of ``--frame-counts`` and sent when their last edge has happened
(``--rate`` times faster; 0 = without pause).

``--loop`` repeats the recording endlessly and seamlessly (:func:`looped_frames`): cut to
whole pinion revolutions, timer ticks and pulse indices running on, the gear marking each
seam by a one-pulse gap.

For tests of the receiver: ``--drop-every N`` skips every N-th frame (a sequence and pulse
gap), ``--garbage-every N`` sends a bad datagram after every N frames (cycling through random
bytes, a bad CRC, an oversized frame, an unknown encoder, a bad version, a truncated frame).

Frames only go to loopback addresses (127.0.0.0/8, ::1): this tool never sends traffic off
the machine.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
import heapq
import ipaddress
import socket
import struct
import sys
import time
import zlib

import numpy as np

from gear_io.frame import MAX_COUNTS, Frame, pack_frame
from gear_msgs_py.batch import edge_times

DEFAULT_CLOCK_HZ = 80_000_000


class EmulatorError(ValueError):
    """Bad emulator input (one line)."""


@dataclass(frozen=True)
class TimedFrame:
    """A frame and the device time at which it is complete (its last edge) [s]."""

    due_s: float
    frame: Frame


def ticks_from_intervals(intervals: np.ndarray, clock_hz: int, t0_s: float = 0.0) -> np.ndarray:
    """Timer values (uint64) of every edge: ``floor((t0 + cumsum) * clock_hz)``.

    Raises:
        EmulatorError: If two edges fall on the same tick (interval below one tick).
    """
    times = edge_times(intervals, t0_s)
    ticks = np.floor(times * clock_hz).astype(np.uint64)
    diffs = np.diff(ticks)
    if diffs.size and (diffs.min() < 1 or diffs.max() >= 2**32):
        raise EmulatorError(f'intervals must be between one tick ({1 / clock_hz:g} s) and '
                            f'2^32 ticks at clock {clock_hz} Hz')
    return ticks


def frames_from_ticks(encoder_id: str, ticks: np.ndarray, clock_hz: int,
                      frame_counts: int = 3600, first_index: int = 0,
                      first_sequence: int = 0) -> list[TimedFrame]:
    """Cut one encoder's edge ticks into frames of ``frame_counts`` counts."""
    if not 1 <= frame_counts <= MAX_COUNTS:
        raise EmulatorError(f'frame counts {frame_counts} must be in 1..{MAX_COUNTS}')
    counts = np.diff(ticks).astype(np.uint32)
    out = []
    for n, k in enumerate(range(0, counts.size, frame_counts)):
        c = counts[k:k + frame_counts]
        out.append(TimedFrame(
            due_s=float(ticks[k + c.size]) / clock_hz,
            frame=Frame(encoder_id, (first_sequence + n) % 2**32, clock_hz,
                        first_index + k, int(ticks[k]), c)))
    return out


def frames_from_streams(streams: dict[str, np.ndarray], clock_hz: int = DEFAULT_CLOCK_HZ,
                        frame_counts: int = 3600) -> list[TimedFrame]:
    """Frames of both encoders from interval arrays [s], ordered by completion time."""
    per = []
    for eid in ('pinion', 'gear'):
        if eid in streams and len(streams[eid]):
            ticks = ticks_from_intervals(streams[eid], clock_hz)
            per.append(frames_from_ticks(eid, ticks, clock_hz, frame_counts))
    return list(heapq.merge(*per, key=lambda f: f.due_s))


def garbage_datagrams(seed: int = 0) -> Iterator[bytes]:
    """Endless cycle of bad datagrams, one of each kind the receiver must reject."""
    rng = np.random.default_rng(seed)
    good = pack_frame(Frame('pinion', 0, DEFAULT_CLOCK_HZ, 0, 0, np.full(64, 1333, np.uint32)))
    n = 0
    while True:
        kind = n % 6
        n += 1
        if kind == 0:
            yield rng.integers(0, 256, int(rng.integers(1, 2000)), dtype=np.uint8).tobytes()
        elif kind == 1:
            bad = bytearray(good)
            bad[100] ^= 0x5A
            yield bytes(bad)
        elif kind == 2:      # header announcing more counts than allowed, body to match
            count = MAX_COUNTS + 1
            body = struct.pack('<4sBBHIIQQI', b'GENC', 1, 0, 0, 0, DEFAULT_CLOCK_HZ, 0, 0,
                               count) + bytes(4 * count)
            yield body + struct.pack('<I', 0)
        elif kind == 3:
            body = bytearray(good[:-4])
            body[5] = 9      # unknown encoder code
            yield bytes(body) + struct.pack('<I', zlib.crc32(bytes(body)))
        elif kind == 4:
            yield b'GENC\x07' + good[5:]
        else:
            yield good[:len(good) // 2]


def check_loopback(host: str) -> str:
    """Return ``host`` if it is a loopback address literal.

    Raises:
        EmulatorError: For any other address.
    """
    try:
        addr = ipaddress.ip_address(host)
    except ValueError:
        raise EmulatorError(f'--host {host!r} is not an IP address (use 127.0.0.1)') from None
    if not addr.is_loopback:
        raise EmulatorError(f'--host {host}: the emulator only sends to loopback addresses')
    return host


def stream_udp(frames: Iterable[TimedFrame], port: int, host: str = '127.0.0.1',
               rate: float = 1.0, drop_every: int = 0, garbage_every: int = 0,
               max_frames: int | None = None) -> dict:
    """Send frames as UDP datagrams, paced by their completion times.

    Args:
        frames: Frames in completion order.
        port: Destination port on ``host``.
        host: A loopback address.
        rate: 1 = real time, N = N times faster, 0 = no pause.
        drop_every: Skip every N-th frame (0 = none).
        garbage_every: Send a bad datagram after every N frames (0 = none).
        max_frames: Stop after this many frames (sent or dropped).

    Returns:
        Counts: ``sent``, ``dropped``, ``garbage``, ``pulses`` sent.
    """
    check_loopback(host)
    family = socket.AF_INET6 if ':' in host else socket.AF_INET
    stats = {'sent': 0, 'dropped': 0, 'garbage': 0, 'pulses': 0}
    bad = garbage_datagrams()
    t_wall0 = time.monotonic()
    t_dev0 = None
    with socket.socket(family, socket.SOCK_DGRAM) as sock:
        for n, tf in enumerate(frames, start=1):
            if t_dev0 is None:
                t_dev0 = tf.due_s
            if rate > 0:
                wait = t_wall0 + (tf.due_s - t_dev0) / rate - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            if drop_every and n % drop_every == 0:
                stats['dropped'] += 1
            else:
                sock.sendto(pack_frame(tf.frame), (host, port))
                stats['sent'] += 1
                stats['pulses'] += len(tf.frame.counts)
            if garbage_every and n % garbage_every == 0:
                sock.sendto(next(bad), (host, port))
                stats['garbage'] += 1
            if max_frames is not None and n >= max_frames:
                break
    return stats


def looped_frames(streams: dict[str, np.ndarray], clock_hz: int = DEFAULT_CLOCK_HZ,
                  frame_counts: int = 3600, pulses_per_rev: int = 3600
                  ) -> Iterator[TimedFrame]:
    """Frames of interval arrays [s] repeated endlessly, seamless at every loop seam.

    The device counts on across seams (pulse indices, timer ticks, sequences), and both
    encoders stay on one time base, as ``replay``'s loop planning does for bags
    (:mod:`gear_encoder_bridge.playback`):

    * The reference encoder (the pinion, else the only one) keeps the largest whole number
      of revolutions of its intervals, ``S_ref`` pulses; the loop period ``T`` is the ticks
      they take. Loop ``n`` adds ``n * S_ref`` to its indices and ``n * T`` to its ticks, so
      its edges keep their shaft angle and its timer ticks run on without a jump.
    * The other encoder keeps its edges that fall within ``T`` of its first edge, ``S``
      of them, and loop ``n`` adds ``n * S`` to its indices and ``n * T`` to its ticks. Its
      interval straddling the seam is no recorded interval and is not sent: a one-pulse
      gap at each seam (the frames' sequence stays contiguous), on which a receiver
      re-anchors that encoder's timing to the frame's ticks. If its recording ends before
      the seam, the gap holds the pulses the rest of the period takes at its median
      interval.

    Args:
        streams: ``pinion`` and/or ``gear`` intervals [s].
        clock_hz: Timer clock [Hz].
        frame_counts: Counts per frame (the last frame of a loop may be shorter).
        pulses_per_rev: Encoder lines, for the whole revolutions of the reference.

    Returns:
        An endless iterator of frames in completion order.

    Raises:
        EmulatorError: With one line, if the reference holds less than one revolution or
            the other encoder less than one interval within the period.
    """
    if pulses_per_rev < 1:
        raise EmulatorError(f'pulses per revolution {pulses_per_rev} must be >= 1')
    ticks = {eid: ticks_from_intervals(streams[eid], clock_hz)
             for eid in ('pinion', 'gear') if eid in streams and len(streams[eid])}
    if not ticks:
        return iter(())
    ref = 'pinion' if 'pinion' in ticks else next(iter(ticks))
    whole = (ticks[ref].size - 1) // pulses_per_rev * pulses_per_rev
    if whole == 0:
        raise EmulatorError(f'--loop needs at least one {ref} revolution ({pulses_per_rev} '
                            f'pulses); the recording has {ticks[ref].size - 1}')
    period = int(ticks[ref][whole]) - int(ticks[ref][0])
    loops = []
    for eid, tk in ticks.items():
        if eid == ref:
            edges, step = tk[:whole + 1], whole
        else:
            step = int(np.searchsorted(tk, tk[0] + np.uint64(period), side='left'))
            if step < 2:
                raise EmulatorError(f'--loop: the {eid} encoder has no interval within the '
                                    f'loop period of {whole // pulses_per_rev} {ref} '
                                    f'revolutions')
            edges = tk[:step]       # the interval from edge step-1 to the seam is not sent
            if step == tk.size:     # recording ends before the seam: pulses it misses
                rest = int(tk[0]) + period - int(tk[-1])
                typical = float(np.median(np.diff(tk)))
                step = tk.size - 1 + max(1, round(rest / typical))
        loops.append(_repeat(frames_from_ticks(eid, edges, clock_hz, frame_counts), step,
                             period))
    return heapq.merge(*loops, key=lambda f: f.due_s)


def _repeat(frames: list[TimedFrame], index_step: int, period_ticks: int
            ) -> Iterator[TimedFrame]:
    """One encoder's frames of one loop, repeated: loop ``n`` shifted by ``n`` steps."""
    n = 0
    while True:
        for tf in frames:
            f = tf.frame
            shifted = Frame(f.encoder_id, (f.sequence + n * len(frames)) % 2**32, f.clock_hz,
                            f.first_pulse_index + n * index_step,
                            f.first_edge_ticks + n * period_ticks, f.counts)
            yield TimedFrame(tf.due_s + n * period_ticks / f.clock_hz, shifted)
        n += 1


def emulator_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """The options every emulator front end shares: destination, framing, pacing, faults."""
    ap = argparse.ArgumentParser(prog=prog, description=description)
    ap.add_argument('--port', type=int, required=True, help='destination UDP port')
    ap.add_argument('--host', default='127.0.0.1', help='loopback address (default 127.0.0.1)')
    ap.add_argument('--frame-counts', type=int, default=3600, help='counts per frame')
    ap.add_argument('--rate', type=float, default=1.0, help='1 = real time, 0 = no pause')
    ap.add_argument('--drop-every', type=int, default=0, help='skip every N-th frame')
    ap.add_argument('--garbage-every', type=int, default=0,
                    help='send a bad datagram after every N frames')
    ap.add_argument('--max-frames', type=int, default=None)
    return ap


def serve(args: argparse.Namespace,
          frames_of: Callable[[argparse.Namespace], Iterable[TimedFrame]]) -> int:
    """Check the shared options, stream ``frames_of(args)`` and print one summary line.

    Returns:
        0 on success (or Ctrl-C), 2 with one line on stderr for bad input.
    """
    try:
        check_loopback(args.host)
        if not 0 < args.port < 65536:
            raise EmulatorError(f'--port {args.port} is not a UDP port')
        if args.rate < 0 or args.drop_every < 0 or args.garbage_every < 0:
            raise EmulatorError('--rate, --drop-every and --garbage-every must be >= 0')
        stats = stream_udp(frames_of(args), args.port, args.host, args.rate, args.drop_every,
                           args.garbage_every, args.max_frames)
    except (EmulatorError, ValueError, OSError) as err:
        print(f'emulator: {" ".join(str(err).split())}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0
    print(f'emulator: sent {stats["sent"]} frames ({stats["pulses"]} pulses), dropped '
          f'{stats["dropped"]}, garbage {stats["garbage"]} to {args.host}:{args.port}')
    return 0


def _npz_frames(args: argparse.Namespace) -> Iterable[TimedFrame]:
    """Frames of the interval arrays of an NPZ DAQ file (``--from-npz``)."""
    from gear_io.sources import RecordingError, open_recording

    try:
        rec = open_recording(args.from_npz)
    except RecordingError as err:
        raise EmulatorError(str(err)) from None
    if rec.info.kind != 'npz':
        raise EmulatorError(f'{args.from_npz}: --from-npz needs an .npz file')
    lines = {}
    parts: dict[str, list[np.ndarray]] = {e: [] for e in rec.info.encoder_topics}
    for eid, b in rec:
        parts.setdefault(eid, []).append(b.intervals)
        lines[eid] = b.pulses_per_rev
    streams = {e: np.concatenate(v) for e, v in parts.items() if v}
    if args.loop:
        ref = 'pinion' if 'pinion' in lines else next(iter(lines), None)
        return looped_frames(streams, args.clock_hz, args.frame_counts,
                             lines.get(ref, 3600))
    return frames_from_streams(streams, args.clock_hz, args.frame_counts)


def main(argv: Sequence[str] | None = None) -> int:
    """The emulator CLI over a recorded NPZ; exit 0, or 2 with one line on stderr."""
    ap = emulator_parser('python -m gear_io.emulator',
                         'Counter-device emulator (UDP to loopback) replaying an NPZ DAQ file. '
                         'Frames from the gear model: python -m gear_sim.emulator.')
    ap.add_argument('--from-npz', metavar='FILE', required=True,
                    help='NPZ with pinion and gear intervals [s]')
    ap.add_argument('--clock-hz', type=int, default=DEFAULT_CLOCK_HZ,
                    help='timer clock of the emulated counter [Hz]')
    ap.add_argument('--loop', action='store_true', help='repeat the recording endlessly')
    return serve(ap.parse_args(argv), _npz_frames)


if __name__ == '__main__':
    sys.exit(main())

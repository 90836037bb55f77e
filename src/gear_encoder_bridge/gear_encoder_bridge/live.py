"""From counter-device frames to encoder batches, with loss and rejection counters (ROS-free).

:class:`FrameTracker` takes UDP datagrams (one frame each) or serial bytes, validates every
frame (:mod:`gear_io.frame`), follows each encoder's sequence number and pulse
index, and returns the batches to publish. Nothing is silently dropped or altered:

* A frame that fails validation is rejected and counted by reason (:data:`frame.REASONS`).
* A jump in ``sequence`` counts the lost frames; a jump in ``first_pulse_index`` counts the
  lost pulses. The batch is still published, with its true ``first_pulse_index``, so
  downstream sees the gap in the index (the contract's loss signal).
* A frame whose sequence is not ahead of the last one (``stale``: repeated or reordered), or
  whose pulses overlap pulses already published (``overlap``), is rejected: downstream never
  gets a pulse twice.
* A device restart (sequence and pulse index both back to 0, after more than one frame)
  restarts the tracking of that encoder and is counted.
* Resynchronisation: one CRC-valid frame with an absurd sequence or pulse index (say
  sequence +2^31-1, or pulse index 2^62) would otherwise lock its encoder out, every later
  frame being ``stale`` or ``overlap``. When :data:`RESYNC_FRAMES` frames of one encoder in a
  row are rejected so and continue each other (sequence +1, pulse index contiguous), the
  tracker follows them from the last of the run on: it is published, the event is counted
  once in ``resyncs``, and the frames of the run before it stay counted as rejected. If the
  run continues the stream from before the last accepted jump (the jump was that absurd
  frame, accepted because it looked like a loss), the loss that jump counted is taken back:
  the lost-frame and lost-pulse totals never keep an absurd jump (between the absurd frame
  and the resynchronisation they show it).

Every notable event is also queued as a log line (:meth:`FrameTracker.pop_events`).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from gear_io.frame import MAX_COUNTS, MAX_FRAME_BYTES, Frame, FrameError, FrameStream, unpack_frame
from gear_msgs_py.batch import EncoderBatch

SEQ_MOD = 2**32
RESYNC_FRAMES = 3
"""Frames in a row, rejected as stale or overlap and continuing each other, after which the
tracker follows them (module docstring)."""
MAX_EVENTS = 1000
"""Event lines kept for the log between two :meth:`FrameTracker.pop_events` calls."""


@dataclass
class EncoderTrack:
    """What is known of one encoder's stream."""

    next_sequence: int
    next_index: int
    frames: int = 0
    pulses: int = 0
    jump: tuple[int, int, int, int] | None = None
    """Last accepted jump, while no frame was accepted after it: (next sequence and next
    index before it, frames and pulses it counted as lost)."""
    run: tuple[int, int, int, int, int] | None = None
    """Rejected frames continuing each other: (their next sequence and next index, how many,
    sequence and pulse index of the first of them)."""


@dataclass
class LiveCounters:
    """Totals since start (all frames, both encoders)."""

    frames: int = 0
    pulses: int = 0
    lost_frames: int = 0
    lost_pulses: int = 0
    restarts: int = 0
    resyncs: int = 0
    garbage_bytes: int = 0
    rejected: Counter = field(default_factory=Counter)

    def line(self) -> str:
        """One log line."""
        rej = ', '.join(f'{k} {v}' for k, v in sorted(self.rejected.items())) or 'none'
        return (f'{self.frames} frames, {self.pulses} pulses; lost {self.lost_frames} frames, '
                f'{self.lost_pulses} pulses; rejected: {rej}'
                + (f'; {self.garbage_bytes} garbage bytes' if self.garbage_bytes else '')
                + (f'; {self.restarts} device restarts' if self.restarts else '')
                + (f'; {self.resyncs} resynchronisations' if self.resyncs else ''))


OK, WARN, ERROR, STALE = 0, 1, 2, 3


def link_health(now: LiveCounters, before: LiveCounters, period_s: float
                ) -> tuple[int, str, dict[str, float]]:
    """Level, one-line message and numbers of the device link over the last period.

    ERROR when frames were rejected (or garbage bytes skipped) in the period, WARN when frames
    or pulses were lost or the tracker resynchronised, STALE when no frame arrived, OK
    otherwise; the numbers are totals. A loss taken back by a resynchronisation (module
    docstring) is no negative loss.
    """
    rejected = sum(now.rejected.values()) - sum(before.rejected.values())
    garbage = now.garbage_bytes - before.garbage_bytes
    frames = now.frames - before.frames
    lost_f = max(0, now.lost_frames - before.lost_frames)
    lost_p = max(0, now.lost_pulses - before.lost_pulses)
    resyncs = now.resyncs - before.resyncs
    new = now.rejected - before.rejected
    why = ', '.join(f'{k} {v}' for k, v in sorted(new.items()))
    served = f'{frames} frames served in the last {period_s:.1f} s'
    resynced = f'resynchronised {resyncs} times; ' if resyncs else ''
    if rejected or garbage:
        level = ERROR
        msg = (f'{rejected} bad frames rejected' + (f' ({why})' if why else '')
               + (f', {garbage} garbage bytes' if garbage else '') + f'; {resynced}{served}')
    elif lost_f or lost_p or resyncs:
        level, msg = WARN, f'lost {lost_f} frames, {lost_p} pulses; {resynced}{served}'
    elif frames == 0:
        level, msg = STALE, f'no frames in the last {period_s:.1f} s'
    else:
        level, msg = OK, served
    values = {'frames': now.frames, 'pulses': now.pulses, 'lost_frames': now.lost_frames,
              'lost_pulses': now.lost_pulses, 'rejected_frames': sum(now.rejected.values()),
              'garbage_bytes': now.garbage_bytes, 'device_restarts': now.restarts,
              'resyncs': now.resyncs}
    values.update({f'rejected_{k}': v for k, v in sorted(now.rejected.items())})
    return level, msg, values


class FrameTracker:
    """Validates frames and turns them into batches (module docstring).

    Args:
        pulses_per_rev: Encoder lines, for the published batches (the frame does not carry
            them).
        max_counts: Frames with more counts are rejected as ``oversize``.
    """

    def __init__(self, pulses_per_rev: int = 3600, max_counts: int = MAX_COUNTS) -> None:
        if not 1 <= max_counts <= MAX_COUNTS:
            raise ValueError(f'max_counts {max_counts} must be in 1..{MAX_COUNTS}')
        self.pulses_per_rev = int(pulses_per_rev)
        self.max_counts = int(max_counts)
        self.counters = LiveCounters()
        self.tracks: dict[str, EncoderTrack] = {}
        self._stream = FrameStream(max_counts)
        self._events: list[str] = []
        self._dropped_events = 0

    # ------------------------------------------------------------------ input
    def datagram(self, data: bytes) -> list[EncoderBatch]:
        """One UDP datagram, which must be exactly one frame."""
        if len(data) > MAX_FRAME_BYTES:
            self._reject(FrameError('oversize', f'{len(data)}-byte datagram'))
            return []
        try:
            frame = unpack_frame(data, self.max_counts)
        except FrameError as err:
            self._reject(err)
            return []
        batch = self.frame(frame)
        return [batch] if batch is not None else []

    def stream(self, data: bytes) -> list[EncoderBatch]:
        """Bytes from a serial line (frames back to back, garbage in between)."""
        out = []
        before = self._stream.garbage_bytes
        for item in self._stream.feed(data):
            if isinstance(item, FrameError):
                self._reject(item)
            else:
                batch = self.frame(item)
                if batch is not None:
                    out.append(batch)
        self.counters.garbage_bytes += self._stream.garbage_bytes - before
        return out

    def reset_stream(self) -> None:
        """Forget a partial frame (the serial port was reopened)."""
        self._stream = FrameStream(self.max_counts)

    def frame(self, frame: Frame) -> EncoderBatch | None:
        """Track one valid frame; return its batch, or None if rejected."""
        eid = frame.encoder_id
        track = self.tracks.get(eid)
        if track is not None and frame.sequence == 0 and frame.first_pulse_index == 0 \
                and track.next_sequence != 1:   # (next 1: a repeat of the first frame)
            self.counters.restarts += 1
            self._event(f'{eid}: device restarted (sequence and pulse index back to 0)')
            track = None
        if track is None:
            if eid not in self.tracks:
                self._event(f'{eid}: first frame, sequence {frame.sequence}, pulse index '
                            f'{frame.first_pulse_index}, clock {frame.clock_hz} Hz')
            track = self.tracks[eid] = EncoderTrack(frame.sequence, frame.first_pulse_index)
        ahead = (frame.sequence - track.next_sequence) % SEQ_MOD
        if ahead >= SEQ_MOD // 2:
            err = FrameError('stale', f'{eid} sequence {frame.sequence}, expected '
                                      f'{track.next_sequence} or later')
        elif frame.first_pulse_index < track.next_index:
            err = FrameError('overlap', f'{eid} pulses from {frame.first_pulse_index}, '
                                        f'{track.next_index} already published')
        else:
            err = None
        if err is not None:
            if not self._resync(track, frame):
                self._reject(err)
                return None
        else:
            track.run = None
            track.jump = None
            if ahead:
                self.counters.lost_frames += ahead
            lost = frame.first_pulse_index - track.next_index
            if lost:
                self.counters.lost_pulses += lost
            if ahead or lost:
                track.jump = (track.next_sequence, track.next_index, ahead, lost)
                self._event(f'{eid}: {ahead} frame(s) lost (sequence {track.next_sequence} '
                            f'-> {frame.sequence}), {lost} pulses lost (index '
                            f'{track.next_index} -> {frame.first_pulse_index})')
        track.next_sequence = (frame.sequence + 1) % SEQ_MOD
        track.next_index = frame.end_pulse_index
        track.frames += 1
        track.pulses += len(frame.counts)
        self.counters.frames += 1
        self.counters.pulses += len(frame.counts)
        return EncoderBatch(
            encoder_id=eid, pulses_per_rev=self.pulses_per_rev,
            first_pulse_index=frame.first_pulse_index, stamp_s=frame.stamp_s,
            intervals=frame.intervals_s,
            frame_id=f'{eid}_encoder')

    def _resync(self, track: EncoderTrack, frame: Frame) -> bool:
        """Note a frame rejected as stale or overlap; True if it completes a resync run.

        The run is :data:`RESYNC_FRAMES` such frames in a row continuing each other (module
        docstring). On True the caller accepts ``frame`` as the new continuation of its
        encoder; the jump counted before the lockout is taken back if the run continues the
        stream from before it.
        """
        seq, first = frame.sequence, frame.first_pulse_index
        run = track.run
        if run is not None and run[:2] == (seq, first):
            n, run_seq, run_first = run[2] + 1, run[3], run[4]
        else:
            n, run_seq, run_first = 1, seq, first
        track.run = ((seq + 1) % SEQ_MOD, frame.end_pulse_index, n, run_seq, run_first)
        if n < RESYNC_FRAMES:
            return False
        undone = ''
        if track.jump is not None:
            seq0, idx0, lost_f, lost_p = track.jump
            if (run_seq - seq0) % SEQ_MOD < SEQ_MOD // 2 and run_first >= idx0:
                self.counters.lost_frames -= lost_f
                self.counters.lost_pulses -= lost_p
                undone = (f'; the jump before ({lost_f} frames, {lost_p} pulses) was one '
                          f'absurd frame, not counted as loss')
        self.counters.resyncs += 1
        self._event(f'{frame.encoder_id}: resynchronised on {n} consistent frames (sequence '
                    f'{track.next_sequence} -> {seq}, pulse index {track.next_index} -> '
                    f'{first}){undone}')
        track.run = None
        track.jump = None
        return True

    # ------------------------------------------------------------------ reporting
    def pop_events(self) -> list[str]:
        """Event lines since the last call (a summary line if there were too many)."""
        events, self._events = self._events, []
        if self._dropped_events:
            events.append(f'... and {self._dropped_events} more events')
            self._dropped_events = 0
        return events

    def _event(self, text: str) -> None:
        if len(self._events) < MAX_EVENTS:
            self._events.append(text)
        else:
            self._dropped_events += 1

    def _reject(self, err: FrameError) -> None:
        self.counters.rejected[err.reason] += 1

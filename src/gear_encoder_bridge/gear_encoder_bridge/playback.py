"""The replay timeline over a recording: offsets, seamless loops and pacing (ROS-free).

Offsets select batches by header stamp (see :meth:`sources.Recording.batches`). Batches are
played whole; their original ``first_pulse_index`` is kept, so edge ``k`` stays at shaft
angle ``k mod pulses_per_rev`` even when playback starts mid-recording.

Looping, and why the loop is cut to whole revolutions
-----------------------------------------------------
Downstream must see no gap at a loop seam: the first batch of loop ``n + 1`` must start at
exactly the index where loop ``n`` ended, and every edge must keep its angle (the TSA averages
by ``k mod pulses_per_rev``; an index shifted by a fraction of a revolution would smear the
average over wrong angles and move the crack). Both hold only if the index offset of a loop
is a whole number of revolutions. So with ``loop`` the window is cut once, before the first
loop:

* The reference encoder (the pinion, else the only one) keeps the largest whole number of
  revolutions of its window, ``S_ref = floor(span / L) * L`` pulses. The loop period ``T`` is
  the time those pulses take (from the stamps and intervals).
* The other encoder keeps its edges that fall within the same period ``T`` from its first
  played edge, ``S_other`` of them.
* Loop ``n`` adds ``n * S_e`` to each encoder's ``first_pulse_index`` and ``n * T`` to every
  stamp. The reference's indices and stamps are continuous across seams. The other
  encoder's last interval straddles the seam and is not played (:func:`seam_intervals`): a
  one-pulse gap per loop, on which a receiver re-anchors its timing to the stamp, so both
  encoders stay on one time base (no drift between them however many loops are played).
* Only the reference keeps edge angles exactly. The gear's index advances by ``S_other``
  per loop, generally not a whole revolution: its absolute angle is offset after a seam,
  which leaves its timing (what TE speed uses) intact.
* The cut-off tail (less than one revolution) is reported by :attr:`LoopPlan.dropped` and
  logged by the node; it is played in no loop.

The shaft positions at the end of a window never match those at its start exactly, so a
seam is a small discontinuity in the physics (one revolution of transient for the
monitor). Loop for demos and soak tests; diagnose a recording without it.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
import math
import time

import numpy as np

from gear_io.sources import Recording, RecordingError, ScanResult, scan
from gear_msgs_py.batch import EncoderBatch


@dataclass(frozen=True)
class PlayItem:
    """One batch to publish, already shifted for its loop.

    Attributes:
        encoder_id: ``pinion`` or ``gear``.
        batch: The batch to publish (index and stamp shifted for loop ``loop``).
        play_time_s: Rig time since the start of playback; at ``rate`` r it is due
            ``play_time_s / r`` seconds after the first batch.
        loop: Loop number (0 without looping).
    """

    encoder_id: str
    batch: EncoderBatch
    play_time_s: float
    loop: int


@dataclass(frozen=True)
class LoopPlan:
    """How a window is looped (module docstring).

    Attributes:
        reference: Encoder whose whole revolutions define the period.
        period_s: Loop period ``T`` [s].
        first_index: Encoder -> first played pulse index.
        span: Encoder -> pulses per loop (the index offset of each loop).
        dropped: Encoder -> pulse indices of the window's tail played in no loop.
        revolutions: Whole revolutions of the reference per loop.
        first_stamp_s: Encoder -> stamp of its first played edge [s].
    """

    reference: str
    period_s: float
    first_index: dict[str, int]
    span: dict[str, int]
    dropped: dict[str, int]
    revolutions: int
    first_stamp_s: dict[str, float] = field(default_factory=dict)


def _edge_time(batch: EncoderBatch, index: int) -> float:
    """Time of edge ``index`` (within ``[first, end]``) of a batch."""
    k = index - batch.first_pulse_index
    return batch.stamp_s + (float(batch.intervals[:k].sum()) if k else 0.0)


def plan_loop(recording: Recording, start_offset_s: float = 0.0, end_offset_s: float = 0.0,
              stats: ScanResult | None = None) -> LoopPlan:
    """Cut a window for seamless looping (module docstring).

    Raises:
        RecordingError: If the window holds no whole revolution of the reference encoder.
    """
    stats = stats or scan(recording, start_offset_s, end_offset_s)
    if not stats.encoders:
        raise RecordingError(f'{recording.info.path}: nothing to play in the selected window')
    ref = 'pinion' if 'pinion' in stats.encoders else next(iter(stats.encoders))
    rs = stats.encoders[ref]
    ppr = rs.pulses_per_rev
    revs = (rs.end_pulse_index - rs.first_pulse_index) // ppr
    if revs < 1:
        raise RecordingError(
            f'{recording.info.path}: loop needs at least one whole {ref} revolution in the '
            f'window ({rs.end_pulse_index - rs.first_pulse_index} of {ppr} pulses)')
    cut = rs.first_pulse_index + revs * ppr
    period = math.nan
    for eid, b in recording.batches(start_offset_s, end_offset_s):
        if eid != ref or b.end_pulse_index < cut:
            continue
        if b.first_pulse_index > cut:   # the cut edge was lost: estimate it from the stamp
            mean = float(b.intervals.mean())
            period = b.stamp_s - (b.first_pulse_index - cut) * mean - rs.first_stamp_s
        else:
            period = _edge_time(b, cut) - rs.first_stamp_s
        break
    span = {ref: revs * ppr}
    others = {e: s for e, s in stats.encoders.items() if e != ref}
    for eid, b in recording.batches(start_offset_s, end_offset_s):
        if not others:
            break
        if eid not in others:
            continue
        limit = others[eid].first_stamp_s + period
        times = b.edge_times()
        if times[-1] < limit and b.end_pulse_index < others[eid].end_pulse_index:
            continue
        inside = int(np.searchsorted(times[:-1], limit, side='left'))  # start edges t < T
        span[eid] = b.first_pulse_index + inside - others[eid].first_pulse_index
        del others[eid]
    for eid, s in others.items():   # stream shorter than the period: play all of it
        span[eid] = s.end_pulse_index - s.first_pulse_index
    first = {e: s.first_pulse_index for e, s in stats.encoders.items()}
    dropped = {e: s.end_pulse_index - s.first_pulse_index - span[e]
               for e, s in stats.encoders.items()}
    first_stamp = {e: s.first_stamp_s for e, s in stats.encoders.items()}
    return LoopPlan(ref, period, first, span, dropped, revs, first_stamp)


def seam_intervals(batch: EncoderBatch, limit: int, reference: bool) -> np.ndarray:
    """The intervals of a loop's last batch of one encoder, up to the loop seam.

    The reference encoder's loop ends on an edge, so its intervals up to edge ``limit`` are
    played as recorded. The other encoder's last interval (``limit - 1`` to ``limit``)
    straddles the seam: its true end lies up to one interval after the next loop's first
    edge. It is not played, so the next loop starts one pulse later than the index sum: a
    one-pulse gap at each seam that a receiver re-anchors on (the next batch's stamp), where
    timing by the summed intervals would slip by up to one interval per loop against the
    reference (microseconds, enough to distort the TE speed at the mesh frequency).
    """
    n = limit - batch.first_pulse_index - (0 if reference else 1)
    return np.ascontiguousarray(batch.intervals[:max(n, 0)])


def playback(recording: Recording, start_offset_s: float = 0.0, end_offset_s: float = 0.0,
             loop: bool = False, plan: LoopPlan | None = None,
             keep_looping: Callable[[], bool] = lambda: True) -> Iterator[PlayItem]:
    """Yield the batches to publish, in order, with their play times.

    Args:
        recording: The source.
        start_offset_s: Window start after the recording's first stamp [s].
        end_offset_s: Window end after the recording's first stamp [s] (0: to the end).
        loop: Replay the window endlessly (cut to whole revolutions, module docstring).
        plan: A plan from :func:`plan_loop` (computed here when looping without one).
        keep_looping: Asked before each further loop; False ends playback.

    Raises:
        RecordingError: From the source, or if a loop cannot be planned.
    """
    if loop and plan is None:
        plan = plan_loop(recording, start_offset_s, end_offset_s)
    origin = None
    n = 0
    while True:
        for eid, b in recording.batches(start_offset_s, end_offset_s):
            if plan is not None:
                limit = plan.first_index[eid] + plan.span[eid]
                if b.first_pulse_index >= limit:
                    continue
                iv = b.intervals if b.end_pulse_index < limit else \
                    seam_intervals(b, limit, eid == plan.reference)
                if iv.size == 0:
                    continue
                b = EncoderBatch(eid, b.pulses_per_rev, b.first_pulse_index + n * plan.span[eid],
                                 b.stamp_s + n * plan.period_s, iv, b.frame_id)
            if origin is None:
                origin = b.stamp_s
            yield PlayItem(eid, b, b.stamp_s - origin, n)
        if plan is None or not keep_looping():
            return
        n += 1


class Pacer:
    """Maps play time to wall time at a rate that may change while playing.

    ``rate`` 1 plays at recorded speed, ``r`` at r times it; 0 means no pacing (as fast as
    the consumer allows). A rate change re-anchors at the current position, so the
    schedule never jumps.
    """

    def __init__(self, rate: float, clock: Callable[[], float] = time.monotonic):
        self._clock = clock
        self._rate = float(rate)
        self._anchor: tuple[float, float] | None = None   # (wall, play)
        self._last_play = 0.0

    @property
    def rate(self) -> float:
        """Current rate."""
        return self._rate

    def set_rate(self, rate: float) -> None:
        """Change the rate from the current position on."""
        if self._anchor is not None:
            self._anchor = (self._clock(), self._last_play)
        self._rate = float(rate)

    def delay_s(self, play_time_s: float) -> float:
        """Seconds to wait before the item at ``play_time_s`` is due (0 if due or unpaced)."""
        self._last_play = play_time_s
        if self._rate <= 0.0:
            self._anchor = None
            return 0.0
        now = self._clock()
        if self._anchor is None:
            self._anchor = (now, play_time_s)
        wall, play = self._anchor
        return max(0.0, wall + (play_time_s - play) / self._rate - now)


@dataclass
class _Consumer:
    taken: dict[str, int] = field(default_factory=dict)   # encoder -> end index taken
    last_report: float = 0.0


class ConsumerWindow:
    """Bounds how far the replay runs ahead of consumers that report what they have taken.

    DDS acknowledges a message when it reaches the subscriber's history, not when the
    subscriber has taken it, so acknowledgements cannot stop a slow subscriber's keep-last
    history from overflowing. A consumer that reports its progress (the end pulse index it
    has taken, per encoder) closes that gap: the replay publishes a batch only while every
    reporting consumer has at most ``window`` published batches of that encoder not yet
    taken. ``window`` must stay below the subscribers' history depth (>= 50 by contract)
    and above the consumers' reporting interval.

    Consumers are known by name. ``expected`` is how many there are (the publishers of the
    feedback topic); one that has not reported yet counts as having taken nothing. A consumer
    silent for ``timeout_s`` while it holds the replay back is dropped (it went away).
    """

    def __init__(self, window: int, timeout_s: float = 5.0,
                 clock: Callable[[], float] = time.monotonic):
        if window < 1:
            raise ValueError(f'window {window} must be >= 1')
        self.window = int(window)
        self.timeout_s = float(timeout_s)
        self._clock = clock
        self.consumers: dict[str, _Consumer] = {}
        self.expected = 0
        self._published: dict[str, deque[int]] = {}   # encoder -> end indices in flight
        self.dropped: list[str] = []

    def report(self, name: str, taken: dict[str, int]) -> None:
        """A consumer says it has taken every pulse below ``taken[encoder]``."""
        c = self.consumers.setdefault(name, _Consumer())
        for eid, end in taken.items():
            c.taken[eid] = max(int(end), c.taken.get(eid, -1))
        c.last_report = self._clock()

    def published(self, encoder_id: str, end_index: int) -> None:
        """Note a batch published (its end pulse index)."""
        self._published.setdefault(encoder_id, deque()).append(int(end_index))

    def in_flight(self, encoder_id: str) -> int:
        """Published batches of an encoder the slowest consumer has not taken."""
        q = self._published.get(encoder_id)
        if not q:
            return 0
        silent = self.expected > len(self.consumers)
        slowest = min((c.taken.get(encoder_id, -1) for c in self.consumers.values()),
                      default=-1)
        if silent:
            slowest = -1
        while q and q[0] <= slowest:
            q.popleft()
        return len(q)

    def may_publish(self, encoder_id: str) -> bool:
        """True if one more batch of ``encoder_id`` keeps every consumer within the window."""
        if not self.expected and not self.consumers:
            return True
        return self.in_flight(encoder_id) < self.window

    def forget_silent(self) -> int:
        """Stop waiting for announced consumers that never reported; returns how many."""
        n = max(0, self.expected - len(self.consumers))
        self.expected = len(self.consumers)
        return n

    def drop_stale(self) -> list[str]:
        """Forget consumers silent for ``timeout_s``; returns their names."""
        now = self._clock()
        gone = [n for n, c in self.consumers.items() if now - c.last_report > self.timeout_s]
        for n in gone:
            del self.consumers[n]
        self.dropped += gone
        if gone:
            self.expected = min(self.expected, len(self.consumers))
        return gone

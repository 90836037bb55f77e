"""The replay over a recording: offsets, seamless loops, pacing and flow control (ROS-free).

:func:`playback` yields what to publish; :class:`Player` decides when each item goes out
(pacing at ``rate`` by :class:`Pacer`, the consumer window of :class:`ConsumerWindow`, the
acknowledgement window) and hands it to a publish callback. The ``replay`` node supplies
the callbacks (publisher, graph queries, logger) and runs the player in a thread.

Offsets select batches by rig stamp (see :meth:`sources.Recording.batches`). Batches are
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
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
import math
import threading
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

    def __init__(self, rate: float, clock: Callable[[], float] = time.monotonic) -> None:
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
                 clock: Callable[[], float] = time.monotonic) -> None:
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


ACK_SLICE_S = 0.5
"""Longest single wait for acknowledgements; the stop request is checked between [s]."""
ACK_WARN_S = 5.0
"""Acknowledgements missing this long are logged once (playback keeps holding) [s]."""
FINAL_ACK_TIMEOUT_S = 30.0
"""How long the end of playback waits for the last acknowledgements [s]."""
PACE_SLICE_S = 0.1
"""Longest single wait for an item's due time (a rate change is seen within it) [s]."""
CONSUMER_POLL_S = 0.05
"""Longest single wait for consumer progress (a report wakes the wait at once) [s]."""
READY_POLL_S = 0.02
"""Period of the subscriber check before the first item [s]."""
READY_LOG_S = 5.0
"""Period of the "waiting for subscribers" log line [s]."""


@dataclass
class PlayerStats:
    """What a :class:`Player` has published so far.

    Attributes:
        published: Encoder -> batches published.
        pulses: Intervals published over all encoders.
        play_time_s: Rig time played: end of the latest published batch on the playback's
            time base [s].
        started_at: Clock reading when playback began, after the subscriber wait [s]; NaN
            before.
    """

    published: dict[str, int]
    pulses: int = 0
    play_time_s: float = 0.0
    started_at: float = math.nan

    @property
    def batches(self) -> int:
        """Batches published over all encoders."""
        return sum(self.published.values())


class Player:
    """Decides what to publish next and when (ROS-free; the ``replay`` node's policy).

    For each :class:`PlayItem` of a playback, in order, :meth:`run`

    1. waits (before the first item only) until ``ready()`` reports nothing missing
       (e.g. every topic has its subscribers);
    2. waits until the item is due: ``play_time_s / rate`` after the first item at
       ``rate`` > 0 (:class:`Pacer`; a rate change applies at once), at once at rate 0;
    3. waits while one more batch of that encoder would put a reporting consumer more than
       ``consumer_window`` batches behind (:class:`ConsumerWindow`; ``consumers()`` is how
       many consumers are announced). A consumer silent for ``consumer_timeout_s`` while it
       holds playback is dropped, and announced consumers that never reported are no
       longer waited for, with a warning;
    4. publishes it (``publish(item)``) and, every ``max_outstanding`` items of an encoder,
       waits until ``acked(encoder_id, timeout_s)`` says every subscriber acknowledged
       them (so a keep-last writer never overwrites an undelivered message);

    and at the end waits up to :data:`FINAL_ACK_TIMEOUT_S` for the last acknowledgements.
    Every wait ends promptly on :meth:`stop`. Consumer reports (:meth:`report`), rate
    changes (:meth:`set_rate`) and :meth:`stop` may come from other threads.

    Args:
        topics: Encoder id -> the name its messages go out on (for log lines); the encoders
            the playback may hold.
        publish: Sends one item; called without the player's lock held.
        rate: Initial playback rate (1 = recorded speed, 0 = unpaced).
        consumer_window: Batches per encoder a reporting consumer may lag behind.
        consumer_timeout_s: Silence after which a consumer holding playback is dropped [s].
        consumers: Number of consumers announced (the publishers of the feedback topic).
        acked: ``acked(encoder_id, timeout_s)``: block up to ``timeout_s`` until every
            subscriber of the encoder's topic has acknowledged everything published; True
            if so. None: no acknowledgement window.
        max_outstanding: Unacknowledged items per encoder before waiting for ``acked``.
        ready: What is still missing before the first item, ``''`` when nothing.
        log: ``log(level, text)`` with level ``info`` or ``warning``.
        on_progress: Called with the item just published every ``progress_period_s``.
        progress_period_s: Seconds between ``on_progress`` calls.
        clock: Monotonic clock [s].
        sleep: ``sleep(timeout_s)``, called with the player's lock held: wait up to that
            long. Default: wait on the player's condition, which :meth:`report`,
            :meth:`set_rate` and :meth:`stop` notify. A fake for tests may call
            :meth:`report` or :meth:`stop` (the lock is re-entrant).
    """

    def __init__(self, topics: Mapping[str, str], publish: Callable[[PlayItem], None], *,
                 rate: float = 1.0, consumer_window: int = 40, consumer_timeout_s: float = 5.0,
                 consumers: Callable[[], int] = lambda: 0,
                 acked: Callable[[str, float], bool] | None = None, max_outstanding: int = 25,
                 ready: Callable[[], str] = lambda: '',
                 log: Callable[[str, str], None] = lambda level, text: None,
                 on_progress: Callable[[PlayItem], None] | None = None,
                 progress_period_s: float = 2.0, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], object] | None = None) -> None:
        if max_outstanding < 1:
            raise ValueError(f'max_outstanding {max_outstanding} must be >= 1')
        self.topics = dict(topics)
        self._publish = publish
        self._cond = threading.Condition(threading.RLock())
        self._clock = clock
        self._sleep = sleep or self._cond.wait
        self.pacer = Pacer(rate, clock)
        self.flow = ConsumerWindow(consumer_window, consumer_timeout_s, clock)
        self._consumers = consumers
        self._ignored_silent = 0
        self._acked = acked
        self.max_outstanding = int(max_outstanding)
        self._ready = ready
        self._log = log
        self._on_progress = on_progress
        self.progress_period_s = float(progress_period_s)
        self._stopped = False
        self.started = False
        self.stats = PlayerStats(published=dict.fromkeys(self.topics, 0))

    # ------------------------------------------------------------------ other threads
    def report(self, name: str, taken: Mapping[str, int]) -> None:
        """A consumer has taken every pulse below ``taken[encoder_id]`` (wakes a wait)."""
        with self._cond:
            self.flow.report(name, dict(taken))
            self._cond.notify_all()

    def set_rate(self, rate: float) -> None:
        """Change the rate from the current position on (wakes a wait)."""
        with self._cond:
            self.pacer.set_rate(rate)
            self._cond.notify_all()

    def stop(self) -> None:
        """Ask :meth:`run` to end: it returns without publishing anything more."""
        with self._cond:
            self._stopped = True
            self._cond.notify_all()

    @property
    def stopped(self) -> bool:
        """True once :meth:`stop` was called."""
        return self._stopped

    def elapsed_s(self) -> float:
        """Clock time since playback began (NaN before) [s]."""
        return self._clock() - self.stats.started_at

    # ------------------------------------------------------------------ playing
    def run(self, items: Iterable[PlayItem]) -> bool:
        """Publish ``items`` (class docstring); True at their end, False if stopped."""
        if not self._await_ready():
            return False
        self.stats.started_at = last_log = self._clock()
        outstanding = dict.fromkeys(self.topics, 0)
        stats = self.stats
        for item in items:
            eid = item.encoder_id
            if not (self._await_due(item.play_time_s) and self._await_consumers(eid)):
                break
            self._publish(item)
            with self._cond:
                self.flow.published(eid, item.batch.end_pulse_index)
            outstanding[eid] += 1
            stats.published[eid] += 1
            stats.pulses += len(item.batch.intervals)
            stats.play_time_s = item.play_time_s + float(item.batch.intervals.sum())
            if self._acked is not None and outstanding[eid] >= self.max_outstanding:
                if not self._await_acked(eid):
                    break
                outstanding[eid] = 0
            now = self._clock()
            if self._on_progress is not None and now - last_log >= self.progress_period_s:
                last_log = now
                self._on_progress(item)
        if self._stopped:
            return False
        for eid, n in outstanding.items():
            if n and self._acked is not None \
                    and not self._await_acked(eid, FINAL_ACK_TIMEOUT_S):
                self._log('warning', f'{self.topics[eid]}: last messages not acknowledged '
                                     f'within {FINAL_ACK_TIMEOUT_S:.0f} s')
        return True

    def _await_ready(self) -> bool:
        """Wait until ``ready()`` reports nothing missing; False if stopped."""
        last_log = -math.inf
        with self._cond:
            while not self._stopped:
                missing = self._ready()
                if not missing:
                    self.started = True
                    return True
                if self._clock() - last_log > READY_LOG_S:
                    last_log = self._clock()
                    self._log('info', f'waiting for {missing}')
                self._sleep(READY_POLL_S)
        return False

    def _await_due(self, play_time_s: float) -> bool:
        """Wait until the item at ``play_time_s`` is due at the current rate; False if stopped."""
        with self._cond:
            delay = self.pacer.delay_s(play_time_s)
            while delay > 0 and not self._stopped:
                self._sleep(min(delay, PACE_SLICE_S))
                delay = self.pacer.delay_s(play_time_s)
            return not self._stopped

    def _await_consumers(self, encoder_id: str) -> bool:
        """Wait while publishing would overrun a reporting consumer; False if stopped."""
        flow = self.flow
        with self._cond:
            t0 = self._clock()
            while not self._stopped:
                flow.expected = max(0, self._consumers() - self._ignored_silent)
                if flow.may_publish(encoder_id):
                    return True
                self._sleep(CONSUMER_POLL_S)
                if self._clock() - t0 > flow.timeout_s:
                    gone = flow.drop_stale()
                    silent = flow.forget_silent()
                    self._ignored_silent += silent
                    self._log('warning',
                              f'consumers holding playback for {flow.timeout_s:g} s without a '
                              f'report: dropped {", ".join(gone) or "none"}'
                              + (f', {silent} that never reported' if silent else '')
                              + '; continuing')
                    t0 = self._clock()
        return False

    def _await_acked(self, encoder_id: str, timeout_s: float = math.inf) -> bool:
        """Wait for every acknowledgement of an encoder's topic; False if stopped or late."""
        t0 = self._clock()
        warned = False
        while not self._stopped:
            if self._acked(encoder_id, ACK_SLICE_S):
                return True
            waited = self._clock() - t0
            if waited >= timeout_s:
                return False
            if waited > ACK_WARN_S and not warned:
                warned = True
                self._log('warning',
                          f'{self.topics[encoder_id]}: subscribers have not acknowledged for '
                          f'{waited:.0f} s; holding playback (nothing is dropped)')
        return False

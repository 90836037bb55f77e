"""When the live monitor diagnoses and publishes, and what it does with an internal error.

ROS-free policy of the ``monitor`` node (times are passed in, so tests drive it with a fake
clock): :class:`UpdatePolicy` (rate limit, heartbeat, stale timeout, per-encoder silence)
answers with a :class:`TimerAction`; :class:`ErrorBoundary` turns an exception at the node's
update boundary into a one-line FAULT, logged once per reason. The diagnosis itself is
:mod:`gear_te_monitor.pipeline`'s.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from gear_te_monitor.pipeline import Analysis, MonitorPipeline

HEARTBEAT_S = 1.0
"""The diagnosis is published at least this often [s], whatever the input does."""
MISMATCH_REPORT_S = 0.2
"""With a lines-per-revolution mismatch no revolution completes; the FAULT is re-reported
after each batch once this long has passed since the last publication [s]."""

ERROR_REASON_CHARS = 200
"""An internal error's reason is cut to this many characters (one readable line)."""


def internal_error_reason(exc: BaseException) -> str:
    """One readable line naming an exception: "ValueError: <first line of its text>"."""
    text = str(exc).strip().splitlines()
    line = f'{type(exc).__name__}: {text[0]}' if text else type(exc).__name__
    return line if len(line) <= ERROR_REASON_CHARS else line[:ERROR_REASON_CHARS - 3] + '...'


@dataclass
class ErrorBoundary:
    """What the node does with an exception at its update boundary (ROS-free).

    The node catches any exception of its timer / update path and hands it to
    :meth:`failed`, which gives the FAULT diagnosis to publish and whether to log it: once
    per distinct reason, so a pipeline failing on every tick logs one line, not 20 a
    second. :meth:`succeeded` after an update that worked arms the log again.

    Attributes:
        errors: Exceptions caught so far.
        reason: The reason of the current run of failures ('' when the last update worked).
    """

    errors: int = 0
    reason: str = ''

    def failed(self, exc: BaseException, pipeline: MonitorPipeline,
               stamp_s: float = 0.0) -> tuple[Analysis, bool]:
        """The FAULT diagnosis for ``exc`` and True when its reason is new (log it)."""
        reason, new = self.record(exc)
        return pipeline.fault_analysis(reason, stamp_s, prefix='internal error'), new

    def record(self, exc: BaseException) -> tuple[str, bool]:
        """Count ``exc``: its one-line reason and True when that is new (log it)."""
        reason = internal_error_reason(exc)
        new = reason != self.reason
        self.errors += 1
        self.reason = reason
        return reason, new

    def succeeded(self) -> None:
        """An update worked: the next failure is logged again."""
        self.reason = ''


@dataclass(frozen=True)
class TimerAction:
    """What the monitor does on a timer tick (:meth:`UpdatePolicy.on_timer`).

    Attributes:
        kind: ``idle``: nothing; ``update``: diagnose and publish
            (:meth:`MonitorPipeline.evaluate`); ``stale``: republish the last diagnosis with
            level STALE and ``message``; ``fault``: publish a FAULT diagnosis with
            ``message`` as its reason (one encoder silent while the other runs).
        message: Why the input is stale or broken (``stale`` and ``fault`` only).
    """

    kind: Literal['idle', 'update', 'stale', 'fault'] = 'idle'
    message: str = ''


@dataclass
class UpdatePolicy:
    """When the live monitor diagnoses and publishes; ROS-free, clock given by the caller.

    All times are monotonic seconds passed in as ``now``, so a test drives the policy with a
    fake clock. The caller reports what happened (:meth:`data_received`, :meth:`updated`,
    :meth:`published`) and asks what to do (:meth:`update_after_batch`, :meth:`on_timer`).

    * Rate limit: at most ``max_update_hz`` diagnoses a second (a replay faster than real
      time would otherwise ask for one per revolution); 0 = no limit. Revolutions held back
      are diagnosed on a later timer tick.
    * Stale: encoders silent for more than ``stale_timeout_s`` (or no data yet) -> the last
      diagnosis is republished with level STALE every :data:`HEARTBEAT_S`.
    * Heartbeat: data flowing but no update due (e.g. every revolution dropped) -> a fresh
      diagnosis every :data:`HEARTBEAT_S`, so input faults are reported at >= 1 Hz.
    * One encoder silent: each encoder has its own silence timer (:meth:`silent_encoder`);
      one silent for more than ``stale_timeout_s`` while the other runs -> a FAULT
      "gear encoder silent" (or "pinion ...") at once and then every :data:`HEARTBEAT_S`,
      never the last diagnosis (no revolution completes, so that one is old). Both
      silent is STALE as above.

    Attributes:
        max_update_hz: Most diagnoses a second [Hz]; <= 0 = no limit.
        stale_timeout_s: Silence after which the input is stale [s].
        last_data_s: When the last encoder message arrived (None: none yet).
        encoder_data_s: When the last message of each encoder arrived (absent: none yet;
            an encoder never heard of counts as silent since the first message of any).
        first_data_s: When the first encoder message arrived (None: none yet).
        encoders: The encoders whose silence is watched.
        last_update_s: When the last diagnosis started.
        last_published_s: When a diagnosis was last published.
    """

    max_update_hz: float = 20.0
    stale_timeout_s: float = 1.0
    last_data_s: float | None = None
    last_update_s: float = -math.inf
    last_published_s: float = -math.inf
    encoder_data_s: dict = field(default_factory=dict)
    first_data_s: float | None = None
    encoders: tuple = ('pinion', 'gear')
    encoder_rig_end_s: dict = field(default_factory=dict)
    _fault_reported: str = field(default='', init=False, repr=False)

    # -- what happened --------------------------------------------------------------------

    def data_received(self, now: float, encoder: str | None = None) -> None:
        """An encoder message arrived at ``now`` (usable or not).

        ``encoder`` names the encoder it came from (its own silence timer); None counts it
        for the input as a whole only (e.g. a message whose id contradicts its topic).
        """
        self.last_data_s = now
        if self.first_data_s is None:
            self.first_data_s = now
        if encoder is not None:
            self.encoder_data_s[encoder] = now

    def rig_time(self, encoder: str, end_s: float) -> None:
        """``encoder``'s data now reach rig time ``end_s`` [s] (its last edge so far).

        Lets :meth:`silent_encoder` tell a silent encoder from one whose data are merely
        processed later: a node working through a backlog handles one topic's last
        batches after the other's, so their arrival times part although the rig times
        do not. A rig time that goes back by more than ``stale_timeout_s`` is a new time
        base: the other encoders' rig times are forgotten until they report again.
        """
        if not math.isfinite(end_s):
            return
        prev = self.encoder_rig_end_s.get(encoder)
        if prev is not None and end_s < prev - self.stale_timeout_s:
            self.encoder_rig_end_s.clear()  # a new time base (a source restarted): the
        self.encoder_rig_end_s[encoder] = end_s  # other's end is unknown until it reports

    def updated(self, now: float) -> None:
        """A diagnosis started at ``now`` (counts against the rate limit)."""
        self.last_update_s = now

    def published(self, now: float) -> None:
        """A diagnosis (fresh or republished) went out at ``now``."""
        self.last_published_s = now

    # -- what to do ----------------------------------------------------------------------

    def rate_allows(self, now: float) -> bool:
        """True when a diagnosis at ``now`` keeps within ``max_update_hz``."""
        hz = self.max_update_hz
        return hz <= 0 or now - self.last_update_s >= 1.0 / hz

    def silent_s(self, now: float) -> float:
        """Seconds since the last encoder message (inf before any)."""
        return now - self.last_data_s if self.last_data_s is not None else math.inf

    def encoder_silent_s(self, now: float, encoder: str) -> float:
        """Seconds since ``encoder``'s last message.

        An encoder never heard of counts from the first message of any; inf before any.
        """
        last = self.encoder_data_s.get(encoder, self.first_data_s)
        return now - last if last is not None else math.inf

    def silent_encoder(self, now: float) -> str:
        """The FAULT reason when one encoder is silent while another runs, else ''.

        "gear encoder silent: no data for 1.2 s" when the gear encoder sent nothing for
        more than ``stale_timeout_s`` and the pinion encoder did within it (both silent:
        '' here, STALE in :meth:`on_timer`).
        """
        if self.silent_s(now) > self.stale_timeout_s:
            return ''
        silent = [(e, self.encoder_silent_s(now, e)) for e in self.encoders]
        quiet = [(e, s) for e, s in silent if s > self.stale_timeout_s]
        if not quiet or len(quiet) == len(silent):
            return ''
        quiet = [(e, s) for e, s in quiet if self._rig_lead_s(e) > self.stale_timeout_s]
        if not quiet:  # the others' data reach no further in rig time: a backlog, not silence
            return ''
        return '; '.join(f'{e} encoder silent: no data for {s:.1f} s' for e, s in quiet)

    def _rig_lead_s(self, encoder: str) -> float:
        """How far the other encoders' data reach beyond ``encoder``'s in rig time [s].

        inf when a rig time is unknown (the arrival times alone decide).
        """
        ends = self.encoder_rig_end_s
        others = [ends.get(e) for e in self.encoders if e != encoder]
        if encoder not in ends or not others or None in others:
            return math.inf
        return max(others) - ends[encoder]

    def update_after_batch(self, now: float, revolutions: int, update_due: bool,
                           lines_mismatch: bool) -> bool:
        """Whether to diagnose right after a batch was fed.

        Args:
            now: Monotonic time [s].
            revolutions: Revolutions the batch completed.
            update_due: :attr:`MonitorPipeline.update_due`.
            lines_mismatch: The input reports other lines per revolution than the rig.

        Returns:
            True for a due update within the rate limit; also True when the batch completed
            nothing because of a lines mismatch and nothing was published for
            :data:`MISMATCH_REPORT_S` (no revolution can complete: say why now).
        """
        if revolutions and update_due and self.rate_allows(now):
            return True
        return bool(not revolutions and lines_mismatch
                    and now - self.last_published_s > MISMATCH_REPORT_S)

    def on_timer(self, now: float, update_due: bool) -> TimerAction:
        """What to do on a timer tick at ``now``.

        Args:
            now: Monotonic time [s].
            update_due: :attr:`MonitorPipeline.update_due`.

        Returns:
            ``fault`` when one encoder is silent while the other runs
            (:meth:`silent_encoder`), at once when that starts and then once per
            :data:`HEARTBEAT_S`; else ``update`` for revolutions held back by the rate
            limit; else, when the encoders are silent beyond ``stale_timeout_s``, ``stale``
            once per :data:`HEARTBEAT_S` (message "no encoder data yet" / "no encoder data
            for X.X s"); else ``update`` once per :data:`HEARTBEAT_S`; else ``idle``.
        """
        heartbeat = now - self.last_published_s >= HEARTBEAT_S
        one_silent = self.silent_encoder(now)
        newly = bool(one_silent) and not self._fault_reported
        self._fault_reported = one_silent
        if one_silent:
            return TimerAction('fault', one_silent) if heartbeat or newly else TimerAction()
        if update_due and self.rate_allows(now):
            return TimerAction('update')
        silent = self.silent_s(now)
        if silent > self.stale_timeout_s:
            if not heartbeat:
                return TimerAction()
            what = ('no encoder data yet' if self.last_data_s is None
                    else f'no encoder data for {silent:.1f} s')
            return TimerAction('stale', what)
        return TimerAction('update') if heartbeat else TimerAction()

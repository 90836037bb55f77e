"""What the dashboard shows for one rig, built from the monitor's messages (ROS-free).

A :class:`RigView` is fed plain values decoded from the messages of one monitored rig (one
namespace): the ``CrackEstimate`` of ``gear/crack``, the statuses of ``gear/diagnosis``
and ``/diagnostics`` (parsed by :func:`gear_msgs_py.diagnosis.parse_status`), the TSA and
the moving average of ``gear/tsa`` and ``gear/moving_average`` (mm/s over pinion angle in
degrees, as published), and the link statuses of the encoder bridge. :meth:`RigView.snapshot`
gives the page a frozen copy. :class:`Rigs` holds every rig found, keyed by namespace, behind
one lock, with a version number that changes on every update so a page redraws only what
changed. Time is passed in (seconds of a monotonic clock), so the tests drive it.

The banner is the monitor's state (COLLECTING / HEALTHY / CRACK / FAULT) or STALE: when the
monitor itself reports STALE (its encoders are silent, /gear/diagnosis level STALE) or when
the monitor has said nothing for ``stale_after_s`` (it stopped, or the network did).
"""
from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
import math
import threading
from typing import Any

import numpy as np

from gear_msgs_py.diagnosis import ERROR, OK, STALE, STATE_LEVEL, WARN, summary_line
from gear_msgs_py.estimate import COLLECTING, CRACK, FAULT, HEALTHY, CrackEstimate

BANNERS = {COLLECTING: 'COLLECTING', HEALTHY: 'HEALTHY', CRACK: 'CRACK', FAULT: 'FAULT'}
"""Banner text per ``CrackEstimate.state``; ``STALE`` is the fifth banner."""
STALE_BANNER = 'STALE'
TREND_POINTS = 3600
"""Depth trend length: one point per update, an hour at 1 update/s."""
LINK_KEYS = ('pulse_loss_fraction', 'lost_pulses', 'bad_messages', 'bad_intervals',
             'source_restarts', 'speed_ratio')
"""The monitor's counters the encoder-link panel shows (gear_te_monitor.pipeline.counters)."""


@dataclass(frozen=True)
class Signal:
    """A signal over pinion angle as published (``gear_msgs/AngleSignal``).

    Attributes:
        angles_deg: Sample angles [deg].
        values: Values [``unit``].
        unit: Unit of the values (mm/s for the TSA and the moving average).
        revolutions: Revolutions averaged into it.
    """

    angles_deg: np.ndarray
    values: np.ndarray
    unit: str = 'mm/s'
    revolutions: int = 0


@dataclass(frozen=True)
class Link:
    """One encoder-link status (``gear_encoder_bridge: <node>`` on ``/diagnostics``)."""

    name: str
    level: int
    message: str


@dataclass(frozen=True)
class Snapshot:
    """A frozen copy of one rig's view, what the page draws.

    Attributes:
        namespace: The rig's namespace (``/`` for the root).
        gearbox: Gearbox name from the status name.
        banner: COLLECTING, HEALTHY, CRACK, FAULT or STALE.
        reason: The one-line reason under the banner (the monitor's message, or why STALE).
        level: diagnostic level of the banner (OK, WARN, ERROR, STALE).
        estimate: The latest estimate (None before the first).
        values: The latest KeyValues of ``gear/diagnosis`` (numbers).
        trend: (N, 4) array of [time_s, depth, depth_low, depth_high] per update (NaN where
            there is none), time in seconds of the dashboard's monotonic clock; the last
            :data:`TREND_POINTS` updates.
        trend_total: Updates ever added to the trend (a page streams only the new ones).
        tsa: The latest TSA, or None.
        moving_average: The latest moving average, or None.
        links: Encoder-link statuses of the rig's bridges, by name.
        age_s: Seconds since the monitor's last message (inf before the first).
        version: The rig's update counter.
    """

    namespace: str
    gearbox: str
    banner: str
    reason: str
    level: int
    estimate: CrackEstimate | None
    values: Mapping[str, float]
    trend: np.ndarray
    trend_total: int
    tsa: Signal | None
    moving_average: Signal | None
    links: Mapping[str, Link]
    age_s: float
    version: int

    @property
    def marked_teeth(self) -> tuple[int, int]:
        """(cracked tooth, runner-up tooth), 1-based, 0 when none (CRACK only)."""
        est = self.estimate
        if est is None or est.state != CRACK or self.banner == STALE_BANNER:
            return 0, 0
        return int(est.tooth_id), int(est.runner_up_tooth)

    def link_text(self) -> str:
        """The encoder-link health in one line: bridge statuses, else the monitor's counters."""
        if self.links:
            return '; '.join(f'{k}: {v.message}' for k, v in sorted(self.links.items()))
        v = self.values
        if not v:
            return 'no report yet'
        loss = v.get('pulse_loss_fraction', math.nan)
        parts = [f'pulse loss {100 * loss:.3f} %' if math.isfinite(loss) else 'pulse loss n/a',
                 f'lost pulses {int(v.get("lost_pulses", 0))}',
                 f'bad messages {int(v.get("bad_messages", 0))}']
        if int(v.get('source_restarts', 0)):
            parts.append(f'source restarts {int(v["source_restarts"])}')
        return ', '.join(parts)


@dataclass
class RigView:
    """The live view of one rig (one namespace), fed from its messages.

    Args:
        namespace: The rig's namespace.
        stale_after_s: Silence of the monitor after which the banner is STALE [s].
    """

    namespace: str
    stale_after_s: float = 3.0
    gearbox: str = ''
    estimate: CrackEstimate | None = None
    level: int = OK
    message: str = 'waiting for the monitor'
    values: dict = field(default_factory=dict)
    tsa: Signal | None = None
    moving_average: Signal | None = None
    links: dict = field(default_factory=dict)
    last_heard_s: float = -math.inf
    version: int = 0
    trend: deque = field(default_factory=lambda: deque(maxlen=TREND_POINTS))
    trend_total: int = 0

    def on_crack(self, est: CrackEstimate, now_s: float) -> None:
        """A ``gear/crack`` estimate: the banner follows its state, the trend gets a point."""
        self.estimate = est
        self.level = STATE_LEVEL[est.state]
        self.message = summary_line(est)
        self.trend.append((now_s, est.depth_ratio, est.depth_low, est.depth_high))
        self.trend_total += 1
        self._heard(now_s)

    def on_status(self, status: Mapping[str, Any], now_s: float) -> None:
        """A parsed monitor status (``gear/diagnosis`` or ``/diagnostics``).

        Its level and message replace the banner's (STALE included); its KeyValues update
        the numbers. A status carries the estimate's fields too, so the banner's state
        follows it when no ``gear/crack`` came (``/diagnostics`` alone).
        """
        self.gearbox = status.get('gearbox', self.gearbox)
        self.level = int(status['level'])
        self.message = str(status['message'])
        values = dict(status.get('values', {}))
        self.values.update(values)
        state = values.get('state')
        if isinstance(state, int) and state in BANNERS:
            if self.estimate is None or self.estimate.state != state:
                known = {k: v for k, v in values.items() if k in CrackEstimate.__dataclass_fields__}
                self.estimate = CrackEstimate(**known)
        self._heard(now_s)

    def on_signal(self, name: str, signal: Signal, now_s: float) -> None:
        """A ``gear/tsa`` (``name`` 'tsa') or ``gear/moving_average`` signal.

        A TSA without values (the te_tsa's COLLECTING or FAULT update) keeps the last one
        drawn, as before the TSA carried its state.
        """
        if name == 'tsa':
            if signal.values.size:  # empty: a COLLECTING / FAULT update, no TSA to draw
                self.tsa = signal
        elif name == 'moving_average':
            self.moving_average = signal
        else:
            raise ValueError(f'signal {name!r}: expected tsa or moving_average')
        self._heard(now_s)

    def on_link(self, link: Link) -> None:
        """An encoder-link status of a bridge in this rig's namespace."""
        self.links[link.name] = link
        self.version += 1

    def _heard(self, now_s: float) -> None:
        self.last_heard_s = now_s
        self.version += 1

    def banner(self, now_s: float) -> tuple[str, str, int]:
        """(banner, reason, level) at ``now_s``."""
        silent = now_s - self.last_heard_s
        if silent > self.stale_after_s:
            if math.isinf(silent):
                return STALE_BANNER, self.message, STALE
            return (STALE_BANNER, f'no message from the monitor for {silent:.1f} s '
                    f'(last: {self.message})', STALE)
        if self.level == STALE:
            return STALE_BANNER, self.message, STALE
        state = self.estimate.state if self.estimate is not None else COLLECTING
        level = self.level if self.level in (OK, WARN, ERROR) else STATE_LEVEL[state]
        return BANNERS[state], self.message, level

    def snapshot(self, now_s: float) -> Snapshot:
        """A frozen copy for the page."""
        banner, reason, level = self.banner(now_s)
        trend = np.array(self.trend, dtype=np.float64).reshape(-1, 4)
        est = replace(self.estimate) if self.estimate is not None else None
        return Snapshot(self.namespace, self.gearbox, banner, reason, level, est,
                        dict(self.values), trend, self.trend_total, self.tsa, self.moving_average,
                        dict(self.links), now_s - self.last_heard_s, self.version)


class Rigs:
    """Every rig the dashboard found, by namespace, thread-safe (ROS thread writes, pages read).

    Args:
        stale_after_s: Passed to each :class:`RigView`.
    """

    def __init__(self, stale_after_s: float = 3.0) -> None:
        self.stale_after_s = stale_after_s
        self._lock = threading.Lock()
        self._rigs: dict[str, RigView] = {}
        self.version = 0

    def rig(self, namespace: str) -> RigView:
        """The view of ``namespace``, created on first use (call with the lock held)."""
        view = self._rigs.get(namespace)
        if view is None:
            view = self._rigs[namespace] = RigView(namespace, self.stale_after_s)
        return view

    def update(self, namespace: str, method: str, *args: Any) -> None:
        """Call ``RigView.<method>(*args)`` on the rig of ``namespace`` under the lock."""
        with self._lock:
            getattr(self.rig(namespace), method)(*args)
            self.version += 1

    def namespaces(self) -> list[str]:
        """The namespaces found so far, sorted."""
        with self._lock:
            return sorted(self._rigs)

    def snapshots(self, now_s: float) -> list[Snapshot]:
        """A snapshot of every rig, sorted by namespace (the page's columns, left to right)."""
        with self._lock:
            return [self._rigs[ns].snapshot(now_s) for ns in sorted(self._rigs)]


def link_from_status(status: Mapping[str, Any]) -> Link:
    """A bridge's parsed ``/diagnostics`` status as a :class:`Link`."""
    return Link(status['gearbox'], int(status['level']), str(status['message']))

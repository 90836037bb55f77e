"""When a crack started: the persistence rule over a timeline (model.md 7.1).

One diagnosis can be a false alarm (the localiser's threshold is crossed by noise about once
in a few hundred healthy windows) and a crack near the detection limit comes and goes from
window to window. The onset is therefore confirmed by persistence: **k of n consecutive
diagnoses** (default 3 of 4) say ``crack`` on the same tooth. The onset is the first of
those k crack diagnoses: its time, revolution, tooth and depth. With windows of 10
revolutions at 1000 rpm (0.6 s each) the rule adds no meaningful delay, and a single false
alarm (1 of 4) never confirms.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from gear_te_monitor.timeline import TimelineRow

DEFAULT_K = 3
DEFAULT_N = 4


@dataclass(frozen=True)
class Onset:
    """The confirmed start of a crack.

    Attributes:
        time_s: Rig time of the first confirming diagnosis [s].
        revolution: Its last averaged pinion revolution.
        tooth_id: The tooth the k diagnoses agree on.
        depth_ratio: Its depth (NaN below the curves' resolution).
        depth_low: Lower end of the 90 % interval.
        depth_high: Upper end (the resolution when below it).
        index: Row index of the first confirming diagnosis.
    """

    time_s: float
    revolution: int
    tooth_id: int
    depth_ratio: float
    depth_low: float
    depth_high: float
    index: int

    def to_json_dict(self) -> dict:
        """The contract's ``onset`` object (time_s, revolution, tooth_id, depth_ratio, ...)."""
        return {'time_s': self.time_s, 'revolution': self.revolution,
                'tooth_id': self.tooth_id, 'depth_ratio': self.depth_ratio,
                'depth_interval': [self.depth_low, self.depth_high]}


def find_onset(rows: Sequence[TimelineRow], k: int = DEFAULT_K,
               n: int = DEFAULT_N) -> Onset | None:
    """The first crack confirmed by k of n consecutive diagnoses on one tooth; None if none.

    Args:
        rows: Timeline rows, oldest first.
        k: Crack diagnoses on the same tooth needed (1 <= k <= n).
        n: Consecutive diagnoses they must fall in.
    """
    if not 1 <= k <= n:
        raise ValueError(f'persistence needs 1 <= k <= n, got k={k}, n={n}')
    for i, row in enumerate(rows):
        if row.state != 'crack':
            continue
        window = rows[i:i + n]
        same = [r for r in window if r.state == 'crack' and r.tooth_id == row.tooth_id]
        if len(same) >= k:
            return Onset(row.time_s, row.revolution, row.tooth_id, row.depth_ratio,
                         row.depth_low, row.depth_high, i)
    return None


class OnsetTracker:
    """:func:`find_onset` over a growing list of rows, checking only what each new row adds.

    Once confirmed the onset never changes (it is the first). Before that, a window that
    starts more than n rows before the newest row was already complete at the previous
    update and failed, so only the last n + 1 starts are checked.
    """

    def __init__(self, k: int = DEFAULT_K, n: int = DEFAULT_N) -> None:
        """Persistence k of n (as :func:`find_onset`)."""
        self.k, self.n = k, n
        self.onset: Onset | None = None

    def update(self, rows: Sequence[TimelineRow]) -> Onset | None:
        """The onset of ``rows`` (the same list, grown since the last call)."""
        if self.onset is None:
            start = max(len(rows) - self.n - 1, 0)
            found = find_onset(rows[start:], self.k, self.n)
            if found is not None:
                self.onset = Onset(found.time_s, found.revolution, found.tooth_id,
                                   found.depth_ratio, found.depth_low, found.depth_high,
                                   found.index + start)
        return self.onset


def onset_time(onset: Onset | None) -> float:
    """The onset time for CrackEstimate.onset_time [s]; NaN when there is none."""
    return math.nan if onset is None else onset.time_s

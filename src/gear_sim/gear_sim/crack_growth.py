"""A crack that grows over a recording: the depth schedule q(t) (model.md 5.1).

The growth law is linear in depth: healthy until the onset time T, then

    q(t) = q0 + (q1 - q0) (t - T) / D        for T <= t <= T + D,  q1 after it,

with t the model time since the first revolution [s] (the rig time when the speed is
constant; with a speed fluctuation, the time of the constant-speed steady state that is
replayed, :mod:`gear_sim.encoder`), q0, q1 crack depth ratios in [0, 1] and D the growth
duration [s]. ``make_bag --crack-growth Q0:Q1 --crack-onset-s T`` spreads the growth over
the rest of the recording; the ``sim`` node's ``crack_growth_per_hour`` gives the rate
(q1 - q0) / D [1/h] from its ``crack_depth`` up to 1.

The model steps the crack at pinion revolution boundaries (the stream solves one steady
state per depth): the depth of revolution r is q(t_r) at its start time t_r rounded to a
multiple of ``step`` (default 0.005, so the depth that is simulated is within 0.0025 of the
schedule and a 0 -> 0.9 growth needs 181 steady states, about 10 s). Depths below ``step``/2
round to 0, healthy.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from gear_sim.stiffness import CrackSpec

DEFAULT_STEP = 0.005
"""Depth quantum the model steps the crack by [depth ratio]."""


class GrowthError(ValueError):
    """A growth schedule that cannot be simulated (the message is one line)."""


@dataclass(frozen=True)
class CrackGrowth:
    """Linear crack growth on one pinion tooth (module docstring).

    Attributes:
        tooth: 1-based pinion tooth carrying the crack.
        q0: Depth ratio at the onset [-], in [0, 1].
        q1: Depth ratio at the end of the growth [-], in [q0, 1].
        onset_s: Healthy time before the onset, T [s] (>= 0).
        duration_s: Growth duration D [s] (> 0).
        step: Depth quantum of the simulated crack [-] (> 0).
    """

    tooth: int
    q0: float
    q1: float
    onset_s: float
    duration_s: float
    step: float = DEFAULT_STEP

    def __post_init__(self) -> None:
        """Refuse a schedule outside [0, 1], decreasing, or with a bad time (GrowthError)."""
        problem = growth_problem(self.q0, self.q1, self.onset_s, self.duration_s, self.step)
        if problem:
            raise GrowthError(problem)

    @property
    def rate_per_hour(self) -> float:
        """Growth rate (q1 - q0) / D [depth ratio per hour]."""
        return (self.q1 - self.q0) / self.duration_s * 3600.0

    def depth_at(self, t_s: float) -> float:
        """The scheduled depth q(t) [-] at model time ``t_s`` [s] (0 before the onset)."""
        if t_s < self.onset_s:
            return 0.0
        frac = min((t_s - self.onset_s) / self.duration_s, 1.0)
        return self.q0 + (self.q1 - self.q0) * frac

    def simulated_depth(self, t_s: float) -> float:
        """The depth the model simulates at ``t_s``: q(t) rounded to a multiple of ``step``."""
        q = self.depth_at(t_s)
        return min(round(q / self.step) * self.step, 1.0)

    def crack_at(self, t_s: float) -> CrackSpec | None:
        """The model's crack for a revolution starting at ``t_s`` [s]; None when healthy."""
        q = self.simulated_depth(t_s)
        return CrackSpec(int(self.tooth), float(q)) if q > 0.0 else None

    def first_time_at(self, depth: float) -> float:
        """The first time the schedule reaches ``depth`` [s] (inf if it never does)."""
        if depth <= 0.0:
            return 0.0
        if depth <= self.q0:
            return self.onset_s
        if depth > self.q1:
            return math.inf
        return self.onset_s + (depth - self.q0) / (self.q1 - self.q0) * self.duration_s \
            if self.q1 > self.q0 else self.onset_s


def growth_problem(q0: float, q1: float, onset_s: float, duration_s: float,
                   step: float = DEFAULT_STEP) -> str | None:
    """Why a schedule cannot be simulated, as one line naming the value; None if it can."""
    for name, q in (('start depth', q0), ('end depth', q1)):
        if not (math.isfinite(q) and 0.0 <= q <= 1.0):
            return f'crack growth {name} {q!r} must be a depth ratio in [0, 1]'
    if q1 < q0:
        return f'crack growth {q0:g}:{q1:g} decreases; a crack only grows (Q0 <= Q1)'
    if not (math.isfinite(onset_s) and onset_s >= 0.0):
        return f'crack onset {onset_s!r} s must be >= 0'
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        return (f'crack growth duration {duration_s!r} s must be > 0 (the onset must lie '
                'before the end of the recording)')
    if not (math.isfinite(step) and 0.0 < step <= 0.1):
        return f'crack growth step {step!r} must be in (0, 0.1]'
    return None


def parse_growth(text: str) -> tuple[float, float]:
    """``"Q0:Q1"`` -> (q0, q1), both checked to lie in [0, 1] with q0 <= q1 (GrowthError)."""
    parts = text.split(':')
    if len(parts) != 2:
        raise GrowthError(f'--crack-growth {text!r} must be Q0:Q1, e.g. 0:0.9')
    try:
        q0, q1 = float(parts[0]), float(parts[1])
    except ValueError:
        raise GrowthError(f'--crack-growth {text!r} must be two numbers Q0:Q1, '
                          'e.g. 0:0.9') from None
    problem = growth_problem(q0, q1, 0.0, 1.0)
    if problem:
        raise GrowthError(problem)
    return q0, q1


def growth_per_hour(tooth: int, q0: float, rate_per_hour: float, onset_s: float = 0.0,
                    step: float = DEFAULT_STEP) -> CrackGrowth | None:
    """Growth at ``rate_per_hour`` [1/h] from ``q0`` up to depth 1; None for rate 0."""
    if not (math.isfinite(rate_per_hour) and rate_per_hour >= 0.0):
        raise GrowthError(f'crack growth rate {rate_per_hour!r} per hour must be >= 0')
    if rate_per_hour == 0.0 or q0 >= 1.0:
        return None
    return CrackGrowth(tooth, q0, 1.0, onset_s, (1.0 - q0) / rate_per_hour * 3600.0, step)

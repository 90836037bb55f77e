"""The monitor's chain over a whole recording, a diagnosis every STEP (model.md 7.1).

``diagnose --timeline STEP`` feeds every batch through one
:class:`gear_te_monitor.pipeline.MonitorPipeline` (the live node's chain) and, every STEP,
records the diagnosis of the TSA over the last N revolutions as a :class:`TimelineRow`.
STEP is a number of pinion revolutions (``10``) or, with an ``s`` suffix, seconds of rig
time (``5s``, ``0.5s``); it may not be shorter than the N revolutions averaged, so
consecutive rows never share a revolution. The first row is due when the average is full.

The depth curves are those of the measured operating point (``curves_at``), fetched when it
first becomes known and again whenever the measured speed leaves the curves' bin.

Units: times in s of rig time (the recording's encoder time base), speeds in rpm (an edge),
depths as ratios.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
import math
import re
from typing import TYPE_CHECKING

from gear_msgs_py.estimate import INDICATOR_KEYS

if TYPE_CHECKING:
    from pathlib import Path

    from gear_msgs_py.batch import EncoderBatch
    from gear_rig.rig import Rig
    from gear_te_monitor.estimator import IndicatorCurves
    from gear_te_monitor.operating_point import OperatingPoint
    from gear_te_monitor.pipeline import Analysis, MonitorPipeline, MonitorSettings

CurvesAt = Callable[['OperatingPoint'], 'tuple[IndicatorCurves, Path | None]']

_STEP = re.compile(r'^\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*(s?)\s*$')


class StepError(ValueError):
    """A STEP that cannot be used (the message is one line)."""


@dataclass(frozen=True)
class TimelineStep:
    """How often the timeline diagnoses.

    Attributes:
        value: Revolutions (``unit == 'rev'``, an integer >= 1) or seconds (``'s'``, > 0).
        unit: ``'rev'`` or ``'s'``.
    """

    value: float
    unit: str

    def __str__(self) -> str:
        """``10`` or ``5s``, as given on the command line."""
        return f'{self.value:g}s' if self.unit == 's' else f'{int(self.value)}'

    def seconds(self, speed_rpm: float) -> float:
        """The step in seconds at a pinion speed of ``speed_rpm`` [s]."""
        return self.value if self.unit == 's' else self.value * 60.0 / speed_rpm

    def problem(self, revolutions: int, speed_rpm: float, record_s: float | None) -> str | None:
        """Why the step does not fit the average or the record; None when it does.

        Args:
            revolutions: Revolutions averaged per diagnosis (N).
            speed_rpm: Pinion speed [rpm] converting between revolutions and seconds.
            record_s: Length of the recording [s]; None when unknown.
        """
        rev_s = 60.0 / speed_rpm
        if self.seconds(speed_rpm) < revolutions * rev_s * (1.0 - 1e-9):
            return (f'--timeline {self}: the step is shorter than the {revolutions} revolutions '
                    f'averaged ({revolutions * rev_s:.3g} s at {speed_rpm:g} rpm); use at '
                    f'least {revolutions} or {revolutions * rev_s:.3g}s')
        if record_s is not None and self.seconds(speed_rpm) > record_s:
            return (f'--timeline {self}: the step is longer than the recording '
                    f'({record_s:.3g} s = {record_s / rev_s:.0f} revolutions at '
                    f'{speed_rpm:g} rpm)')
        return None


def parse_step(text: str) -> TimelineStep:
    """``"10"`` (revolutions) or ``"5s"`` (seconds) -> :class:`TimelineStep` (StepError)."""
    m = _STEP.match(text)
    if not m:
        raise StepError(f'--timeline {text!r} must be revolutions (e.g. 10) or seconds with '
                        'an s suffix (e.g. 5s)')
    value = float(m.group(1))
    if m.group(2):
        if not (math.isfinite(value) and value > 0):
            raise StepError(f'--timeline {text!r}: seconds must be > 0')
        return TimelineStep(value, 's')
    if value != int(value) or value < 1:
        raise StepError(f'--timeline {text!r}: revolutions must be a whole number >= 1')
    return TimelineStep(float(int(value)), 'rev')


@dataclass
class TimelineRow:
    """One diagnosis of the timeline.

    Attributes:
        time_s: Rig time of the end of the averaged revolutions [s].
        revolution: The last pinion revolution in the average.
        state: collecting | healthy | crack | fault.
        tooth_id: 1-based pinion tooth (0 = none).
        depth_ratio: Combined depth (NaN below resolution or without curves).
        depth_low: Lower end of its 90 % interval.
        depth_high: Upper end (the resolution when below it).
        indicators: The five indicators of the TSA (paper eqs. 24-28).
        speed_rpm: Mean pinion speed over the average [rpm].
        pulse_loss: Fraction of pulses lost over the recent batches [-].
        message: The diagnosis's one-line message.
        depth_window_s: Rig time the depth's TSA spans [s]: its revolutions
            (``Analysis.depth_average``) at the row's speed; NaN when unknown (not a CSV
            column: the growth fit's thinning, :func:`gear_te_monitor.growth_rate.apart`).
    """

    time_s: float
    revolution: int
    state: str
    tooth_id: int
    depth_ratio: float
    depth_low: float
    depth_high: float
    indicators: dict[str, float]
    speed_rpm: float
    pulse_loss: float
    message: str = ''
    depth_window_s: float = math.nan

    @classmethod
    def from_analysis(cls, a: Analysis, time_s: float, revolution: int,
                      pulse_loss: float) -> TimelineRow:
        """The row of one pipeline diagnosis."""
        e = a.estimate
        avg = getattr(a, 'depth_average', None)
        speed = float(e.pinion_speed_rpm)
        window = (avg.revolutions * 60.0 / speed
                  if avg is not None and math.isfinite(speed) and speed > 0 else math.nan)
        return cls(float(time_s), int(revolution), e.state_name, int(e.tooth_id),
                   float(e.depth_ratio), float(e.depth_low), float(e.depth_high),
                   {k: float(getattr(e, k)) for k in INDICATOR_KEYS},
                   speed, float(pulse_loss), a.message, window)

    def flat(self) -> dict[str, object]:
        """The row as one flat mapping (the CSV columns; indicators by their key)."""
        d: dict[str, object] = {
            'time_s': self.time_s, 'revolution': self.revolution, 'state': self.state,
            'tooth_id': self.tooth_id, 'depth_ratio': self.depth_ratio,
            'depth_low': self.depth_low, 'depth_high': self.depth_high}
        d.update(self.indicators)
        d.update({'pinion_speed_rpm': self.speed_rpm, 'pulse_loss': self.pulse_loss,
                  'message': self.message})
        return d


TIMELINE_COLUMNS = tuple(TimelineRow(0.0, 0, '', 0, 0, 0, 0, dict.fromkeys(INDICATOR_KEYS, 0.0),
                                     0, 0).flat())
"""The timeline's CSV columns, in order."""


@dataclass
class Timeline:
    """What :func:`run_timeline` produced.

    Attributes:
        rows: The diagnoses, oldest first.
        pipeline: The pipeline after the last batch (its counters, final TSA).
        step: The step used.
        batches: Batches fed.
        revolutions: Complete pinion revolutions.
        last: The :class:`~gear_te_monitor.pipeline.Analysis` of the last row.
    """

    rows: list[TimelineRow]
    pipeline: MonitorPipeline
    step: TimelineStep
    batches: int = 0
    revolutions: int = 0
    last: Analysis | None = None


class TimelineRunner:
    """Feeds batches through a :class:`MonitorPipeline` and diagnoses every step.

    Args:
        rig: Rig description.
        settings: Chain settings (N revolutions averaged, load).
        step: How often to diagnose.
        curves_at: ``curves_at(op) -> (curves, cache file)`` for the measured operating
            point; None diagnoses without depth curves.
    """

    def __init__(self, rig: Rig, settings: MonitorSettings, step: TimelineStep,
                 curves_at: CurvesAt | None = None) -> None:
        from gear_te_monitor.pipeline import MonitorPipeline

        self.pipeline = MonitorPipeline(rig, settings)
        self.step = step
        self.rows: list[TimelineRow] = []
        self.curves_at = curves_at
        self.revolutions = 0
        self.batches = 0
        self.last: Analysis | None = None
        self._since = 0
        self._next_time: float | None = None
        self._restarts = 0

    def _refresh_curves(self) -> None:
        """Fetch the curves of the measured operating point when they are not in use."""
        from gear_te_monitor.operating_point import speed_problem

        pipe = self.pipeline
        if self.curves_at is None:
            return
        op = pipe.operating_point()
        if op is None or speed_problem(op.pinion_speed_rpm) is not None:
            return
        if pipe.curves is not None and pipe.curves_op == op:
            return
        curves, _ = self.curves_at(op)
        pipe.set_curves(curves, op)

    def _due(self, rev_end_s: float) -> bool:
        need = self.pipeline.settings.revolutions
        if self.pipeline.accumulator.count < need:
            return False
        if self.step.unit == 'rev':
            return not self.rows or self._since >= self.step.value
        if self._next_time is None:
            return True
        return rev_end_s >= self._next_time - 1e-9

    def feed(self, batch: EncoderBatch) -> list[TimelineRow]:
        """Process one batch; the rows it made due (usually none or one)."""
        pipe = self.pipeline
        revs = pipe.feed(batch)
        self.batches += 1
        if pipe.source_restarts != self._restarts:  # the averaging restarted with the source
            self._restarts = pipe.source_restarts
            self._since = 0
        out = []
        for rev in revs:
            self.revolutions += 1
            self._since += 1
            pipe.fault_reason()  # samples the input health after every revolution
            end_s = rev.start_time_s + 2.0 * math.pi / rev.mean_speed_rad_s
            if not self._due(end_s):
                continue
            self._refresh_curves()
            a = pipe.evaluate(end_s)
            row = TimelineRow.from_analysis(a, end_s, rev.revolution,
                                            pipe.health.recent_pulse_loss)
            self.rows.append(row)
            out.append(row)
            self.last = a
            self._since = 0
            if self.step.unit == 's':
                base = end_s if self._next_time is None else self._next_time
                self._next_time = base + self.step.value
                while self._next_time <= end_s:  # a gap in the record: no burst of rows
                    self._next_time += self.step.value
        return out

    def result(self) -> Timeline:
        """The timeline so far."""
        return Timeline(self.rows, self.pipeline, self.step, self.batches, self.revolutions,
                        self.last)


def run_timeline(batches: Iterable[EncoderBatch | tuple[str, EncoderBatch]], rig: Rig,
                 settings: MonitorSettings, step: TimelineStep,
                 curves_at: CurvesAt | None = None,
                 on_batch: Callable[[], None] | None = None) -> Timeline:
    """The timeline of a whole recording (module docstring).

    Args:
        batches: ``EncoderBatch`` objects, or ``(encoder_id, batch)`` pairs, in recorded order.
        rig: Rig description.
        settings: Chain settings.
        step: How often to diagnose.
        curves_at: Curves of the measured operating point (None: no depth).
        on_batch: Called after every batch (progress).
    """
    runner = TimelineRunner(rig, settings, step, curves_at)
    for item in batches:
        runner.feed(item[1] if isinstance(item, tuple) else item)
        if on_batch is not None:
            on_batch()
    return runner.result()

"""Progress of a long CLI step as log lines, for a stderr that is not a terminal (ROS-free).

On a terminal the CLIs draw a tqdm bar (:func:`gear_te_monitor.cli.progress_bar`); in a log
file, a CI job or ``2> run.log`` a bar is either nothing or a stream of carriage returns, so
:class:`LineProgress` writes plain lines instead: one every :func:`period_s` seconds while
the step runs and, if it wrote any, one when it ends::

    diagnose: 212/481 batches (44 %), 5.0 s
    diagnose: 431/481 batches (90 %), 10.0 s
    diagnose: done, 481/481 batches (100 %), 11.2 s

A step shorter than the period writes nothing, so a quick run stays quiet and a failure is
still one line on stderr. ``GEAR_PROGRESS_PERIOD_S`` sets the period (default
:data:`PERIOD_S`; 0 = a line at every update). It has the part of tqdm's interface the CLIs
use (``update``, ``n``, a context manager), so the caller does not know which one it got.
"""
from __future__ import annotations

from collections.abc import Callable
import math
import os
import sys
import time
from types import TracebackType
from typing import TextIO

PERIOD_S = 5.0
"""Seconds between two progress lines of a running step (default of :func:`period_s`)."""
PERIOD_ENV = 'GEAR_PROGRESS_PERIOD_S'


def period_s() -> float:
    """The period from ``GEAR_PROGRESS_PERIOD_S`` (seconds >= 0), else :data:`PERIOD_S`."""
    try:
        value = float(os.environ.get(PERIOD_ENV, ''))
    except ValueError:
        return PERIOD_S
    return value if math.isfinite(value) and value >= 0.0 else PERIOD_S


class LineProgress:
    """Progress lines on ``file``: every ``period`` seconds, and at the end if any."""

    def __init__(self, total: int | None, desc: str, unit: str, file: TextIO | None = None,
                 period: float | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """Set up the step's counter.

        Args: ``total`` steps (None: unknown), ``desc`` names the step, ``unit`` a step
        (``batch``: written ``batches``), ``period`` [s] (None: :func:`period_s`),
        ``clock`` gives seconds (injected by tests).
        """
        self.total, self.desc, self.unit = total, desc, unit
        self.file = sys.stderr if file is None else file
        self.period = period_s() if period is None else period
        self.clock = clock
        self.n = 0
        self.lines = 0
        self._t0 = self._last = clock()

    def _count(self) -> str:
        """``212/481 batches (44 %)``, or ``212 batches`` with no total."""
        units = self.unit + ('es' if self.unit.endswith(('s', 'x', 'ch', 'sh')) else 's')
        if self.total:
            return f'{self.n}/{self.total} {units} ({100.0 * self.n / self.total:.0f} %)'
        return f'{self.n} {units}'

    def _line(self, text: str) -> None:
        """Write one line and flush it (a log reader sees it at once)."""
        self.file.write(f'{self.desc}: {text}\n')
        self.file.flush()
        self.lines += 1

    def __enter__(self) -> LineProgress:
        """Start the clock of the step."""
        self._t0 = self._last = self.clock()
        return self

    def update(self, k: int = 1) -> None:
        """Count ``k`` more steps; a line when ``period`` passed since the last one."""
        self.n += k
        now = self.clock()
        if now - self._last >= self.period:
            self._last = now
            self._line(f'{self._count()}, {now - self._t0:.1f} s')

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        """The end line (``done``, or ``stopped`` when the step raised), if any was written.

        A step that outlasted the period without an update since (one long last item)
        gets its end line too.
        """
        now = self.clock()
        if self.lines or now - self._t0 >= self.period:
            what = 'done' if exc_type is None else 'stopped'
            self._line(f'{what}, {self._count()}, {now - self._t0:.1f} s')

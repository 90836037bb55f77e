"""When the monitor restarts its average rather than diagnose mixed data (ROS-free; issue 11).

A TSA (model.md 6) is only meaningful over revolutions of one operating point measured on
one consistent time base. Three kinds of input break that, and each restarts the average
(:class:`gear_te_monitor.pipeline.MonitorPipeline` owns the TSA; this module holds the
rules and what the diagnosis says until the average is full again):

* **Implausible batch** (item 5): CRC-valid frames with absurd content (1-tick counts, a
  1 Hz clock) give intervals no rig produces. The rule is
  :func:`gear_te_monitor.plausibility.speed_problem` on the batch's usable intervals
  (finite, > 0; single bad intervals are the TE stream's to count and bridge). Such a batch
  is not fed to the TE stream at all, so the next valid batch is bridged on its stamp like
  lost pulses, and the monitor recovers within one average of valid data. FAULT with the
  reason until then.
* **Time base** (item 1): an encoder's stamps disagree with its summed intervals
  (:mod:`gear_te_monitor.te_stamps`): FAULT with the misfit; once the offset has moved for
  good the pipeline starts new time bases (a new TE stream) from the next batches' stamps.
* **Speed step** (item 4): a revolution whose mean speed lies outside what the average's
  operating point serves (:func:`gear_te_monitor.operating_point.keeps_curves`: the
  speed's 5 rpm bin plus the hysteresis, 4 rpm from the average's mean speed) starts a new
  average: COLLECTING "speed changed (1000 -> 1500 rpm), collecting k/N revolutions". That
  revolution and the one before it are left out (the gear speed is interpolated across the
  step at the end of one and the start of the other: a spike at 0 degrees, read as "tooth
  44"), so the pipeline averages a revolution only once its successor has arrived.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import TYPE_CHECKING

import numpy as np

from gear_te_monitor.operating_point import OperatingPoint, keeps_curves
from gear_te_monitor.plausibility import PLAUSIBLE_SPEED_RPM, pinion_speed_rpm, speed_problem

if TYPE_CHECKING:
    from gear_msgs_py.batch import EncoderBatch
    from gear_rig.rig import Rig

SPEED_CHANGED = 'speed changed'
"""Start of the COLLECTING message after a restart on a speed step."""


def implausible_reason(batch: EncoderBatch, rig: Rig) -> str | None:
    """Why a batch's usable intervals cannot come from ``rig``; None if they can.

    Usable: finite and > 0 (a batch with none is left to the TE stream, which counts it as
    bad intervals). The rule is :func:`gear_te_monitor.plausibility.speed_problem`.
    """
    iv = np.asarray(batch.intervals, dtype=np.float64).reshape(-1)
    if iv.size == 0:
        return None
    try:  # fast path (every batch): if all intervals are plausible, so is their median
        lo_rpm, hi_rpm = PLAUSIBLE_SPEED_RPM
        speeds = [pinion_speed_rpm(batch.encoder_id, float(x), batch.pulses_per_rev, rig)
                  for x in (iv.min(), iv.max())]
        if all(lo_rpm <= v <= hi_rpm for v in speeds):
            return None
        good = iv[np.isfinite(iv) & (iv > 0.0)]
        if good.size == 0:
            return None
        return speed_problem(replace(batch, intervals=good), rig)
    except (TypeError, ValueError, ZeroDivisionError):
        return f'{batch.encoder_id} encoder: unusable pulses_per_rev {batch.pulses_per_rev!r}'


def speed_changed(mean_rpm: float, rev_rpm: float, power_w: float) -> bool:
    """True when a revolution at ``rev_rpm`` no longer belongs to an average at ``mean_rpm``.

    Both speeds [rpm]; the average's operating point no longer serves the revolution
    (:func:`gear_te_monitor.operating_point.keeps_curves`).
    """
    if not (math.isfinite(mean_rpm) and math.isfinite(rev_rpm)):
        return False
    return not keeps_curves(OperatingPoint(mean_rpm, power_w), rev_rpm, power_w)


def duration_text(seconds: float) -> str:
    """A time offset for a message: ``1.20 ms``, ``90.0 ms``, ``3.1e+11 s``."""
    s = float(seconds)
    if not math.isfinite(s):
        return 'an unknown time'
    if abs(s) < 1.0:
        return f'{s * 1e3:.3g} ms'
    return f'{s:.3g} s'


@dataclass
class RestartState:
    """Why the average was restarted last, and how often (diagnosis KeyValues).

    Attributes:
        reason: The input fault behind the newest restart ('' after a speed step or none);
            the diagnosis is FAULT with it until the average is full again.
        speed_note: ``speed changed (1000 -> 1500 rpm)`` after a restart on a speed step,
            until the average is full again.
        implausible_batches: Batches refused as implausible.
        stamp_disagreements: Batches whose stamp disagreed with the summed intervals.
        time_base_restarts: Times the time bases were started anew.
        speed_restarts: Averages restarted on a speed step.
    """

    reason: str = ''
    speed_note: str = ''
    implausible_batches: int = 0
    stamp_disagreements: int = 0
    time_base_restarts: int = 0
    speed_restarts: int = 0

    def counters(self) -> dict[str, int]:
        """The counts, by their KeyValue names."""
        return {'implausible_batches': self.implausible_batches,
                'stamp_disagreements': self.stamp_disagreements,
                'time_base_restarts': self.time_base_restarts,
                'speed_restarts': self.speed_restarts}

    def stamp_disagreed(self, encoder_id: str, misfit_s: float) -> str:
        """Count a disagreeing stamp; the FAULT reason (:mod:`gear_te_monitor.te_stamps`)."""
        self.stamp_disagreements += 1
        return (f'{encoder_id} encoder stamp disagrees with its summed intervals by '
                f'{duration_text(misfit_s)}')

    def time_base_moved(self, encoder_id: str, offset_s: float) -> str:
        """Count a restart of the time bases; the FAULT reason.

        ``offset_s``: the stamp-minus-summed-time offset's move [s] (negative: the summed
        intervals ran ahead).
        """
        self.time_base_restarts += 1
        side = 'ahead of' if offset_s < 0 else 'behind'
        return (f'{encoder_id} encoder summed intervals ran {duration_text(abs(offset_s))} '
                f'{side} its stamps: time bases restarted')

    def fault(self, reason: str) -> None:
        """An input fault restarted the average."""
        self.reason, self.speed_note = reason, ''

    def speed_step(self, old_rpm: float, new_rpm: float) -> None:
        """A speed step restarted the average."""
        self.speed_restarts += 1
        self.reason, self.speed_note = '', f'{SPEED_CHANGED} ({old_rpm:.0f} -> {new_rpm:.0f} rpm)'

    def full_again(self) -> None:
        """The average is full again: nothing to report any more."""
        self.reason = self.speed_note = ''


__all__ = ['SPEED_CHANGED', 'RestartState', 'duration_text', 'implausible_reason',
           'speed_changed']

"""Input plausibility for the rig and input precision, in one ROS-free place.

The chain turns any positive intervals into a TE speed, so data no rig could produce (every
interval 1e9 s, or 1e-300 s) or data stored too coarsely to carry the TE (intervals saved as
float16) would otherwise end in a confident "healthy". This module holds the rule; the
offline CLIs (``diagnose``, ``calibrate``) refuse such input with its reason (exit 2) through
:func:`plausible_batches`, and the live pipeline can call :func:`batch_problem` on each batch
and report a FAULT with the same reason.

The rule:

* **Speed.** A batch's median interval ``dt`` and its encoder's lines ``L`` give the shaft
  speed ``60 / (dt L)`` rpm; the gear shaft's is referred to the pinion by the teeth counts.
  It must lie within :data:`PLAUSIBLE_SPEED_RPM` (1 rpm up to the simulator's
  ``MAX_SPEED_RPM``). The median, so one lost pulse (a double interval) or a glitch does not
  condemn a batch. Whether the model can simulate depth curves at a plausible speed is a
  separate, narrower question (:mod:`gear_te_monitor.operating_point`).
* **Lines.** A batch's ``pulses_per_rev`` must be the rig's ``encoder.lines`` (the pipeline
  reports a mismatch as its own FAULT; :func:`lines_problem` is the same rule).
* **Precision.** Rounding an interval to its stored type must move it by less than
  1/:data:`PRECISION_MARGIN` of one tick of the rig's counter clock (``encoder.clock_hz``),
  the finest step the device itself resolves, at the recording's own interval size. float16
  fails at any speed the Table 1 rig runs (1000 rpm, 3600 lines: intervals of 16.7 us are
  float16 subnormals, rounded to 6e-8 s against a 12.5 ns tick; measured: a 0.4-deep crack
  read as "healthy"); float32 passes from about 2 rpm up (rounding 1.8e-12 s at 16.7 us;
  measured: the same depth as float64 to 2e-4) and float64 always.
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator
import math
from typing import TYPE_CHECKING

import numpy as np

from gear_te_monitor.operating_point import MAX_SPEED_RPM

if TYPE_CHECKING:
    from gear_io.recording import RecordingInfo
    from gear_msgs_py.batch import EncoderBatch
    from gear_rig.rig import Rig

PLAUSIBLE_SPEED_RPM = (1.0, MAX_SPEED_RPM)
"""Pinion speeds [rpm] a monitored gearbox can run at; intervals implying others are refused."""
PRECISION_MARGIN = 10.0
"""Stored-type rounding must be this many times finer than one counter tick."""


class ImplausibleInput(ValueError):
    """Input no rig could produce, or too coarse to carry the TE; the message says why."""


def pinion_speed_rpm(encoder_id: str, median_interval_s: float, lines: int, rig: Rig) -> float:
    """The pinion speed [rpm] that a shaft's median interval implies.

    Args:
        encoder_id: ``pinion`` or ``gear``.
        median_interval_s: Typical pulse interval of that encoder [s].
        lines: The encoder's lines per revolution.
        rig: The rig (teeth counts refer the gear shaft to the pinion).

    Returns:
        The speed [rpm]; 0 or inf for intervals beyond float64.
    """
    with np.errstate(over='ignore', divide='ignore'):
        shaft = 60.0 / (float(median_interval_s) * lines) if median_interval_s > 0 else math.inf
    if encoder_id == 'gear':
        shaft *= rig.gear.teeth / rig.pinion.teeth
    return shaft


def speed_problem(batch: EncoderBatch, rig: Rig) -> str | None:
    """Why the batch's intervals imply an implausible speed; None if they do not."""
    iv = np.asarray(batch.intervals, dtype=np.float64)
    if iv.size == 0:
        return None
    if not np.all(np.isfinite(iv) & (iv > 0.0)):
        return f'{batch.encoder_id} encoder: intervals must be finite and > 0 s'
    lo, hi = PLAUSIBLE_SPEED_RPM
    # Fast path (every batch of a recording): the speed falls as the interval grows, so if
    # the shortest and the longest interval imply plausible speeds, so does the median.
    if all(lo <= pinion_speed_rpm(batch.encoder_id, float(x), batch.pulses_per_rev, rig) <= hi
           for x in (iv.min(), iv.max())):
        return None
    median = float(np.median(iv))
    rpm = pinion_speed_rpm(batch.encoder_id, median, batch.pulses_per_rev, rig)
    if lo <= rpm <= hi:
        return None
    return (f'{batch.encoder_id} encoder intervals of {median:.3g} s ({batch.pulses_per_rev} '
            f'lines) imply a pinion speed of {rpm:.3g} rpm, outside the plausible '
            f'{lo:g}..{hi:g} rpm: not data this rig can produce')


def lines_problem(batch: EncoderBatch, rig: Rig) -> str | None:
    """Why the batch's lines per revolution do not fit the rig; None if they do."""
    if batch.pulses_per_rev == rig.encoder.lines:
        return None
    return (f'{batch.encoder_id} encoder reports {batch.pulses_per_rev} lines per '
            f'revolution, the rig has {rig.encoder.lines}')


def precision_problem(dtype: str | np.dtype, typical_interval_s: float, rig: Rig) -> str | None:
    """Why intervals stored as ``dtype`` cannot carry the TE speed; None if they can.

    Args:
        dtype: The type the intervals were stored in (``RecordingInfo.interval_dtype``).
        typical_interval_s: The recording's typical interval [s] (the precision of a float
            type depends on the size of the number).
        rig: The rig (its counter clock sets the resolution the data must keep).
    """
    dt = np.dtype(dtype)
    if dt.kind != 'f' or not (math.isfinite(typical_interval_s) and typical_interval_s > 0):
        return None
    with np.errstate(over='ignore', under='ignore'):
        spacing = float(np.spacing(dt.type(typical_interval_s)))
    tick = 1.0 / rig.encoder.clock_hz
    if math.isfinite(spacing) and spacing <= tick / PRECISION_MARGIN:
        return None
    return (f'intervals stored as {dt.name} are rounded to {spacing:.2g} s at '
            f'{typical_interval_s:.3g} s, coarser than 1/{PRECISION_MARGIN:g} of the '
            f'{rig.encoder.clock_hz:g} Hz counter tick: too coarse to resolve the TE speed '
            f'of a {rig.encoder.lines}-line encoder; store the intervals as float64')


def batch_problem(batch: EncoderBatch, rig: Rig, dtype: str = 'float64') -> str | None:
    """Every rule for one batch: lines, speed, and (for ``dtype``) precision; None if fine."""
    problem = lines_problem(batch, rig) or speed_problem(batch, rig)
    if problem or dtype == 'float64' or not len(batch.intervals):
        return problem
    return precision_problem(dtype, float(np.median(batch.intervals)), rig)


def plausible_batches(batches: Iterable[tuple[str, EncoderBatch]], info: RecordingInfo,
                      rig: Rig) -> Iterator[tuple[str, EncoderBatch]]:
    """The recording's batches, checked by :func:`speed_problem` and the stored precision.

    A lines mismatch is left to the pipeline (its FAULT names it, and ``diagnose`` writes it).
    The precision is checked on each encoder's first batch.

    Raises:
        ImplausibleInput: At the first implausible batch, naming the recording.
    """
    checked: set[str] = set()
    for eid, batch in batches:
        problem = speed_problem(batch, rig)
        if problem is None and eid not in checked and len(batch.intervals):
            checked.add(eid)
            problem = precision_problem(info.interval_dtype,
                                        float(np.median(batch.intervals)), rig)
        if problem:
            raise ImplausibleInput(f'{info.path}: {problem}')
        yield eid, batch

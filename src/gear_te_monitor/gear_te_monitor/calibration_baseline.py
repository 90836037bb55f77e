"""The healthy baseline of a calibration: a healthy recording through the monitor's chain.

:func:`healthy_baseline` feeds a healthy recording through the monitor's own chain
(:class:`gear_te_monitor.pipeline.MonitorPipeline`) and returns its TSA over every complete
revolution and its operating point (:class:`HealthyBaseline`), which
:func:`gear_te_monitor.calibration.fit_rig` fits the model to and
:mod:`gear_te_monitor.calibration_file` stores beside the calibrated rig file. Recordings
that are cracked, too short, at a speed outside :data:`SPEED_RANGE_RPM` or faulty are
refused with one line (:class:`CalibrationError`). ROS-free; SI units inside.
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gear_sim.scenario import MAX_SPEED_RPM, MIN_SPEED_RPM

if TYPE_CHECKING:
    from gear_msgs_py.batch import EncoderBatch
    from gear_rig.rig import Rig

SPEED_RANGE_RPM = (MIN_SPEED_RPM, MAX_SPEED_RPM)
"""Pinion speeds a calibration accepts [rpm]: the model's range (``gear_sim.scenario``; below
200 rpm its explicit RK4 steady state goes unstable on the Table 1 rig: 150 rpm fails, 200
works), so neither a fit nor curves could be simulated outside it. A rig that is unstable at
a speed inside this range is refused as well (:func:`model_runs`)."""


class CalibrationError(ValueError):
    """A recording cannot be calibrated from; the message is one line."""


@dataclass(frozen=True)
class HealthyBaseline:
    """The healthy recording as the monitor's chain sees it.

    Attributes:
        tsa: TSA of the TE speed over every complete revolution [m/s] (M samples).
        revolutions: Revolutions averaged into it.
        pinion_speed_rpm: Mean measured pinion speed [rpm].
        speed_spread: Relative rms spread of the per-revolution speed [-].
        counters: The pipeline's input counters.
    """

    tsa: NDArray[np.float64]
    revolutions: int
    pinion_speed_rpm: float
    speed_spread: float
    counters: dict = field(default_factory=dict)


def healthy_baseline(batches: Iterable[EncoderBatch | tuple[str, EncoderBatch]], rig: Rig,
                     revolutions: int = 10, max_order: int | None = None) -> HealthyBaseline:
    """Feed a healthy recording through :class:`MonitorPipeline` and check it is healthy.

    The pipeline averages ``revolutions`` (the monitor's average) and diagnoses the last of
    them as the monitor would; every complete revolution is kept for the baseline TSA.

    Args:
        batches: The recording's batches (or ``(encoder_id, batch)`` pairs).
        rig: The base rig (teeth, lines, contact zones).
        revolutions: The monitor's average; fewer complete revolutions are refused.
        max_order: Band limit of the chain; None = 4 N1.

    Raises:
        CalibrationError: input fault, too short, crack zone found, speed outside
            :data:`SPEED_RANGE_RPM`.
    """
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings
    from gear_te_monitor.tsa import tsa

    settings = MonitorSettings(revolutions=revolutions, indicator_max_order=max_order)
    pipe = MonitorPipeline(rig, settings)
    revs: list = []
    restarts = pipe.source_restarts
    for item in batches:
        batch = item[1] if isinstance(item, tuple) else item
        got = pipe.feed(batch)
        if pipe.source_restarts != restarts:
            restarts, revs = pipe.source_restarts, []
        if got:
            revs.extend(got)
            pipe.fault_reason()
    analysis = pipe.evaluate()
    state = analysis.estimate.state_name
    if state == 'fault':
        raise CalibrationError(f'not a usable recording: {analysis.message}')
    if state == 'collecting' or len(revs) < revolutions:
        raise CalibrationError(
            f'recording too short: {len(revs)} complete revolutions, at least {revolutions} '
            '(the monitor\'s average) needed')
    if state == 'crack':
        e = analysis.estimate
        raise CalibrationError(
            f'not a healthy recording: crack zone at {e.zone_start_deg:.0f}-'
            f'{e.zone_end_deg:.0f} deg (tooth {e.tooth_id})')
    speeds = np.array([r.mean_speed_rad_s for r in revs]) * 60.0 / (2.0 * math.pi)
    speed = float(np.mean(speeds))
    lo, hi = SPEED_RANGE_RPM
    if not lo <= speed <= hi or not model_runs(rig, speed):
        raise CalibrationError(f'pinion speed {speed:.1f} rpm is outside the calibration '
                               f'range {lo:g}-{hi:g} rpm')
    x = tsa(np.stack([r.te_speed for r in revs]))
    if not np.all(np.isfinite(x)):
        raise CalibrationError('the healthy TSA has missing samples (pulse loss in every '
                               'revolution at the same angle)')
    return HealthyBaseline(np.asarray(x, dtype=np.float64), len(revs), speed,
                           float(np.std(speeds) / speed), pipe.counters())


def model_runs(rig: Rig, speed_rpm: float) -> bool:
    """True when the rig's steady state can be solved at ``speed_rpm``."""
    from gear_sim.dynamics import steady_state

    try:
        with np.errstate(all='ignore'):
            x = steady_state(rig.with_values({'operation.pinion_speed_rpm': speed_rpm}))
        return bool(np.all(np.isfinite(x.te_speed())))
    except (np.linalg.LinAlgError, ValueError, FloatingPointError):
        return False

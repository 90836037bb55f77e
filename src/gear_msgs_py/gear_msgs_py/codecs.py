"""Fast, strict conversion between numpy arrays and ``gear_msgs`` messages.

Filling a ``float64[]`` field from an ndarray is slow in rclpy (0.4 ms for 3600 values);
assigning an ``array.array('d')`` built from the array's bytes takes a few microseconds
(ros-env.md, "Throughput"). On receipt ``numpy.frombuffer`` views the field without a copy.

Encoding is strict: a wrong dtype, a non-finite value or, for intervals, a value <= 0 raises
``ValueError`` naming the field. Nothing is ever cast silently. Decoding never raises on the
values: a receiver counts bad data itself (a monitor must keep running on bad input).
"""
from __future__ import annotations

from array import array
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from gear_msgs_py.batch import EncoderBatch

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time
    from gear_msgs.msg import AngleSignal, EncoderIntervals

ANGLE_SIGNAL_NAMES = ('te_speed', 'tsa', 'residual', 'moving_average')


def stamp_to_time(stamp_s: float) -> Time:
    """Convert a time in seconds to ``builtin_interfaces/Time``."""
    from builtin_interfaces.msg import Time

    if not math.isfinite(stamp_s) or stamp_s < 0.0:
        raise ValueError(f'header.stamp: {stamp_s!r} s is not a finite time >= 0')
    sec = int(stamp_s)
    nanosec = int(round((stamp_s - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return Time(sec=sec, nanosec=nanosec)


def time_to_stamp(t: Any) -> float:
    """Convert a ``builtin_interfaces/Time`` (rclpy or rosbags, duck-typed) to seconds."""
    return t.sec + t.nanosec * 1e-9


def check_float64(values: Any, field: str, positive: bool = False) -> np.ndarray:
    """Return ``values`` as a contiguous float64 array after strict checks.

    Args:
        values: A 1-D numpy array of dtype float64 (anything else is rejected).
        field: The message field's name, used in error messages.
        positive: Require every value to be > 0 (intervals).

    Raises:
        ValueError: Naming the field, if the array is not float64 and 1-D, or holds a
            non-finite value (or a value <= 0 with ``positive``).
    """
    if not isinstance(values, np.ndarray):
        raise ValueError(f'{field}: expected a numpy float64 array, got {type(values).__name__}')
    if values.dtype != np.float64:
        raise ValueError(f'{field}: dtype {values.dtype} is not float64 (no silent cast)')
    if values.ndim != 1:
        raise ValueError(f'{field}: expected a 1-D array, got shape {values.shape}')
    if values.size:
        if positive:
            ok = (values > 0.0) & (values < np.inf)
            if not ok.all():
                i = int(np.argmin(ok))
                raise ValueError(
                    f'{field}[{i}] = {values[i]!r}: intervals must be finite and > 0 s')
        elif not np.isfinite(values).all():
            i = int(np.argmin(np.isfinite(values)))
            raise ValueError(f'{field}[{i}] = {values[i]!r}: values must be finite')
    return np.ascontiguousarray(values)


def _float64_field(values: np.ndarray) -> array:
    return array('d', values.tobytes())


def encoder_intervals_msg(batch: EncoderBatch, stamp_s: float | None = None
                          ) -> EncoderIntervals:
    """Build a ``gear_msgs/EncoderIntervals`` from an :class:`EncoderBatch` (strict).

    ``rig_stamp`` is the batch's rig time (``batch.stamp_s``, the time base of its
    intervals); ``header.stamp`` is ``stamp_s``, the publisher's clock [s] (wall or sim
    time, ``node.get_clock()``), so encoder stamps share the time base of every other
    topic. ``stamp_s`` None puts the rig time in both (a recording in rig time).
    """
    from gear_msgs.msg import EncoderIntervals

    intervals = check_float64(batch.intervals, 'intervals', positive=True)
    if batch.encoder_id not in ('pinion', 'gear'):
        raise ValueError(f'encoder_id: {batch.encoder_id!r} is not "pinion" or "gear"')
    if not 0 < int(batch.pulses_per_rev) < 2**32:
        raise ValueError(f'pulses_per_rev: {batch.pulses_per_rev!r} must be in 1..2^32-1')
    if not 0 <= int(batch.first_pulse_index) < 2**64:
        raise ValueError(f'first_pulse_index: {batch.first_pulse_index!r} must be >= 0')
    msg = EncoderIntervals()
    msg.header.stamp = stamp_to_time(batch.stamp_s if stamp_s is None else stamp_s)
    msg.rig_stamp = stamp_to_time(batch.stamp_s)
    msg.header.frame_id = batch.frame_id or f'{batch.encoder_id}_encoder'
    msg.encoder_id = batch.encoder_id
    msg.pulses_per_rev = int(batch.pulses_per_rev)
    msg.first_pulse_index = int(batch.first_pulse_index)
    msg.intervals = _float64_field(intervals)
    return msg


def encoder_batch_from_msg(msg: Any) -> EncoderBatch:
    """View a received ``EncoderIntervals`` (rclpy or rosbags) as an :class:`EncoderBatch`.

    The batch's ``stamp_s`` is the rig time: ``rig_stamp``, or ``header.stamp`` for a
    message of the first release (recorded before ``rig_stamp`` existed, whose header held
    the rig time). The intervals are a zero-copy float64 view; their values are not checked
    here.
    """
    rig_stamp = getattr(msg, 'rig_stamp', None)
    return EncoderBatch(
        encoder_id=msg.encoder_id,
        pulses_per_rev=int(msg.pulses_per_rev),
        first_pulse_index=int(msg.first_pulse_index),
        stamp_s=time_to_stamp(msg.header.stamp if rig_stamp is None else rig_stamp),
        intervals=np.frombuffer(msg.intervals, dtype=np.float64),
        frame_id=msg.header.frame_id)


def angle_signal_msg(name: str, unit: str, values: np.ndarray, angle_start_deg: float,
                     angle_step_deg: float, revolutions: int, stamp_s: float,
                     frame_id: str = 'pinion', allow_nan: bool = False) -> AngleSignal:
    """Build a ``gear_msgs/AngleSignal`` on a uniform pinion-angle grid (strict).

    ``allow_nan`` lets NaN mark missing samples (a single revolution's TE speed where pulses
    were lost); infinities are always rejected.
    """
    from gear_msgs.msg import AngleSignal

    if name not in ANGLE_SIGNAL_NAMES:
        raise ValueError(f'name: {name!r} is not one of {", ".join(ANGLE_SIGNAL_NAMES)}')
    if allow_nan and isinstance(values, np.ndarray) and values.dtype == np.float64:
        if np.isinf(values).any():
            i = int(np.argmax(np.isinf(values)))
            raise ValueError(f'values[{i}] = {values[i]!r}: values must not be infinite')
        values = np.ascontiguousarray(values)
    else:
        values = check_float64(values, 'values')
    if not (math.isfinite(angle_step_deg) and angle_step_deg > 0.0):
        raise ValueError(f'angle_step_deg: {angle_step_deg!r} must be finite and > 0')
    if not math.isfinite(angle_start_deg):
        raise ValueError(f'angle_start_deg: {angle_start_deg!r} must be finite')
    msg = AngleSignal()
    msg.header.stamp = stamp_to_time(stamp_s)
    msg.header.frame_id = frame_id
    msg.name = name
    msg.unit = unit
    msg.angle_start_deg = float(angle_start_deg)
    msg.angle_step_deg = float(angle_step_deg)
    msg.revolutions = int(revolutions)
    msg.values = _float64_field(values)
    return msg


def angle_signal_values(msg: Any) -> np.ndarray:
    """Zero-copy float64 view of an ``AngleSignal``'s values."""
    return np.frombuffer(msg.values, dtype=np.float64)


def angle_signal_angles_deg(msg: Any) -> np.ndarray:
    """Pinion angles [deg] of an ``AngleSignal``'s samples."""
    return msg.angle_start_deg + msg.angle_step_deg * np.arange(len(msg.values))

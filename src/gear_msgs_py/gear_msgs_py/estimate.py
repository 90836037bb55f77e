"""``gear_msgs/CrackEstimate`` as a plain dataclass, and conversion to and from the message."""
from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from gear_msgs.msg import CrackEstimate as CrackEstimateMsg

COLLECTING, HEALTHY, CRACK, FAULT = 0, 1, 2, 3
STATE_NAMES = {COLLECTING: 'collecting', HEALTHY: 'healthy', CRACK: 'crack', FAULT: 'fault'}
INDICATOR_KEYS = ('crest_factor', 'impulse_factor', 'clearance_factor', 's_r', 's_alpha')
"""The paper's five indicators (eq. 24-28), in the contract's key spelling."""

NAN = math.nan

FLAG_OK, FLAG_LOW, FLAG_HIGH, FLAG_FLAT, FLAG_INVALID = 0, 1, 2, 3, 4
FLAG_NAMES = {FLAG_OK: 'ok', FLAG_LOW: 'low', FLAG_HIGH: 'high', FLAG_FLAT: 'flat',
              FLAG_INVALID: 'invalid'}
"""Per-indicator depth flags (message constants ``FLAG_*``), and their JSON spelling."""
CALIBRATION_NONE, CALIBRATION_OK, CALIBRATION_POOR = 0, 1, 2
CALIBRATION_NAMES = {CALIBRATION_NONE: 'none', CALIBRATION_OK: 'ok', CALIBRATION_POOR: 'poor'}
"""What the curves' rig model is (message constants ``CALIBRATION_*``), and the JSON spelling."""


@dataclass
class CrackEstimate:
    """The monitor's typed diagnosis (contract, CrackEstimate); angles in degrees (an edge).

    ``depth_<indicator>`` are the per-indicator depth estimates, ``depth_ratio`` their
    combined estimate (NaN when there is none); the indicators are the values measured on
    the TSA behind the estimate. The fields after ``pinion_speed_rpm`` were appended after
    the first release (contract): the 90 % interval, the five-indicator mean, per-indicator
    flags (``FLAG_*``), the runner-up tooth, the calibration state (``CALIBRATION_*``), the
    curves' load and the endurance figures.
    """

    state: int = COLLECTING
    tooth_id: int = 0
    zone_start_deg: float = NAN
    zone_end_deg: float = NAN
    depth_ratio: float = NAN
    depth_crest_factor: float = NAN
    depth_impulse_factor: float = NAN
    depth_clearance_factor: float = NAN
    depth_s_r: float = NAN
    depth_s_alpha: float = NAN
    crest_factor: float = NAN
    impulse_factor: float = NAN
    clearance_factor: float = NAN
    s_r: float = NAN
    s_alpha: float = NAN
    revolutions: int = 0
    pinion_speed_rpm: float = NAN
    depth_low: float = NAN
    depth_high: float = NAN
    depth_mean_all: float = NAN
    depth_flag_crest_factor: int = FLAG_INVALID
    depth_flag_impulse_factor: int = FLAG_INVALID
    depth_flag_clearance_factor: int = FLAG_INVALID
    depth_flag_s_r: int = FLAG_INVALID
    depth_flag_s_alpha: int = FLAG_INVALID
    runner_up_tooth: int = 0
    tooth_confidence: float = NAN
    calibration: int = CALIBRATION_NONE
    power_w: float = NAN
    onset_time: float = NAN
    growth_rate_per_hour: float = NAN
    growth_rate_low: float = NAN
    growth_rate_high: float = NAN
    stamp_s: float = 0.0

    @property
    def state_name(self) -> str:
        """``collecting``, ``healthy``, ``crack`` or ``fault`` (the diagnose JSON spelling)."""
        return STATE_NAMES[self.state]

    def numbers(self) -> dict[str, float | int]:
        """Every numeric field but the stamp, keyed as in the message (field order).

        The fields are plain numbers: read directly (``dataclasses.asdict`` would deep-copy
        each, ten times the cost, on every diagnosis's KeyValues).
        """
        return {k: getattr(self, k) for k in NUMBER_KEYS}


NUMBER_KEYS = tuple(f.name for f in fields(CrackEstimate) if f.name != 'stamp_s')
INT_KEYS = ('state', 'tooth_id', 'revolutions', 'depth_flag_crest_factor',
            'depth_flag_impulse_factor', 'depth_flag_clearance_factor', 'depth_flag_s_r',
            'depth_flag_s_alpha', 'runner_up_tooth', 'calibration')


def crack_estimate_msg(est: CrackEstimate) -> CrackEstimateMsg:
    """Build a ``gear_msgs/CrackEstimate`` message from the dataclass."""
    from gear_msgs.msg import CrackEstimate as CrackEstimateMsg

    from gear_msgs_py.codecs import stamp_to_time

    if est.state not in STATE_NAMES:
        raise ValueError(f'state: {est.state!r} is not one of {sorted(STATE_NAMES)}')
    msg = CrackEstimateMsg()
    msg.header.stamp = stamp_to_time(est.stamp_s)
    msg.header.frame_id = 'pinion'
    for key in NUMBER_KEYS:
        value = getattr(est, key)
        setattr(msg, key, int(value) if key in INT_KEYS else float(value))
    return msg


def crack_estimate_from_msg(msg: Any) -> CrackEstimate:
    """Read a ``gear_msgs/CrackEstimate`` (rclpy or rosbags, duck-typed) into the dataclass."""
    from gear_msgs_py.codecs import time_to_stamp

    values = {k: getattr(msg, k) for k in NUMBER_KEYS}
    return CrackEstimate(stamp_s=time_to_stamp(msg.header.stamp), **values)

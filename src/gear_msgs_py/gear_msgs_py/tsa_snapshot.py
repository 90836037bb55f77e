"""The TSA as a sufficient statistic of the diagnosis, and its ``gear/tsa`` message.

The ``te_tsa`` node reduces the encoder stream to one :class:`TsaSnapshot` per update; the
``diagnoser`` (or ``diagnose`` on a recording of ``gear/tsa``) needs nothing else to give the
``monitor``'s diagnosis: the TSA of TE speed over the last N revolutions, its per-order noise
power, the long detection average's statistics (:class:`DetectionStatistics`), the speed it
was taken at, the input's state and counters, and what identifies the rig. It travels in
``gear_msgs/AngleSignal`` on ``gear/tsa``: the TSA in ``values`` [mm/s] (what dashboards
plot), the rest in the appended ``context`` (``gear_msgs/TsaContext``). Plain fields only.

:func:`tsa_signal_msg` and :func:`tsa_snapshot_from_msg` convert (rclpy or rosbags
messages); a message without context (a recording of the first release) decodes to None.
"""
from __future__ import annotations

from array import array
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np

from gear_msgs_py.codecs import stamp_to_time, time_to_stamp

MM_PER_M = 1e3
STATUS_NONE, STATUS_OK, STATUS_COLLECTING, STATUS_FAULT, STATUS_STALE = 0, 1, 2, 3, 4
"""``TsaContext.status``: none (not a TSA), usable, collecting k/N, unusable, input silent."""
STATUS_NAMES = {STATUS_NONE: 'none', STATUS_OK: 'ok', STATUS_COLLECTING: 'collecting',
                STATUS_FAULT: 'fault', STATUS_STALE: 'stale'}


def _empty() -> np.ndarray:
    return np.zeros(0)


@dataclass
class DetectionStatistics:
    """The long detection average reduced to what the decision needs (model.md 6).

    The statistics step of the detection (``gear_te_monitor.detection``): computed by the
    TSA stage from the order coefficients of the last revolutions (whole hunting periods);
    the decision (baseline, matched filter, thresholds) is the diagnoser's.

    Attributes:
        revolutions: Revolutions N behind the statistics.
        speed_rpm: Their mean pinion speed [rpm] (the baseline's speed check).
        window_mean: (max_order + 1,) complex mean rfft coefficients of orders 0..max_order
            over the N revolutions [m/s] (the long TSA's spectrum, mesh orders included).
        mean: (K,) complex mean coefficients at the detection orders [m/s] (whole hunting
            periods: the mean of the periods' means).
        variance: (K,) their noise variance with its floor [(m/s)^2].
        dof: Degrees of freedom of ``variance``.
    """

    revolutions: int
    speed_rpm: float
    window_mean: np.ndarray
    mean: np.ndarray
    variance: np.ndarray
    dof: float


@dataclass
class TsaSnapshot:
    """One update of the TSA stage: everything the diagnosis of it needs (module docstring).

    Attributes:
        stamp_s: Time of the update [s] (node clock).
        status: ``STATUS_*`` code.
        reason: The diagnosis line of a FAULT ("input fault: ..."), STALE ("no encoder data
            for 1.2 s") or COLLECTING ("collecting 3/10 revolutions"); '' when usable.
        rig_id: The TSA stage's rig id.
        lines: Encoder lines per revolution M (= TSA samples per revolution).
        pinion_teeth: N1.
        gear_teeth: N2.
        max_order: Band limit of the statistics [shaft orders] (the chain's max_order).
        revolutions_target: Revolutions the TSA averages when full (N).
        revolutions: Revolutions in it now.
        speed_rpm: Mean pinion speed over them [rpm] (NaN before any).
        tsa: (M,) TSA of TE speed [m/s]; empty unless usable.
        noise_power: (order + 1,) per-order noise power of the TSA from its revolutions
            (``tooth_scores.order_noise_power``) [(m/s)^2]; empty when not computed.
        detection: The long average's statistics; None below its minimum revolutions.
        last_revolution: Number of the newest averaged revolution (-1: none).
        last_revolution_end_s: Rig time at its end [s] (NaN: none).
        recent_pulse_loss: Pulse-loss fraction over the recent window [-].
        counters: The input counters for the diagnosis KeyValues (name -> number).
        held_revolutions: Revolutions the long detection average holds (0: none), for the
            depth's average (``gear_te_monitor.depth_average``).
        depth_revolutions: Revolutions of :attr:`depth_window` (0: none).
        depth_window: (max_order + 1,) complex mean rfft coefficients of the newest
            ``depth_revolutions`` revolutions [m/s], when the depth's rule wants more than
            the TSA's revolutions; empty otherwise.
    """

    stamp_s: float = 0.0
    status: int = STATUS_COLLECTING
    reason: str = ''
    rig_id: str = ''
    lines: int = 0
    pinion_teeth: int = 0
    gear_teeth: int = 0
    max_order: int = 0
    revolutions_target: int = 0
    revolutions: int = 0
    speed_rpm: float = math.nan
    tsa: np.ndarray = field(default_factory=_empty)
    noise_power: np.ndarray = field(default_factory=_empty)
    detection: DetectionStatistics | None = None
    last_revolution: int = -1
    last_revolution_end_s: float = math.nan
    recent_pulse_loss: float = 0.0
    counters: dict = field(default_factory=dict)
    held_revolutions: int = 0
    depth_revolutions: int = 0
    depth_window: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.complex128))

    @property
    def status_name(self) -> str:
        """``ok``, ``collecting``, ``fault``, ``stale`` (``none``: not a TSA)."""
        return STATUS_NAMES.get(self.status, f'unknown ({self.status})')


def _field(values: np.ndarray) -> array:
    return array('d', np.ascontiguousarray(values, dtype=np.float64).tobytes())


def _view(values: Any) -> np.ndarray:
    return np.frombuffer(values, dtype=np.float64) if len(values) else np.zeros(0)


def _complex(re: Any, im: Any) -> np.ndarray:
    return _view(re) + 1j * _view(im) if len(re) else np.zeros(0, dtype=np.complex128)


def context_fields(snap: TsaSnapshot | None) -> dict[str, Any]:
    """The ``gear_msgs/TsaContext`` fields of ``snap`` (None: the empty context, status 0).

    The empty context holds the message defaults (zeros), as an rclpy ``AngleSignal()`` does.

    Arrays as contiguous float64 numpy arrays; the one mapping both the rclpy message
    (:func:`tsa_signal_msg`) and the rosbags record (``typestore.tsa_context_record``) use.
    """
    e = np.zeros(0)
    f: dict[str, Any] = {
        'status': STATUS_NONE, 'reason': '', 'rig_id': '', 'lines': 0, 'pinion_teeth': 0,
        'gear_teeth': 0, 'max_order': 0, 'revolutions_target': 0,
        'pinion_speed_rpm': 0.0, 'tsa': e, 'noise_power': e, 'detect_revolutions': 0,
        'detect_speed_rpm': 0.0, 'detect_window_re': e, 'detect_window_im': e,
        'detect_mean_re': e, 'detect_mean_im': e, 'detect_variance': e,
        'detect_dof': 0.0, 'last_revolution': 0, 'last_revolution_end_s': 0.0,
        'recent_pulse_loss': 0.0, 'counter_names': [], 'counter_values': e,
        'held_revolutions': 0, 'depth_revolutions': 0, 'depth_window_re': e,
        'depth_window_im': e}
    if snap is None:
        return f

    def arr(x: Any) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=np.float64)

    f.update(status=int(snap.status), reason=str(snap.reason), rig_id=str(snap.rig_id),
             lines=int(snap.lines), pinion_teeth=int(snap.pinion_teeth),
             gear_teeth=int(snap.gear_teeth), max_order=int(snap.max_order),
             revolutions_target=int(snap.revolutions_target),
             pinion_speed_rpm=float(snap.speed_rpm), tsa=arr(snap.tsa),
             noise_power=arr(snap.noise_power), last_revolution=int(snap.last_revolution),
             last_revolution_end_s=float(snap.last_revolution_end_s),
             recent_pulse_loss=float(snap.recent_pulse_loss),
             counter_names=[str(k) for k in snap.counters],
             counter_values=arr([float(v) for v in snap.counters.values()]),
             held_revolutions=int(snap.held_revolutions),
             depth_revolutions=int(snap.depth_revolutions),
             depth_window_re=arr(np.real(snap.depth_window)),
             depth_window_im=arr(np.imag(snap.depth_window)))
    d = snap.detection
    if d is not None:
        f.update(detect_revolutions=int(d.revolutions), detect_speed_rpm=float(d.speed_rpm),
                 detect_window_re=arr(d.window_mean.real),
                 detect_window_im=arr(d.window_mean.imag), detect_mean_re=arr(d.mean.real),
                 detect_mean_im=arr(d.mean.imag), detect_variance=arr(d.variance),
                 detect_dof=float(d.dof))
    return f


def tsa_signal_msg(snap: TsaSnapshot, frame_id: str = 'pinion') -> Any:
    """``gear_msgs/AngleSignal`` "tsa" [mm/s] with the snapshot in its ``context``.

    ``values`` is empty when the snapshot has no usable TSA (COLLECTING, FAULT, STALE);
    NaN in the statistics (no speed yet) passes as NaN.
    """
    from gear_msgs.msg import AngleSignal

    msg = AngleSignal()
    msg.header.stamp = stamp_to_time(snap.stamp_s)
    msg.header.frame_id = frame_id
    msg.name, msg.unit = 'tsa', 'mm/s'
    step = 360.0 / snap.lines if snap.lines > 0 else 1.0
    msg.angle_start_deg, msg.angle_step_deg = 0.5 * step, step
    msg.revolutions = int(snap.revolutions)
    msg.values = _field(np.asarray(snap.tsa, dtype=np.float64) * MM_PER_M)
    for name, value in context_fields(snap).items():
        setattr(msg.context, name, _field(value) if isinstance(value, np.ndarray) else value)
    return msg


def tsa_snapshot_from_msg(msg: Any) -> TsaSnapshot | None:
    """The :class:`TsaSnapshot` of a received ``gear/tsa`` (rclpy or rosbags message).

    None when the message carries no context (first-release recordings, or another
    AngleSignal). The TSA is the context's exact copy in m/s (``values`` is mm/s for display).
    """
    c = getattr(msg, 'context', None)
    if c is None or int(c.status) == STATUS_NONE:
        return None
    det = None
    if int(c.detect_revolutions) > 0:
        det = DetectionStatistics(
            int(c.detect_revolutions), float(c.detect_speed_rpm),
            _complex(c.detect_window_re, c.detect_window_im),
            _complex(c.detect_mean_re, c.detect_mean_im), _view(c.detect_variance).copy(),
            float(c.detect_dof))
    values = _view(c.counter_values)
    return TsaSnapshot(
        stamp_s=time_to_stamp(msg.header.stamp), status=int(c.status), reason=str(c.reason),
        rig_id=str(c.rig_id), lines=int(c.lines), pinion_teeth=int(c.pinion_teeth),
        gear_teeth=int(c.gear_teeth), max_order=int(c.max_order),
        revolutions_target=int(c.revolutions_target), revolutions=int(msg.revolutions),
        speed_rpm=float(c.pinion_speed_rpm), tsa=_view(c.tsa).copy(),
        noise_power=_view(c.noise_power).copy(), detection=det,
        last_revolution=int(c.last_revolution),
        last_revolution_end_s=float(c.last_revolution_end_s),
        recent_pulse_loss=float(c.recent_pulse_loss),
        counters={str(k): _counter(float(v)) for k, v in zip(c.counter_names, values)},
        held_revolutions=int(c.held_revolutions), depth_revolutions=int(c.depth_revolutions),
        depth_window=_complex(c.depth_window_re, c.depth_window_im))


def _counter(v: float) -> float | int:
    """Integral counters back as int (the KeyValues print them so), others as float."""
    return int(v) if math.isfinite(v) and v == int(v) and abs(v) < 2**53 else v

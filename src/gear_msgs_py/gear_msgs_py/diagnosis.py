"""The ``DiagnosticArray`` the monitor publishes on ``/gear/diagnosis`` and ``/diagnostics``.

Contract: one ``DiagnosticStatus`` per monitored gearbox, named
``gear_te_monitor: <gearbox name>`` (``gear_te_monitor: <gearbox name> (/rig_a)`` for a
monitor in the namespace ``/rig_a``, so several rigs on the one absolute ``/diagnostics``
stay apart: :func:`status_name`), ``hardware_id`` the rig id, level OK (healthy, or still
collecting: "collecting 4/10 revolutions"), WARN (crack found), ERROR (input fault), STALE
(no data: silence only), a one-line message a person reads, and one ``KeyValue`` per number
whose value is a plain number string (``nan`` where there is no value), keys as in
``CrackEstimate``.

Levels follow diagnostic_msgs' convention: STALE is what diagnostic_aggregator gives an item
that stopped reporting (its analyzers' ``timeout``), so a monitor that is collecting, i.e.
working as it should, reports OK with its progress in the message.

``/gear/diagnosis`` carries every KeyValue at each update; ``/diagnostics`` (the system-wide
topic, read at about 1 Hz by the aggregator and rqt_robot_monitor, diagnostic_updater's
default period) carries the same status with the :data:`ESSENTIAL_KEYS` only
(:func:`essential_status`).
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
import math
import re
from typing import TYPE_CHECKING, Any

from gear_msgs_py.estimate import COLLECTING, CRACK, FAULT, HEALTHY, INT_KEYS, CrackEstimate

if TYPE_CHECKING:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}
STATE_LEVEL = {HEALTHY: OK, CRACK: WARN, FAULT: ERROR, COLLECTING: OK}
STATUS_PREFIX = 'gear_te_monitor: '
ESSENTIAL_KEYS = ('state', 'tooth_id', 'depth_ratio', 'depth_low', 'depth_high',
                  'runner_up_tooth', 'tooth_confidence', 'revolutions', 'pinion_speed_rpm',
                  'pulse_loss_fraction', 'lost_pulses', 'bad_messages', 'curves_ready')
"""The KeyValues ``/diagnostics`` carries (the full set stays on ``/gear/diagnosis``)."""
MA_LEVEL_KEYS = ('ma_baseline_mm_s', 'ma_detect_level_mm_s', 'ma_zone_threshold_mm_s')
"""KeyValues of ``/gear/diagnosis``: the moving average's baseline, detection level and zone
threshold [mm/s] (gear_te_monitor.localiser_levels), for plots of ``/gear/moving_average``."""
_NAMESPACED = re.compile(r'^(?P<gearbox>.*) \((?P<namespace>/[^()\s]+)\)$')


def status_name(gearbox_name: str, namespace: str = '/', prefix: str = STATUS_PREFIX) -> str:
    """The status name of a gearbox monitored in ``namespace`` (the node's namespace).

    ``gear_te_monitor: <gearbox name>`` in the root namespace (the contract's name), and
    ``gear_te_monitor: <gearbox name> (/rig_a)`` in ``/rig_a``. Other nodes of the suite
    that report on ``/diagnostics`` pass their own ``prefix`` (``gear_encoder_bridge: ``).
    """
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return prefix + gearbox_name + (f' ({ns})' if ns else '')


def essential_status(status: DiagnosticStatus) -> DiagnosticStatus:
    """A copy of ``status`` with only the :data:`ESSENTIAL_KEYS` among its values."""
    from diagnostic_msgs.msg import DiagnosticStatus

    keep = set(ESSENTIAL_KEYS)
    return DiagnosticStatus(level=status.level, name=status.name, message=status.message,
                            hardware_id=status.hardware_id,
                            values=[kv for kv in status.values if kv.key in keep])


def number_string(value: float) -> str:
    """Format a number as a plain string that ``float()`` reads back exactly."""
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, int):
        return str(value)
    value = float(value)
    if math.isnan(value):
        return 'nan'
    if math.isinf(value):
        return 'inf' if value > 0 else '-inf'
    if value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return repr(value)


def depth_text(est: CrackEstimate) -> str:
    """The depth part of the one-line message ('' when there is no depth at all).

    ``depth ratio 0.62 (0.57-0.67)`` (the combined estimate and its 90 % interval; CF, IF
    and CLF are one measurement, so their separate values are not repeated here),
    ``depth below 0.25`` (below the curves' resolution), ``depth beyond the model curves
    (>= 1.00)`` (outside the model).
    """
    if math.isfinite(est.depth_ratio):
        text = f'depth ratio {est.depth_ratio:.2f}'
        if math.isfinite(est.depth_low) and math.isfinite(est.depth_high):
            text += f' ({est.depth_low:.2f}-{est.depth_high:.2f})'
        return text
    if math.isfinite(est.depth_high):
        return f'depth below {est.depth_high:.2f}'
    if math.isfinite(est.depth_low):
        return f'depth beyond the model curves (>= {est.depth_low:.2f})'
    return ''


def summary_line(est: CrackEstimate, reason: str = '', teeth: str = '') -> str:
    """The one-line message a person reads.

    For example ``crack on pinion tooth 15, depth ratio 0.62 (0.57-0.67)`` (the combined
    depth and its 90 % interval), ``crack on pinion tooth 15, depth below 0.25``; ``teeth``
    replaces ``tooth <tooth_id>`` when the monitor cannot choose (``tooth 14 or 15``).
    """
    if est.state == CRACK:
        parts = [f'crack on pinion {teeth or f"tooth {est.tooth_id}"}']
        depth = depth_text(est)
        if depth:
            parts.append(depth)
        elif not reason:
            parts.append('no depth estimate')
        return ', '.join(parts) + (f'; {reason}' if reason else '')
    if est.state == HEALTHY:
        return (f'healthy: no localised fault over {est.revolutions} revolutions'
                + (f'; {reason}' if reason else ''))
    if est.state == FAULT:
        return f'input fault: {reason}' if reason else 'input fault'
    return reason or f'collecting {est.revolutions} revolutions'


def diagnosis_status(est: CrackEstimate, gearbox_name: str, hardware_id: str, message: str,
                     level: int | None = None, extra: Mapping[str, float] | None = None,
                     namespace: str = '/') -> DiagnosticStatus:
    """Build one ``diagnostic_msgs/DiagnosticStatus`` for a gearbox.

    Args:
        est: The current estimate; every number in it becomes a ``KeyValue``.
        gearbox_name: Name from the rig description.
        hardware_id: The rig id.
        message: The one-line message (see :func:`summary_line`).
        level: Override of the level derived from ``est.state`` (e.g. STALE when silent).
        extra: More numbers (counters, speeds) to publish as ``KeyValue`` pairs.
        namespace: The monitor's namespace, named in the status name (:func:`status_name`).
    """
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    level = STATE_LEVEL[est.state] if level is None else level
    if level not in LEVEL_NAMES:
        raise ValueError(f'level: {level!r} is not OK, WARN, ERROR or STALE')
    status = DiagnosticStatus()
    status.level = bytes([level])
    status.name = status_name(gearbox_name, namespace)
    status.hardware_id = hardware_id
    status.message = message
    numbers = est.numbers()
    numbers.update(extra or {})
    status.values = [KeyValue(key=k, value=number_string(v)) for k, v in numbers.items()]
    return status


def diagnosis_array(statuses: Iterable[DiagnosticStatus], stamp_s: float) -> DiagnosticArray:
    """Wrap statuses into a ``diagnostic_msgs/DiagnosticArray`` stamped ``stamp_s``."""
    from diagnostic_msgs.msg import DiagnosticArray

    from gear_msgs_py.codecs import stamp_to_time

    arr = DiagnosticArray()
    arr.header.stamp = stamp_to_time(stamp_s)
    arr.status = list(statuses)
    return arr


def parse_status(status: Any) -> dict[str, Any]:
    """Parse a ``DiagnosticStatus`` (rclpy or rosbags, duck-typed) into a plain dict.

    Returns:
        ``{'name', 'gearbox', 'namespace', 'hardware_id', 'level', 'message', 'values'}``
        where ``namespace`` is the monitor's (``/`` in the root namespace, see
        :func:`status_name`) and ``values`` maps each key to a float (int for the integer
        keys).

    Raises:
        ValueError: If a value is not a plain number string.
    """
    level = status.level
    level = level[0] if isinstance(level, (bytes, bytearray)) else int(level)
    values = {}
    for kv in status.values:
        try:
            number = float(kv.value)
        except ValueError:
            raise ValueError(f'KeyValue {kv.key!r}: {kv.value!r} is not a number') from None
        values[kv.key] = int(number) if kv.key in INT_KEYS and math.isfinite(number) else number
    name = status.name
    gearbox = name[len(STATUS_PREFIX):] if name.startswith(STATUS_PREFIX) else name
    namespace = '/'
    match = _NAMESPACED.match(gearbox)
    if match:
        gearbox, namespace = match['gearbox'], match['namespace']
    return {'name': name, 'gearbox': gearbox, 'namespace': namespace,
            'hardware_id': status.hardware_id, 'level': level, 'message': status.message,
            'values': values}


def estimate_from_status(status: Any) -> CrackEstimate:
    """Rebuild the :class:`CrackEstimate` a status carries (the inverse of its KeyValues)."""
    values = parse_status(status)['values']
    return CrackEstimate(**{k: values[k] for k in CrackEstimate().numbers() if k in values})

"""The model's crack signature for the tooth decision, one per operating point (model.md 6.1).

The signature of a crack on tooth 1 is the simulated TSA of TE speed with a crack of depth
:data:`TEMPLATE_DEPTH` on tooth 1 minus the healthy one, both through the same chain as the
curves (:func:`gear_te_monitor.curves_build.simulated_tsa`) with noise-free encoders, one
steady-state revolution each (about 0.1 s for the Table 1 rig). It depends on the speed and
the load (the response of a lightly damped rig rings at its own frequencies), so it is
made for the rig at the measured operating point (``operating_point.rig_at``) and kept in
a small in-process cache keyed by that rig's fingerprint; the rig's
``encoder.index_offset_deg`` places tooth 1 as the simulation does. Imports no ROS code.
"""
from __future__ import annotations

from collections import OrderedDict
import threading
from typing import TYPE_CHECKING

from gear_te_monitor.tooth_scores import SignatureTemplate

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_te_monitor.operating_point import OperatingPoint

TEMPLATE_DEPTH = 0.5
"""Crack depth ratio of the simulated signature: mid-range, so its shape stands for the
depths the monitor localises (0.2 ... 1); the scores are normalised, its size does not
matter."""
CACHE_SIZE = 32
"""Cache entries kept in memory: two per operating point visited (under the rig at it, and
under the base rig with the operating point, so a diagnosis makes no rig copy)."""

_cache: OrderedDict = OrderedDict()
_lock = threading.Lock()


def simulate_template(rig: Rig, max_order: int, depth: float = TEMPLATE_DEPTH
                      ) -> SignatureTemplate:
    """Simulate the tooth-1 signature of ``rig`` (at its operating point) and prepare it.

    Args:
        rig: The rig at the operating point to match (speed, load, preset, index offset).
        max_order: Band of the match, the chain's band limit (orders <= max_order).
        depth: Crack depth ratio simulated on tooth 1.
    """
    from gear_sim.encoder import CounterSettings
    from gear_te_monitor.curves_build import simulated_tsa

    ideal = CounterSettings.ideal()
    cache: dict = {}
    cracked = simulated_tsa(rig, depth, 1, 0, tooth=1, counter=ideal, response_cache=cache)
    healthy = simulated_tsa(rig, 0.0, 1, 0, tooth=1, counter=ideal, response_cache=cache)
    info = {'rig_fingerprint': rig.fingerprint(), 'depth': float(depth),
            'pinion_speed_rpm': rig.operation.pinion_speed_rpm, 'power_w': rig.operation.power}
    return SignatureTemplate.from_signal(cracked - healthy, rig.pinion.teeth, max_order, info)


def template_for(rig: Rig, max_order: int) -> SignatureTemplate:
    """The cached template of ``rig`` (simulated on first use; thread-safe)."""
    key = (rig.fingerprint(), int(max_order))
    with _lock:
        hit = _cache.get(key)
        if hit is not None:
            _cache.move_to_end(key)
            return hit
    made = simulate_template(rig, max_order)
    with _lock:
        _cache[key] = made
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    return made


def template_at(rig: Rig, op: OperatingPoint | None, max_order: int
                ) -> SignatureTemplate | None:
    """The template of ``rig`` at operating point ``op`` (``operating_point.rig_at``).

    None when there is no operating point yet (no revolution) or the model cannot simulate
    it (speed or load out of range): the tooth is then decided by the zone's coverage.
    """
    from gear_te_monitor.operating_point import OperatingPointError, rig_at

    if op is None:
        return None
    key = ('at', rig.fingerprint(), float(op.pinion_speed_rpm), float(op.power_w),
           int(max_order))
    with _lock:
        hit = _cache.get(key)
    if hit is not None:  # no rig copy per diagnosis
        return hit
    try:
        made = template_for(rig_at(rig, op), max_order)
    except (OperatingPointError, ValueError, RuntimeError):
        return None
    with _lock:
        _cache[key] = made
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    return made


def template_order(max_order: int, lines: int) -> int:
    """Highest order of the tooth template and of the TSA's noise power for a band limit.

    The chain's ``max_order`` when it lies within the revolution's spectrum
    (0 < max_order < M/2), else M/2 - 1 (M = ``lines`` samples per revolution).
    """
    return int(max_order) if 0 < int(max_order) < int(lines) // 2 else int(lines) // 2 - 1

"""TsaSnapshot <-> gear/tsa AngleSignal: exact round trips, NaN and empty, rosbags too."""
import math

import numpy as np
import pytest

from gear_msgs_py.tsa_snapshot import (
    STATUS_COLLECTING,
    STATUS_OK,
    DetectionStatistics,
    TsaSnapshot,
    tsa_signal_msg,
    tsa_snapshot_from_msg,
)
from gear_msgs_py.typestore import (
    ANGLE_SIGNAL,
    deserialize_angle_signal,
    gear_typestore,
    tsa_context_record,
)


def full_snapshot() -> TsaSnapshot:
    rng = np.random.default_rng(3)
    k = 170
    det = DetectionStatistics(59, 1000.25, rng.normal(size=177) + 1j * rng.normal(size=177),
                              rng.normal(size=k) + 1j * rng.normal(size=k),
                              rng.uniform(1e-12, 1e-9, k), 2 * 58 * 44.0)
    return TsaSnapshot(
        stamp_s=12.5, status=STATUS_OK, rig_id='paper_table1', lines=512, pinion_teeth=44,
        gear_teeth=59, max_order=176, revolutions_target=10, revolutions=10,
        speed_rpm=999.875, tsa=rng.normal(size=512) * 1e-4 / 3.0,
        noise_power=rng.uniform(0, 1e-10, 177), detection=det, last_revolution=70,
        last_revolution_end_s=4.2, recent_pulse_loss=0.001,
        counters={'lost_pulses': 3, 'speed_ratio': 1.3409090909, 'source_restarts': 0,
                  'pulse_loss_fraction': math.nan},
        held_revolutions=60, depth_revolutions=23,
        depth_window=rng.normal(size=177) + 1j * rng.normal(size=177))


def same(a: TsaSnapshot, b: TsaSnapshot) -> None:
    for name in ('stamp_s', 'status', 'reason', 'rig_id', 'lines', 'pinion_teeth',
                 'gear_teeth', 'max_order', 'revolutions_target', 'revolutions',
                 'last_revolution', 'recent_pulse_loss', 'held_revolutions',
                 'depth_revolutions'):
        assert getattr(a, name) == getattr(b, name), name
    for name in ('speed_rpm', 'last_revolution_end_s'):
        x, y = getattr(a, name), getattr(b, name)
        assert x == y or (math.isnan(x) and math.isnan(y)), name
    np.testing.assert_array_equal(a.tsa, b.tsa)  # exact: the context's m/s copy
    np.testing.assert_array_equal(a.noise_power, b.noise_power)
    np.testing.assert_array_equal(a.depth_window, b.depth_window)
    assert a.counters.keys() == b.counters.keys()
    np.testing.assert_array_equal(list(a.counters.values()), list(b.counters.values()))
    assert (a.detection is None) == (b.detection is None)
    if a.detection is not None:
        d, e = a.detection, b.detection
        assert (d.revolutions, d.speed_rpm, d.dof) == (e.revolutions, e.speed_rpm, e.dof)
        for name in ('window_mean', 'mean', 'variance'):
            np.testing.assert_array_equal(getattr(d, name), getattr(e, name))


def test_round_trip_full_is_exact():
    snap = full_snapshot()
    msg = tsa_signal_msg(snap)
    np.testing.assert_allclose(np.frombuffer(msg.values), snap.tsa * 1e3, rtol=1e-15)
    assert msg.revolutions == 10 and msg.name == 'tsa'
    back = tsa_snapshot_from_msg(msg)
    same(snap, back)
    assert isinstance(back.counters['lost_pulses'], int)


def test_round_trip_collecting_empty_and_nan():
    snap = TsaSnapshot(stamp_s=1.0, status=STATUS_COLLECTING,
                       reason='collecting 3/10 revolutions', rig_id='r', lines=512,
                       pinion_teeth=44, gear_teeth=59, max_order=176, revolutions_target=10,
                       revolutions=3)
    msg = tsa_signal_msg(snap)
    assert len(msg.values) == 0  # dashboards get an empty TSA, not a partial one
    back = tsa_snapshot_from_msg(msg)
    assert math.isnan(back.speed_rpm) and back.detection is None and back.tsa.size == 0
    same(snap, back)


def test_angle_signal_without_context_is_not_a_snapshot():
    from gear_msgs.msg import AngleSignal

    assert tsa_snapshot_from_msg(AngleSignal()) is None


@pytest.mark.parametrize('snap', [full_snapshot(), TsaSnapshot(rig_id='x', lines=8)])
def test_rosbags_record_and_rclpy_agree(snap):
    """A rosbags-written and an rclpy-written gear/tsa decode to the same snapshot."""
    from rclpy.serialization import serialize_message

    store = gear_typestore()
    ros = serialize_message(tsa_signal_msg(snap))
    same(snap, tsa_snapshot_from_msg(deserialize_angle_signal(ros, store)))
    rec = store.types[ANGLE_SIGNAL](
        header=store.types['std_msgs/msg/Header'](
            stamp=store.types['builtin_interfaces/msg/Time'](sec=int(snap.stamp_s),
                                                             nanosec=500_000_000 * 0),
            frame_id='pinion'),
        name='tsa', unit='mm/s', angle_start_deg=0.0, angle_step_deg=1.0,
        revolutions=snap.revolutions, values=np.asarray(snap.tsa) * 1e3,
        context=tsa_context_record(store, snap))
    back = tsa_snapshot_from_msg(deserialize_angle_signal(
        bytes(store.serialize_cdr(rec, ANGLE_SIGNAL)), store))
    back.stamp_s = snap.stamp_s
    same(snap, back)

"""The dashboard's data model: one rig's view built from its messages (ROS-free)."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gear_dashboard.rig_view import Rigs, RigView, Signal, link_from_status
from gear_msgs_py.diagnosis import ERROR, OK, STALE, WARN, parse_status
from gear_msgs_py.estimate import COLLECTING, CRACK, FAULT, HEALTHY, CrackEstimate


def crack(depth: float = 0.8, tooth: int = 15, runner: int = 14) -> CrackEstimate:
    return CrackEstimate(state=CRACK, tooth_id=tooth, runner_up_tooth=runner, depth_ratio=depth,
                         depth_low=depth - 0.05, depth_high=depth + 0.05, revolutions=10,
                         pinion_speed_rpm=1000.0, zone_start_deg=118.0, zone_end_deg=127.0)


def status(name: str, level: int, message: str, **values: float) -> dict:
    """A DiagnosticStatus as the node parses it (gear_msgs_py.diagnosis.parse_status)."""
    kvs = [SimpleNamespace(key=k, value=str(v)) for k, v in values.items()]
    return parse_status(SimpleNamespace(name=name, level=bytes([level]), message=message,
                                        hardware_id='rig', values=kvs))


def test_banner_follows_the_state_and_marks_the_cracked_and_runner_up_tooth() -> None:
    view = RigView('/rig_a', stale_after_s=3.0)
    assert view.snapshot(0.0).banner == 'STALE'  # nothing heard yet
    view.on_status(status('gear_te_monitor: box (/rig_a)', OK, 'collecting 4/10 revolutions',
                          state=COLLECTING, revolutions=4), 1.0)
    snap = view.snapshot(1.5)
    assert (snap.banner, snap.reason, snap.level) == (
        'COLLECTING', 'collecting 4/10 revolutions', OK)
    assert snap.gearbox == 'box' and snap.marked_teeth == (0, 0)
    view.on_crack(crack(), 2.0)
    snap = view.snapshot(2.1)
    assert snap.banner == 'CRACK' and snap.level == WARN
    assert snap.marked_teeth == (15, 14)
    assert snap.reason.startswith('crack on pinion tooth 15, depth ratio 0.80 (0.75-0.85)')
    view.on_crack(CrackEstimate(state=HEALTHY, revolutions=10), 3.0)
    assert view.snapshot(3.0).banner == 'HEALTHY' and view.snapshot(3.0).marked_teeth == (0, 0)
    view.on_status(status('gear_te_monitor: box (/rig_a)', ERROR, 'input fault: gear encoder '
                          'silent', state=FAULT), 4.0)
    snap = view.snapshot(4.0)
    assert (snap.banner, snap.reason, snap.level) == (
        'FAULT', 'input fault: gear encoder silent', ERROR)


def test_stale_when_the_monitor_says_so_and_when_it_falls_silent() -> None:
    view = RigView('/', stale_after_s=3.0)
    view.on_crack(crack(), 10.0)
    # The monitor reports STALE (its encoders silent): the banner says so, no tooth marked.
    view.on_status(status('gear_te_monitor: box', STALE, 'no encoder data for 1.0 s',
                          state=CRACK, tooth_id=15), 11.0)
    snap = view.snapshot(11.0)
    assert snap.banner == 'STALE' and snap.reason == 'no encoder data for 1.0 s'
    assert snap.marked_teeth == (0, 0)
    # The monitor itself stops: STALE after stale_after_s of silence, not before.
    view.on_crack(crack(), 20.0)
    assert view.snapshot(22.9).banner == 'CRACK'
    snap = view.snapshot(23.5)
    assert snap.banner == 'STALE' and snap.level == STALE
    assert snap.reason.startswith('no message from the monitor for 3.5 s')


def test_trend_holds_depth_and_interval_per_update() -> None:
    view = RigView('/')
    for i, q in enumerate((0.5, 0.6, 0.7)):
        view.on_crack(crack(q), float(i))
    view.on_crack(CrackEstimate(state=HEALTHY), 3.0)
    tr = view.snapshot(3.0).trend
    assert tr.shape == (4, 4)
    np.testing.assert_allclose(tr[:3, 1], [0.5, 0.6, 0.7])
    np.testing.assert_allclose(tr[:3, 2], [0.45, 0.55, 0.65])
    np.testing.assert_allclose(tr[:3, 3], [0.55, 0.65, 0.75])
    assert np.isnan(tr[3, 1:]).all()  # a healthy update: a gap in the trend, not a zero


def test_signals_numbers_and_link_text() -> None:
    view = RigView('/')
    ang = np.arange(3600) * 0.1 + 0.05
    view.on_signal('tsa', Signal(ang, np.sin(np.radians(ang)), 'mm/s', 10), 0.0)
    view.on_signal('moving_average', Signal(ang, np.ones(3600), 'mm/s', 10), 0.0)
    with pytest.raises(ValueError):
        view.on_signal('te_speed', Signal(ang, ang), 0.0)
    view.on_status(status('gear_te_monitor: box', OK, 'healthy', state=HEALTHY,
                          pulse_loss_fraction=0.00125, lost_pulses=9, bad_messages=1,
                          ma_zone_threshold_mm_s=1.5), 0.0)
    snap = view.snapshot(0.0)
    assert snap.tsa.values.size == 3600 and snap.moving_average.revolutions == 10
    assert snap.values['ma_zone_threshold_mm_s'] == 1.5
    assert snap.link_text() == 'pulse loss 0.125 %, lost pulses 9, bad messages 1'
    # A bridge's own link report (gear_encoder_bridge: <node> on /diagnostics) takes over.
    link = link_from_status(status('gear_encoder_bridge: live', WARN,
                                   'frames lost: 3 in the last second'))
    view.on_link(link)
    assert view.snapshot(0.0).link_text() == (
        'gear_encoder_bridge: live: frames lost: 3 in the last second')


def test_snapshot_is_a_copy() -> None:
    view = RigView('/')
    view.on_crack(crack(0.5), 0.0)
    snap = view.snapshot(0.0)
    view.on_crack(crack(0.9), 1.0)
    assert snap.estimate.depth_ratio == 0.5 and snap.trend.shape == (1, 4)


def test_rigs_side_by_side_by_namespace() -> None:
    rigs = Rigs(stale_after_s=2.0)
    rigs.update('/rig_b', 'on_crack', CrackEstimate(state=HEALTHY), 0.0)
    rigs.update('/rig_a', 'on_crack', crack(), 0.0)
    v0 = rigs.version
    rigs.update('/rig_a', 'on_crack', crack(0.81), 1.0)
    assert rigs.version == v0 + 1
    snaps = rigs.snapshots(1.0)
    assert [s.namespace for s in snaps] == ['/rig_a', '/rig_b']
    assert [s.banner for s in snaps] == ['CRACK', 'HEALTHY']
    assert math.isclose(snaps[0].estimate.depth_ratio, 0.81)
    assert [s.banner for s in rigs.snapshots(2.5)] == ['CRACK', 'STALE']


def test_a_tsa_without_values_keeps_the_last_one_drawn() -> None:
    # Issue 14: gear/tsa carries no values while COLLECTING or FAULT (its context says why).
    view = RigView('/')
    empty = Signal(np.empty(0), np.empty(0), 'mm/s', 0)
    view.on_signal('tsa', empty, 0.0)
    assert view.snapshot(0.0).tsa is None  # nothing to draw yet
    ang = np.arange(3600) * 0.1 + 0.05
    view.on_signal('tsa', Signal(ang, np.sin(np.radians(ang)), 'mm/s', 10), 1.0)
    view.on_signal('tsa', empty, 2.0)  # a FAULT update after it
    snap = view.snapshot(2.0)
    assert snap.tsa.values.size == 3600 and snap.tsa.revolutions == 10

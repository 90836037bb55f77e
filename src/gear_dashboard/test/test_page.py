"""The page's per-rig panel: what a snapshot puts into the Bokeh models (ROS-free)."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from gear_dashboard.page import RigPanel, client_busy, make_document
from gear_dashboard.pinion import pinion_outline
from gear_dashboard.rig_view import Rigs, Signal
from gear_msgs_py.estimate import CRACK, CrackEstimate
from gear_rig.geometry import contact_zones
from gear_rig.rig import load_rig

OUTLINE = pinion_outline(contact_zones(load_rig().geometry))


def cracked_rig(rigs: Rigs, ns: str = '/rig_a', wrap: bool = False) -> None:
    est = CrackEstimate(state=CRACK, tooth_id=15, runner_up_tooth=16, depth_ratio=0.8,
                        depth_low=0.75, depth_high=0.86, revolutions=10, pinion_speed_rpm=1000,
                        zone_start_deg=355.0 if wrap else 118.0,
                        zone_end_deg=367.0 if wrap else 127.0)
    rigs.update(ns, 'on_crack', est, 1.0)
    ang = np.arange(3600) * 0.1 + 0.05
    rigs.update(ns, 'on_signal', 'tsa', Signal(ang, np.sin(ang)), 1.0)
    rigs.update(ns, 'on_signal', 'moving_average', Signal(ang, np.ones(3600)), 1.0)
    rigs.update(ns, 'on_status', {'gearbox': 'box', 'level': 1, 'message': 'crack on pinion '
                                  'tooth 15', 'values': {'ma_baseline_mm_s': 1.0,
                                                         'ma_detect_level_mm_s': 1.3,
                                                         'ma_zone_threshold_mm_s': 1.1}}, 1.0)


def test_panel_draws_banner_teeth_depth_zone_and_levels() -> None:
    rigs = Rigs()
    cracked_rig(rigs)
    panel = RigPanel('/rig_a', OUTLINE)
    panel.draw(rigs.snapshots(1.0)[0], 0.0)
    assert '>CRACK<' in panel.banner.text and 'crack on pinion tooth 15' in panel.banner.text
    marks = panel.teeth.data['mark']
    assert marks[14] == 'cracked' and marks[15] == 'runner-up' and marks.count('') == 42
    assert 'depth 0.80 (0.75-0.86, 90 %)' in panel.facts.text
    assert '1000 rpm' in panel.facts.text and 'pulse loss' in panel.facts.text
    assert list(panel.trend.data['q']) == [0.8] and list(panel.trend.data['t']) == [1.0]
    assert len(panel.signals.data['tsa']) == 3600
    assert panel.zone.visible and (panel.zone.left, panel.zone.right) == (118.0, 127.0)
    assert not panel.zone_wrap.visible
    assert [s.location for s in panel.levels.values()] == [1.0, 1.3, 1.1]
    # Silence: STALE, no tooth marked, no zone.
    panel.draw(rigs.snapshots(10.0)[0], 0.0)
    assert '>STALE<' in panel.banner.text and panel.teeth.data['mark'].count('') == 44
    assert not panel.zone.visible
    assert 'last known: depth 0.80' in panel.facts.text


def test_trend_streams_only_new_points() -> None:
    rigs = Rigs()
    panel = RigPanel('/', OUTLINE)
    for i in range(5):
        rigs.update('/', 'on_crack', CrackEstimate(state=CRACK, tooth_id=3, depth_ratio=0.1 * i),
                    float(i))
        panel.draw(rigs.snapshots(float(i))[0], 0.0)
    np.testing.assert_allclose(panel.trend.data['q'], [0.0, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(panel.trend.data['t'], [0, 1, 2, 3, 4])
    assert (panel.trend_range.start, panel.trend_range.end) == (0.0, 4.0)


def test_a_zone_through_zero_is_drawn_in_two_parts() -> None:
    rigs = Rigs()
    cracked_rig(rigs, wrap=True)
    panel = RigPanel('/rig_a', OUTLINE)
    panel.draw(rigs.snapshots(1.0)[0], 0.0)
    assert (panel.zone.left, panel.zone.right) == (355.0, 360.0)
    assert panel.zone_wrap.visible and (panel.zone_wrap.left, panel.zone_wrap.right) == (0.0, 7.0)


class FakeDoc:
    """A Bokeh document stand-in: roots, periodic callbacks, one connection's stream."""

    def __init__(self, writing: bool) -> None:
        self.roots, self.callbacks, self.title = [], [], ''
        stream = SimpleNamespace(writing=lambda: writing)
        conn = SimpleNamespace(_socket=SimpleNamespace(ws_connection=SimpleNamespace(
            stream=stream)))
        self.session_context = SimpleNamespace(
            _session=SimpleNamespace(_subscribed_connections=[conn]))

    def add_root(self, model: object) -> None:
        self.roots.append(model)

    def add_periodic_callback(self, fn: object, ms: int) -> None:
        self.callbacks.append((fn, ms))


def test_every_rig_gets_a_column_and_a_busy_client_is_skipped() -> None:
    rigs = Rigs()
    cracked_rig(rigs, '/rig_b')
    build = make_document(rigs, OUTLINE, lambda: 1.0, 0.0, poll_s=0.1)
    doc = FakeDoc(writing=False)
    build(doc)
    assert doc.callbacks[0][1] == 100
    cracked_rig(rigs, '/rig_a')
    doc.callbacks[0][0]()
    names = [c.name for c in doc.roots[0].children]
    assert names == ['rig /rig_a', 'rig /rig_b']  # side by side, sorted by namespace
    busy = FakeDoc(writing=True)
    assert client_busy(busy) and not client_busy(doc)
    make_document(rigs, OUTLINE, lambda: 1.0, 0.0)(busy)
    assert [c.name for c in busy.roots[0].children] == ['waiting']  # its poll was skipped


def test_panel_draws_no_tsa_or_the_last_one_when_the_tsa_has_no_values() -> None:
    # Issue 14: while COLLECTING or FAULT gear/tsa has empty values.
    empty = Signal(np.empty(0), np.empty(0))
    rigs = Rigs()
    rigs.update('/', 'on_signal', 'tsa', empty, 0.0)  # a rig still collecting
    panel = RigPanel('/', OUTLINE, signals_period_s=0.0)  # every draw draws the signals
    panel.draw(rigs.snapshots(0.0)[0], 0.0)
    assert len(panel.signals.data['a']) == len(panel.signals.data['tsa']) == 0
    cracked_rig(rigs, '/')
    rigs.update('/', 'on_signal', 'tsa', empty, 1.5)  # then a FAULT update
    panel.draw(rigs.snapshots(1.5)[0], 0.0)
    assert len(panel.signals.data['a']) == len(panel.signals.data['tsa']) == 3600

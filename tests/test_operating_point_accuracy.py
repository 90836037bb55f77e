"""Depth at the recording's own operating point (issue 9 item 1 acceptance, fixed sample).

make_bag recordings (default noisy chain: 80 MHz counter, 37 ppm, 1 ns jitter; 20
revolutions; tooth 15) at 600, 1000 and 1500 rpm, diagnosed with the default rig file (whose
speed is 1000 rpm) by ``diagnose``'s replay: the pipeline measures the speed, curves are
simulated at that operating point, the final TSA is analysed. Tolerances: the issue's
|depth - truth| <= 0.05 and the exact tooth. The full 3 x 3 grid over several seeds, with the
"before" figures, is ``bench/bench_operating_point.py``.
"""
import pytest

from gear_io.sources import open_recording
from gear_msgs_py.estimate import CRACK
from gear_rig.rig import load_rig
from gear_sim.make_bag import main as make_bag
from gear_te_monitor.cli import curves_for
from gear_te_monitor.depth_average import rule_revolutions
from gear_te_monitor.diagnose import replay
from gear_te_monitor.operating_point import OperatingPoint
from gear_te_monitor.pipeline import MonitorSettings

SETTINGS = MonitorSettings()
SEED = 11
SAMPLE = [(600.0, 0.6, 20), (1000.0, 0.6, 20), (1500.0, 0.6, 20), (600.0, 0.8, 20),
          (1500.0, 0.4, 20), (1500.0, 0.4, 24)]
"""(speed, depth, recorded revolutions). At 1500 rpm the curves are nearly flat below
q = 0.4 (CF 1.621 -> 1.655) and the counter noise is (1.5)^2 times that at 1000 rpm, so the
depth averages ceil(10 * 1.5^2) = 23 revolutions (depth_average.rule_revolutions), or all
the recording holds (19 of a 20-revolution recording); with the paper's 10 most seeds read
"depth below" there (bench/bench_operating_point.py)."""


@pytest.fixture(scope='module')
def rig():
    return load_rig()


@pytest.fixture(scope='module')
def curves_at(rig, tmp_path_factory):
    cache = str(tmp_path_factory.mktemp('op_curves'))
    asked = []

    def get(op):
        asked.append(op)
        curves, path, _ = curves_for(rig, SETTINGS.max_order(rig.pinion.teeth),
                                     SETTINGS.revolutions, cache, progress=False, op=op)
        return curves, path

    get.asked = asked
    return get


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    root = tmp_path_factory.mktemp('op_recordings')

    def make(speed, depth, revolutions):
        out = root / f'rpm{speed:.0f}_q{depth}_{revolutions}'
        assert make_bag([str(out), '--crack-tooth', '15', '--crack-depth', str(depth),
                         '--revolutions', str(revolutions), '--seed', str(SEED),
                         '--speed-rpm', str(speed)]) == 0
        return out

    return make


@pytest.mark.parametrize(('speed', 'depth', 'revolutions'), SAMPLE)
def test_depth_at_the_recordings_speed_within_0_05(rig, curves_at, recording, speed, depth,
                                                   revolutions):
    batches = open_recording(recording(speed, depth, revolutions)).batches()
    run = replay(batches, rig, SETTINGS, progress=False, curves_at=curves_at)
    est = run.analysis.estimate
    wanted = rule_revolutions(speed, SETTINGS.revolutions)
    held = revolutions - 1  # complete revolutions of a make_bag recording
    n_depth = max(SETTINGS.revolutions, min(wanted, held))
    assert run.analysis.depth_average.revolutions == n_depth
    expected = OperatingPoint(speed, rig.operation.power,
                              0 if n_depth == SETTINGS.revolutions else n_depth)
    assert curves_at.asked[-1] == expected
    assert run.operating_point == expected
    assert est.pinion_speed_rpm == pytest.approx(speed, rel=1e-3)
    assert est.power_w == rig.operation.power
    assert est.state == CRACK and est.tooth_id == 15, run.analysis.message
    assert abs(est.depth_ratio - depth) <= 0.05, run.analysis.message

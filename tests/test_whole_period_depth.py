"""Issue 13 between the detection limit and the 10-revolution resolution: a number, unbiased.

With the paper's 10 revolutions at 1000 rpm the crest-factor curves rise out of their noise
only at about q = 0.31 (numbers from 0.38): a crack between the detection limit (0.1) and
there reads "depth below 0.38", or, in the upper tail of the noise, a number 0.07-0.16 high.
Once the long average holds a whole hunting period (59 revolutions), the depth inverts that
window on curves for it (depth_average.PERIOD): the resolution falls to about 0.21.

``make_bag`` recordings (default noisy chain, tooth 15, 70 revolutions: 60 held), diagnosed
as ``diagnose`` does (curves at the recording's operating point and average): every one
gives a number within issue 13's 0.07 (about four spreads of 0.015-0.019 there), and the
90 % interval holds the truth in at least 3 of 4 (binomial at 0.9: 95 %).
"""
import math

import pytest

from gear_io.sources import open_recording
from gear_msgs_py.estimate import CRACK
from gear_rig.rig import load_rig
from gear_sim.make_bag import main as make_bag
from gear_te_monitor.cli import curves_for
from gear_te_monitor.diagnose import replay
from gear_te_monitor.pipeline import MonitorSettings

SETTINGS = MonitorSettings()
CASES = [(0.2, 31), (0.2, 32), (0.28, 31), (0.28, 32)]
"""(depth, seed): under the 10-revolution resolution 0.38, over the whole-period one 0.21."""
TOLERANCE = 0.07
"""Issue 13: the depth trend within 0.07 wherever the depth is above the detection limit."""


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    rig = load_rig()
    cache = str(tmp_path_factory.mktemp('period_curves'))
    root = tmp_path_factory.mktemp('period_recordings')

    def curves_at(op):
        curves, path, _ = curves_for(rig, SETTINGS.max_order(rig.pinion.teeth),
                                     SETTINGS.revolutions, cache, progress=False, op=op)
        return curves, path

    out = []
    for depth, seed in CASES:
        bag = root / f'q{depth}_{seed}'
        assert make_bag([str(bag), '--crack-tooth', '15', '--crack-depth', str(depth),
                         '--revolutions', '70', '--seed', str(seed)]) == 0
        out.append((depth, replay(open_recording(bag).batches(), rig, SETTINGS,
                                  progress=False, curves_at=curves_at)))
    return out


def test_the_depth_reads_the_whole_period_on_its_own_curves(runs):
    for _, run in runs:
        avg = run.analysis.depth_average
        assert (avg.method, avg.revolutions, avg.curves_revolutions) == ('period', 59, 59)
        assert run.operating_point.depth_revolutions == 59


def test_below_the_short_resolution_a_number_within_0_07(runs):
    held = 0
    for depth, run in runs:
        est = run.analysis.estimate
        assert est.state == CRACK and est.tooth_id == 15, run.analysis.message
        assert math.isfinite(est.depth_ratio), run.analysis.message
        assert abs(est.depth_ratio - depth) <= TOLERANCE, run.analysis.message
        held += est.depth_low <= depth <= est.depth_high
    assert held >= 3, [r.analysis.message for _, r in runs]

"""Depth behind encoder graduation errors (issue 10 item 3; model.md 6 "Graduation errors").

Both encoders carry a graduation error of 5e-6 rad rms (the same encoders in every
recording: the pattern is drawn from the encoders' own seed). A healthy 120-revolution
make_bag recording of them is calibrated by the ``calibrate`` CLI (seed 3; its fit reads
``poor``: the pattern is pinion-synchronous content the model lacks), then recordings of
other seeds are diagnosed by ``diagnose``'s replay with the calibrated rig and the
118-revolution (two hunting periods) detection: the depth inverts the baseline-corrected TSA
model(0) + (x_long - x_baseline) against the model's own curves for the same averaging
(depth_average). Tolerances are the issue's: healthy stays healthy; a 0.4-deep crack on
tooth 15 is found on tooth 15 with |depth - 0.4| <= 0.07. Without the baseline the
pattern is reported as a pattern, never a crack with a depth.
"""
import pytest

from gear_io.sources import open_recording
from gear_msgs_py.estimate import CRACK, HEALTHY
from gear_rig.rig import load_rig
from gear_sim.make_bag import main as make_bag
from gear_te_monitor.calibrate_cli import main as calibrate
from gear_te_monitor.cli import curves_for
from gear_te_monitor.depth_average import CORRECTED
from gear_te_monitor.diagnose import replay
from gear_te_monitor.pipeline import MonitorSettings

GRADUATION = 5e-6
REVOLUTIONS = 120
SETTINGS = MonitorSettings()  # the default long average: 118 revolutions behind a baseline
CAL_SEED = 3


@pytest.fixture(scope='module')
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp('graduation_depth')
    rig_file = root / 'graduated.yaml'
    rig_file.write_text(load_rig().with_values(
        {'encoder.graduation_error': GRADUATION}).to_yaml())

    def record(name, depth, seed):
        out = root / name
        if out.exists():  # made by an earlier test of this module
            return out
        assert make_bag([str(out), '--crack-tooth', '15', '--crack-depth', str(depth),
                         '--revolutions', str(REVOLUTIONS), '--seed', str(seed),
                         '--rig', str(rig_file)]) == 0
        return out

    cal_file = root / 'cal.yaml'
    assert calibrate([str(record('healthy_cal', 0.0, CAL_SEED)), '--out', str(cal_file),
                      '--rig', str(rig_file)]) == 0
    cache = str(root / 'cache')

    def diagnose(recording, rig):
        def curves_at(op):
            curves, path, _ = curves_for(rig, SETTINGS.max_order(rig.pinion.teeth),
                                         SETTINGS.revolutions, cache, progress=False, op=op)
            return curves, path

        return replay(open_recording(recording).batches(), rig, SETTINGS, progress=False,
                      curves_at=curves_at).analysis

    return load_rig(rig_file), load_rig(cal_file), record, diagnose


@pytest.mark.parametrize('seed', [21, 22])
def test_a_0_4_crack_behind_the_pattern_gets_its_tooth_and_depth(setup, seed):
    _, cal, record, diagnose = setup
    a = diagnose(record(f'cracked_{seed}', 0.4, seed), cal)
    assert a.depth_average.method == CORRECTED
    assert a.estimate.state == CRACK and a.estimate.tooth_id == 15, a.message
    assert abs(a.estimate.depth_ratio - 0.4) <= 0.07, a.message


def test_a_healthy_gear_behind_the_pattern_stays_healthy(setup):
    _, cal, record, diagnose = setup
    a = diagnose(record('healthy_24', 0.0, 24), cal)
    assert a.estimate.state == HEALTHY, a.message


def test_without_the_baseline_the_pattern_is_not_a_crack_with_a_depth(setup):
    graduated, _, record, diagnose = setup
    a = diagnose(record('cracked_21', 0.4, 21), graduated)
    assert a.depth_average.method != CORRECTED
    assert a.estimate.state != CRACK, a.message
    assert 'calibrate' in a.message

"""The monitor's chain on recordings made with gear_sim's make_bag (issue 4 acceptance).

Every recording: the default encoder chain (80 MHz counter, 37 ppm offset, 1 ns jitter),
20 revolutions, read back through gear_encoder_bridge's recording sources, and diagnosed by
MonitorPipeline over the last 10 revolutions with curves built by the same chain (other
noise seeds). Tolerances: the tooth id must be exact; the depth within 0.05 (the issue's
figure; the seed-to-seed spread of the band-limited CF/IF/CLF estimates is about 0.01).
"""
import pytest

from gear_io.sources import open_recording
from gear_msgs_py.estimate import COLLECTING, CRACK, HEALTHY
from gear_rig.rig import load_rig
from gear_sim.make_bag import main as make_bag
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

SETTINGS = MonitorSettings()


@pytest.fixture(scope='module')
def rig():
    return load_rig()


@pytest.fixture(scope='module')
def curves(default_curves):
    return default_curves


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('recordings')
    made = {}

    def bag(tooth=15, depth=0.0, seed=0, *extra):
        key = (tooth, depth, seed, extra)
        if key not in made:
            out = root / f'bag{len(made)}'
            args = [str(out), '--crack-tooth', str(tooth), '--crack-depth', str(depth),
                    '--revolutions', '20', '--seed', str(seed), *map(str, extra)]
            assert make_bag(args) == 0
            made[key] = out
        return made[key]

    return bag


def diagnose(path, rig, curves):
    pipe = MonitorPipeline(rig, SETTINGS, curves)
    for _, batch in open_recording(path).batches():
        pipe.feed(batch)
    return pipe, pipe.evaluate()


@pytest.mark.parametrize('tooth', [1, 15, 44])
@pytest.mark.parametrize('depth', [0.4, 0.6, 0.8, 1.0])
def test_tooth_is_exact(bags, rig, curves, tooth, depth):
    _, a = diagnose(bags(tooth, depth, seed=tooth), rig, curves)
    assert a.estimate.state == CRACK, a.message
    assert a.estimate.tooth_id == tooth, a.message
    # The corrected zone lies inside the tooth's contact zone widened by w/2 (check 13).
    zone = rig.geometry.w * (tooth - 1)
    span = rig.geometry.contact_span
    half = rig.geometry.w / 2
    import math
    lo, hi = math.radians(a.estimate.zone_start_deg), math.radians(a.estimate.zone_end_deg)
    lo_rel = (lo - zone + half) % (2 * math.pi)
    assert lo_rel + (hi - lo) <= span + 2 * half + 1e-9


@pytest.mark.parametrize('seed', [1, 2, 3, 4, 5])
def test_healthy_reports_healthy_with_no_zone(bags, rig, curves, seed):
    _, a = diagnose(bags(15, 0.0, seed), rig, curves)
    assert a.estimate.state == HEALTHY, a.message
    assert a.estimate.tooth_id == 0
    assert a.estimate.zone_start_deg != a.estimate.zone_start_deg  # NaN: no zone


@pytest.mark.parametrize('depth', [0.5, 0.6, 0.8, 1.0])
def test_depth_within_0_05(bags, rig, curves, depth):
    _, a = diagnose(bags(15, depth, seed=11), rig, curves)
    assert a.estimate.state == CRACK, a.message
    assert abs(a.estimate.depth_ratio - depth) <= 0.05, a.message


def test_random_pulse_loss_still_gives_the_tooth(bags, rig, curves):
    pipe, a = diagnose(bags(15, 0.8, 21, '--drop-pulses', 0.001), rig, curves)
    counters = pipe.counters()
    assert counters['lost_pulses'] > 0 and counters['dropped_revolutions'] > 0
    assert a.estimate.state == CRACK and a.estimate.tooth_id == 15, a.message


@pytest.mark.parametrize('amplitude', [0.05, -0.05])
def test_speed_ramp_gives_no_false_crack(bags, rig, curves, amplitude):
    # s(t) = 1 + a sin(2 pi t / 2.4 s): over the averaged revolutions 10..19 (0.6..1.2 s)
    # the speed ramps monotonically by 5 % (from 1 + a back to 1).
    # Issue 11 item 4: a TSA never spans an operating-point change (4 rpm from its mean
    # speed), so the average restarts along the ramp: no diagnosis, and never a crack.
    path = bags(15, 0.0, 31, '--speed-fluctuation', amplitude, '--fluctuation-period', 2.4)
    pipe, a = diagnose(path, rig, curves)
    assert pipe.counters()['speed_restarts'] > 0  # the ramp was seen
    assert a.estimate.state in (HEALTHY, COLLECTING), a.message
    assert a.estimate.state == HEALTHY or a.message.startswith('speed changed'), a.message

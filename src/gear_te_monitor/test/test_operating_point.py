"""Operating point of the depth curves: binning, rig_at, and the live monitor's switching rule.

The switching tests drive a real MonitorPipeline with make_bag recordings at 1000 and 1500
rpm and a fake loader (the curves handed over are stand-ins built once at a coarse grid), so
no thread and no ROS graph is involved.
"""
import math

import pytest

from gear_io.sources import open_recording
from gear_msgs_py.estimate import CRACK
from gear_rig.rig import load_rig
from gear_sim.make_bag import main as make_bag
from gear_te_monitor.curves import build_curves
from gear_te_monitor.operating_point import (
    MAX_SPEED_RPM,
    MIN_SPEED_RPM,
    SPEED_BIN_RPM,
    SPEED_HYSTERESIS_RPM,
    CurvesFollower,
    OperatingPoint,
    OperatingPointError,
    choose_operating_point,
    keeps_curves,
    nominal_operating_point,
    resolve_power,
    rig_at,
    speed_bin,
)
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

RIG = load_rig()
SETTINGS = MonitorSettings()


# --------------------------------------------------------------------------- binning


def test_bins_are_multiples_of_the_width_and_common_speeds_are_centres():
    for n in (600.0, 1000.0, 1500.0):
        assert speed_bin(n) == n
    assert speed_bin(1002.4) == 1000.0 and speed_bin(1002.6) == 1005.0
    assert speed_bin(997.6) == 1000.0 and speed_bin(997.4) == 995.0
    # a measured speed never lies more than half a bin from its bin's centre
    for i in range(2000):
        n = 300.0 + 0.731 * i
        assert abs(speed_bin(n) - n) <= SPEED_BIN_RPM / 2 + 1e-9
    assert math.isnan(speed_bin(math.nan)) and math.isnan(speed_bin(-5.0))


def test_hysteresis_keeps_curves_across_a_bin_edge_but_not_beyond():
    op = OperatingPoint(1000.0, 2700.0)
    edge = SPEED_BIN_RPM / 2 + SPEED_HYSTERESIS_RPM
    assert keeps_curves(op, 1000.0 + edge - 1e-6, 2700.0)
    assert keeps_curves(op, 1000.0 - edge + 1e-6, 2700.0)
    assert not keeps_curves(op, 1000.0 + edge + 1e-3, 2700.0)
    assert not keeps_curves(op, 1000.0, 2000.0)  # another load is another operating point
    assert not keeps_curves(None, 1000.0, 2700.0)
    # the bin edge at 1002.5: the current curves stay, a fresh choice takes the bin
    assert choose_operating_point(op, 1003.0, 2700.0) == op
    assert choose_operating_point(None, 1003.0, 2700.0) == OperatingPoint(1005.0, 2700.0)
    assert choose_operating_point(op, 1500.2, 2700.0) == OperatingPoint(1500.0, 2700.0)


def test_the_binning_budget_is_what_the_docstring_measured():
    # Measured worst sensitivity 0.0019 per rpm (module docstring, bench section 2): the
    # largest mismatch the bins allow must cost < 0.01 in depth.
    assert (SPEED_BIN_RPM / 2 + SPEED_HYSTERESIS_RPM) * 0.0019 < 0.01


# --------------------------------------------------------------------------- rig_at


def test_rig_at_is_a_validated_copy_with_its_own_fingerprint():
    fast = rig_at(RIG, OperatingPoint(1500.0, 2000.0))
    assert fast.operation.pinion_speed_rpm == 1500.0 and fast.operation.power == 2000.0
    assert fast.fingerprint() != RIG.fingerprint()
    assert RIG.operation.pinion_speed_rpm == 1000.0  # the original is untouched
    assert fast.pinion == RIG.pinion and fast.model == RIG.model
    assert rig_at(RIG, nominal_operating_point(RIG)) is RIG
    assert rig_at(RIG, OperatingPoint(1500.0, 2700.0)).fingerprint() != fast.fingerprint()


@pytest.mark.parametrize('op', [OperatingPoint(150.0, 2700.0), OperatingPoint(0.0, 2700.0),
                                OperatingPoint(MAX_SPEED_RPM * 1.01, 2700.0),
                                OperatingPoint(math.nan, 2700.0),
                                OperatingPoint(1000.0, -1.0), OperatingPoint(1000.0, math.inf),
                                OperatingPoint(1000.0, 1e12)])
def test_rig_at_refuses_what_the_model_cannot_simulate(op):
    with pytest.raises(OperatingPointError) as err:
        rig_at(RIG, op)
    assert '\n' not in str(err.value) and ('speed' in str(err.value) or 'power' in str(err.value))


def test_the_speed_range_matches_the_simulator():
    from gear_sim.scenario import MAX_SPEED_RPM as SIM_MAX
    from gear_sim.scenario import MIN_SPEED_RPM as SIM_MIN

    assert MAX_SPEED_RPM == SIM_MAX and MIN_SPEED_RPM == SIM_MIN
    assert MIN_SPEED_RPM > 150.0  # the steady state fails at 150 rpm (module docstring)


def test_power_override_zero_or_negative_means_the_rigs():
    assert resolve_power(RIG, None) == resolve_power(RIG, 0.0) == RIG.operation.power
    assert resolve_power(RIG, -3.0) == RIG.operation.power
    assert resolve_power(RIG, 1800.0) == 1800.0
    for bad in (math.nan, math.inf, 1e12, 0.5):
        with pytest.raises(OperatingPointError):
            resolve_power(RIG, bad)


# --------------------------------------------------------------------------- switching


@pytest.fixture(scope='module')
def recordings(tmp_path_factory):
    root = tmp_path_factory.mktemp('op_recordings')
    out = {}
    for speed in (1000, 1500):
        path = root / f'rpm{speed}'
        assert make_bag([str(path), '--crack-tooth', '15', '--crack-depth', '0.6',
                         '--revolutions', '12', '--seed', '7', '--speed-rpm', str(speed)]) == 0
        out[speed] = [b for _, b in open_recording(path).batches()]
    return out


@pytest.fixture(scope='module')
def stand_in_curves():
    """Curves on a coarse grid, one seed: stand-ins, only their identity matters here."""
    return {n: build_curves(rig_at(RIG, OperatingPoint(float(n), 2700.0)), 176,
                            depths=(0.0, 0.25, 0.5, 0.75, 1.0), seeds=(1,))
            for n in (1000, 1500)}


class FakeLoader:
    """Records requests; the test decides when each finishes."""

    def __init__(self):
        self.jobs = []

    def request(self, load, on_ready=None, on_failed=None):
        self.jobs.append((load, on_ready, on_failed))

    def finish_newest(self):
        load, on_ready, _ = self.jobs[-1]
        on_ready(load(), 0.0)


def test_a_speed_change_switches_curves_and_says_so_meanwhile(recordings, stand_in_curves):
    loader = FakeLoader()
    built = []

    def load_for(op):
        built.append(op)
        return stand_in_curves[int(op.pinion_speed_rpm)]

    follower = CurvesFollower(loader, load_for)
    pipe = MonitorPipeline(RIG, SETTINGS)
    assert follower.follow(pipe) == OperatingPoint(1000.0, 2700.0)  # start: the rig file's
    loader.finish_newest()
    for b in recordings[1000]:
        pipe.feed(b)
    assert follower.follow(pipe) is None  # 1000 rpm measured: the curves in use serve
    a = pipe.evaluate()
    assert a.estimate.state == CRACK and math.isfinite(a.estimate.depth_ratio), a.message
    assert a.estimate.power_w == 2700.0

    for b in recordings[1500]:  # the source restarts at 1500 rpm
        pipe.feed(b)
    pipe.finish()  # the recording ends: its last revolution is averaged too
    assert pipe.speed_rpm == pytest.approx(1500.0, abs=0.5)
    # 1500 rpm: the depth averages what the stream holds (11 of the 23 the speed asks for,
    # depth_average.rule_revolutions), so the curves are those of an 11-revolution TSA
    wanted = OperatingPoint(1500.0, 2700.0, depth_revolutions=pipe.detector.count)
    assert pipe.detector.count == 11
    assert follower.follow(pipe) == wanted
    assert follower.follow(pipe) is None  # requested once, not on every update
    a = pipe.evaluate()  # the 1000 rpm curves are still loaded but must not be used
    assert a.estimate.state == CRACK and a.estimate.tooth_id == 15
    assert math.isnan(a.estimate.depth_ratio)
    assert all(math.isnan(getattr(a.estimate, 'depth_' + k)) for k in a.indicators)
    assert 'depth: curves for 1500 rpm not ready yet' in a.message
    loader.finish_newest()
    assert pipe.curves is stand_in_curves[1500] and pipe.curves_op.pinion_speed_rpm == 1500.0
    a = pipe.evaluate()
    assert math.isfinite(a.estimate.depth_ratio) and 'not ready' not in a.message
    assert built == [OperatingPoint(1000.0, 2700.0), wanted]


def test_a_power_change_requests_curves_for_the_new_load(recordings, stand_in_curves):
    loader = FakeLoader()
    follower = CurvesFollower(loader, lambda op: stand_in_curves[1000])
    pipe = MonitorPipeline(RIG, SETTINGS)
    follower.follow(pipe)
    loader.finish_newest()
    for b in recordings[1000]:
        pipe.feed(b)
    assert math.isfinite(pipe.evaluate().estimate.depth_ratio)
    pipe.settings = MonitorSettings(power_w=2000.0)
    assert follower.follow(pipe) == OperatingPoint(1000.0, 2000.0)
    a = pipe.evaluate()
    assert math.isnan(a.estimate.depth_ratio)
    assert 'depth: curves for 1000 rpm, 2000 W not ready yet' in a.message
    loader.finish_newest()
    a = pipe.evaluate()
    assert math.isfinite(a.estimate.depth_ratio) and a.estimate.power_w == 2000.0


def test_curves_given_without_an_operating_point_serve_only_the_rig_files_speed(
        recordings, stand_in_curves):
    pipe = MonitorPipeline(RIG, SETTINGS, stand_in_curves[1000])  # as built for RIG
    for b in recordings[1500]:
        pipe.feed(b)
    a = pipe.evaluate()
    assert math.isnan(a.estimate.depth_ratio)
    assert 'curves for 1500 rpm not ready yet' in a.message


def test_a_speed_outside_the_models_range_gives_no_curves_and_says_why(stand_in_curves):
    pipe = MonitorPipeline(RIG, SETTINGS, stand_in_curves[1000])
    pipe._speeds.append(150.0 * 2 * math.pi / 60)  # as a 150 rpm revolution would record it
    curves, op, note = pipe.depth_curves()
    assert curves is None and op is None
    assert 'no curves' in note and '150.0 rpm is outside' in note
    follower = CurvesFollower(FakeLoader(), lambda op: stand_in_curves[1000])
    assert follower.follow(pipe) is None  # nothing to request
    pipe._speeds[-1] = 198.0 * 2 * math.pi / 60  # its bin, 200 rpm, can be simulated
    assert 'curves for 200 rpm not ready yet' in pipe.depth_curves()[2]

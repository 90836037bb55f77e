"""MonitorPipeline: states, input faults and restarts on synthetic encoder batches."""
import math

import numpy as np
import pytest

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.estimate import (
    COLLECTING,
    FAULT,
    FLAG_FLAT,
    FLAG_HIGH,
    FLAG_INVALID,
    FLAG_LOW,
    FLAG_OK,
    HEALTHY,
    CrackEstimate,
)
from gear_rig.rig import load_rig
from gear_te_monitor.estimator import DepthEstimate
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings, depth_note, fill_depth

LINES = 3600


@pytest.fixture(scope='module')
def rig():
    return load_rig()


def rigid_batches(revolutions, ratio=44 / 59, rpm=1000.0, size=1800, first_rev=0,
                  wobble=0.0):
    """Batches of a rigid pair at constant speed: gear angle = ratio x pinion angle.

    ``wobble`` adds a 3rd-shaft-order pinion speed modulation (relative amplitude) so the
    TE speed is not identically zero.
    """
    omega = rpm * 2 * math.pi / 60
    n_p = revolutions * LINES
    k = np.arange(first_rev * LINES, first_rev * LINES + n_p + 1)
    theta = k * 2 * math.pi / LINES
    t_p = (theta + wobble / 3 * np.sin(3 * theta)) / omega
    n_g = int(n_p * ratio) - 2
    kg = np.arange(int(first_rev * LINES * ratio) + 1, int(first_rev * LINES * ratio) + n_g)
    theta_g = kg * 2 * math.pi / LINES / ratio  # pinion angle when gear edge kg passes
    t_g = (theta_g + wobble / 3 * np.sin(3 * theta_g)) / omega
    out = []
    for enc, kk, tt in (('pinion', k, t_p), ('gear', kg, t_g)):
        for i in range(0, kk.size - 1, size):
            j = min(i + size, kk.size - 1)
            out.append((tt[i], EncoderBatch(enc, LINES, int(kk[i]), float(tt[i]),
                                            np.diff(tt[i:j + 1]))))
    return [b for _, b in sorted(out, key=lambda x: x[0])]


def run(rig, batches, **settings):
    pipe = MonitorPipeline(rig, MonitorSettings(**settings))
    for b in batches:
        pipe.feed(b)
    return pipe, pipe.evaluate()


def test_collecting_until_the_average_is_full(rig):
    pipe, a = run(rig, rigid_batches(5, wobble=1e-4))
    assert a.estimate.state == COLLECTING
    assert a.message == f'collecting {pipe.accumulator.count}/10 revolutions'
    assert 1 <= pipe.accumulator.count < 10


def test_rigid_pair_is_healthy_with_the_right_speed(rig):
    pipe, a = run(rig, rigid_batches(14, wobble=1e-4))
    assert a.estimate.state == HEALTHY, a.message
    assert a.estimate.pinion_speed_rpm == pytest.approx(1000.0, rel=1e-9)
    assert a.estimate.revolutions == 10


def test_perfectly_rigid_pair_is_healthy_and_an_all_zero_tsa_does_not_crash(rig):
    from gear_rig.geometry import contact_zones
    from gear_te_monitor.pipeline import analyse

    _, a = run(rig, rigid_batches(12))
    assert a.estimate.state == HEALTHY  # TE at rounding level (1e-11 m/s)
    z = analyse(np.zeros(LINES), 44, contact_zones(rig.geometry), MonitorSettings(), None,
                10, 1000.0)
    assert z.estimate.state == HEALTHY and math.isnan(z.estimate.crest_factor)


def test_speed_ratio_contradicting_the_teeth_is_a_fault(rig):
    # 16 revolutions (0.96 s) of the pinion plus the gear at a 45/59 ratio: 2.3 % off.
    _, a = run(rig, rigid_batches(20, ratio=45 / 59, wobble=1e-4))
    assert a.estimate.state == FAULT
    assert 'speed ratio' in a.message and '59/44' in a.message


def test_persistent_pulse_loss_is_a_fault(rig):
    batches = rigid_batches(20, wobble=1e-4, size=100)
    pipe = MonitorPipeline(rig, MonitorSettings())
    states = []
    rng = np.random.default_rng(0)
    for i, b in enumerate(batches):
        if i > 40 and rng.random() < 0.03:  # lose 3 % of the batches after a good start
            continue
        pipe.feed(b)
        if i % 50 == 0:
            states.append(pipe.evaluate())
    last = pipe.evaluate()
    assert last.estimate.state == FAULT, last.message
    assert 'persistent pulse loss' in last.message


def test_lines_mismatch_is_a_fault(rig):
    bad = [EncoderBatch(b.encoder_id, 1000, b.first_pulse_index, b.stamp_s, b.intervals)
           for b in rigid_batches(3)]
    _, a = run(rig, bad)
    assert a.estimate.state == FAULT and '1000 lines' in a.message


def test_source_restart_restarts_the_average(rig):
    pipe = MonitorPipeline(rig, MonitorSettings())
    for b in rigid_batches(30, wobble=1e-4):
        pipe.feed(b)
    assert pipe.accumulator.count == 10
    for b in rigid_batches(4, wobble=1e-4):  # the source came back and counts from 0
        pipe.feed(b)
    assert pipe.source_restarts == 1
    assert pipe.accumulator.count < 4
    assert pipe.counters()['source_restarts'] == 1


def test_depth_fields_and_note_from_the_estimate():
    keys = ('crest_factor', 'impulse_factor', 'clearance_factor', 's_r', 's_alpha')
    top = DepthEstimate(depth={k: 1.0 for k in keys}, flags={k: 'high' for k in keys},
                        depth_ratio=1.0, depth_ratio_all5=math.nan, depth_low=0.97,
                        depth_high=1.0)
    assert 'lower bound' in depth_note(top)
    est = CrackEstimate()
    fill_depth(est, top)
    assert (est.depth_ratio, est.depth_low, est.depth_high) == (1.0, 0.97, 1.0)
    assert est.depth_flag_crest_factor == FLAG_HIGH and est.depth_crest_factor == 1.0
    flags = dict(zip(keys, ('ok', 'low', 'invalid', 'flat', 'ok'), strict=True))
    ok = DepthEstimate(depth={k: 0.5 for k in keys}, flags=flags, depth_ratio=0.5,
                       depth_ratio_all5=0.5, depth_low=0.45, depth_high=0.55)
    assert depth_note(ok) == ''
    fill_depth(est, ok)
    assert [getattr(est, 'depth_flag_' + k) for k in keys] == [
        FLAG_OK, FLAG_LOW, FLAG_INVALID, FLAG_FLAT, FLAG_OK]
    assert est.depth_mean_all == 0.5

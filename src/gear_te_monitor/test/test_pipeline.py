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


def ratio_step_batches(t_end, t_bad, t_good, gear_gain=1.03, rpm=1000.0, size=1800,
                       pinion_gain=1.0):
    """(end time, batch) of a rigid pair with a ratio error, in time order.

    The gear turns ``gear_gain`` times too fast between ``t_bad`` and ``t_good`` [s]; pulse
    indices stay contiguous. ``pinion_gain`` scales the speed of both shafts over the same
    stretch (a speed step with the right ratio when ``gear_gain`` equals it).
    """
    omega = rpm * 2 * math.pi / 60
    ratio = 44 / 59
    knots_t = np.array([0.0, t_bad, t_good, t_end])

    def edge_times(gain, scale, first):
        # Shaft angle as a piecewise-linear function of time, inverted at the edges.
        angle = np.r_[0.0, np.cumsum(np.diff(knots_t) * np.array([1.0, gain, 1.0]))]
        angle *= omega * scale
        n = int(angle[-1] / (2 * math.pi) * LINES)
        return np.interp(np.arange(first, n) * 2 * math.pi / LINES, angle, knots_t)

    t_p = edge_times(pinion_gain, 1.0, 0)
    t_g = edge_times(gear_gain, ratio, 1)
    out = []
    for enc, tt, k0 in (('pinion', t_p, 0), ('gear', t_g, 1)):
        for i in range(0, tt.size - 1, size):
            j = min(i + size, tt.size - 1)
            out.append((tt[j], EncoderBatch(enc, LINES, k0 + i, float(tt[i]),
                                            np.diff(tt[i:j + 1]))))
    return [(t, b) for t, b in sorted(out, key=lambda x: x[0])]


def states_over_time(rig, timed_batches, every_s=0.1):
    """(rig time, state, message) of a diagnosis every ``every_s`` of rig time."""
    pipe = MonitorPipeline(rig, MonitorSettings())
    out, next_t = [], every_s
    for t, b in timed_batches:
        pipe.feed(b)
        if t >= next_t:
            a = pipe.evaluate(t)
            out.append((t, a.estimate.state, a.message))
            next_t = t + every_s
    return out


def test_ratio_error_after_long_good_data_is_a_fault_within_2_s_and_clears(rig):
    # Issue 11 item 2: 115 s of good data, then the gear 3 % too fast (3x the tolerance)
    # for 5 s, then good again. Totals since start saw 0.13 %: no FAULT, tooth named.
    t_bad, t_good = 115.0, 120.0
    seq = states_over_time(rig, ratio_step_batches(124.0, t_bad, t_good))
    before = [s for t, s, _ in seq if 2.0 < t < t_bad]
    assert before and all(s != FAULT for s in before)  # (a rigid pair: TE at rounding level)
    faults = [t for t, s, m in seq if s == FAULT and 'speed ratio' in m]
    assert faults and t_bad <= faults[0] <= t_bad + 2.0, faults[:3]
    during = [s for t, s, _ in seq if t_bad + 2.0 <= t < t_good]
    assert during and all(s == FAULT for s in during)
    after = [s for t, s, _ in seq if t >= t_good + 2.0]
    assert after and all(s == HEALTHY for s in after), after


def test_a_speed_step_with_the_right_ratio_is_no_ratio_fault(rig):
    # The recent window must not mistake a speed change for a ratio error: 1000 -> 1500
    # -> 1000 rpm, both shafts together (the window is common to both encoders).
    seq = states_over_time(rig, ratio_step_batches(8.0, 3.0, 5.0, gear_gain=1.5,
                                                   pinion_gain=1.5), every_s=0.05)
    assert len(seq) > 100
    assert not any('speed ratio' in m for _, _, m in seq), [m for _, _, m in seq
                                                             if 'speed ratio' in m][:2]


def test_ratio_check_starts_once_each_encoder_has_half_a_second(rig):
    seq = states_over_time(rig, ratio_step_batches(2.0, 0.0, 2.0), every_s=0.05)
    assert all(s != FAULT for t, s, _ in seq if t < 0.5)
    assert any(s == FAULT and 'speed ratio' in m for t, s, m in seq if t < 1.0)


class _Broken(MonitorPipeline):
    """A pipeline whose evaluation raises (a bug met during integration)."""

    def evaluate(self, stamp_s=0.0):
        raise ValueError('operands could not be broadcast together\n' + 'x' * 10000)


def test_error_boundary_turns_an_exception_into_a_one_line_fault_logged_once(rig):
    from gear_te_monitor.update_policy import ErrorBoundary

    pipe, guard = _Broken(rig), ErrorBoundary()
    logged = []
    for _ in range(3):
        try:
            pipe.evaluate(1.0)
        except Exception as exc:  # noqa: BLE001 - what the node does at its boundary
            a, new = guard.failed(exc, pipe, 1.0)
            logged += [guard.reason] if new else []
    assert a.estimate.state == FAULT and a.estimate.stamp_s == 1.0
    assert a.message == 'internal error: ValueError: operands could not be broadcast together'
    assert logged == ['ValueError: operands could not be broadcast together']
    assert guard.errors == 3
    guard.succeeded()
    assert guard.failed(RuntimeError('x' * 500), pipe)[1]  # a new run of failures: log it
    assert len(guard.reason) == 200 and '\n' not in guard.reason


def test_fault_analysis_of_a_broken_pipeline_still_reports(rig):
    pipe = MonitorPipeline(rig)
    pipe.accumulator = None  # whatever broke, the FAULT goes out
    a = pipe.fault_analysis('gear encoder silent: no data for 1.2 s', 3.0)
    assert a.estimate.state == FAULT and a.estimate.revolutions == 0
    assert a.message == 'input fault: gear encoder silent: no data for 1.2 s'

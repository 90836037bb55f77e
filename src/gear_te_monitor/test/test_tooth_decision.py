"""The tooth decision on simulated recordings (issue 10 items 1-2).

A small fixed sample; the full grid is ``bench/bench_tooth.py``.
Recordings: gear_sim's encoders with the rig's default noisy chain (80 MHz counter, 37 ppm,
1 ns jitter), 20 revolutions, diagnosed by MonitorPipeline over the last 10, through the
offline API (``EncoderStream`` -> ``MonitorPipeline``, what ``make_bag`` and ``diagnose``
run); one case goes through a ``make_bag`` recording read back from disk. Seeds differ
from the bench's. The issue's usable margin: runner-up score <= 80 % of the winner's,
i.e. ``tooth_confidence`` >= 0.2.
"""
import math

import pytest

from gear_io.sources import open_recording
from gear_msgs_py.estimate import CRACK, HEALTHY
from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.make_bag import main as make_bag
from gear_sim.stiffness import CrackSpec
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings, analyse
from gear_te_monitor.tooth_scores import MAX_RATIO, order_noise_power, signature_shift
from gear_te_monitor.tooth_template import template_for

STEEL_E = 206e9
"""Young's modulus of steel [Pa] (the rig file's aluminium: 68.9e9)."""
PITCH_DEG = 360.0 / 44


def rig_for(preset='paper', steel=False, speed=1000.0, offset_deg=None):
    values = {'model.preset': preset, 'operation.pinion_speed_rpm': speed}
    if steel:
        values['material.youngs_modulus'] = STEEL_E
    if offset_deg is not None:
        values['encoder.index_offset_deg'] = offset_deg
    return load_rig().with_values(values)


def diagnose(recorded, monitor=None, tooth=15, depth=0.8, seed=1):
    """Simulate ``recorded`` with a crack, diagnose with the ``monitor`` rig (default same)."""
    pipe = MonitorPipeline(monitor or recorded, MonitorSettings())
    crack = CrackSpec(tooth, depth) if depth > 0 else None
    for batch in EncoderStream(recorded, crack, batch_size=1800, revolutions=20, seed=seed):
        pipe.feed(batch)
    return pipe, pipe.evaluate()


def rig_template(rig):
    return template_for(rig, MonitorSettings().max_order(rig.pinion.teeth))


def assert_exact(a, tooth):
    est = a.estimate
    assert est.state == CRACK, a.message
    assert est.tooth_id == tooth, (a.message, a.tooth_scores.scores)
    assert est.tooth_confidence >= 1 - MAX_RATIO, a.message
    assert est.runner_up_tooth not in (0, tooth)
    assert a.tooth.status == 'decided'
    assert a.message.startswith(f'crack on pinion tooth {tooth},') or \
        a.message.startswith(f'crack on pinion tooth {tooth};'), a.message


@pytest.mark.parametrize(('preset', 'steel', 'speed', 'tooth', 'depth'), [
    ('physical', False, 1000.0, 1, 0.8),   # zone rule: tooth 4
    ('physical', True, 1000.0, 15, 0.8),
    ('paper', True, 600.0, 15, 0.8),
    ('physical', False, 1500.0, 44, 0.8),  # zone rule: tooth 2
    ('paper', False, 600.0, 44, 0.4),
    ('physical', True, 600.0, 1, 0.8),
    ('paper', False, 1500.0, 15, 0.4),
])
def test_tooth_is_exact_with_a_usable_margin(preset, steel, speed, tooth, depth):
    _, a = diagnose(rig_for(preset, steel, speed), tooth=tooth, depth=depth, seed=tooth + 5)
    assert_exact(a, tooth)


def test_physical_preset_crack_on_tooth_15_from_a_make_bag_recording(tmp_path):
    """Issue 10's case: the lightly damped rig rings on; the zone rule said tooth 18."""
    rig = rig_for('physical')
    rig_file = tmp_path / 'physical.yaml'
    rig_file.write_text(rig.to_yaml(), encoding='utf-8')
    out = tmp_path / 'bag'
    assert make_bag([str(out), '--rig', str(rig_file), '--crack-tooth', '15',
                     '--crack-depth', '0.8', '--revolutions', '20', '--seed', '4']) == 0
    pipe = MonitorPipeline(rig, MonitorSettings())
    for _, batch in open_recording(out).batches():
        pipe.feed(batch)
    a = pipe.evaluate()
    assert_exact(a, 15)
    # The paper's zone (eqs. 21-23) is still computed and reported beside the decision.
    assert math.isfinite(a.estimate.zone_start_deg) and a.localiser.detected


@pytest.mark.parametrize('preset', ['paper', 'physical'])
def test_healthy_gear_names_no_tooth(preset):
    _, a = diagnose(rig_for(preset), depth=0.0, seed=11)
    assert a.estimate.state == HEALTHY, a.message
    assert a.estimate.tooth_id == 0 and a.estimate.runner_up_tooth == 0
    assert a.tooth_scores.z < 5.0  # no signature above the noise


def test_index_offset_in_both_rigs_gives_the_exact_tooth():
    """Offset 3.7 deg in the recording's and the monitor's rig: the tooth is exact.

    The signature sits where the rig says: measured shift within 0.25 deg of 0.
    """
    rig = rig_for(offset_deg=3.7)
    _, a = diagnose(rig, tooth=15, seed=21)
    assert_exact(a, 15)
    shift = math.degrees(signature_shift(a.tsa, rig_template(rig), 15))
    assert abs(shift) < 0.25


@pytest.mark.parametrize('preset', ['paper', 'physical'])
def test_index_offset_missing_in_the_monitor_shifts_the_signature_by_it(preset):
    """Recorded with 3.7 deg, monitored with 0: the signature sits 3.7 deg off every tooth.

    3.7 deg is 0.45 pitch, so the nearest tooth would still be 15; but no tooth's rotation
    fits (the paper preset's signature is far narrower than 3.7 deg, the physical preset's
    ringing changes sign over it): the winner's fit falls from about 1 to about 0.1, and the
    monitor names no tooth ("healthy or unknown ... fits no tooth: check
    encoder.index_offset_deg") rather than a wrong one. The matched rotation measures the
    missing offset, +3.7 deg (+-0.25) from tooth 15: how a rig engineer finds it (README).
    The zone (same TSA) does not move.
    """
    recorded, monitor = rig_for(preset, offset_deg=3.7), rig_for(preset)
    _, right = diagnose(recorded, recorded, tooth=15, seed=22)
    _, wrong = diagnose(recorded, monitor, tooth=15, seed=22)
    assert_exact(right, 15)
    assert right.tooth_scores.fit > 0.9
    assert math.degrees(signature_shift(wrong.tsa, rig_template(monitor), 15)) == \
        pytest.approx(3.7, abs=0.25)
    assert wrong.tooth.status == 'undecided' and wrong.tooth_scores.fit < 0.3, wrong.message
    assert wrong.estimate.state == HEALTHY and wrong.estimate.tooth_id == 0
    assert 'fits no tooth' in wrong.message and 'encoder.index_offset_deg' in wrong.message
    assert wrong.estimate.runner_up_tooth == 0
    assert wrong.localiser.detected  # the zone rule still sees the peak, where it was
    assert wrong.localiser.peak_angle == pytest.approx(right.localiser.peak_angle)


def test_a_tsa_too_noisy_for_a_decision_is_healthy_or_unknown():
    """A localised peak with no tooth signature above the noise names no tooth."""
    rig = rig_for()
    pipe, a = diagnose(rig, tooth=15, depth=0.8, seed=31)
    assert a.estimate.state == CRACK  # the same TSA with its real noise is decided
    template = rig_template(rig)
    # As noisy as 10^4 times the measured noise power (scores 100 x noisier).
    noise = 1e4 * order_noise_power(pipe.accumulator.revolutions, 44, template.max_order)
    b = analyse(a.tsa, 44, pipe.zones, MonitorSettings(), None, 10, 1000.0,
                template=template, noise_power=noise)
    assert b.localiser.detected
    assert b.estimate.state == HEALTHY and b.estimate.tooth_id == 0
    assert b.message.startswith('healthy or unknown: a localised peak at')
    assert 'no tooth signature above the noise' in b.message

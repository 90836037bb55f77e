"""The /gear/diagnosis DiagnosticArray: levels, one-line messages, numeric KeyValues."""
import math

import pytest

from gear_msgs_py.diagnosis import (
    ERROR,
    ESSENTIAL_KEYS,
    OK,
    STALE,
    WARN,
    diagnosis_array,
    diagnosis_status,
    essential_status,
    estimate_from_status,
    number_string,
    parse_status,
    summary_line,
)
from gear_msgs_py.estimate import COLLECTING, CRACK, FAULT, HEALTHY, NUMBER_KEYS, CrackEstimate

pytest.importorskip('diagnostic_msgs.msg')

CRACKED = CrackEstimate(state=CRACK, tooth_id=15, zone_start_deg=122.6, zone_end_deg=124.4,
                        depth_ratio=0.8233, depth_crest_factor=0.84, depth_impulse_factor=0.82,
                        depth_clearance_factor=0.81, depth_s_r=0.9, depth_s_alpha=0.72,
                        crest_factor=2.81, impulse_factor=3.18, clearance_factor=3.50,
                        s_r=1.28, s_alpha=1.85, revolutions=10, pinion_speed_rpm=1000.2,
                        depth_low=0.78, depth_high=0.87, depth_mean_all=0.818,
                        depth_flag_crest_factor=0, depth_flag_impulse_factor=0,
                        depth_flag_clearance_factor=0, depth_flag_s_r=2, depth_flag_s_alpha=3,
                        runner_up_tooth=14, tooth_confidence=0.9, calibration=1,
                        power_w=31000.0, onset_time=3600.5, growth_rate_per_hour=0.012,
                        growth_rate_low=0.010, growth_rate_high=0.014,
                        stamp_s=3.0)


def test_crack_message_gives_the_depth_and_its_interval():
    # CF, IF and CLF are one measurement: the message shows the combined depth and its 90 %
    # interval, not the three as separate confirmations.
    assert summary_line(CRACKED) == 'crack on pinion tooth 15, depth ratio 0.82 (0.78-0.87)'


def test_crack_message_below_resolution_and_beyond_the_curves():
    below = CrackEstimate(state=CRACK, tooth_id=15, depth_low=0.0, depth_high=0.2549)
    assert summary_line(below) == 'crack on pinion tooth 15, depth below 0.25'
    beyond = CrackEstimate(state=CRACK, tooth_id=15, depth_low=1.0)
    assert summary_line(beyond) == (
        'crack on pinion tooth 15, depth beyond the model curves (>= 1.00)')
    no_interval = CrackEstimate(state=CRACK, tooth_id=3, depth_ratio=0.5)
    assert summary_line(no_interval, 'x') == 'crack on pinion tooth 3, depth ratio 0.50; x'


@pytest.mark.parametrize('state,level', [(HEALTHY, OK), (CRACK, WARN), (FAULT, ERROR),
                                         (COLLECTING, OK)])
def test_level_follows_state(state, level):
    est = CrackEstimate(state=state)
    st = diagnosis_status(est, 'rig A', 'rig-a', summary_line(est, 'lines mismatch'))
    assert parse_status(st)['level'] == level
    assert st.name == 'gear_te_monitor: rig A' and st.hardware_id == 'rig-a'


def test_stale_override():
    st = diagnosis_status(CRACKED, 'g', 'h', 'encoders silent for 1.4 s', level=STALE)
    assert parse_status(st)['level'] == STALE


def test_every_number_is_a_keyvalue_that_parses_back():
    st = diagnosis_status(CRACKED, 'g', 'h', summary_line(CRACKED),
                          extra={'lost_pulses': 12, 'dropped_revolutions': 1})
    keys = [kv.key for kv in st.values]
    assert keys[:len(NUMBER_KEYS)] == list(NUMBER_KEYS)
    assert len(keys) == len(set(keys))
    for kv in st.values:
        float(kv.value)  # a plain number string, or this raises
    parsed = parse_status(st)['values']
    assert parsed['tooth_id'] == 15 and isinstance(parsed['tooth_id'], int)
    assert parsed['lost_pulses'] == 12
    back = estimate_from_status(st)
    for key in NUMBER_KEYS:
        assert getattr(back, key) == pytest.approx(getattr(CRACKED, key))


def test_nan_is_published_as_nan():
    st = diagnosis_status(CrackEstimate(), 'g', 'h', 'collecting 3/10 revolutions')
    values = {kv.key: kv.value for kv in st.values}
    assert values['depth_ratio'] == 'nan' and math.isnan(float(values['depth_ratio']))


def test_number_string_round_trips():
    for v in (0, 15, -3, 0.1, 1e-12, 2.8098, 1e300, float('inf'), True):
        assert float(number_string(v)) == float(v)
    assert number_string(15.0) == '15' and number_string(0.25) == '0.25'


def test_array_is_stamped():
    arr = diagnosis_array([diagnosis_status(CRACKED, 'g', 'h', 'x')], 12.5)
    assert arr.header.stamp.sec == 12 and arr.header.stamp.nanosec == 500_000_000
    assert len(arr.status) == 1


def test_non_numeric_keyvalue_is_reported():
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    st = DiagnosticStatus(values=[KeyValue(key='tooth_id', value='fifteen')])
    with pytest.raises(ValueError, match='tooth_id'):
        parse_status(st)


def test_collecting_is_ok_and_stale_is_only_asked_for():
    # diagnostic_aggregator marks an item STALE when it stops reporting: a monitor that is
    # collecting is working, so OK with its progress; STALE only by override (silence).
    est = CrackEstimate(state=COLLECTING, revolutions=4)
    st = diagnosis_status(est, 'g', 'h', 'collecting 4/10 revolutions')
    assert parse_status(st)['level'] == OK
    assert parse_status(st)['message'] == 'collecting 4/10 revolutions'


@pytest.mark.parametrize('namespace,name,parsed_ns', [
    ('/', 'gear_te_monitor: rig A', '/'), ('', 'gear_te_monitor: rig A', '/'),
    ('/rig_a', 'gear_te_monitor: rig A (/rig_a)', '/rig_a'),
    ('/plant/rig_b/', 'gear_te_monitor: rig A (/plant/rig_b)', '/plant/rig_b')])
def test_status_name_names_the_namespace_and_parses_back(namespace, name, parsed_ns):
    st = diagnosis_status(CRACKED, 'rig A', 'rig-a', 'x', namespace=namespace)
    assert st.name == name
    parsed = parse_status(st)
    assert parsed['gearbox'] == 'rig A'
    assert parsed['namespace'] == parsed_ns


def test_essential_status_keeps_level_name_message_and_the_essential_keys():
    st = diagnosis_status(CRACKED, 'g', 'h', summary_line(CRACKED), namespace='/rig_b',
                          extra={'lost_pulses': 12, 'pulse_loss_fraction': 0.001,
                                 'processing_ms_p95': 3.0, 'curves_ready': 1})
    small = essential_status(st)
    assert (small.level, small.name, small.message, small.hardware_id) == (
        st.level, st.name, st.message, st.hardware_id)
    keys = [kv.key for kv in small.values]
    assert set(keys) <= set(ESSENTIAL_KEYS) and len(keys) < len(st.values) / 2
    full = parse_status(st)['values']
    for key in ('state', 'tooth_id', 'depth_ratio', 'revolutions', 'lost_pulses',
                'curves_ready'):
        assert parse_status(small)['values'][key] == full[key]
    assert 'processing_ms_p95' not in keys and 'crest_factor' not in keys

"""Round trips and strictness of the numpy <-> message codecs (contract, EncoderIntervals)."""
import numpy as np
import pytest

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.codecs import (
    angle_signal_angles_deg,
    angle_signal_msg,
    angle_signal_values,
    check_float64,
    encoder_batch_from_msg,
    encoder_intervals_msg,
    stamp_to_time,
    time_to_stamp,
)

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')


def batch(intervals, first=7_200_123, stamp=12.345678901):
    return EncoderBatch('pinion', 3600, first, stamp, intervals)


@pytest.mark.parametrize('n', [0, 1, 3600, 1_000_000])
def test_encoder_intervals_round_trip(n):
    rng = np.random.default_rng(n)
    x = rng.uniform(1e-6, 1e-4, n)
    back = encoder_batch_from_msg(encoder_intervals_msg(batch(x)))
    assert back.encoder_id == 'pinion' and back.pulses_per_rev == 3600
    assert back.first_pulse_index == 7_200_123
    assert back.stamp_s == pytest.approx(12.345678901, abs=1e-9)
    assert back.intervals.dtype == np.float64
    np.testing.assert_array_equal(back.intervals, x)


def test_first_pulse_index_keeps_64_bits():
    big = 2**63 + 12345
    msg = encoder_intervals_msg(batch(np.full(3, 1e-5), first=big))
    assert encoder_batch_from_msg(msg).first_pulse_index == big


@pytest.mark.parametrize('bad', [np.nan, np.inf, -np.inf, 0.0, -1e-5])
def test_bad_interval_is_rejected_naming_the_field(bad):
    x = np.full(10, 1e-5)
    x[4] = bad
    with pytest.raises(ValueError, match=r'intervals\[4\]'):
        encoder_intervals_msg(batch(x))


@pytest.mark.parametrize('values', [np.ones(4, np.float32), np.ones(4, np.int64), [1e-5, 2e-5],
                                    np.ones((2, 2))])
def test_wrong_dtype_or_shape_is_never_cast(values):
    with pytest.raises(ValueError, match='intervals'):
        encoder_intervals_msg(batch(values))


def test_bad_header_fields_are_rejected():
    with pytest.raises(ValueError, match='encoder_id'):
        encoder_intervals_msg(EncoderBatch('motor', 3600, 0, 0.0, np.ones(2)))
    with pytest.raises(ValueError, match='pulses_per_rev'):
        encoder_intervals_msg(EncoderBatch('gear', 0, 0, 0.0, np.ones(2)))
    with pytest.raises(ValueError, match='stamp'):
        encoder_intervals_msg(EncoderBatch('gear', 3600, 0, float('nan'), np.ones(2)))


@pytest.mark.parametrize('n', [0, 1, 3600, 1_000_000])
def test_angle_signal_round_trip(n):
    x = np.sin(np.arange(n) * 0.01)
    msg = angle_signal_msg('tsa', 'mm/s', x, 0.05, 0.1, 10, 3.5)
    np.testing.assert_array_equal(angle_signal_values(msg), x)
    assert msg.revolutions == 10 and msg.unit == 'mm/s' and msg.name == 'tsa'
    np.testing.assert_allclose(angle_signal_angles_deg(msg)[:2], [0.05, 0.15][:n])


def test_angle_signal_rejects_nan_and_unknown_names():
    with pytest.raises(ValueError, match=r'values\[1\]'):
        angle_signal_msg('tsa', 'mm/s', np.array([0.0, np.nan]), 0.0, 0.1, 1, 0.0)
    with pytest.raises(ValueError, match='name'):
        angle_signal_msg('spectrum', 'mm/s', np.zeros(3), 0.0, 0.1, 1, 0.0)


def test_stamp_conversion_is_exact_to_the_nanosecond():
    for s in (0.0, 1.999999999, 1234567.000000001, 0.5):
        t = stamp_to_time(s)
        assert 0 <= t.nanosec < 1_000_000_000
        assert abs(time_to_stamp(t) - s) < 1e-9 * max(1.0, s) * 2


def test_check_float64_returns_contiguous():
    x = np.arange(10, dtype=np.float64)[::2] + 1.0
    y = check_float64(x, 'values', positive=True)
    assert y.flags['C_CONTIGUOUS']
    np.testing.assert_array_equal(x, y)


def test_angle_signal_may_mark_missing_samples_with_nan_but_never_inf():
    x = np.array([1.0, np.nan, 3.0])
    msg = angle_signal_msg('te_speed', 'mm/s', x, 0.05, 0.1, 1, 0.0, allow_nan=True)
    np.testing.assert_array_equal(angle_signal_values(msg), x)
    with pytest.raises(ValueError, match=r'values\[1\]'):
        angle_signal_msg('te_speed', 'mm/s', np.array([0.0, np.inf]), 0.0, 0.1, 1, 0.0,
                         allow_nan=True)


def test_header_stamp_is_the_publishers_clock_and_rig_stamp_the_rig_time():
    wall = 1_765_800_000.25  # the publisher's clock (wall time), 2025
    msg = encoder_intervals_msg(batch(np.full(4, 1e-5)), stamp_s=wall)
    assert time_to_stamp(msg.header.stamp) == pytest.approx(wall, abs=1e-6)
    assert time_to_stamp(msg.rig_stamp) == pytest.approx(12.345678901, abs=1e-9)
    # The receiver's batch lives in rig time, the time base of its intervals.
    assert encoder_batch_from_msg(msg).stamp_s == pytest.approx(12.345678901, abs=1e-9)
    # No publisher clock given (a recording written in rig time): rig time in both.
    rec = encoder_intervals_msg(batch(np.full(4, 1e-5)))
    assert time_to_stamp(rec.header.stamp) == time_to_stamp(rec.rig_stamp)

"""rclpy's serialize_message and the rosbags typestore must write identical CDR bytes."""
import numpy as np
import pytest

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.estimate import CRACK, CrackEstimate
from gear_msgs_py.typestore import (
    ANGLE_SIGNAL,
    CRACK_ESTIMATE,
    ENCODER_INTERVALS,
    TSA_CONTEXT,
    deserialize_encoder_intervals,
    gear_typestore,
    msg_definitions,
    serialize_encoder_intervals,
    tsa_context_record,
)

SIZES = {'bool': 1, 'int8': 1, 'uint8': 1, 'byte': 1, 'char': 1, 'int16': 2, 'uint16': 2,
         'int32': 4, 'uint32': 4, 'float32': 4, 'int64': 8, 'uint64': 8, 'float64': 8}


def padding_mask(store, typename, msg, length):
    """Mark the CDR alignment-padding bytes of ``msg`` (a rosbags object).

    Fast CDR leaves padding bytes uninitialised, so two correct writers agree on every byte
    except these. The walk follows XCDR1 rules: each primitive aligned to its size (relative
    to the end of the 4-byte encapsulation header), strings and sequences prefixed by a
    4-byte length.
    """
    mask = np.zeros(length, bool)
    pos = [0]

    def align(n):
        new = (pos[0] + n - 1) // n * n
        mask[4 + pos[0]:4 + new] = True
        pos[0] = new

    def walk_value(node, value):
        kind, detail = node
        if kind == 1:  # base type
            name = detail[0]
            if name == 'string':
                align(4)
                pos[0] += 4 + len(value.encode()) + 1
            else:
                align(SIZES[name])
                pos[0] += SIZES[name]
        elif kind == 2:  # nested message
            walk_msg(detail, value)
        elif kind == 4:  # sequence
            align(4)
            pos[0] += 4
            sub, _ = detail
            if sub[0] == 1 and sub[1][0] in SIZES:
                if len(value):
                    align(SIZES[sub[1][0]])
                pos[0] += SIZES[sub[1][0]] * len(value)
            else:
                for item in value:
                    walk_value(sub, item)
        else:
            raise NotImplementedError(f'node type {kind} is not used by gear_msgs')

    def walk_msg(name, value):
        for fname, node in store.fielddefs[name][1]:
            walk_value(node, getattr(value, fname))

    walk_msg(typename, msg)
    assert 4 + pos[0] <= length < 4 + pos[0] + 8
    mask[4 + pos[0]:] = True  # trailing padding to the CDR length
    return mask


def assert_same_cdr(store, typename, record, ros_bytes):
    ours = bytes(store.serialize_cdr(record, typename))
    # Fast CDR may align an empty float64 sequence to 8 bytes, adding trailing padding only.
    assert 0 <= len(ros_bytes) - len(ours) < 8 or 0 <= len(ours) - len(ros_bytes) < 8
    n = max(len(ours), len(ros_bytes))
    mask = padding_mask(store, typename, record, n)
    a = np.frombuffer(ours.ljust(n, b'\0'), np.uint8)
    b = np.frombuffer(ros_bytes.ljust(n, b'\0'), np.uint8)
    diff = np.flatnonzero(a != b)
    assert mask[diff].all(), f'payload bytes differ at {diff[~mask[diff]][:10]}'
    assert np.count_nonzero(~mask) > 0.9 * len(ours) or len(ours) < 200


@pytest.fixture(scope='module')
def rclpy_serialization():
    pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')
    from rclpy.serialization import deserialize_message, serialize_message

    return serialize_message, deserialize_message


def test_types_come_from_the_msg_files():
    defs = msg_definitions()
    assert set(defs) == {ENCODER_INTERVALS, ANGLE_SIGNAL, CRACK_ESTIMATE, TSA_CONTEXT}
    store = gear_typestore()
    fields = [f for f, _ in store.fielddefs[CRACK_ESTIMATE][1]]
    # Append-only (contract): the first release's fields first, in order, then the added ones.
    assert fields[:3] == ['header', 'state', 'tooth_id']
    assert fields.index('pinion_speed_rpm') == 17 and fields[-3:] == [
        'growth_rate_per_hour', 'growth_rate_low', 'growth_rate_high']
    consts = dict((c[0], c[2]) for c in store.fielddefs[CRACK_ESTIMATE][0])
    assert {k: consts[k] for k in ('COLLECTING', 'HEALTHY', 'CRACK', 'FAULT')} == {
        'COLLECTING': 0, 'HEALTHY': 1, 'CRACK': 2, 'FAULT': 3}
    assert consts['FLAG_INVALID'] == 4 and consts['CALIBRATION_POOR'] == 2


def test_encoder_intervals_cdr_identical(rclpy_serialization):
    serialize, deserialize = rclpy_serialization
    from gear_msgs.msg import EncoderIntervals

    from gear_msgs_py.codecs import encoder_intervals_msg
    from gear_msgs_py.typestore import encoder_intervals_record

    store = gear_typestore()
    rng = np.random.default_rng(1)
    for n, enc in ((0, 'gear'), (1, 'pinion'), (3600, 'pinion'), (2685, 'gear')):
        b = EncoderBatch(enc, 3600, 2**40 + 17, 1234.000000321, rng.uniform(1e-5, 3e-5, n),
                         frame_id=f'{enc}_encoder_x')
        ros = serialize(encoder_intervals_msg(b))
        assert_same_cdr(store, ENCODER_INTERVALS, encoder_intervals_record(b, store), ros)
        # Each side decodes the other's bytes to the same content.
        back = deserialize_encoder_intervals(ros, store)
        np.testing.assert_array_equal(back.intervals, b.intervals)
        assert (back.first_pulse_index, back.frame_id) == (b.first_pulse_index, b.frame_id)
        theirs = deserialize(serialize_encoder_intervals(b, store), EncoderIntervals)
        np.testing.assert_array_equal(np.frombuffer(theirs.intervals), b.intervals)
        assert theirs.header.stamp.nanosec == 321


def test_angle_signal_cdr_identical(rclpy_serialization):
    """Same bytes with a filled context; an empty one still decodes in rclpy.

    Fast CDR pads empty float64 sequences, rosbags does not, so those bytes differ.
    """
    serialize, deserialize = rclpy_serialization
    from gear_msgs.msg import AngleSignal

    from gear_msgs_py.codecs import angle_signal_msg
    from gear_msgs_py.tsa_snapshot import context_fields

    store = gear_typestore()
    x = np.cos(np.arange(3600) * 2 * np.pi / 3600 * 44) * 3.2e-3
    msg = angle_signal_msg('moving_average', 'mm/s', x, 0.05, 0.1, 10, 42.5)
    t = store.types

    def record(context):
        return t[ANGLE_SIGNAL](
            header=t['std_msgs/msg/Header'](
                stamp=t['builtin_interfaces/msg/Time'](sec=42, nanosec=500_000_000),
                frame_id='pinion'),
            name='moving_average', unit='mm/s', angle_start_deg=0.05, angle_step_deg=0.1,
            revolutions=10, values=x, context=context)

    theirs = deserialize(bytes(store.serialize_cdr(record(tsa_context_record(store)),
                                                   ANGLE_SIGNAL)), AngleSignal)
    np.testing.assert_array_equal(np.frombuffer(theirs.values), x)
    assert theirs.context.status == 0 and len(theirs.context.tsa) == 0
    full = {k: (np.arange(1.0, 4.0) if isinstance(v, np.ndarray) else v)
            for k, v in context_fields(None).items()}
    full['counter_names'] = ['a', 'b', 'c']
    for name, value in full.items():
        setattr(msg.context, name, value if not isinstance(value, np.ndarray)
                else value.tolist())
    assert_same_cdr(store, ANGLE_SIGNAL, record(t[TSA_CONTEXT](**full)), serialize(msg))


def test_crack_estimate_cdr_identical(rclpy_serialization):
    serialize, deserialize = rclpy_serialization
    from gear_msgs.msg import CrackEstimate as Msg

    from gear_msgs_py.estimate import crack_estimate_from_msg, crack_estimate_msg

    est = CrackEstimate(state=CRACK, tooth_id=15, zone_start_deg=122.6, zone_end_deg=124.4,
                        depth_ratio=0.81, depth_crest_factor=0.84, depth_impulse_factor=0.82,
                        depth_clearance_factor=0.78, depth_s_r=float('nan'),
                        depth_s_alpha=0.7, crest_factor=2.04, impulse_factor=2.31,
                        clearance_factor=2.57, s_r=0.14, s_alpha=1.78, revolutions=10,
                        pinion_speed_rpm=999.93, stamp_s=7.25)
    ros = serialize(crack_estimate_msg(est))
    store = gear_typestore()
    t = store.types
    values = est.numbers()
    record = t[CRACK_ESTIMATE](
        header=t['std_msgs/msg/Header'](
            stamp=t['builtin_interfaces/msg/Time'](sec=7, nanosec=250_000_000),
            frame_id='pinion'), **values)
    assert_same_cdr(store, CRACK_ESTIMATE, record, ros)
    back = crack_estimate_from_msg(store.deserialize_cdr(ros, CRACK_ESTIMATE))
    assert back.tooth_id == 15 and back.depth_ratio == 0.81 and np.isnan(back.depth_s_r)
    again = crack_estimate_from_msg(deserialize(ros, Msg))
    assert again.numbers().keys() == est.numbers().keys()
    assert again.stamp_s == pytest.approx(7.25)


def test_strict_checks_apply_to_bag_records_too():
    with pytest.raises(ValueError, match=r'intervals\[0\]'):
        serialize_encoder_intervals(EncoderBatch('gear', 3600, 0, 0.0, np.array([-1.0])))

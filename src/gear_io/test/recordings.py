"""Known synthetic encoder batches and writers of the recordings the sources read.

Three independent writers: rosbags' rosbag2 ``Writer`` (mcap and sqlite3 storage) and the
``mcap_ros2`` writer, which writes ROS 2 MCAP files the way ``ros2 bag record`` does (schema
text with its dependencies, cdr channels, log times). Shared by the tests and the bench.
"""
from pathlib import Path

import numpy as np

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.typestore import (
    ENCODER_INTERVALS,
    first_release_text,
    gear_typestore,
    msg_definitions,
    serialize_encoder_intervals,
)

PINION_S = 60.0 / 1000.0 / 3600.0        # one pinion interval at 1000 rpm, 3600 lines
GEAR_S = PINION_S * 59.0 / 44.0          # the gear turns 44/59 as fast


def synthetic_streams(pinion_pulses: int, seed: int = 0, gear_pulses: int | None = None):
    """Interval arrays of both encoders: the nominal intervals with a 1 % random ripple."""
    rng = np.random.default_rng(seed)
    if gear_pulses is None:
        gear_pulses = int(pinion_pulses * 44 / 59)
    return {
        'pinion': PINION_S * (1.0 + 0.01 * rng.standard_normal(pinion_pulses)),
        'gear': GEAR_S * (1.0 + 0.01 * rng.standard_normal(gear_pulses)),
    }


def batches_of(streams: dict, size: int = 3600, ppr: int = 3600, t0: float = 0.0):
    """Cut streams into batches (continuous indices, cumulative stamps), ordered by stamp."""
    out = []
    for eid, iv in streams.items():
        times = t0 + np.concatenate(([0.0], np.cumsum(iv)))
        for k in range(0, iv.size, size):
            out.append(EncoderBatch(eid, ppr, k, float(times[k]), iv[k:k + size].copy(),
                                    f'{eid}_encoder'))
    out.sort(key=lambda b: (b.stamp_s, b.encoder_id != 'pinion'))
    return out


def log_time_ns(batch: EncoderBatch) -> int:
    """Log time of a batch: when its last edge was seen (as a recorder would log it)."""
    return int(round((batch.stamp_s + float(batch.intervals.sum())) * 1e9)) + 1_000_000_000


def write_rosbag2(path: Path, batches, storage: str = 'mcap', extra_topics=()) -> Path:
    """Write a rosbag2 bag with rosbags (``storage`` mcap or sqlite3)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = gear_typestore()
    plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}[storage]
    items = sorted(batches, key=log_time_ns)
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conns = {}
        for b in items:
            topic = f'/gear/encoder/{b.encoder_id}'
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, ENCODER_INTERVALS, typestore=store)
            writer.write(conns[topic], log_time_ns(b), serialize_encoder_intervals(b, store))
        for topic in extra_topics:
            conn = writer.add_connection(topic, 'std_msgs/msg/String', typestore=store)
            msg = store.types['std_msgs/msg/String'](data='hello')
            writer.write(conn, 1, bytes(store.serialize_cdr(msg, 'std_msgs/msg/String')))
    return path


def full_msgdef(first_release: bool = False) -> str:
    """EncoderIntervals' definition with its dependencies, as ``ros2 bag record`` stores it.

    ``first_release``: the definition before ``rig_stamp`` was appended.
    """
    sep = '=' * 80
    header = ('builtin_interfaces/Time stamp\nstring frame_id\n')
    time = 'int32 sec\nuint32 nanosec\n'
    text = msg_definitions()[ENCODER_INTERVALS]
    if first_release:
        text = first_release_text(text)
    return (f'{text}\n{sep}\nMSG: std_msgs/Header\n{header}'
            f'{sep}\nMSG: builtin_interfaces/Time\n{time}')


WALL_S = 1.7e9
"""A wall-clock time [s] the recorder's header stamps start at (rig time starts at 0)."""


def _time(stamp_s: float) -> dict:
    """``builtin_interfaces/Time`` as the mcap_ros2 writer takes it."""
    sec = int(stamp_s)
    nsec = int(round((stamp_s - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return {'sec': sec, 'nanosec': nsec}


def write_mcap_ros2(path: Path, batches, extra_topics=(), first_release: bool = False) -> Path:
    """Write a bare ROS 2 ``.mcap`` with the independent mcap_ros2 writer.

    As ``ros2 bag record`` of a live rig stores it: header stamps in wall time
    (:data:`WALL_S` on), the rig time in ``rig_stamp``; ``first_release``: the definition
    of the first release, with the rig time in the header stamps.
    """
    from mcap_ros2.writer import Writer

    with path.open('wb') as f:
        writer = Writer(f)
        schema = writer.register_msgdef(ENCODER_INTERVALS, full_msgdef(first_release))
        for b in sorted(batches, key=log_time_ns):
            msg = {'header': {'stamp': _time(b.stamp_s + (0.0 if first_release else WALL_S)),
                              'frame_id': b.frame_id},
                   'encoder_id': b.encoder_id, 'pulses_per_rev': b.pulses_per_rev,
                   'first_pulse_index': b.first_pulse_index,
                   'intervals': b.intervals.tolist()}
            if not first_release:
                msg['rig_stamp'] = _time(b.stamp_s)
            writer.write_message(f'/gear/encoder/{b.encoder_id}', schema, msg,
                                 log_time=log_time_ns(b))
        if extra_topics:
            s2 = writer.register_msgdef('std_msgs/msg/String', 'string data\n')
            for topic in extra_topics:
                writer.write_message(topic, s2, {'data': 'hi'}, log_time=1)
        writer.finish()
    return path


def assert_same_batches(got, expected):
    """Compare (encoder_id, batch) lists field by field, intervals bit for bit."""
    assert len(got) == len(expected), f'{len(got)} batches, expected {len(expected)}'
    for (eid, g), e in zip(got, expected):
        assert eid == e.encoder_id == g.encoder_id
        assert g.first_pulse_index == e.first_pulse_index
        assert g.pulses_per_rev == e.pulses_per_rev
        assert abs(g.stamp_s - e.stamp_s) < 1e-9
        assert g.frame_id == e.frame_id
        np.testing.assert_array_equal(g.intervals, e.intervals)

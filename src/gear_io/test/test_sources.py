"""Recording sources: round trips through three writers, DAQ files, and every error line."""
from pathlib import Path
import sys

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from recordings import (  # noqa: E402
    assert_same_batches,
    batches_of,
    log_time_ns,
    synthetic_streams,
    write_mcap_ros2,
    write_rosbag2,
)

from gear_io.sources import (  # noqa: E402
    CsvRecording,
    McapRecording,
    NpzRecording,
    Recording,
    RecordingError,
    Rosbag2Recording,
    open_recording,
    scan,
)


@pytest.fixture(scope='module')
def streams():
    return synthetic_streams(3600 * 5 + 1234, seed=3)


@pytest.fixture(scope='module')
def batches(streams):
    return batches_of(streams)


def in_log_order(batches):
    return sorted(batches, key=log_time_ns)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_rosbag2_round_trip(tmp_path, batches, storage):
    bag = write_rosbag2(tmp_path / 'bag', batches, storage, extra_topics=['/chatter'])
    rec = open_recording(bag)
    assert isinstance(rec, Rosbag2Recording) and isinstance(rec, Recording)
    assert rec.info.kind == 'rosbag2' and rec.info.storage == storage
    assert rec.info.encoder_topics == {'pinion': '/gear/encoder/pinion',
                                       'gear': '/gear/encoder/gear'}
    assert rec.info.topics['/chatter'] == 'std_msgs/msg/String'
    n_p = sum(b.encoder_id == 'pinion' for b in batches)
    assert rec.info.message_counts == {'pinion': n_p, 'gear': len(batches) - n_p}
    assert rec.info.start_s == 0.0 and rec.info.duration_s > 0.1
    assert_same_batches(list(rec), in_log_order(batches))
    # metadata.yaml works as the path too; iterating twice gives the same batches
    assert_same_batches(list(open_recording(bag / 'metadata.yaml')), in_log_order(batches))


def test_mcap_ros2_writer_round_trip(tmp_path, batches):
    path = write_mcap_ros2(tmp_path / 'rec.mcap', batches, extra_topics=['/rosout_like'])
    rec = open_recording(path)
    assert isinstance(rec, McapRecording) and rec.info.kind == 'mcap'
    assert '/rosout_like' in rec.info.topics
    assert rec.info.message_count == len(batches)
    assert_same_batches(list(rec), in_log_order(batches))


def test_first_release_recording_keeps_its_rig_time_in_the_header(tmp_path, batches):
    # Recorded before rig_stamp was appended to EncoderIntervals: still read, rig time from
    # header.stamp; the wall-clock header stamps of a current recording are not used.
    old = open_recording(write_mcap_ros2(tmp_path / 'v1.mcap', batches, first_release=True))
    assert_same_batches(list(old), in_log_order(batches))
    new = open_recording(write_mcap_ros2(tmp_path / 'v2.mcap', batches))
    assert_same_batches(list(new), in_log_order(batches))


def test_a_definition_that_is_neither_release_is_refused(tmp_path, batches):
    from gear_io.sources import RecordingError

    path = write_mcap_ros2(tmp_path / 'v1.mcap', batches, first_release=True)
    data = path.read_bytes().replace(b'float64[] intervals', b'float32[] intervals')
    (tmp_path / 'odd.mcap').write_bytes(data)
    with pytest.raises(RecordingError, match='definition differs from gear_msgs'):
        open_recording(tmp_path / 'odd.mcap')


def test_rosbag2_mcap_file_opened_bare(tmp_path, batches):
    bag = write_rosbag2(tmp_path / 'bag', batches, 'mcap')
    (mcap_file,) = bag.glob('*.mcap')
    assert_same_batches(list(open_recording(mcap_file)), in_log_order(batches))


def test_offsets_select_by_header_stamp(tmp_path, batches):
    rec = open_recording(write_rosbag2(tmp_path / 'bag', batches))
    got = list(rec.batches(start_offset_s=0.1, end_offset_s=0.2))
    want = [b for b in in_log_order(batches) if 0.1 <= b.stamp_s < 0.2]
    assert want and len(want) < len(batches)
    assert_same_batches(got, want)
    with pytest.raises(ValueError, match='end_offset_s'):
        list(rec.batches(start_offset_s=0.2, end_offset_s=0.1))


def test_scan_counts_pulses_and_gaps(tmp_path, batches, streams):
    kept = [b for b in batches if not (b.encoder_id == 'gear' and b.first_pulse_index == 3600)]
    stats = scan(open_recording(write_rosbag2(tmp_path / 'bag', kept)))
    assert stats.encoders['pinion'].pulses == streams['pinion'].size
    assert stats.encoders['pinion'].gaps == 0
    assert stats.encoders['gear'].gaps == 1 and stats.encoders['gear'].lost_pulses == 3600
    assert stats.encoders['gear'].end_pulse_index == streams['gear'].size


def test_npz_round_trip(tmp_path, streams):
    path = tmp_path / 'daq.npz'
    np.savez(path, pinion=streams['pinion'], gear=streams['gear'], pulses_per_rev=3600)
    rec = open_recording(path, batch_size=1000)
    assert isinstance(rec, NpzRecording) and rec.info.kind == 'npz'
    got = list(rec)
    assert_same_batches(got, batches_of(streams, size=1000))
    for eid in ('pinion', 'gear'):
        joined = np.concatenate([b.intervals for e, b in got if e == eid])
        np.testing.assert_array_equal(joined, streams[eid])
    stamps = [b.stamp_s for _, b in got]
    assert stamps == sorted(stamps)


def test_npz_errors(tmp_path):
    p = tmp_path / 'x.npz'
    np.savez(p, shaft=np.ones(3))
    with pytest.raises(RecordingError, match='no "pinion" or "gear" array; arrays: shaft'):
        open_recording(p)
    np.savez(p, pinion=np.array([1e-5, -1e-5]))
    with pytest.raises(RecordingError, match=r'pinion\[1\] = .* is not a finite interval'):
        open_recording(p)
    np.savez(p, pinion=np.array([1e-5]), pulses_per_rev=1000)
    with pytest.raises(RecordingError, match='pulses_per_rev 3600 given, but the file says 1000'):
        open_recording(p, pulses_per_rev=3600)


def test_csv_intervals_and_counts(tmp_path, streams):
    rows = [('pinion', v) for v in streams['pinion'][:5000]] + [
        ('gear', v) for v in streams['gear'][:4000]]
    p = tmp_path / 'daq.csv'
    p.write_text('# exported by the DAQ\nencoder,interval_s\n'
                 + ''.join(f'{e},{float(v)!r}\n' for e, v in rows))
    rec = open_recording(p, batch_size=700)
    assert isinstance(rec, CsvRecording)
    got = list(rec)
    want = batches_of({'pinion': streams['pinion'][:5000], 'gear': streams['gear'][:4000]}, 700)
    assert_same_batches(got, want)
    # counts with the clock stated in the file
    ticks = np.array([1333, 1334, 1333, 2000])
    p2 = tmp_path / 'counts.csv'
    p2.write_text('# clock_hz: 80e6\n# pulses_per_rev: 1024\nencoder,counts\n'
                  'pinion,1333\npinion,1334\r\npinion,1333\n\ngear,2000\n')
    got = list(open_recording(p2))
    assert [e for e, _ in got] == ['pinion', 'gear']
    np.testing.assert_array_equal(got[0][1].intervals, ticks[:3] / 80e6)
    assert got[0][1].pulses_per_rev == 1024
    with pytest.raises(RecordingError, match=r'clock_hz 1e\+06 given, but the file says 8e\+07'):
        open_recording(p2, clock_hz=1e6)


def test_csv_bad_rows_reported_with_line_numbers(tmp_path):
    p = tmp_path / 'bad.csv'
    p.write_text('encoder,interval_s\npinion,1e-5\npinon,1e-5\ngear,abc\npinion,1e-5\n'
                 'gear,-2e-5\npinion,1e-5,3\n')
    with pytest.raises(RecordingError) as err:
        open_recording(p)
    msg = str(err.value)
    assert '\n' not in msg
    assert msg == (f"{p}: 4 bad rows: line 3 (unknown encoder 'pinon'), "
                   "line 4 (interval_s 'abc' is not a number), "
                   "line 6 (interval_s -2e-5 must be finite and > 0), "
                   "line 7 (3 fields, expected 2)")


def test_csv_counts_need_a_clock_and_integers(tmp_path):
    p = tmp_path / 'c.csv'
    p.write_text('encoder,counts\npinion,100\n')
    with pytest.raises(RecordingError, match='counts need a timer clock'):
        open_recording(p)
    p.write_text('# clock_hz: 1e6\nencoder,counts\npinion,100\npinion,1.5\ngear,0\n')
    with pytest.raises(RecordingError, match=r"2 bad rows: line 4 \(counts '1.5' is not an "
                                             r"integer\), line 5 \(counts 0 must be in"):
        open_recording(p)
    p.write_text('enc,val\npinion,1\n')
    with pytest.raises(RecordingError, match='line 1: header'):
        open_recording(p)


def test_missing_and_unknown_paths(tmp_path):
    with pytest.raises(RecordingError, match='nope: no such file or directory'):
        open_recording(tmp_path / 'nope')
    (tmp_path / 'x.txt').write_text('x')
    with pytest.raises(RecordingError, match='unknown recording type'):
        open_recording(tmp_path / 'x.txt')
    (tmp_path / 'dir').mkdir()
    with pytest.raises(RecordingError, match='not a rosbag2 directory'):
        open_recording(tmp_path / 'dir')


def test_truncated_mcap_is_one_line_error(tmp_path, batches):
    path = write_mcap_ros2(tmp_path / 'rec.mcap', batches)
    data = path.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) * 2 // 3])
    with pytest.raises(RecordingError, match='truncated mcap file') as err:
        open_recording(cut)
    assert '\n' not in str(err.value)


def test_corrupt_mcap_chunk_detected(tmp_path, batches):
    path = write_mcap_ros2(tmp_path / 'rec.mcap', batches)
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = bytes(64)
    path.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match='corrupt mcap file') as err:
        rec = open_recording(path)
        scan(rec)
    assert '\n' not in str(err.value)


def test_truncated_mcap_inside_rosbag2(tmp_path, batches):
    bag = write_rosbag2(tmp_path / 'bag', batches, 'mcap')
    (f,) = bag.glob('*.mcap')
    data = f.read_bytes()
    f.write_bytes(data[:len(data) // 2])
    with pytest.raises(RecordingError, match='corrupt') as err:
        scan(open_recording(bag))
    assert '\n' not in str(err.value)


def test_corrupt_sqlite3_bag(tmp_path, batches):
    bag = write_rosbag2(tmp_path / 'bag', batches, 'sqlite3')
    (db,) = bag.glob('*.db3')
    db.write_bytes(b'this is not a database' * 100)
    with pytest.raises(RecordingError, match='corrupt or unreadable rosbag2 bag') as err:
        open_recording(bag)
    assert '\n' not in str(err.value)


def test_garbage_metadata_yaml(tmp_path, batches):
    bag = write_rosbag2(tmp_path / 'bag', batches, 'mcap')
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed')
    with pytest.raises(RecordingError, match='corrupt or unreadable rosbag2 bag'):
        open_recording(bag)


@pytest.mark.parametrize('kind', ['rosbag2', 'mcap'])
def test_no_encoder_topics_lists_topics(tmp_path, kind):
    if kind == 'rosbag2':
        path = write_rosbag2(tmp_path / 'bag', [], 'mcap', extra_topics=['/chatter', '/odom'])
    else:
        path = write_mcap_ros2(tmp_path / 'x.mcap', [], extra_topics=['/chatter', '/odom'])
    with pytest.raises(RecordingError) as err:
        open_recording(path)
    msg = str(err.value)
    assert 'no gear_msgs/msg/EncoderIntervals topics' in msg
    assert '/chatter (std_msgs/msg/String), /odom (std_msgs/msg/String)' in msg


def test_bad_encoder_id_in_bag(tmp_path, batches):
    b = batches[0]
    bad = type(b)('shaft', b.pulses_per_rev, 0, b.stamp_s, b.intervals)
    with pytest.raises(RecordingError, match="encoder_id 'shaft' is not"):
        open_recording(write_rosbag2(tmp_path / 'bag', [bad]))


def test_foreign_definition_rejected(tmp_path, batches):
    from mcap_ros2.writer import Writer

    path = tmp_path / 'other.mcap'
    with path.open('wb') as f:
        w = Writer(f)
        schema = w.register_msgdef('gear_msgs/msg/EncoderIntervals', 'string encoder_id\n')
        w.write_message('/gear/encoder/pinion', schema, {'encoder_id': 'pinion'}, log_time=1)
        w.finish()
    with pytest.raises(RecordingError, match='definition differs from gear_msgs'):
        open_recording(path)


def _open_in_child(path, py_env):
    """open_recording(path) in a child process (a blocking open must fail the test, not hang).

    Returns the child's completed process; the timeout only bounds a defect (a FIFO open
    blocks forever), it is not a timing assertion.
    """
    import subprocess

    code = ('import sys\n'
            'from gear_io.sources import RecordingError, open_recording\n'
            'try:\n'
            '    open_recording(sys.argv[1])\n'
            'except RecordingError as exc:\n'
            '    sys.exit(str(exc))\n')
    return subprocess.run([sys.executable, '-c', code, str(path)], capture_output=True,
                          text=True, env=py_env, timeout=120)


@pytest.mark.parametrize('name', ['fifo.csv', 'fifo.npz', 'fifo.mcap'])
def test_fifo_is_refused_not_opened(tmp_path, py_env, name):
    import os

    fifo = tmp_path / name
    os.mkfifo(fifo)
    r = _open_in_child(fifo, py_env)
    assert r.returncode == 1
    assert r.stderr.strip() == f'{fifo}: not a regular file (a FIFO, socket or device is not a '\
                               'recording)'


def test_fifo_as_storage_file_of_a_bag_is_refused(tmp_path, py_env, batches):
    import os

    bag = tmp_path / 'bag'
    write_rosbag2(bag, in_log_order(batches), 'mcap')
    (storage,) = bag.glob('*.mcap')
    storage.unlink()
    os.mkfifo(storage)
    r = _open_in_child(bag, py_env)
    assert r.returncode == 1
    assert 'not a regular file' in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize('value', ['nan', 'inf', '-inf'])
def test_csv_non_finite_pulses_per_rev_is_a_recording_error(tmp_path, value):
    p = tmp_path / 'ppr.csv'
    p.write_text(f'# pulses_per_rev: {value}\nencoder,interval_s\npinion,1e-5\ngear,1e-5\n')
    with pytest.raises(RecordingError, match=f'pulses_per_rev {value} is not an integer'):
        open_recording(p)


def test_npz_non_finite_pulses_per_rev_is_a_recording_error(tmp_path):
    p = tmp_path / 'ppr.npz'
    np.savez(p, pinion=np.array([1e-5]), pulses_per_rev=np.nan)
    with pytest.raises(RecordingError, match='is not one integer'):
        open_recording(p)


def test_header_only_csv_gives_no_numpy_warning(tmp_path):
    import warnings

    p = tmp_path / 'h.csv'
    p.write_text('encoder,interval_s\n')
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        with pytest.raises(RecordingError, match='no data rows after the header'):
            open_recording(p)


@pytest.mark.parametrize('row', ['pinion,{big}x', 'pinion,1{big}', '{big},1e-5'])
def test_huge_csv_value_is_cut_in_the_error(tmp_path, row):
    big = '9' * 5_000_000
    p = tmp_path / 'big.csv'
    p.write_text('encoder,interval_s\npinion,1e-5\n' + row.format(big=big) + '\n')
    with pytest.raises(RecordingError) as err:
        open_recording(p)
    msg = str(err.value)
    assert len(msg) < 300 and '\n' not in msg
    assert '5000001 characters' in msg or '5000000 characters' in msg


def test_huge_header_and_meta_values_are_cut(tmp_path):
    big = 'z' * 1_000_000
    p = tmp_path / 'big.csv'
    p.write_text(f'# clock_hz: {big}\nencoder,counts\npinion,1\n')
    with pytest.raises(RecordingError) as err:
        open_recording(p)
    assert len(str(err.value)) < 300 and '1000000 characters' in str(err.value)
    p.write_text(f'encoder,{big}\npinion,1\n')
    with pytest.raises(RecordingError) as err:
        open_recording(p)
    assert len(str(err.value)) < 300


def test_npz_records_the_stored_interval_type(tmp_path):
    p = tmp_path / 'h.npz'
    np.savez(p, pinion=np.full(4, 1e-5, np.float16), gear=np.full(3, 1e-5, np.float32))
    rec = open_recording(p)
    assert rec.info.interval_dtype == 'float16'
    assert next(iter(rec))[1].intervals.dtype == np.float64
    np.savez(p, pinion=np.full(4, 1e-5), gear=np.full(3, 1e-5))
    assert open_recording(p).info.interval_dtype == 'float64'

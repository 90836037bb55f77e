"""`make_bag` writes recordings that rosbags and the mcap library both read back."""
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from gear_msgs_py.topics import RECORDED_ENCODER_TOPICS
from gear_msgs_py.typestore import ENCODER_INTERVALS, deserialize_encoder_intervals
from gear_sim.make_bag import main as make_bag


def run(*args):
    return make_bag([str(a) for a in args])


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('bags') / 'cracked'
    assert run(out, '--crack-tooth', 15, '--crack-depth', 0.8, '--revolutions', 3,
               '--batch-size', 3600) == 0
    return out


def read_rosbags(path):
    from rosbags.highlevel import AnyReader

    from gear_msgs_py.typestore import gear_typestore

    out = {t: [] for t in RECORDED_ENCODER_TOPICS.values()}
    with AnyReader([Path(path)], default_typestore=gear_typestore()) as reader:
        for conn, _, raw in reader.messages():
            assert conn.msgtype == ENCODER_INTERVALS
            out[conn.topic].append(deserialize_encoder_intervals(raw))
    return out


def test_reads_back_with_rosbags(bag):
    msgs = read_rosbags(bag)
    pinion, gear = msgs[RECORDED_ENCODER_TOPICS['pinion']], msgs[RECORDED_ENCODER_TOPICS['gear']]
    assert len(pinion) == 3  # 3 revolutions of 3600 pinion pulses, one message each
    total_gear = sum(len(b.intervals) for b in gear)
    assert abs(total_gear - 3 * 3600 * 44 / 59) <= 3600  # gear lines per pinion rev: 2684.75
    for batches in (pinion, gear):
        firsts = [b.first_pulse_index for b in batches]
        assert firsts == sorted(firsts) and firsts[0] == 0
        assert all(b.end_pulse_index == c.first_pulse_index
                   for b, c in zip(batches[:-1], batches[1:]))
    pin = np.concatenate([b.intervals for b in pinion])
    assert 60.0 * 3 / pin.sum() == pytest.approx(1000.0, rel=1e-4)


def test_reads_back_with_the_mcap_library(bag):
    from mcap.reader import make_reader

    files = list(Path(bag).glob('*.mcap'))
    assert len(files) == 1
    with open(files[0], 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {s.name for s in summary.schemas.values()}
        assert schemas == {'gear_msgs/msg/EncoderIntervals'}
        counts = {summary.channels[c].topic: n
                  for c, n in summary.statistics.channel_message_counts.items()}
        assert counts[RECORDED_ENCODER_TOPICS['pinion']] == 3
        n = 0
        for _, channel, message in reader.iter_messages():
            b = deserialize_encoder_intervals(message.data)
            assert RECORDED_ENCODER_TOPICS[b.encoder_id] == channel.topic
            n += 1
    assert n == sum(counts.values())


def test_sqlite3_storage(tmp_path):
    out = tmp_path / 'healthy_sqlite'
    assert run(out, '--crack-depth', 0, '--revolutions', 2, '--storage', 'sqlite3') == 0
    assert list(out.glob('*.db3'))
    msgs = read_rosbags(out)
    assert sum(len(b.intervals) for b in msgs[RECORDED_ENCODER_TOPICS['pinion']]) == 2 * 3600


def test_refuses_to_overwrite_without_force(bag, capsys):
    before = sorted(p.stat().st_mtime_ns for p in Path(bag).iterdir())
    assert run(bag, '--revolutions', 1) == 2
    assert 'exists' in capsys.readouterr().err
    assert sorted(p.stat().st_mtime_ns for p in Path(bag).iterdir()) == before


def test_force_replaces(tmp_path):
    out = tmp_path / 'b'
    assert run(out, '--revolutions', 1) == 0
    assert run(out, '--revolutions', 2, '--force') == 0
    pinion = read_rosbags(out)[RECORDED_ENCODER_TOPICS['pinion']]
    assert sum(len(b.intervals) for b in pinion) == 7200


@pytest.mark.parametrize('args,needle', [
    (('--crack-tooth', 0), 'crack_tooth'), (('--crack-tooth', 45), 'crack_tooth'),
    (('--crack-depth', 1.2), 'crack_depth'), (('--crack-depth', -0.1), 'crack_depth'),
    (('--speed-rpm', 0), 'speed_rpm'), (('--speed-rpm', -100), 'speed_rpm'),
    (('--revolutions', 0), 'revolutions'), (('--storage', 'rosbag1'), 'storage'),
    (('--speed-rpm', 'nan'), 'speed_rpm'), (('--speed-rpm', '1e-6'), 'speed_rpm'),
    (('--seed', -1), 'seed')])
def test_bad_values_exit_2_with_one_line(tmp_path, py_env, args, needle):
    r = subprocess.run([sys.executable, '-m', 'gear_sim.make_bag', tmp_path / 'x', *map(str, args)],
                       capture_output=True, text=True, env=py_env)
    assert r.returncode == 2
    assert needle in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert 'Traceback' not in r.stderr
    assert not (tmp_path / 'x').exists()


def test_bad_rig_file_exits_2(tmp_path, capsys):
    rig = tmp_path / 'rig.yaml'
    rig.write_text('pinion: {teeth: 44}\n')
    assert run(tmp_path / 'x', '--rig', rig) == 2
    assert 'rig.yaml' in capsys.readouterr().err


def test_malformed_rig_yaml_is_one_line(tmp_path, capsys):
    rig = tmp_path / 'rig.yaml'
    rig.write_text('gear:\n  teeth: [1\n')
    assert run(tmp_path / 'x', '--rig', rig) == 2
    err = capsys.readouterr().err
    assert 'malformed YAML' in err and len(err.strip().splitlines()) == 1


def test_dropped_pulses_leave_index_gaps(tmp_path):
    out = tmp_path / 'lossy'
    assert run(out, '--revolutions', 3, '--drop-pulses', 0.001, '--seed', 3) == 0
    msgs = read_rosbags(out)[RECORDED_ENCODER_TOPICS['pinion']]
    got = sum(len(b.intervals) for b in msgs)
    lost = 3 * 3600 - got
    assert 0 < lost < 40  # 10.8 expected, Poisson
    gaps = sum(c.first_pulse_index - b.end_pulse_index for b, c in zip(msgs[:-1], msgs[1:]))
    assert gaps + (3 * 3600 - msgs[-1].end_pulse_index) == lost


def tree(path):
    """Every path under ``path`` with its bytes (files) or None (directories)."""
    return {str(p.relative_to(path)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(Path(path).rglob('*'))}


def one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('make_bag: '), err
    return err[0]


def test_force_refuses_a_folder_with_other_files(tmp_path, capsys):
    home = tmp_path / 'home'
    (home / '.ssh').mkdir(parents=True)
    (home / 'notes.txt').write_text('mine')
    (home / '.ssh' / 'id_ed25519').write_text('key')
    before = tree(home)
    assert run(home, '--revolutions', 1, '--force') == 2
    assert 'is not a recording make_bag wrote' in one_error_line(capsys)
    assert tree(home) == before


def test_force_refuses_a_bag_with_a_file_beside_it(tmp_path, capsys):
    out = tmp_path / 'b'
    assert run(out, '--revolutions', 1) == 0
    (out / 'README.txt').write_text('my notes on this run')
    capsys.readouterr()
    before = tree(out)
    assert run(out, '--revolutions', 2, '--force') == 2
    line = one_error_line(capsys)
    assert 'is not a recording make_bag wrote' in line and 'README.txt' in line
    assert tree(out) == before


@pytest.mark.parametrize('kind', ['file', 'symlink', 'empty dir', 'foreign bag'])
def test_force_refuses_what_make_bag_did_not_write(tmp_path, capsys, kind):
    out = tmp_path / 'out'
    if kind == 'file':
        out.write_text('a user file')
    elif kind == 'symlink':
        assert run(tmp_path / 'real', '--revolutions', 1) == 0
        out.symlink_to(tmp_path / 'real')
    elif kind == 'empty dir':
        out.mkdir()
    else:
        assert run(out, '--revolutions', 1) == 0
        meta = out / 'metadata.yaml'
        meta.write_text(meta.read_text().replace('/gear/encoder/gear', '/camera/image'))
    capsys.readouterr()
    before = tree(tmp_path)
    assert run(out, '--revolutions', 1, '--force') == 2
    assert 'is not a recording make_bag wrote' in one_error_line(capsys)
    assert tree(tmp_path) == before


def test_force_replaces_a_sqlite3_bag_with_mcap(tmp_path):
    out = tmp_path / 'b'
    assert run(out, '--revolutions', 1, '--storage', 'sqlite3') == 0
    assert run(out, '--revolutions', 2, '--force') == 0
    assert sorted(p.name for p in out.iterdir()) == ['b.mcap', 'metadata.yaml']
    assert sorted(p.name for p in tmp_path.iterdir()) == ['b']


def _start_long_make_bag(py_env, out, *extra):
    """Start make_bag writing a long recording (minutes) in a child process."""
    return subprocess.Popen([sys.executable, '-m', 'gear_sim.make_bag', str(out),
                             '--revolutions', '100000', *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=py_env, start_new_session=True)


def _wait_for_bytes(proc, where):
    """Block until some storage bytes exist under ``where`` (the write is under way)."""
    import time

    while proc.poll() is None:
        if any(p.is_file() and p.suffix == '.mcap' and p.stat().st_size > 1_000_000
               for p in Path(where).rglob('*')):
            return
        time.sleep(0.2)
    raise AssertionError(f'make_bag ended early: {proc.communicate()}')


@pytest.mark.parametrize('sig,rc', [('SIGTERM', 143), ('SIGINT', 130)])
def test_signal_mid_write_removes_the_partial_recording(tmp_path, py_env, sig, rc):
    import signal

    out = tmp_path / 'long'
    proc = _start_long_make_bag(py_env, out)
    try:
        _wait_for_bytes(proc, tmp_path)
        proc.send_signal(getattr(signal, sig))
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == rc
    assert 'the partial recording was removed' in err
    assert list(tmp_path.iterdir()) == []


def test_sigterm_during_force_keeps_the_old_recording(tmp_path, py_env):
    import signal

    out = tmp_path / 'b'
    assert run(out, '--revolutions', 1) == 0
    before = tree(tmp_path)
    proc = _start_long_make_bag(py_env, out, '--force')
    try:
        _wait_for_bytes(proc, tmp_path)
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 143
    assert tree(tmp_path) == before

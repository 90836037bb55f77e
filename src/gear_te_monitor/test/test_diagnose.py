"""`diagnose` CLI on make_bag recordings: contract JSON, figures, and one-line failures."""
import json
import math
from pathlib import Path

import pytest
import yaml

from gear_sim.make_bag import main as make_bag
from gear_te_monitor.diagnose import main as diagnose_main
from gear_te_monitor.indicators import INDICATOR_KEYS

CONTRACT_KEYS = {'state', 'tooth_id', 'zone_start_deg', 'zone_end_deg', 'depth_ratio',
                 'depth', 'indicators', 'revolutions', 'pinion_speed_rpm'}
FIGURES = ('fig05_te_speed.png', 'fig06_tsa.png', 'fig07_residual.png',
           'fig09_moving_average.png', 'fig10_contact_zones.png',
           'fig11_indicator_curves.png')
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('recordings')
    made = {}

    def bag(name, depth=0.8, revolutions=20, seed=0):
        if name not in made:
            out = root / name
            assert make_bag([str(out), '--crack-tooth', '15', '--crack-depth', str(depth),
                             '--revolutions', str(revolutions), '--seed', str(seed)]) == 0
            made[name] = out
        return made[name]

    return bag


@pytest.fixture(scope='module')
def cracked(bags, cli, curves_cache, tmp_path_factory):
    """Run diagnose (a subprocess, as a user runs it) on tooth 15, depth 0.8, 20 revolutions."""
    out = tmp_path_factory.mktemp('diag')
    result = cli('diagnose', bags('cracked'), '--json', out / 'd.json', '--figures',
                 out / 'figs', '--curves-cache', curves_cache,
                 env={'GEAR_PROGRESS_PERIOD_S': '0'})  # a progress line at every update
    return result, out


def is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def test_cracked_recording_exit_0_one_line_result_and_progress_lines(cracked):
    result, out = cracked
    assert result.returncode == 0, result.stderr
    # The result as one line on stdout, as estimate_depth prints its own.
    assert result.stdout.splitlines() == [
        result.stdout.strip()], result.stdout
    line = result.stdout.strip()
    assert line.startswith('crack on pinion tooth 15, depth ratio 0.'), line
    assert f'(JSON {out / "d.json"}, {len(FIGURES)} figures in {out / "figs"})' in line
    # stderr is not a terminal: progress as plain lines (no bar, no carriage returns),
    # for the replay and for the figure writing, each ending with its "done" line.
    err = result.stderr.splitlines()
    assert '\r' not in result.stderr and err, result.stderr
    assert all(ln.startswith('diagnose: ') for ln in err), err
    assert any(ln.startswith('diagnose: done, ') and ln.endswith(' s') for ln in err), err
    assert f'diagnose: figures: done, {len(FIGURES)} figures' in '\n'.join(err), err


def test_json_dash_writes_the_json_to_stdout_and_the_result_to_stderr(
        bags, curves_cache, tmp_path, capsys):
    bag = bags('cracked')
    capsys.readouterr()
    assert diagnose_main([bag, '--json', '-', '--curves-cache', curves_cache,
                          '--no-progress']) == 0
    got = capsys.readouterr()
    data = json.loads(got.out)
    assert CONTRACT_KEYS <= set(data) and data['state'] == 'crack' and data['tooth_id'] == 15
    assert got.err.splitlines() == [f'{data["message"]} (JSON stdout)']
    assert not (Path.cwd() / '-').exists()


def test_cracked_recording_json_follows_the_contract(cracked):
    data = json.loads((cracked[1] / 'd.json').read_text())
    assert CONTRACT_KEYS <= set(data)
    assert data['state'] == 'crack'
    assert data['tooth_id'] == 15 and isinstance(data['tooth_id'], int)
    assert set(data['depth']) == set(INDICATOR_KEYS) == set(data['indicators'])
    assert all(is_number(v) for v in data['indicators'].values())
    # A per-indicator depth is a number, or null where that indicator is below its
    # resolution / flat (S_r and S_alpha barely move with the crack).
    assert all(is_number(v) or (v is None and data['depth_flags'][k] in ('low', 'flat'))
               for k, v in data['depth'].items())
    assert all(is_number(data['depth'][k]) for k in ('crest_factor', 'impulse_factor',
                                                     'clearance_factor'))
    low, high = data['depth_interval']
    assert low <= data['depth_ratio'] <= high
    assert set(data['depth_flags']) == set(INDICATOR_KEYS) and is_number(data['depth_mean_all'])
    assert abs(data['depth_ratio'] - 0.8) <= 0.05
    assert data['revolutions'] == 10 and isinstance(data['revolutions'], int)
    assert data['pinion_speed_rpm'] == pytest.approx(1000.0, rel=0.01)
    # The corrected zone (degrees) lies in tooth 15's contact zone 114.5-132.7 deg (Fig. 10).
    assert 114.0 < data['zone_start_deg'] <= data['zone_end_deg'] < 133.0
    assert data['message'].startswith('crack on pinion tooth 15')
    # The matched tooth decision (model.md 6.1): runner-up, margin, the score of each tooth.
    assert isinstance(data['runner_up_tooth'], int) and data['runner_up_tooth'] not in (0, 15)
    assert 0.2 <= data['tooth_confidence'] <= 1.0
    tooth = data['tooth']
    assert (tooth['status'], tooth['best']) == ('decided', 15)
    if tooth['named_by'] == 'detection':  # the detection's whitened z named the teeth
        z = tooth['z_per_tooth']
        ranked = sorted(range(1, 45), key=lambda k: -z[k - 1])
        assert ranked[:2] == [15, data['runner_up_tooth']]
        assert data['tooth_confidence'] == pytest.approx(1 - z[ranked[1] - 1] / z[14])
    else:
        assert tooth['runner_up'] == data['runner_up_tooth']
    assert len(tooth['scores']) == 44 and max(tooth['scores']) == tooth['scores'][14]
    assert tooth['z'] >= 5.0 and tooth['noise'] > 0
    assert abs(tooth['signature_shift_deg']) < 0.25  # the rig's index offset is right
    assert data['revolutions_complete'] >= 10 and data['revolutions_needed'] == 10
    assert data['counters']['lost_pulses'] == 0


def test_figures_are_written(cracked):
    data = json.loads((cracked[1] / 'd.json').read_text())
    figs = cracked[1] / 'figs'
    assert sorted(p.name for p in figs.iterdir()) == sorted(FIGURES)
    assert [Path(p).name for p in data['figures']] == list(FIGURES)
    for name in FIGURES:
        raw = (figs / name).read_bytes()
        assert raw.startswith(PNG_MAGIC) and len(raw) > 30_000, name
        width, height = int.from_bytes(raw[16:20], 'big'), int.from_bytes(raw[20:24], 'big')
        assert width >= 900 and height >= 400, (name, width, height)


def test_same_answer_as_the_pipeline_itself(bags, curves_cache, cracked):
    from gear_io.sources import open_recording
    from gear_rig.rig import load_rig
    from gear_te_monitor.curves import load_or_build_curves
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

    rig, settings = load_rig(), MonitorSettings()
    curves = load_or_build_curves(rig, settings.max_order(rig.pinion.teeth), curves_cache)
    pipe = MonitorPipeline(rig, settings, curves)
    for _, batch in open_recording(bags('cracked')).batches():
        pipe.feed(batch)
    est = pipe.evaluate().estimate
    data = json.loads((cracked[1] / 'd.json').read_text())
    assert data['tooth_id'] == est.tooth_id
    assert data['depth_ratio'] == est.depth_ratio
    assert data['indicators']['crest_factor'] == est.crest_factor


def test_healthy_recording(bags, curves_cache, tmp_path, capsys):
    out = tmp_path / 'h.json'
    bag = bags('healthy', depth=0.0, seed=4)
    capsys.readouterr()  # make_bag's report
    assert diagnose_main([bag, '--json', out,
                          '--curves-cache', curves_cache, '--figures', tmp_path / 'f',
                          '--no-progress']) == 0
    data = json.loads(out.read_text())
    assert data['state'] == 'healthy' and data['tooth_id'] == 0
    assert data['zone_start_deg'] is None and data['zone_end_deg'] is None
    assert data['depth_ratio'] is None and all(v is None for v in data['depth'].values())
    assert all(is_number(v) for v in data['indicators'].values())
    assert len(list((tmp_path / 'f').glob('*.png'))) == len(FIGURES)
    got = capsys.readouterr()
    assert got.err == ''  # --no-progress
    assert got.out.splitlines() == [f'{data["message"]} (JSON {out}, {len(FIGURES)} figures '
                                    f'in {tmp_path / "f"})']
    assert got.out.startswith('healthy: ')


def test_fewer_revolutions_uses_the_last_n(bags, curves_cache, tmp_path):
    out = tmp_path / 'd.json'
    assert diagnose_main([bags('cracked'), '--json', out, '--revolutions', '5',
                          '--curves-cache', curves_cache, '--no-progress']) == 0
    data = json.loads(out.read_text())
    assert data['revolutions'] == 5 and data['tooth_id'] == 15


def test_too_short_writes_collecting_and_says_how_many(bags, cli, error_line, curves_cache,
                                                       tmp_path):
    out = tmp_path / 'short.json'
    line = error_line(cli('diagnose', bags('short', revolutions=3), '--json', out,
                          '--curves-cache', curves_cache))
    assert '2 complete revolutions, 10 needed' in line
    data = json.loads(out.read_text())
    assert data['state'] == 'collecting' and data['revolutions'] == 2
    assert data['tooth_id'] == 0 and data['depth_ratio'] is None


def write_bag(path, topics):
    """A rosbag2 (mcap) bag with ``topics``: {topic: (msgtype, [cdr bytes])}."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from gear_msgs_py.typestore import gear_typestore

    store = gear_typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic, (msgtype, records) in topics.items():
            conn = writer.add_connection(topic, msgtype, typestore=store)
            for i, raw in enumerate(records):
                writer.write(conn, 1_000_000 * (i + 1), raw)
    return path


def string_only_bag(path, _bags):
    from gear_msgs_py.typestore import gear_typestore

    store = gear_typestore()
    msg = store.types['std_msgs/msg/String'](data='hello')
    raw = bytes(store.serialize_cdr(msg, 'std_msgs/msg/String'))
    return write_bag(path, {'/chatter': ('std_msgs/msg/String', [raw] * 3)})


def pinion_only_bag(path, bags):
    from gear_io.sources import open_recording
    from gear_msgs_py.typestore import ENCODER_INTERVALS, serialize_encoder_intervals

    raws = [serialize_encoder_intervals(b) for e, b in open_recording(bags('cracked'))
            if e == 'pinion']
    return write_bag(path, {'/gear/encoder/pinion': (ENCODER_INTERVALS, raws)})


def truncated_mcap(path, bags):
    src = next(bags('cracked').glob('*.mcap')).read_bytes()
    path = path.with_suffix('.mcap')
    path.write_bytes(src[:len(src) // 2])
    return path


def truncated_bag(path, bags):
    src = bags('cracked')
    path.mkdir()
    (path / 'metadata.yaml').write_text((src / 'metadata.yaml').read_text())
    for f in src.glob('*.mcap'):
        (path / f.name).write_bytes(f.read_bytes()[:len(f.read_bytes()) * 2 // 3])
    return path


def garbage_mcap(path, _bags):
    path = path.with_suffix('.mcap')
    path.write_bytes(bytes(range(256)) * 64)
    return path


def garbage_file(path, _bags):
    path = path.with_suffix('.dat')
    path.write_bytes(b'\x00garbage' * 100)
    return path


def missing(path, _bags):
    return path / 'does-not-exist'


def fifo_csv(path, _bags):
    import os

    path = path.with_suffix('.csv')
    os.mkfifo(path)  # opening it for reading would block until a writer comes
    return path


def nan_lines_csv(path, _bags):
    path = path.with_suffix('.csv')
    path.write_text('# pulses_per_rev: nan\nencoder,interval_s\npinion,1e-5\ngear,1e-5\n')
    return path


def inf_lines_csv(path, _bags):
    path = path.with_suffix('.csv')
    path.write_text('# pulses_per_rev: inf\nencoder,interval_s\npinion,1e-5\ngear,1e-5\n')
    return path


def header_only_csv(path, _bags):
    path = path.with_suffix('.csv')
    path.write_text('encoder,interval_s\n')
    return path


def huge_value_csv(path, _bags):
    path = path.with_suffix('.csv')
    path.write_text('encoder,interval_s\npinion,' + '7' * 2_000_000 + 'x\n')
    return path


@pytest.mark.parametrize('make,needle', [
    (missing, 'no such file or directory'),
    (truncated_mcap, 'truncated'),
    (truncated_bag, 'corrupt'),
    (garbage_mcap, 'not an mcap file'),
    (garbage_file, 'unknown recording type'),
    (fifo_csv, 'not a regular file'),
    (string_only_bag, 'no gear_msgs/msg/EncoderIntervals topics'),
    (pinion_only_bag, 'no gear encoder data'),
    (nan_lines_csv, 'pulses_per_rev nan is not an integer'),
    (inf_lines_csv, 'pulses_per_rev inf is not an integer'),
    (header_only_csv, 'no data rows after the header'),
    (huge_value_csv, '2000001 characters'),
], ids=lambda v: v.__name__ if callable(v) else '')
def test_bad_recording_exit_2_with_one_line(make, needle, bags, cli, error_line, curves_cache,
                                            tmp_path):
    bag = make(tmp_path / 'input', bags)
    out = tmp_path / 'out.json'
    line = error_line(cli('diagnose', bag, '--json', out, '--curves-cache', curves_cache))
    assert line.startswith('diagnose: ') and str(bag) in line
    assert needle in line and len(line) < 400
    assert not out.exists()


def test_never_writes_into_the_recording(bags, cli, error_line, tmp_path):
    bag = bags('cracked')
    before = sorted(p.name for p in bag.iterdir())
    assert 'refusing to write into the recording' in error_line(
        cli('diagnose', bag, '--json', bag / 'd.json'))
    assert 'refusing' in error_line(
        cli('diagnose', bag, '--json', tmp_path / 'd.json', '--figures', bag / 'figs'))
    mcap = next(bag.glob('*.mcap'))
    assert 'refusing' in error_line(cli('diagnose', mcap, '--json', mcap))
    assert sorted(p.name for p in bag.iterdir()) == before


@pytest.mark.parametrize('args,needle', [
    ((), 'required: --json'),
    (('--json',), 'expected one argument'),
    (('--json', 'x.json', '--revolutions', 'ten'), "'ten' is not an integer"),
    (('--json', 'x.json', '--revolutions', '0'), 'must be >= 1'),
])
def test_bad_arguments_exit_2_with_one_line(bags, cli, error_line, args, needle):
    line = error_line(cli('diagnose', bags('cracked'), *args))
    assert needle in line


def test_bad_rig_exit_2(bags, cli, error_line, tmp_path):
    rig = tmp_path / 'rig.yaml'
    rig.write_text('gearbox_name: x\n')
    line = error_line(cli('diagnose', bags('cracked'), '--json', tmp_path / 'd.json',
                          '--rig', rig))
    assert str(rig) in line and not (tmp_path / 'd.json').exists()


@pytest.mark.parametrize('offset', [360, -3.7])
def test_index_offset_outside_0_360_is_refused_with_one_line(bags, cli, error_line, tmp_path,
                                                             offset):
    from gear_rig.rig import load_rig

    raw = load_rig().to_dict()
    raw['encoder']['index_offset_deg'] = offset
    rig = tmp_path / 'rig.yaml'
    rig.write_text(yaml.safe_dump(raw), encoding='utf-8')
    line = error_line(cli('diagnose', bags('cracked'), '--json', tmp_path / 'd.json',
                          '--rig', rig))
    assert f'encoder.index_offset_deg = {offset} must be in [0, 360)' in line
    assert not (tmp_path / 'd.json').exists()


def test_nan_is_written_as_null(bags, curves_cache, tmp_path):
    out = tmp_path / 'short.json'
    assert diagnose_main([bags('short', revolutions=3), '--json', out, '--curves-cache',
                          curves_cache, '--no-progress']) == 2
    text = out.read_text()
    assert 'NaN' not in text and 'Infinity' not in text
    data = json.loads(text)
    assert data['zone_start_deg'] is None
    assert is_number(data['pinion_speed_rpm']) and math.isfinite(data['pinion_speed_rpm'])


def test_input_fault_writes_fault_and_exits_2(cli, error_line, curves_cache, tmp_path):
    # A DAQ file whose two encoders turn equally fast contradicts the 59/44 teeth counts.
    import numpy as np

    daq = tmp_path / 'ratio1.npz'
    iv = np.full(3600 * 20, 60.0 / 1000.0 / 3600.0)  # 1.2 s: the ratio check needs > 1 s
    np.savez(daq, pinion=iv, gear=iv.copy())
    out = tmp_path / 'f.json'
    line = error_line(cli('diagnose', daq, '--json', out, '--curves-cache', curves_cache))
    assert 'speed ratio' in line and 'state fault' in line
    data = json.loads(out.read_text())
    assert data['state'] == 'fault' and data['tooth_id'] == 0
    assert data['message'].startswith('input fault: speed ratio pinion/gear 1.0000')


def _with_umask(mask, fn):
    import os

    old = os.umask(mask)
    try:
        return fn()
    finally:
        os.umask(old)


@pytest.mark.parametrize('mask', [0o022, 0o027, 0o002])
def test_json_mode_follows_the_umask(tmp_path, mask):
    from gear_te_monitor.cli import write_json

    out = tmp_path / 'd.json'
    _with_umask(mask, lambda: write_json(out, {'state': 'healthy'}))
    assert out.stat().st_mode & 0o777 == 0o666 & ~mask
    assert json.loads(out.read_text()) == {'state': 'healthy'}
    assert [p.name for p in tmp_path.iterdir()] == ['d.json']


def test_diagnose_outputs_follow_the_umask(cracked):
    import os

    mask = os.umask(0o022)
    os.umask(mask)  # the child inherited this process's umask
    _, out = cracked
    assert (out / 'd.json').stat().st_mode & 0o777 == 0o666 & ~mask
    assert (out / 'figs').stat().st_mode & 0o777 == 0o777 & ~mask
    assert all(p.stat().st_mode & 0o777 == 0o666 & ~mask for p in (out / 'figs').iterdir())


def test_unwritable_json_leaves_no_figures(bags, curves_cache, tmp_path, capsys):
    not_a_file = tmp_path / 'taken'
    not_a_file.mkdir()
    figs = tmp_path / 'new' / 'figs'
    capsys.readouterr()
    assert diagnose_main([bags('cracked'), '--json', not_a_file, '--figures', figs,
                          '--curves-cache', curves_cache, '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'names a directory' in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ['taken']  # not even figs' parent
    assert list(not_a_file.iterdir()) == []


def test_figures_folder_holds_only_this_runs_figures(bags, curves_cache, tmp_path, cli,
                                                     error_line):
    figs = tmp_path / 'figs'
    assert diagnose_main([bags('cracked'), '--json', tmp_path / 'a.json', '--figures', figs,
                          '--curves-cache', curves_cache, '--no-progress']) == 0
    assert sorted(p.name for p in figs.iterdir()) == sorted(FIGURES)
    (figs / 'notes.txt').write_text('mine')
    (figs / 'fig06_tsa.png.bak').write_text('mine too')
    # Too short for a diagnosis: this run draws Fig. 5 only.
    error_line(cli('diagnose', bags('short', revolutions=3), '--json', tmp_path / 'b.json',
                   '--figures', figs, '--curves-cache', curves_cache))
    data = json.loads((tmp_path / 'b.json').read_text())
    assert data['state'] == 'collecting'
    assert sorted(p.name for p in figs.iterdir()) == [
        'fig05_te_speed.png', 'fig06_tsa.png.bak', 'notes.txt']
    assert [Path(p).name for p in data['figures']] == ['fig05_te_speed.png']
    assert (figs / 'notes.txt').read_text() == 'mine'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['a.json', 'b.json', 'figs']

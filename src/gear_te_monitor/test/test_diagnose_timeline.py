"""``diagnose --timeline / --timeline-out / --mcap-out`` on a small growing-crack recording."""
import csv
import json
import math
from pathlib import Path

import pytest

from gear_te_monitor.diagnose import main as diagnose_main
from gear_te_monitor.timeline import TIMELINE_COLUMNS

MCAP_TOPICS = {'/gear/crack', '/gear/diagnosis', '/gear/tsa', '/gear/moving_average'}


@pytest.fixture(scope='module')
def grown_bag(tmp_path_factory):
    """400 revolutions (24 s) at 1000 rpm: healthy 4 s, then tooth 15 growing 0.3 -> 0.9."""
    from gear_sim.make_bag import main as make_bag

    out = tmp_path_factory.mktemp('grown') / 'bag'
    assert make_bag([str(out), '--revolutions', '400', '--crack-growth', '0.3:0.9',
                     '--crack-onset-s', '4', '--seed', '3']) == 0
    return out


@pytest.fixture(scope='module')
def run(grown_bag, curves_cache, tmp_path_factory):
    out = tmp_path_factory.mktemp('timeline_out')
    code = diagnose_main([str(grown_bag), '--json', str(out / 'd.json'), '--timeline', '2s',
                          '--timeline-out', str(out / 't.csv'), '--mcap-out',
                          str(out / 'o.mcap'), '--figures', str(out / 'figs'),
                          '--curves-cache', str(curves_cache), '--no-progress'])
    return code, out


def test_json_has_onset_and_growth_rate(run):
    code, out = run
    assert code == 0
    d = json.loads((out / 'd.json').read_text())
    assert d['timeline']['step'] == '2s' and d['timeline']['rows'] == len(
        list(csv.DictReader((out / 't.csv').open())))
    on = d['onset']
    assert set(on) >= {'time_s', 'revolution', 'tooth_id', 'depth_ratio'}
    assert on['tooth_id'] == 15 and 4.0 <= on['time_s'] <= 10.0
    g = d['growth_rate']
    truth = 0.6 / 20.0 * 3600  # 108 per hour
    assert set(g) >= {'per_hour', 'low', 'high'} and g['per_hour'] == pytest.approx(truth,
                                                                                   rel=0.15)
    assert d['state'] == 'crack' and d['tooth_id'] == 15
    assert (out / 'figs' / 'timeline.png').stat().st_size > 10_000


def test_csv_rows_every_step(run):
    _, out = run
    rows = list(csv.DictReader((out / 't.csv').open()))
    assert tuple(rows[0]) == TIMELINE_COLUMNS
    assert 10 <= len(rows) <= 12  # 24 s every 2 s, the first once 10 revolutions are in
    t = [float(r['time_s']) for r in rows]
    assert all(1.9 <= b - a <= 2.1 for a, b in zip(t, t[1:]))
    assert rows[0]['state'] == 'healthy' and rows[-1]['state'] == 'crack'
    assert rows[-1]['tooth_id'] == '15' and float(rows[-1]['depth_ratio']) > 0.8


def test_mcap_out_decodes_with_anyreader_and_the_mcap_ros2_decoder(run):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    _, out = run
    n_rows = len(list(csv.DictReader((out / 't.csv').open())))
    seen = {}
    with AnyReader([out / 'o.mcap']) as reader:
        for conn, stamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            seen.setdefault(conn.topic, []).append((stamp, msg))
    assert set(seen) == MCAP_TOPICS and all(len(v) == n_rows for v in seen.values())
    last = seen['/gear/crack'][-1][1]
    assert last.tooth_id == 15 and last.state == 2
    # the trend so far: the onset once confirmed, the growth rate once it can be fitted
    d = json.loads((out / 'd.json').read_text())
    assert last.onset_time == pytest.approx(d['onset']['time_s'], abs=1e-6)
    assert last.growth_rate_per_hour == pytest.approx(d['growth_rate']['per_hour'], rel=1e-9)
    assert last.growth_rate_low == pytest.approx(d['growth_rate']['low'], rel=1e-9)
    assert last.growth_rate_high == pytest.approx(d['growth_rate']['high'], rel=1e-9)
    assert last.growth_rate_low < last.growth_rate_per_hour < last.growth_rate_high
    first = seen['/gear/crack'][0][1]
    assert math.isnan(first.onset_time) and math.isnan(first.growth_rate_per_hour)
    assert math.isnan(first.growth_rate_low) and math.isnan(first.growth_rate_high)
    status = seen['/gear/diagnosis'][-1][1].status[0]
    assert status.hardware_id and any(kv.key == 'depth_ratio' for kv in status.values)
    assert len(seen['/gear/tsa'][-1][1].values) == 3600
    decoded = 0
    with (out / 'o.mcap').open('rb') as f:
        for _, channel, _message, ros in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            assert ros is not None and channel.topic in MCAP_TOPICS
            decoded += 1
    assert decoded == 4 * n_rows


def test_timeline_json_out(grown_bag, curves_cache, tmp_path):
    assert diagnose_main([str(grown_bag), '--json', str(tmp_path / 'd.json'), '--timeline',
                          '60', '--timeline-out', str(tmp_path / 't.json'), '--curves-cache',
                          str(curves_cache), '--no-progress']) == 0
    t = json.loads((tmp_path / 't.json').read_text())
    assert t['step'] == '60' and len(t['rows']) == 7  # once 10 are in, then every 60
    revs = [r['revolution'] for r in t['rows']]
    assert revs[0] <= 11 and all(b - a == 60 for a, b in zip(revs, revs[1:]))
    assert set(t) >= {'onset', 'growth_rate'}


@pytest.mark.parametrize('flags, words', [
    (['--timeline', '5'], 'shorter than the 10 revolutions'),
    (['--timeline', '0.3s'], 'shorter than the 10 revolutions'),
    (['--timeline', '30s'], 'longer than the recording'),
    (['--timeline', 'often'], 'must be revolutions'),
    (['--timeline', '10', '--timeline-out', 'x.txt'], 'must end in .csv or .json'),
])
def test_bad_step_or_output_one_line_exit_2(grown_bag, curves_cache, tmp_path, capsys,
                                             flags, words):
    flags = [str(tmp_path / f) if f.endswith('.txt') else f for f in flags]
    code = diagnose_main([str(grown_bag), '--json', str(tmp_path / 'd.json'), *flags,
                          '--curves-cache', str(curves_cache), '--no-progress'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and words in err[0], err
    assert not (tmp_path / 'd.json').exists()


def test_existing_outputs_need_force(grown_bag, curves_cache, tmp_path, capsys):
    tl, mc = tmp_path / 't.csv', tmp_path / 'o.mcap'
    tl.write_text('recorded by the user\n')
    mc.write_bytes(b'keep me')
    base = [str(grown_bag), '--json', str(tmp_path / 'd.json'), '--timeline', '5s',
            '--curves-cache', str(curves_cache), '--no-progress']
    for flag, path in (('--timeline-out', tl), ('--mcap-out', mc)):
        assert diagnose_main([*base, flag, str(path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and 'use --force' in err[0]
    assert tl.read_text() == 'recorded by the user\n' and mc.read_bytes() == b'keep me'
    assert not (tmp_path / 'd.json').exists()
    assert diagnose_main([*base, '--timeline-out', str(tl), '--mcap-out', str(mc),
                          '--force']) == 0
    assert tl.read_text().startswith('time_s,') and Path(mc).read_bytes()[:5] == b'\x89MCAP'
    assert not list(tmp_path.glob('.*.part'))

"""``--power`` / ``--speed-rpm``: the curves' operating point on the CLIs, and bad values."""
import json

import pytest

from gear_sim.make_bag import main as make_bag
from gear_te_monitor.curves_cli import main as curves_main
from gear_te_monitor.diagnose import main as diagnose_main
from gear_te_monitor.estimate_depth_cli import main as estimate_main

INDICATORS = ['--crest-factor', '1.8', '--impulse-factor', '2.0', '--clearance-factor', '2.2',
              '--s-r', '0.14', '--s-alpha', '1.77']


@pytest.fixture(scope='module')
def cracked(tmp_path_factory):
    out = tmp_path_factory.mktemp('rec') / 'q06'
    assert make_bag([str(out), '--crack-tooth', '15', '--crack-depth', '0.6',
                     '--revolutions', '12', '--seed', '3']) == 0
    return out


def test_power_changes_the_curves_key_and_the_json_says_which(cracked, curves_cache, tmp_path,
                                                              capsys):
    """`diagnose --power`: other curves (another cache file), operating_point.power_w."""
    runs = {}
    for power in (None, 2000.0):
        out = tmp_path / f'd{power}.json'
        args = [str(cracked), '--json', str(out), '--curves-cache',
                str(curves_cache), '--no-progress']
        assert diagnose_main(args + ([] if power is None else ['--power', str(power)])) == 0
        runs[power] = json.loads(out.read_text())
    nominal, loaded = runs[None], runs[2000.0]
    assert nominal['operating_point'] == {'pinion_speed_rpm': 1000.0, 'power_w': 2700.0}
    assert loaded['operating_point'] == {'pinion_speed_rpm': 1000.0, 'power_w': 2000.0}
    assert nominal['curves_cache'] != loaded['curves_cache']
    # the same recording, so the same indicators; the depth comes from other curves
    assert nominal['indicators'] == loaded['indicators']
    assert nominal['depth_ratio'] != loaded['depth_ratio']


def test_curves_cli_keys_each_operating_point(curves_cache, tmp_path, capsys):
    files = {}
    for extra in ([], ['--power', '2000'], ['--speed-rpm', '1501.2']):
        out = tmp_path / 'c.json'
        assert curves_main(['--cache-dir', str(curves_cache), '--no-progress', '--json',
                            str(out), *extra]) == 0
        data = json.loads(out.read_text())
        files[tuple(extra)] = (data['cache_file'], data['operating_point'])
    assert len({f for f, _ in files.values()}) == 3
    assert files[()][1] == {'pinion_speed_rpm': 1000.0, 'power_w': 2700.0}
    assert files[('--power', '2000')][1] == {'pinion_speed_rpm': 1000.0, 'power_w': 2000.0}
    # a given speed is rounded to the monitor's bin, so the caches are shared
    assert files[('--speed-rpm', '1501.2')][1] == {'pinion_speed_rpm': 1500.0,
                                                    'power_w': 2700.0}


def test_estimate_depth_at_another_power(curves_cache, tmp_path, capsys):
    out = tmp_path / 'e.json'
    assert estimate_main([*INDICATORS, '--curves-cache', str(curves_cache), '--no-progress',
                          '--power', '2000', '--json', str(out)]) == 0
    assert json.loads(out.read_text())['operating_point']['power_w'] == 2000.0


@pytest.mark.parametrize('value', ['-5', 'nan', 'inf', '1e15', '0', 'lots'])
@pytest.mark.parametrize('module,extra', [
    ('diagnose', ['BAG', '--json', 'OUT']),
    ('curves_cli', []),
    ('estimate_depth_cli', [*INDICATORS, '--json', 'OUT'])])
def test_bad_power_is_one_line_exit_2(cli, error_line, tmp_path, module, extra, value):
    args = [str(tmp_path / 'x.json') if a == 'OUT' else str(tmp_path / 'missing_bag')
            if a == 'BAG' else a for a in extra]
    line = error_line(cli(module, *args, '--power', value, '--curves-cache'
                          if module != 'curves_cli' else '--cache-dir', tmp_path / 'cache'))
    assert '--power' in line
    assert not (tmp_path / 'x.json').exists() and not (tmp_path / 'cache').exists()


@pytest.mark.parametrize('value', ['100', '-1', 'nan', '1e9'])
def test_bad_speed_is_one_line_exit_2(cli, error_line, tmp_path, value):
    line = error_line(cli('curves_cli', '--speed-rpm', value, '--cache-dir', tmp_path))
    assert '--speed-rpm' in line

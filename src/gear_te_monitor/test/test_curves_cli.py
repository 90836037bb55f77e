"""`curves` CLI: builds and caches the indicator curves, reports where, writes JSON."""
import json
import math

import numpy as np

from gear_te_monitor.curves import load_curves
from gear_te_monitor.curves_cli import main as curves_main
from gear_te_monitor.indicators import INDICATOR_KEYS


def test_first_run_builds_and_prints_the_table(curves_build):
    cache, result = curves_build
    lines = result.stdout.strip().splitlines()
    assert lines[0].startswith('built indicator curves')
    path = lines[0].rsplit(': ', 1)[1]
    assert path.startswith(str(cache)) and path.endswith('.npz')
    assert lines[1].split() == ['q', 'CF', 'IF', 'CLF', 'S_r', 'S_alpha']
    rows = [list(map(float, row.split())) for row in lines[2:]]
    assert len(rows) == 21 and rows[0][0] == 0.0 and rows[-1][0] == 1.0
    # The cracked gear's crest factor rises well above the healthy one (paper Fig. 11a).
    assert rows[-1][1] > 1.3 * rows[0][1]


def test_second_run_is_cached_and_json_matches_the_cache_file(curves_cache, tmp_path, capsys,
                                                              monkeypatch):
    import gear_te_monitor.curves as curves_module

    def no_simulation(*args, **kwargs):
        raise AssertionError('the cached curves were simulated again')

    monkeypatch.setattr(curves_module, 'build_curves', no_simulation)
    out = tmp_path / 'curves.json'
    assert curves_main(['--cache-dir', curves_cache, '--json', out, '--no-progress']) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith('cached indicator curves')
    data = json.loads(out.read_text())
    assert np.allclose(data['depths'], np.linspace(0, 1, 21))
    assert set(data['values']) == set(INDICATOR_KEYS)
    stored = load_curves(data['cache_file'])
    for key in INDICATOR_KEYS:
        assert len(data['values'][key]) == 21
        assert all(isinstance(v, float) and math.isfinite(v) for v in data['values'][key])
        assert np.array_equal(data['values'][key], stored.values[key])
    assert data['metadata']['n_avg'] == 10


def test_force_rebuilds_the_same_curves(curves_cache, tmp_path, capsys):
    out = tmp_path / 'forced.json'
    assert curves_main(['--cache-dir', curves_cache, '--json', out, '--force',
                        '--no-progress']) == 0
    assert capsys.readouterr().out.startswith('built indicator curves')
    again = tmp_path / 'again.json'
    assert curves_main(['--cache-dir', curves_cache, '--json', again, '--no-progress']) == 0
    a, b = json.loads(out.read_text()), json.loads(again.read_text())
    assert a['values'] == b['values']  # seeded simulations: rebuilt bit for bit


def test_bad_arguments_exit_2_with_one_line(cli, error_line, tmp_path):
    assert 'revolutions' in error_line(cli('curves_cli', '--revolutions', '0'))
    rig = tmp_path / 'no-such-rig.yaml'
    assert str(rig) in error_line(cli('curves_cli', '--rig', rig))
    blocker = tmp_path / 'file'
    blocker.write_text('not a directory')
    assert 'not a directory' in error_line(cli('curves_cli', '--cache-dir', blocker))
    assert 'unrecognized' in error_line(cli('curves_cli', '--bogus'))

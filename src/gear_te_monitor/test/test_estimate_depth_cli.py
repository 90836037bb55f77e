"""`estimate_depth` CLI: inverts the cached curves for given indicator values."""
import json

import numpy as np
import pytest

from gear_te_monitor.curves_cli import main as curves_main
from gear_te_monitor.estimate_depth_cli import main as estimate_main
from gear_te_monitor.indicators import INDICATOR_KEYS

FLAGS = {k: '--' + k.replace('_', '-') for k in INDICATOR_KEYS}


@pytest.fixture(scope='module')
def curves(curves_cache, tmp_path_factory):
    out = tmp_path_factory.mktemp('c') / 'curves.json'
    assert curves_main(['--cache-dir', curves_cache, '--json', out, '--no-progress']) == 0
    data = json.loads(out.read_text())
    return np.asarray(data['depths']), {k: np.asarray(v) for k, v in data['values'].items()}


def values_at(curves, q):
    """Indicator values read off the curves at depth q (linear between grid points)."""
    depths, values = curves
    return {k: float(np.interp(q, depths, values[k])) for k in INDICATOR_KEYS}


def run(curves_cache, out, values, *extra):
    args = [a for k in INDICATOR_KEYS for a in (FLAGS[k], repr(values[k]))]
    return estimate_main([*args, '--curves-cache', curves_cache, '--json', out,
                          '--no-progress', *extra])


def test_values_on_the_curves_at_0_7_give_0_7(curves, curves_cache, tmp_path, capsys):
    out = tmp_path / 'depth.json'
    assert run(curves_cache, out, values_at(curves, 0.7)) == 0
    data = json.loads(out.read_text())
    assert set(data['depth']) == set(INDICATOR_KEYS)
    # The fit smooths the 5-seed mean (noise about 0.01 in value, 0.008 in depth), so a
    # value read off the raw mean at a grid depth comes back within 4 of those, not exactly.
    assert data['depth_ratio'] == pytest.approx(0.7, abs=0.03)
    for k in INDICATOR_KEYS:
        if k in ('s_r', 's_alpha') and data['depth_flags'][k] in ('low', 'flat'):
            assert data['depth'][k] is None  # below these weak curves' resolution
            continue
        assert data['depth_flags'][k] == 'ok'
        if k in ('s_r', 's_alpha'):
            continue  # flat curves: the same value noise is a large depth difference
        assert data['depth'][k] == pytest.approx(0.7, abs=0.03)
    low, high = data['depth_interval']
    assert low < 0.7 < high
    assert f"depth ratio {data['depth_ratio']:.3f} ({low:.3f}-{high:.3f})" in \
        capsys.readouterr().out


def test_between_grid_points(curves, curves_cache, tmp_path):
    out = tmp_path / 'depth.json'
    assert run(curves_cache, out, values_at(curves, 0.72)) == 0
    data = json.loads(out.read_text())
    # PCHIP through the knots vs the straight line the test read off: within 0.01.
    assert data['depth_ratio'] == pytest.approx(0.72, abs=0.01)
    for k in ('crest_factor', 'impulse_factor', 'clearance_factor'):
        assert data['depth'][k] == pytest.approx(0.72, abs=0.01)


def test_value_beyond_the_curve_is_clipped_and_left_out(curves, curves_cache, tmp_path):
    values = values_at(curves, 0.6)
    values['crest_factor'] = 2 * float(curves[1]['crest_factor'][-1])
    out = tmp_path / 'depth.json'
    assert run(curves_cache, out, values) == 0
    data = json.loads(out.read_text())
    assert data['depth_flags']['crest_factor'] == 'high'
    assert data['depth']['crest_factor'] == 1.0
    # The combined estimate is the mean of the in-range IF and CLF estimates only.
    assert data['depth_ratio'] == pytest.approx(
        (data['depth']['impulse_factor'] + data['depth']['clearance_factor']) / 2)
    assert data['depth_ratio'] == pytest.approx(0.6, abs=0.03)  # smoothed 5-seed mean


@pytest.mark.parametrize('change,needle', [
    (('--s-alpha',), 'required: --s-alpha'),
    (('--crest-factor', 'abc'), "'abc' is not a number"),
    (('--impulse-factor', 'nan'), 'not a finite number'),
    (('--clearance-factor', 'inf'), 'not a finite number'),
    (('--revolutions', '-3'), 'must be >= 1'),
    (('--bogus', '1'), 'unrecognized arguments'),
])
def test_bad_flags_exit_2_with_one_line(cli, error_line, tmp_path, change, needle):
    values = {FLAGS[k]: '1.5' for k in INDICATOR_KEYS}
    if len(change) == 1:
        values.pop(change[0])
    else:
        values[change[0]] = change[1]
    args = [a for kv in values.items() for a in kv]
    line = error_line(cli('estimate_depth_cli', *args, '--json', tmp_path / 'x.json'))
    assert needle in line
    assert not (tmp_path / 'x.json').exists()


def test_unwritable_json_and_bad_rig_exit_2(cli, error_line, curves_cache, tmp_path):
    args = [a for k in INDICATOR_KEYS for a in (FLAGS[k], '1.5')]
    target = tmp_path / 'no' / 'such' / 'dir' / 'x.json'
    line = error_line(cli('estimate_depth_cli', *args, '--curves-cache', curves_cache,
                          '--json', target, '--no-progress'))
    assert 'cannot write the JSON' in line
    rig = tmp_path / 'rig.yaml'
    rig.write_text('pinion: [unclosed\n')
    line = error_line(cli('estimate_depth_cli', *args, '--rig', rig, '--json',
                          tmp_path / 'x.json'))
    assert str(rig) in line

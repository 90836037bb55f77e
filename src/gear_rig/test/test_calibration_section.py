"""The optional ``calibration:`` section of a rig file and its baseline file."""
import dataclasses

import numpy as np
import pytest
import yaml

from gear_rig.calibration import baseline_sha256, write_baseline
from gear_rig.rig import RigError, load_rig


def _calibrated(tmp_path, **changes):
    """A calibrated rig file (fake baseline) in ``tmp_path``; returns its path."""
    rig = load_rig()
    tsa = np.sin(np.arange(rig.encoder.lines) * 2 * np.pi * 44 / rig.encoder.lines) * 1e-3
    write_baseline(tmp_path / 'cal.baseline.npz', tsa, lines=rig.encoder.lines,
                   pinion_teeth=44, gear_teeth=59, pinion_speed_rpm=1000.0, power=2700.0,
                   revolutions=19)
    section = {
        'status': 'ok', 'residual': 0.012, 'noise_floor': 0.015, 'threshold': 0.03,
        'te_mode': 'mesh', 'coupling': 'normal',
        'parameters': {'model.mesh_damping_ratio': {'value': 1.0, 'uncertainty': 0.05}},
        'operating_point': {'pinion_speed_rpm': 1000.0, 'power': 2700.0},
        'recording': {'name': 'healthy', 'sha256': 'ab' * 32},
        'baseline': {'file': 'cal.baseline.npz', 'sha256': baseline_sha256(tsa),
                     'revolutions': 19},
        'base_rig': 'table1.yaml', 'warning': '',
    }
    section.update(changes)
    d = rig.to_dict()
    d['calibration'] = section
    path = tmp_path / 'cal.yaml'
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


def test_loads_with_calibration(tmp_path):
    rig = load_rig(_calibrated(tmp_path))
    cal = rig.calibration
    assert cal.status == 'ok' and cal.ok and cal.baseline_tsa.shape == (3600,)
    assert cal.parameters[0].key == 'model.mesh_damping_ratio'
    assert load_rig().calibration is None
    # The fingerprint includes the calibration (own cache key), not the baseline's location.
    plain = dataclasses.replace(rig, calibration=None)
    assert rig.fingerprint() != plain.fingerprint()
    moved = tmp_path / 'moved'
    moved.mkdir()
    for f in ('cal.yaml', 'cal.baseline.npz'):
        (moved / f).write_bytes((tmp_path / f).read_bytes())
    assert load_rig(moved / 'cal.yaml').fingerprint() == rig.fingerprint()
    # A copy at another speed keeps the calibration (and its operating point).
    faster = rig.with_values({'operation.pinion_speed_rpm': 1500.0})
    assert faster.calibration == cal and faster.calibration.pinion_speed_rpm == 1000.0
    # to_yaml written elsewhere still finds the baseline (resolved path).
    other = tmp_path / 'elsewhere'
    other.mkdir()
    (other / 'r.yaml').write_text(rig.to_yaml())
    assert load_rig(other / 'r.yaml') == rig


def test_poor_is_kept(tmp_path):
    cal = load_rig(_calibrated(tmp_path, status='poor', warning='w')).calibration
    assert cal.status == 'poor' and not cal.ok


@pytest.mark.parametrize('changes, match', [
    ({'status': 'fine'}, 'calibration.status'),
    ({'residual': -1.0}, 'calibration.residual'),
    ({'extra': 1}, 'calibration.extra: unknown key'),
    ({'operating_point': {'pinion_speed_rpm': 1500.0, 'power': 2700.0}},
     'cal.baseline.npz: measured at pinion_speed_rpm = 1000'),
    ({'baseline': {'file': 'cal.baseline.npz', 'sha256': '0' * 64, 'revolutions': 19}},
     'cal.baseline.npz: content does not match'),
    ({'baseline': {'file': 'gone.npz', 'sha256': '0' * 64, 'revolutions': 19}},
     'gone.npz: missing'),
])
def test_refused(tmp_path, changes, match):
    with pytest.raises(RigError, match=match):
        load_rig(_calibrated(tmp_path, **changes))


def test_other_lines_refused(tmp_path):
    path = _calibrated(tmp_path)
    d = yaml.safe_load(path.read_text())
    d['encoder']['lines'] = 1800
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    with pytest.raises(RigError, match='3600 encoder lines.*the rig has 1800'):
        load_rig(path)

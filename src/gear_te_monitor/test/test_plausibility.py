"""Implausible or too coarse input is refused with its reason (issue 11 item 12).

Before: every interval 1e9 s (or 1e-300 s) gave a "healthy" JSON, and a cracked recording
stored as float16 gave "healthy", exit 0.
"""
from pathlib import Path

import numpy as np
import pytest

from gear_msgs_py.batch import EncoderBatch
from gear_rig.rig import load_rig
from gear_te_monitor.plausibility import (
    batch_problem,
    lines_problem,
    precision_problem,
    speed_problem,
)

RIG = load_rig()


def _batch(value: float, encoder: str = 'pinion', lines: int = 3600) -> EncoderBatch:
    return EncoderBatch(encoder_id=encoder, pulses_per_rev=lines, first_pulse_index=0,
                        stamp_s=0.0, intervals=np.full(1800, value), frame_id='')


def test_rig_speed_is_plausible_on_both_shafts():
    pinion = 60.0 / (1000.0 * 3600)
    gear = pinion * RIG.gear.teeth / RIG.pinion.teeth
    assert batch_problem(_batch(pinion), RIG) is None
    assert batch_problem(_batch(gear, 'gear'), RIG) is None


@pytest.mark.parametrize('value', [1e9, 1e-300, 1.0, 1e-9])
def test_implausible_speed_is_named(value):
    problem = speed_problem(_batch(value), RIG)
    assert problem is not None and 'outside the plausible 1..20000 rpm' in problem


def test_lines_must_be_the_rigs():
    assert 'the rig has 3600' in lines_problem(_batch(1e-5, lines=1024), RIG)


@pytest.mark.parametrize('dtype,refused', [('float16', True), ('float32', False),
                                           ('float64', False)])
def test_precision_at_the_rigs_speed(dtype, refused):
    problem = precision_problem(dtype, 60.0 / (1000.0 * 3600), RIG)
    assert (problem is not None) == refused
    if refused:
        assert 'float16' in problem and 'float64' in problem


@pytest.fixture(scope='module')
def streams(tmp_path_factory):
    """Intervals of a cracked (tooth 15, depth 0.4) and a healthy recording, 12 revolutions."""
    from gear_io.sources import open_recording
    from gear_sim.make_bag import main as make_bag

    root = tmp_path_factory.mktemp('plausibility')
    out = {}
    for name, depth in (('cracked', 0.4), ('healthy', 0.0)):
        bag = root / name
        assert make_bag([str(bag), '--crack-tooth', '15', '--crack-depth', str(depth),
                         '--revolutions', '12', '--seed', '3']) == 0
        got: dict = {'pinion': [], 'gear': []}
        for e, b in open_recording(bag):
            got[e].append(b.intervals)
        out[name] = {e: np.concatenate(v) for e, v in got.items()}
    return out


def _npz(path: Path, streams: dict, dtype: str = 'float64') -> Path:
    np.savez(path, **{e: v.astype(dtype) for e, v in streams.items()})
    return path


@pytest.mark.parametrize('value', [1e9, 1e-300])
def test_diagnose_refuses_implausible_intervals(tmp_path, cli, error_line, curves_cache,
                                                value):
    n = 3600 * 12
    ratio = RIG.gear.teeth / RIG.pinion.teeth
    path = tmp_path / 'const.npz'
    np.savez(path, pinion=np.full(n, value), gear=np.full(n * 44 // 59, value * ratio))
    out = tmp_path / 'd.json'
    line = error_line(cli('diagnose', path, '--json', out, '--curves-cache', curves_cache,
                          '--no-progress'))
    assert str(path) in line and 'outside the plausible' in line
    assert not out.exists()


def test_diagnose_refuses_float16_and_reads_float32(tmp_path, streams, cli, error_line,
                                                   curves_cache):
    import json

    coarse = _npz(tmp_path / 'f16.npz', streams['cracked'], 'float16')
    out = tmp_path / 'f16.json'
    line = error_line(cli('diagnose', coarse, '--json', out, '--curves-cache', curves_cache,
                          '--no-progress'))
    assert 'stored as float16' in line and 'store the intervals as float64' in line
    assert not out.exists()
    fine = _npz(tmp_path / 'f32.npz', streams['cracked'], 'float32')
    out = tmp_path / 'f32.json'
    r = cli('diagnose', fine, '--json', out, '--curves-cache', curves_cache, '--no-progress')
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    assert data['state'] == 'crack' and data['tooth_id'] == 15


def test_calibrate_refuses_float16(tmp_path, streams, cli, error_line):
    coarse = _npz(tmp_path / 'healthy16.npz', streams['healthy'], 'float16')
    out = tmp_path / 'cal.yaml'
    line = error_line(cli('calibrate_cli', coarse, '--out', out))
    assert 'stored as float16' in line
    assert not out.exists()

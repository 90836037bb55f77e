"""The growing crack: its schedule, the stream stepping it, and make_bag's flags."""
import math

import numpy as np
import pytest

from gear_rig.rig import load_rig
from gear_sim.crack_growth import CrackGrowth, GrowthError, growth_per_hour, parse_growth
from gear_sim.encoder import CounterSettings, EncoderStream
from gear_sim.make_bag import main as make_bag
from gear_sim.stiffness import CrackSpec


def test_schedule_is_healthy_then_linear_then_holds():
    g = CrackGrowth(15, 0.1, 0.9, onset_s=60.0, duration_s=1200.0)
    assert g.depth_at(59.9) == 0.0 and g.crack_at(59.9) is None
    assert g.depth_at(60.0) == pytest.approx(0.1)
    assert g.depth_at(660.0) == pytest.approx(0.5)
    assert g.depth_at(1e6) == pytest.approx(0.9)
    assert g.rate_per_hour == pytest.approx(0.8 / 1200 * 3600)
    assert g.first_time_at(0.32) == pytest.approx(60.0 + 0.22 / 0.8 * 1200)
    assert math.isinf(g.first_time_at(0.95))


def test_simulated_depth_is_within_half_a_step_of_the_schedule():
    g = CrackGrowth(3, 0.0, 0.9, 0.0, 100.0, step=0.01)
    t = np.linspace(0, 100, 997)
    err = [g.simulated_depth(x) - g.depth_at(x) for x in t]
    assert max(abs(e) for e in err) <= 0.005 + 1e-12
    c = g.crack_at(50.0)
    assert c.tooth == 3 and float(c.depth) == pytest.approx(0.45)


@pytest.mark.parametrize('q0, q1, onset, duration, words', [
    (0.5, 0.2, 0, 10, 'decreases'), (-0.1, 0.5, 0, 10, '[0, 1]'), (0.0, 1.2, 0, 10, '[0, 1]'),
    (0.0, 0.5, -1, 10, 'onset'), (0.0, 0.5, 0, 0, 'duration'), (0, math.nan, 0, 1, '[0, 1]')])
def test_bad_schedules_are_refused_with_a_reason(q0, q1, onset, duration, words):
    with pytest.raises(GrowthError, match=words.replace('[', r'\[').replace(']', r'\]')):
        CrackGrowth(15, q0, q1, onset, duration)


def test_parse_growth():
    assert parse_growth('0:0.9') == (0.0, 0.9)
    for bad in ('0.9', '0.9:0.1', 'a:b', '0:1.5', '0:0.5:1'):
        with pytest.raises(GrowthError):
            parse_growth(bad)


def test_growth_per_hour_reaches_depth_one_at_the_rate():
    g = growth_per_hour(15, 0.2, 0.4)
    assert g.q1 == 1.0 and g.duration_s == pytest.approx(0.8 / 0.4 * 3600)
    assert growth_per_hour(15, 0.2, 0.0) is None
    with pytest.raises(GrowthError):
        growth_per_hour(15, 0.2, -1.0)


def test_stream_steps_the_crack_at_revolution_boundaries():
    """Each revolution of a growing stream is the fixed-crack revolution of its scheduled depth."""
    rig = load_rig()
    lines = rig.encoder.lines
    period = 60.0 / rig.operation.pinion_speed_rpm
    g = CrackGrowth(15, 0.0, 0.3, onset_s=1.0 * period, duration_s=3.0 * period, step=0.1)
    revs = 6

    def pinion(stream):
        iv = stream.collect()['pinion']
        return iv.reshape(revs, lines)

    grown = pinion(EncoderStream(rig, revolutions=revs, counter=CounterSettings.ideal(),
                                 growth=g, batch_size=lines))
    healthy = pinion(EncoderStream(rig, revolutions=revs, counter=CounterSettings.ideal(),
                                   batch_size=lines))
    for r in range(revs):
        q = g.simulated_depth(r * period)
        crack = CrackSpec(15, q) if q > 0 else None
        fixed = pinion(EncoderStream(rig, crack, revolutions=revs, batch_size=lines,
                                     counter=CounterSettings.ideal()))
        # the last interval ends on the next revolution's first edge (another depth)
        np.testing.assert_allclose(grown[r, :-1], fixed[r, :-1], rtol=0, atol=2e-12)
        if crack is not None:  # even a 0.1 crack changes them beyond that tolerance
            assert np.max(np.abs(grown[r, :-1] - healthy[r, :-1])) > 2e-11
    depths = [g.simulated_depth(r * period) for r in range(revs)]
    assert depths == pytest.approx([0.0, 0.0, 0.1, 0.2, 0.3, 0.3])


@pytest.mark.parametrize('args, words', [
    (['--crack-growth', '0.6:0.2'], 'decreases'),
    (['--crack-growth', '0:1.4'], '[0, 1]'),
    (['--crack-growth', 'x'], 'Q0:Q1'),
    (['--crack-growth', '0:0.9', '--crack-onset-s', '100'], 'before the end'),
    (['--crack-growth', '0:0.9', '--crack-depth', '0.5'], 'replaces'),
    (['--crack-onset-s', '5'], 'need --crack-growth'),
])
def test_make_bag_refuses_bad_growth_with_one_line(tmp_path, capsys, args, words):
    out = tmp_path / 'bag'
    assert make_bag([str(out), '--revolutions', '20', *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and err[0].startswith('make_bag: ')
    assert not out.exists()

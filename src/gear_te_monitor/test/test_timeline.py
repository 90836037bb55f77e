"""The timeline runner over a growing crack (a shortened endurance run), and its STEP."""
import math

import numpy as np
import pytest

from gear_te_monitor.timeline import StepError, TimelineStep, parse_step

DETECTION_LIMIT = 0.32
"""README: the default rig's curves detect from about q = 0.32 (resolution 0.39)."""
MISSED_DEPTH = 0.1
"""README: a 0.1-deep crack reads healthy on 12 of 12 seeds."""


def test_parse_step():
    assert parse_step('10') == TimelineStep(10.0, 'rev')
    assert parse_step('2.5s') == TimelineStep(2.5, 's')
    assert str(parse_step('5s')) == '5s' and str(parse_step('20')) == '20'
    for bad in ('', 'x', '0', '1.5', '-3', '0s', '5 min'):
        with pytest.raises(StepError):
            parse_step(bad)


def test_step_must_cover_the_average_and_fit_the_record():
    assert parse_step('9').problem(10, 1000.0, 60.0) is not None
    assert parse_step('0.5s').problem(10, 1000.0, 60.0) is not None   # 10 revs = 0.6 s
    assert parse_step('10').problem(10, 1000.0, 60.0) is None
    assert parse_step('0.6s').problem(10, 1000.0, 60.0) is None
    assert parse_step('61s').problem(10, 1000.0, 60.0) is not None
    assert parse_step('1001').problem(10, 1000.0, 60.0) is not None


@pytest.fixture(scope='module')
def grown(curves_cache):
    """Healthy 10 s, then tooth 15 growing 0 -> 0.9 over 80 s at 1000 rpm, a row every 1 s."""
    from gear_rig.rig import load_rig
    from gear_sim.crack_growth import CrackGrowth
    from gear_sim.encoder import EncoderStream
    from gear_te_monitor.cli import curves_for
    from gear_te_monitor.pipeline import MonitorSettings
    from gear_te_monitor.timeline import run_timeline

    rig = load_rig()
    settings = MonitorSettings()
    period = 60.0 / rig.operation.pinion_speed_rpm
    revs = 1500
    g = CrackGrowth(15, 0.0, 0.9, 10.0, revs * period - 10.0)

    def curves_at(op):
        c, p, _ = curves_for(rig, settings.max_order(rig.pinion.teeth), settings.revolutions,
                             str(curves_cache), False, op=op)
        return c, p

    stream = EncoderStream(rig, revolutions=revs, seed=11, batch_size=1800, growth=g)
    return g, run_timeline(stream, rig, settings, parse_step('1s'), curves_at)


def test_rows_come_every_step_with_their_time_and_revolution(grown):
    g, tl = grown
    t = np.array([r.time_s for r in tl.rows])
    assert len(tl.rows) == pytest.approx(90, abs=1)
    assert np.all(np.diff(t) >= 1.0 - 0.06) and np.all(np.diff(t) <= 1.0 + 0.06)
    revs = np.array([r.revolution for r in tl.rows])
    np.testing.assert_allclose(t, (revs + 1) * 0.06, rtol=1e-3)
    assert all(r.speed_rpm == pytest.approx(1000.0, rel=1e-3) for r in tl.rows)


def test_onset_on_the_right_tooth_between_missed_and_detection_limit(grown):
    from gear_te_monitor.onset import find_onset

    g, tl = grown
    on = find_onset(tl.rows)
    assert on is not None and on.tooth_id == 15
    # no onset while healthy, or while the crack is too small to be seen (README)
    truth = g.depth_at(on.time_s)
    assert truth >= MISSED_DEPTH
    # at the README's detection limit (+ 60 s at the acceptance case's 0.045 / min)
    assert truth <= DETECTION_LIMIT + 0.045


def test_depth_trend_follows_the_truth_above_the_resolution(grown):
    g, tl = grown
    above = [r for r in tl.rows if g.depth_at(r.time_s - 0.3) >= 0.39]
    err = np.array([r.depth_ratio - g.depth_at(r.time_s - 0.3) for r in above])
    assert len(above) >= 45 and all(r.tooth_id == 15 for r in above)
    assert np.all(np.isfinite(err))
    assert abs(float(np.mean(err))) <= 0.02
    assert float(np.max(np.abs(err))) <= 0.07


def test_growth_rate_within_15_percent(grown):
    from gear_te_monitor.growth_rate import timeline_growth_rate

    g, tl = grown
    rate = timeline_growth_rate(tl.rows, 15)
    assert rate is not None
    assert rate.per_hour == pytest.approx(g.rate_per_hour, rel=0.15)
    assert rate.low <= rate.per_hour <= rate.high and math.isfinite(rate.low)

"""Live (the monitor's way of diagnosing) and offline (``diagnose --timeline``) trends agree.

Same batches of a growing crack; the live side emulates the node without ROS: a diagnosis
whenever ``update_due`` (``update_every`` = 10 = the timeline's STEP), ``evaluate(final=False)``,
rows by :func:`gear_te_monitor.history.live_row` into a :class:`HistoryRecorder` with a file.
"""
import math

import pytest

PERIOD_S = 0.06  # one revolution at the default rig's 1000 rpm


@pytest.fixture(scope='module')
def both(curves_cache, tmp_path_factory):
    """Healthy 10 s, then tooth 15 growing 0 -> 0.9 over 80 s: (growth, offline, recorder)."""
    from gear_rig.rig import load_rig
    from gear_sim.crack_growth import CrackGrowth
    from gear_sim.encoder import EncoderStream
    from gear_te_monitor.cli import curves_for
    from gear_te_monitor.history import HistoryRecorder
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings
    from gear_te_monitor.timeline import TimelineRunner, parse_step

    rig = load_rig()
    settings = MonitorSettings(update_every=10)
    revs = 1500
    g = CrackGrowth(15, 0.0, 0.9, 10.0, revs * PERIOD_S - 10.0)

    def curves_at(op):
        c, p, _ = curves_for(rig, settings.max_order(rig.pinion.teeth), settings.revolutions,
                             str(curves_cache), False, op=op)
        return c, p

    offline = TimelineRunner(rig, settings, parse_step('10'), curves_at)
    live = MonitorPipeline(rig, settings)
    rec = HistoryRecorder(str(tmp_path_factory.mktemp('hist') / 'h.sqlite'), rig,
                          lambda *_: None)
    for batch in EncoderStream(rig, revolutions=revs, seed=5, batch_size=1800, growth=g):
        offline.feed(batch)
        live.feed(batch)
        op = live.operating_point()
        if live.curves is None and op is not None:
            live.set_curves(curves_at(op)[0], op)
        if live.update_due:
            a = live.evaluate(0.0, final=False)
            rec.record_analysis(a, live)
            rec.last_estimate = a.estimate
    return g, offline.result(), rec


def test_live_onset_and_growth_rate_agree_with_the_offline_timeline(both):
    from gear_te_monitor.growth_rate import timeline_growth_rate
    from gear_te_monitor.onset import find_onset

    g, tl, rec = both
    off = find_onset(tl.rows)
    live = rec.trend.onset
    assert off is not None and live is not None
    assert off.tooth_id == live.tooth_id == 15
    # Both confirm 3 of 4 windows of 0.6 s while the crack crosses the localiser's limit
    # (0.0068 depth per window); they sample it one revolution apart, so they may confirm
    # a few windows apart: 5 s = 8 windows, far inside the 60 s.
    assert abs(live.time_s - off.time_s) < 5.0, (live.time_s, off.time_s)
    g_off = timeline_growth_rate(tl.rows, off.tooth_id)
    g_live = rec.trend.growth
    truth = 0.9 / (g.duration_s / 3600.0)
    assert abs(g_live.per_hour - g_off.per_hour) < 0.15 * truth, (g_live, g_off)
    assert abs(g_live.per_hour - truth) < 0.15 * truth, (g_live, truth)
    # The estimate the monitor publishes carries them.
    assert not math.isnan(rec.trend.growth_per_hour)
    est = rec.last_estimate
    assert (est.growth_rate_low, est.growth_rate_per_hour, est.growth_rate_high) == (
        g_live.low, g_live.per_hour, g_live.high)
    assert g_live.low < truth < g_live.high
    print(f'onset live {live.time_s:.2f} s offline {off.time_s:.2f} s; growth live '
          f'{g_live.per_hour:.3f}/h offline {g_off.per_hour:.3f}/h truth {truth:.3f}/h')

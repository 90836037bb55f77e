"""The onset's persistence rule and the growth-rate fit over timeline rows."""
import math

import numpy as np
import pytest

from gear_te_monitor.growth_rate import fit_growth_rate, timeline_growth_rate
from gear_te_monitor.onset import find_onset
from gear_te_monitor.timeline import TimelineRow


def row(t, state='healthy', tooth=0, depth=math.nan):
    return TimelineRow(float(t), int(t * 10), state, tooth, depth, depth - 0.05, depth + 0.05,
                       {}, 1000.0, 0.0)


def rows_of(states):
    return [row(i, *s) if isinstance(s, tuple) else row(i, s) for i, s in enumerate(states)]


def test_a_single_false_alarm_never_confirms():
    rows = rows_of(['healthy'] * 5 + [('crack', 7)] + ['healthy'] * 10)
    assert find_onset(rows) is None


def test_three_of_four_confirms_at_the_first_of_them():
    c = ('crack', 15)
    rows = rows_of(['healthy'] * 4 + [('crack', 3)] + ['healthy'] * 3 + [c, 'healthy', c, c, c])
    on = find_onset(rows)
    assert on is not None and on.index == 8 and on.tooth_id == 15 and on.time_s == 8.0


def test_crack_diagnoses_on_different_teeth_do_not_add_up():
    rows = rows_of(['healthy', ('crack', 1), ('crack', 2), ('crack', 3), ('crack', 4)])
    assert find_onset(rows) is None
    assert find_onset(rows, k=1, n=1).tooth_id == 1
    with pytest.raises(ValueError):
        find_onset(rows, k=3, n=2)


def test_growth_rate_recovers_a_known_slope_and_its_interval_covers_it():
    rng = np.random.default_rng(4)
    rate_h, sd = 2.7, 0.02
    cover = []
    for _ in range(200):
        t = np.arange(0.0, 1200.0, 6.0)
        d = 0.3 + rate_h / 3600 * t + rng.normal(0, sd, t.size)
        g = fit_growth_rate(t, d)
        cover.append(g.low <= rate_h <= g.high)
    # a 90 % interval: 180 of 200 expected, binomial sd ~4
    assert 165 <= sum(cover) <= 195


def test_growth_rate_uses_the_last_part_and_leaves_out_no_depth_and_other_teeth():
    t = np.arange(0.0, 100.0, 1.0)
    depth = np.where(t < 50, 0.3, 0.3 + (t - 50) * 0.004)  # flat, then 14.4 / h
    rows = [row(x, 'crack', 15, d) for x, d in zip(t, depth)]
    rows[60] = row(60.0, 'crack', 15, math.nan)          # below resolution: left out
    rows[70] = row(70.0, 'crack', 4, 0.95)               # another tooth: left out
    g = timeline_growth_rate(rows, 15, fraction=0.5)
    assert g.per_hour == pytest.approx(14.4, rel=1e-9) and g.points == 48
    whole = timeline_growth_rate(rows, 15, fraction=1.0)
    assert whole.per_hour < 12.0
    assert timeline_growth_rate(rows[:3], 15) is None


def test_tracker_gives_find_onset_of_every_prefix():
    from gear_te_monitor.onset import OnsetTracker

    rng = np.random.default_rng(2)
    for _ in range(50):
        states = [('crack', int(rng.integers(1, 3))) if rng.random() < 0.35 else 'healthy'
                  for _ in range(40)]
        rows = rows_of(states)
        tracker, grown = OnsetTracker(), []
        for r in rows:
            grown.append(r)
            assert tracker.update(grown) == find_onset(grown)

"""Honest depth numbers on make_bag recordings (issue 9, item 4 acceptance).

Every recording: gear_sim's ``make_bag`` with the default noisy chain, 20 revolutions, crack
on tooth 15, the default rig, read back and diagnosed by ``MonitorPipeline`` over the last 10
revolutions, with the default curves (10 seeds over different windows, built once per
module). ``bench/bench_depth_interval.py`` prints the same figures over more depths.
"""
import math

import pytest

from gear_io.sources import open_recording
from gear_msgs_py.estimate import CRACK, FLAG_HIGH
from gear_rig.rig import load_rig
from gear_sim.make_bag import main as make_bag
from gear_te_monitor.estimator import estimate_depth
from gear_te_monitor.indicators import INDICATOR_KEYS
from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings

SETTINGS = MonitorSettings()
SEEDS = range(1, 13)


@pytest.fixture(scope='module')
def rig():
    return load_rig()


@pytest.fixture(scope='module')
def curves(default_curves):
    return default_curves


def diagnose(tmp_path_factory, rig, curves, depth, seed):
    out = tmp_path_factory.mktemp('rec') / f'q{depth}_s{seed}'
    assert make_bag([str(out), '--crack-tooth', '15', '--crack-depth', str(depth),
                     '--revolutions', '20', '--seed', str(seed)]) == 0
    pipe = MonitorPipeline(rig, SETTINGS, curves)
    for _, batch in open_recording(out).batches():
        pipe.feed(batch)
    return pipe.evaluate()


def test_90_percent_interval_contains_the_truth_in_10_of_12(tmp_path_factory, rig, curves):
    """Depth 0.6, seeds 1-12: the truth inside the interval in at least 10 of 12.

    The issue's bound; a true 90 % interval misses it with probability 11 %. Every message
    shows the interval.
    """
    inside, messages = 0, []
    for seed in SEEDS:
        a = diagnose(tmp_path_factory, rig, curves, 0.6, seed)
        e = a.estimate
        assert e.state == CRACK and e.tooth_id == 15, a.message
        assert math.isfinite(e.depth_ratio) and e.depth_low < e.depth_ratio < e.depth_high
        assert f'({e.depth_low:.2f}-{e.depth_high:.2f})' in a.message
        inside += e.depth_low <= 0.6 <= e.depth_high
        messages.append(a.message)
    assert inside >= 10, messages


def test_deep_crack_interval_holds_the_truth_and_the_depth_is_unbiased(tmp_path_factory, rig,
                                                                      curves):
    """Depth 0.8, seeds 1-12: the interval holds the truth in at least 10 of 12, no bias.

    The deep end is where the interval is narrowest (about +-0.022), so an error the curve
    mean shares with every diagnosis shows there first: with 5 curve seeds the fit lay 0.7
    measurement spreads off and only 9 of these 12 intervals held 0.8. The mean error over
    the 12 must stay within 3 standard errors of zero (the seed-to-seed sd is about 0.017,
    so 3 x 0.017 / sqrt(12) = 0.015) and inside a quarter of the mean interval width.
    """
    inside, errors, widths, messages = 0, [], [], []
    for seed in SEEDS:
        a = diagnose(tmp_path_factory, rig, curves, 0.8, seed)
        e = a.estimate
        assert e.state == CRACK and e.tooth_id == 15, a.message
        inside += e.depth_low <= 0.8 <= e.depth_high
        errors.append(e.depth_ratio - 0.8)
        widths.append(e.depth_high - e.depth_low)
        messages.append(a.message)
    bias = sum(errors) / len(errors)
    assert inside >= 10, messages
    assert abs(bias) <= min(0.015, 0.25 * sum(widths) / len(widths)), (bias, messages)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_a_0_1_deep_crack_never_reports_a_clipped_number(tmp_path_factory, rig, curves, seed):
    """A 0.1-deep crack: no number, or a number whose interval holds 0.1.

    Healthy-looking (no zone), below the resolution (NaN, depth_high = resolution), or an
    interval around 0.1; never the old clipped 0.20.
    """
    a = diagnose(tmp_path_factory, rig, curves, 0.1, seed)
    e = a.estimate
    if e.state != CRACK:
        assert math.isnan(e.depth_ratio)
        return
    if math.isnan(e.depth_ratio):
        assert e.depth_low == 0.0 and e.depth_high > 0.1
        assert f'depth below {e.depth_high:.2f}' in a.message
    else:
        assert e.depth_low <= 0.1 <= e.depth_high, a.message
    # Also straight from the indicators, whatever the localiser said.
    est = estimate_depth(curves, a.indicators)
    assert est.status == 'below' or est.depth_low <= 0.1 <= est.depth_high


def test_table_2_values_come_back_high_not_1(curves):
    """The paper's experimental values (true depth 0.8): flagged high, no clipped 1.0.

    They lie far above this model's curves: every indicator is flagged high and the
    combined depth is no number, the curves' end a lower bound.
    """
    table2 = dict(zip(INDICATOR_KEYS, (2.8098, 3.1759, 3.5026, 1.2798, 1.8474), strict=True))
    est = estimate_depth(curves, table2)
    assert est.flags == {k: 'high' for k in INDICATOR_KEYS}
    assert est.status == 'beyond' and math.isnan(est.depth_ratio)
    assert est.depth_low == 1.0 and math.isnan(est.depth_high)
    assert math.isnan(est.depth_mean_all)
    from gear_msgs_py.estimate import CrackEstimate
    from gear_te_monitor.pipeline import fill_depth

    msg = CrackEstimate(state=CRACK, tooth_id=15)
    fill_depth(msg, est)
    assert msg.depth_flag_crest_factor == FLAG_HIGH and msg.depth_flag_s_alpha == FLAG_HIGH
    from gear_msgs_py.diagnosis import summary_line

    assert summary_line(msg) == 'crack on pinion tooth 15, depth beyond the model curves (>= 1.00)'

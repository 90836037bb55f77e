"""estimator.consistent_families on simulated windows: it rejects at about its stated rate.

The test leaves out a family (S_r, S_alpha) whose depth differs from CF/IF/CLF's by more
than the 1e-3 two-sided quantile of the difference's spread. On windows where every family
measures the same depth (both well above their resolution) it must reject about 1 in 1000
comparisons. With the combination's correlation floor (0.5) in the difference's variance it
rejected 9 of the 810 comparisons below (1.1 %: the CF / S_alpha depth errors of one window
correlate at about 0.1, so the floor shrank the spread); with the curves' own correlation
(0.15-0.22) it rejects 2 (0.25 %, against 0.8 expected at the nominal rate).

The windows are TSAs of 10 revolutions at 1000 rpm through the curves' own chain (gear_sim's
encoders with the rig's counter, the monitor's TE speed and TSA), on noise seeds and windows
of revolutions that no curve seed uses, at depths 0.75-0.85 (S_alpha resolves from 0.70,
S_r from 0.74; a family just over its resolution is what the test exists to reject: its
estimate there is the upper tail of its noise).
"""
import math

from gear_rig.rig import load_rig
from gear_te_monitor.cli import curves_for
from gear_te_monitor.curves_build import simulated_tsa
from gear_te_monitor.estimator import (
    CONSISTENCY_FALSE_REJECT,
    consistent_families,
    estimate_depth,
    fitted_curves,
)
from gear_te_monitor.indicators import indicators
from gear_te_monitor.pipeline import MonitorSettings
from gear_te_monitor.tsa import band_limit

DEPTHS = (0.75, 0.8, 0.85)
WINDOWS = 150
HUNTING = 59
"""Revolutions of the 44/59 pair's hunting period: the windows start at every phase."""


def comparisons(curves, rig, order, q):
    """(comparisons, rejections) of the consistency test over WINDOWS windows at depth q."""
    dirs = {k: c.direction for k, c in fitted_curves(curves).items()}
    cache: dict = {}
    n = rejected = 0
    for w in range(WINDOWS):
        x = simulated_tsa(rig, q, 10, 900_000 + 1000 * w + round(1e4 * q), response_cache=cache,
                          skip=(23 * w + 7) % HUNTING)
        est = estimate_depth(curves, indicators(band_limit(x, order)))
        fams = est.families
        good = [i for i, f in enumerate(fams) if f.status == 'estimate'
                and math.isfinite(f.sigma_q) and f.sigma_q > 0]
        if est.status != 'estimate' or 0 not in good:
            continue
        kept = consistent_families(curves, fams, good, 0, dirs)
        n += len(good) - 1
        rejected += len(good) - len(kept)
    return n, rejected


def test_families_that_agree_are_rejected_at_about_the_stated_rate(curves_cache):
    rig = load_rig()
    order = MonitorSettings().max_order(rig.pinion.teeth)
    curves = curves_for(rig, order, 10, str(curves_cache), False)[0]
    total = rejected = 0
    for q in DEPTHS:
        n, r = comparisons(curves, rig, order, q)
        total, rejected = total + n, rejected + r
    assert total >= 600  # both families join in most windows at these depths
    expected = CONSISTENCY_FALSE_REJECT * total  # about 0.8
    # Poisson(0.8): 5 or more rejections has probability 1.4e-3; the floor's 1.1 % gives 9.
    assert rejected <= 4, (rejected, total, expected)

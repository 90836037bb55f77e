"""StampCheck: stamps vs summed intervals of one encoder, with explicit times (issue 11 item 1)."""
import math

import numpy as np
import pytest

from gear_te_monitor.te_stamps import CONFIRM_BATCHES, RATE_SLACK, StampCheck

DT = 22.3e-6  # a gear interval at 1000 rpm, 3600 lines [s]
BATCH_S = 1800 * DT  # one batch of 1800 intervals [s]


def feed(check, t, d):
    """Batches at internal times t whose stamps sit d off them (stamp = t + d)."""
    seen = []
    for ti, di in zip(t, d):
        check.observe(ti + di, ti, DT)
        seen.append(check.disagreement_s)
    return seen


@pytest.mark.parametrize('ppm', [0.0, 37.0, -100.0])
def test_a_clock_rate_offset_and_one_tick_of_jitter_always_agree(ppm):
    t = np.arange(3000) * BATCH_S  # two minutes
    jitter = np.random.default_rng(1).uniform(-12.5e-9, 12.5e-9, t.size)  # one 80 MHz tick
    check = StampCheck()
    assert not any(feed(check, t, ppm * 1e-6 * t + jitter))
    assert check.moved_s is None and check.disagreements == 0


def test_one_wrong_stamp_disagrees_once_and_the_old_line_stays():
    t = np.arange(60) * BATCH_S
    d = np.zeros(t.size)
    d[30] = 0.25
    check = StampCheck()
    seen = feed(check, t, d)
    assert seen[30] == pytest.approx(0.25) and not any(seen[:30] + seen[31:])
    assert check.moved_s is None


def test_summed_time_running_ahead_then_a_constant_offset_is_a_moved_time_base():
    t = np.arange(120) * BATCH_S
    ahead = np.clip(t - t[40], 0.0, 30 * BATCH_S) * 0.03  # intervals 3 % long for 30 batches
    check = StampCheck()
    seen = feed(check, t, -ahead)
    assert not any(seen[:41]) and all(seen[41:])  # every later batch misses the old line
    assert check.moved_s == pytest.approx(-0.03 * 30 * BATCH_S, abs=1e-12)
    # confirmed after CONFIRM_BATCHES batches on the new offset, not while it still moved
    check2 = StampCheck()
    feed(check2, t[:70 + CONFIRM_BATCHES], -ahead[:70 + CONFIRM_BATCHES])
    assert check2.moved_s is not None
    check3 = StampCheck()
    feed(check3, t[:70 + CONFIRM_BATCHES - 1], -ahead[:70 + CONFIRM_BATCHES - 1])
    assert check3.moved_s is None


def test_the_tolerance_is_one_interval_plus_the_rate_slack():
    check = StampCheck()
    check.observe(0.0, 0.0, DT)
    check.observe(BATCH_S + 0.9 * DT, BATCH_S, DT)  # within one interval
    assert check.disagreement_s == 0.0
    check.observe(2 * BATCH_S + 0.9 * DT + 1.2 * DT + RATE_SLACK * BATCH_S, 2 * BATCH_S, DT)
    assert check.disagreement_s == pytest.approx(1.2 * DT + RATE_SLACK * BATCH_S)


def test_a_non_finite_stamp_disagrees():
    check = StampCheck()
    check.observe(0.0, 0.0, DT)
    check.observe(math.inf, BATCH_S, DT)
    assert check.disagreement_s == math.inf and check.disagreements == 1

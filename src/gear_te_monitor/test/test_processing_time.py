"""gear_te_monitor.processing_time: what one revolution costs the live node."""
from __future__ import annotations

import pytest

from gear_te_monitor.processing_time import RevolutionCost


def test_a_diagnosis_counts_for_the_revolution_that_triggered_it() -> None:
    """In the batch callback or later from the timer: the same revolution pays for it."""
    c = RevolutionCost()
    c.batch(0.001, 0.001, 1)        # revolution 1 complete
    c.diagnosis(0.003, 0.002)       # its diagnosis, in the same callback
    c.batch(0.0005, 0.0005, 0)      # half of revolution 2's data
    c.batch(0.0005, 0.0005, 1)      # revolution 2 complete
    c.diagnosis(0.004, 0.004)       # its diagnosis, held back to the timer
    c.batch(0.001, 0.001, 1)        # revolution 3: 1 and 2 are final now
    f = c.figures()
    assert c.revolutions == 2
    assert f['processing_ms_median'] == pytest.approx(4.5)   # (4 + 5) / 2
    assert f['processing_ms_p95'] == pytest.approx(4.0 + 0.95)
    assert f['processing_feed_ms_median'] == pytest.approx(1.0)
    assert f['diagnosis_ms_median'] == pytest.approx(3.5)
    assert f['processing_cpu_ms_p95'] == pytest.approx(3.0 + 0.95 * 2.0)


def test_a_batch_that_completes_two_revolutions_shares_its_time() -> None:
    c = RevolutionCost()
    c.batch(0.002, 0.002, 2)
    c.diagnosis(0.004, 0.004)
    c.batch(0.001, 0.001, 1)
    assert c.revolutions == 2
    assert c.figures()['processing_ms_median'] == pytest.approx(3.0)  # (2 + 4) / 2
    assert c.figures()['processing_feed_ms_p95'] == pytest.approx(1.0)


def test_a_revolution_is_final_only_when_the_next_completes() -> None:
    c = RevolutionCost()
    c.batch(0.001, 0.001, 1)
    assert c.figures() == {} and c.revolutions == 0
    c.diagnosis(0.002, 0.002)
    c.batch(0.001, 0.001, 0)
    assert c.revolutions == 0
    c.batch(0.001, 0.001, 1)
    assert c.figures()['processing_ms_p95'] == pytest.approx(3.0)


def test_diagnoses_before_any_revolution_count_with_the_first_revolution() -> None:
    c = RevolutionCost()
    c.diagnosis(0.001, 0.001)  # e.g. a FAULT published before data completes a revolution
    c.batch(0.002, 0.002, 1)
    c.batch(0.002, 0.002, 1)
    assert c.figures()['processing_feed_ms_median'] == pytest.approx(3.0)


def test_only_the_last_revolutions_count() -> None:
    c = RevolutionCost(keep=3)
    for ms in (100.0, 1.0, 1.0, 1.0, 1.0):
        c.batch(ms * 1e-3, ms * 1e-3, 1)
    assert c.revolutions == 3
    assert c.figures()['processing_ms_p95'] == pytest.approx(1.0)


def test_gc_pauses_are_timed() -> None:
    import gc

    from gear_te_monitor.processing_time import GcPauses

    pauses = GcPauses()
    try:
        assert pauses.figures() == {'gc_pauses': 0.0}
        gc.collect()
        f = pauses.figures()
        assert f['gc_pauses'] >= 1 and f['gc_gen2_pauses'] >= 1 and f['gc_ms_max'] >= 0.0
    finally:
        pauses.close()
    gc.collect()
    assert pauses.figures()['gc_pauses'] == f['gc_pauses']


def test_figures_follow_numpys_percentile_rule() -> None:
    import numpy as np

    c = RevolutionCost()
    rng = np.random.default_rng(3)
    walls = rng.exponential(0.002, 150)
    for w in walls:
        c.batch(float(w), float(w), 1)
    final = walls[:-1] * 1e3  # the last revolution is not final yet
    f = c.figures()
    assert f['processing_ms_median'] == pytest.approx(np.percentile(final, 50), rel=1e-12)
    assert f['processing_ms_p95'] == pytest.approx(np.percentile(final, 95), rel=1e-12)


def test_the_sorted_window_gives_numpys_quantiles_of_the_last_values() -> None:
    # The figures read the kept values' quantiles each update without sorting them
    # (SortedWindow): the same numbers as np.percentile over the last `keep` values.
    import numpy as np

    from gear_te_monitor.processing_time import SortedWindow

    rng = np.random.default_rng(4)
    values = np.concatenate([rng.exponential(1e-3, 500), np.full(30, 2e-3)])  # ties too
    w = SortedWindow(keep=200)
    for i, v in enumerate(values):
        w.append(float(v))
        last = values[max(0, i - 199): i + 1]
        assert len(w) == last.size
        for q in (0.5, 0.95):
            assert w.quantile(q) == pytest.approx(np.percentile(last, 100 * q), rel=1e-12)
    assert SortedWindow().quantile(0.5) != SortedWindow().quantile(0.5)  # NaN when empty


def test_warm_freeze_freezes_once_per_new_key():
    """WarmFreeze freezes at a new key only (the node's curves), never at None."""
    import gc

    from gear_te_monitor.processing_time import WarmFreeze

    freeze = WarmFreeze()
    gc.unfreeze()
    try:
        assert not freeze.settle(None) and gc.get_freeze_count() == 0
        assert freeze.settle('curves a')
        assert gc.get_freeze_count() > 0 and freeze.freezes == 1
        assert not freeze.settle('curves a')
        assert freeze.settle('curves b') and freeze.freezes == 2
    finally:
        gc.unfreeze()

"""gear_te_monitor.speed_ratio: the ratio window over recent edges (issue 11 item 2)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_msgs_py.batch import EncoderBatch
from gear_te_monitor.speed_ratio import RATIO_KEEP_S, RatioWindow


def _feed(window: RatioWindow, t0: float, seconds: float, pinion_hz: float, gear_hz: float,
          size: int = 1800, start_index: int = 0) -> None:
    """Batches of both encoders at constant edge rates from rig time ``t0``, interleaved."""
    state = {'pinion': [t0, start_index], 'gear': [t0, start_index]}
    rate = {'pinion': pinion_hz, 'gear': gear_hz}
    while min(s[0] for s in state.values()) < t0 + seconds:
        enc = min(state, key=lambda e: state[e][0])
        t, k = state[enc]
        window.record(EncoderBatch(enc, 3600, k, t, np.full(size, 1.0 / rate[enc])))
        state[enc] = [t + size / rate[enc], k + size]


def test_ratio_of_constant_rates() -> None:
    w = RatioWindow()
    assert math.isnan(w.ratio())
    _feed(w, 10.0, 3.0, 60_000.0, 44_745.0)
    assert w.ratio() == pytest.approx(60_000.0 / 44_745.0, rel=1e-9)


def test_a_new_batch_changes_the_kept_ratio() -> None:
    w = RatioWindow()
    _feed(w, 0.0, 3.0, 60_000.0, 44_745.0)
    before = w.ratio()
    assert w.ratio() == before  # kept while nothing changes
    _feed(w, 3.0, 1.5, 66_000.0, 44_745.0, start_index=180_000)  # the pinion speeds up
    assert w.ratio() > before * 1.05


def test_a_restarted_clock_forgets_the_history() -> None:
    """Edges going back by more than the kept history: only the new stretch counts."""
    w = RatioWindow()
    _feed(w, 100.0, 3.0, 60_000.0, 60_000.0)
    assert w.ratio() == pytest.approx(1.0, rel=1e-9)
    _feed(w, 100.0 - 3 * RATIO_KEEP_S, 1.5, 60_000.0, 30_000.0)
    assert w.ratio() == pytest.approx(2.0, rel=1e-9)


def test_unusable_batches_are_left_out() -> None:
    w = RatioWindow()
    _feed(w, 0.0, 3.0, 60_000.0, 44_745.0)
    before = w.ratio()
    w.record(EncoderBatch('pinion', 3600, 10**6, 3.1, np.array([1e-5, -1.0, 1e-5])))
    w.record(EncoderBatch('spare', 3600, 0, 3.1, np.full(10, 1e-5)))
    assert w.ratio() == before

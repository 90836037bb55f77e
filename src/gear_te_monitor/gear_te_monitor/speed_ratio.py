"""The pinion/gear speed ratio over a recent window of edges (ROS-free; issue 11 item 2).

The teeth counts fix the ratio of the shaft speeds, N2/N1; an encoder with the wrong lines,
a slipping coupling or a wrong interval clock shows as a ratio error.
:class:`gear_te_monitor.pipeline.MonitorPipeline` reports a FAULT when the ratio measured
here deviates from N2/N1 by more than ``speed_ratio_tolerance``. It is measured over the last
:data:`RATIO_WINDOW_S` of edges, not since the start, so an error shows within about a
second whatever came before, and clears as fast. SI units (s).
"""
from __future__ import annotations

from collections import deque
from functools import lru_cache
import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gear_msgs_py.batch import EncoderBatch

RATIO_MIN_SPAN_S = 0.5
"""Data needed on each encoder (within :data:`RATIO_WINDOW_S`) before the speed ratio is
checked [s]."""
RATIO_WINDOW_S = 1.0
"""The speed ratio is measured over the last this many seconds of edges of each encoder
(a common window when the two encoders' edge times overlap), so a ratio error is a FAULT
within about a second whatever came before, and clears as fast [s]."""
RATIO_KEEP_S = 2.0 * RATIO_WINDOW_S
"""Edge history kept per encoder for the ratio window [s]."""
RATIO_EDGE_STEP = 64
"""Every this many edges of a batch (and its last) are kept for the ratio window."""


class RatioWindow:
    """Thinned (pulse index, edge time) samples of each encoder's recent batches."""

    def __init__(self) -> None:
        # Per encoder, (samples, last edge time) of each recent batch kept, oldest first,
        # and all those batches' (pulse index, edge time) samples as two arrays in the same
        # order (kept concatenated, so the ratio does not join dozens of batches each time).
        self._edges: dict = {'pinion': deque(), 'gear': deque()}
        self._k: dict = {'pinion': np.empty(0), 'gear': np.empty(0)}
        self._t: dict = {'pinion': np.empty(0), 'gear': np.empty(0)}
        # Per encoder, the newest kept edge time (the max over its batches' last times).
        self._newest: dict = {'pinion': -math.inf, 'gear': -math.inf}
        self._ratio: float | None = None  # ratio() of the samples as they are now

    def record(self, batch: EncoderBatch) -> None:
        """Keep a thinned copy of the batch's (pulse index, edge time) for the ratio window.

        A batch with an unusable interval (not finite, <= 0 or >= 1 s) is left out (it is
        counted as bad intervals by the TE stream). Edge times going back by more than the
        kept history (a restarted clock) forget the encoder's history. Whole batches leave
        the history once their last edge is :data:`RATIO_KEEP_S` older than the newest.
        """
        enc = batch.encoder_id
        hist = self._edges.get(enc)
        iv = np.asarray(batch.intervals, dtype=float)
        if hist is None or iv.size == 0 or not np.all((iv > 0) & (iv < 1.0)):
            return
        keep = _kept_edges(iv.size)
        t = (float(batch.stamp_s) + np.cumsum(iv))[keep]
        k = (int(batch.first_pulse_index) + 1 + keep).astype(float)
        newest = self._newest[enc]
        drop = 0  # samples of the oldest batches that leave
        if hist and t[-1] < newest - RATIO_KEEP_S:
            drop = self._k[enc].size
            hist.clear()
            newest = -math.inf
        hist.append((k.size, float(t[-1])))
        # The newest batch never leaves below, so the max only grows until a clear.
        newest = max(newest, float(t[-1]))
        self._newest[enc] = newest
        while hist and hist[0][1] < newest - RATIO_KEEP_S:
            drop += hist.popleft()[0]
        self._k[enc] = np.concatenate([self._k[enc][drop:], k])
        self._t[enc] = np.concatenate([self._t[enc][drop:], t])
        self._ratio = None

    def ratio(self) -> float:
        """Pinion/gear speed ratio over the last :data:`RATIO_WINDOW_S` of edges (NaN: too little).

        Computed once per change of the samples (:meth:`record`), then kept.

        The window ends at the older of the two encoders' newest edges, so both rates are
        measured over the same stretch of time; if the two encoders' edge times do not
        overlap enough (different clocks), each encoder's own last window is used. Each
        rate is pulses / seconds between the window's first and last kept edge (pulse
        indices, so lost pulses do not bias it). NaN until each encoder has
        :data:`RATIO_MIN_SPAN_S` of edges in its window.
        """
        if self._ratio is None:
            self._ratio = self._measure()
        return self._ratio

    def _measure(self) -> float:
        """:meth:`ratio` from the samples."""
        series = []
        for enc in ('pinion', 'gear'):
            if not self._edges[enc]:
                return math.nan
            k, t = self._k[enc], self._t[enc]
            order = np.argsort(t, kind='stable')
            series.append((k[order], t[order]))
        end = min(t[-1] for _, t in series)

        def rate(k: np.ndarray, t: np.ndarray, stop: float) -> tuple[float, float]:
            sel = (t >= stop - RATIO_WINDOW_S) & (t <= stop)
            if np.count_nonzero(sel) < 2:
                return math.nan, 0.0
            ks, ts = k[sel], t[sel]
            span = float(ts[-1] - ts[0])
            return (float(ks[-1] - ks[0]) / span if span > 0 else math.nan), span

        rates = [rate(k, t, end) for k, t in series]
        if any(span <= RATIO_MIN_SPAN_S for _, span in rates):
            rates = [rate(k, t, t[-1]) for k, t in series]
        if any(span <= RATIO_MIN_SPAN_S or not math.isfinite(r) or r <= 0
               for r, span in rates):
            return math.nan
        return rates[0][0] / rates[1][0]


@lru_cache(maxsize=16)
def _kept_edges(n: int) -> np.ndarray:
    """Indices of the edges of an n-interval batch kept: every RATIO_EDGE_STEP-th and the last."""
    keep = np.unique(np.r_[np.arange(0, n, RATIO_EDGE_STEP), n - 1])
    keep.setflags(write=False)
    return keep


__all__ = ['RATIO_EDGE_STEP', 'RATIO_KEEP_S', 'RATIO_MIN_SPAN_S', 'RATIO_WINDOW_S', 'RatioWindow']

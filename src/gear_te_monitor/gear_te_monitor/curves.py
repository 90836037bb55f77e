"""Indicator-vs-depth curves of a rig, simulated through the live data's own chain (model.md 7).

For each crack depth ratio q on the grid, the gear model (gear_sim) gives the steady-state
response; synthetic encoders with the rig's counter (clock, ppm offset, jitter) turn it into
interval streams; those pass through the *same* TE speed (eq. 20) and TSA code as live data
(:mod:`gear_te_monitor.te`, :mod:`gear_te_monitor.tsa`), and the five indicators (eqs.
24-28) of the TSA are averaged over several noise seeds. Curves built from point samples
instead would underestimate the depth (model.md 7, [ref]: 0.75 came out as 0.736).

The indicators of a TSA do not depend on which tooth is cracked (a circular shift of the
revolution), so one tooth is simulated. Curves are cached on disk keyed by everything they
depend on (:func:`curves_key`), so a second start is instant.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
import os
from pathlib import Path

import numpy as np

from gear_te_monitor.estimator import DEFAULT_DEPTHS, IndicatorCurves, cached_curves
from gear_te_monitor.indicators import INDICATOR_KEYS, indicators
from gear_te_monitor.te import te_speed_revolutions
from gear_te_monitor.tsa import band_limit, tsa

DEFAULT_SEEDS = (101, 202, 303)
DEFAULT_AVERAGED = 10
DEFAULT_TOOTH = 15
CHAIN_VERSION = 'chain-1'
"""Bump when the simulation chain changes, so cached curves are rebuilt."""


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/gear_te_monitor`` (``~/.cache/gear_te_monitor`` by default)."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return Path(base) / 'gear_te_monitor'


def curves_key(rig, depths: Sequence[float], n_avg: int, seeds: Sequence[int],
               tooth: int, max_order: int) -> dict:
    """Everything the curves depend on: the cache key."""
    return {'rig': rig.fingerprint(), 'depths': [round(float(q), 12) for q in depths],
            'n_avg': int(n_avg), 'seeds': [int(s) for s in seeds], 'tooth': int(tooth),
            'max_order': int(max_order), 'chain': CHAIN_VERSION}


def default_curves_key(rig, max_order: int, n_avg: int = DEFAULT_AVERAGED) -> dict:
    """The cache key of :func:`load_or_build_curves` with its default depths, seeds, tooth."""
    return curves_key(rig, DEFAULT_DEPTHS, n_avg, DEFAULT_SEEDS, DEFAULT_TOOTH, max_order)


def simulated_tsa(rig, depth: float, n_avg: int, seed: int, tooth: int = DEFAULT_TOOTH,
                  counter=None, response_cache: dict | None = None) -> np.ndarray:
    """TSA [m/s] of ``n_avg`` revolutions of simulated encoder data for a crack ``depth``.

    Args:
        rig: Rig description (model preset, te_mode, counter settings).
        depth: Crack depth ratio on ``tooth`` (0 = healthy).
        n_avg: Revolutions averaged (the live monitor's ``revolutions``).
        seed: Counter-noise seed.
        tooth: Cracked pinion tooth.
        counter: Counter settings; default the rig's (``gear_sim.encoder.CounterSettings``).
        response_cache: Dict reused across calls so each depth is solved once.
    """
    from gear_sim.dynamics import steady_state
    from gear_sim.encoder import EncoderStream
    from gear_sim.stiffness import CrackSpec

    crack = CrackSpec(tooth, float(depth)) if depth > 0 else None
    cache = response_cache if response_cache is not None else {}

    def response(r, c):
        key = (r.fingerprint(), repr(c))
        if key not in cache:
            cache[key] = steady_state(r, c)
        return cache[key]

    # One extra revolution: the stream starts between index pulses of the gear encoder.
    stream = EncoderStream(rig, crack, batch_size=3600, revolutions=n_avg + 1, seed=seed,
                           counter=counter, response_fn=response)
    batches = {'pinion': [], 'gear': []}
    for b in stream:
        # The stamps matter: they put both encoders on one time base (a few microseconds of
        # misalignment visibly distort the TE speed at the mesh frequency).
        batches[b.encoder_id].append(b)
    geom = rig.geometry
    res = te_speed_revolutions(batches['pinion'], batches['gear'], geom.rb1, geom.rb2,
                               lines_pinion=rig.encoder.lines, lines_gear=rig.encoder.lines)
    if res.te_speed.shape[0] < n_avg:
        raise RuntimeError(f'simulation gave {res.te_speed.shape[0]} of {n_avg} revolutions')
    return tsa(res.te_speed[-n_avg:])


def build_curves(rig, max_order: int, depths: Sequence[float] = DEFAULT_DEPTHS,
                 n_avg: int = DEFAULT_AVERAGED, seeds: Sequence[int] = DEFAULT_SEEDS,
                 tooth: int = DEFAULT_TOOTH,
                 progress: Callable[[int, int], None] | None = None,
                 counter=None) -> IndicatorCurves:
    """Simulate the indicator curves of ``rig`` over ``depths`` (mean over ``seeds``).

    Args:
        rig: Rig description.
        max_order: Band limit of the TSA before the indicators, as the live chain uses it
            (:func:`gear_te_monitor.tsa.band_limit`; 0 = raw TSA).
        depths: Crack depth ratios, increasing, ending at 1 for the inversion.
        n_avg: Revolutions in each TSA.
        seeds: Noise seeds averaged per depth.
        tooth: Cracked tooth simulated.
        progress: ``progress(done, total)`` after each simulation.
        counter: Counter settings (``gear_sim.encoder.CounterSettings``); default the rig's.
    """
    depths = np.asarray(depths, dtype=np.float64)
    values = {k: np.zeros(depths.size) for k in INDICATOR_KEYS}
    total, done = depths.size * len(seeds), 0
    for i, q in enumerate(depths):
        cache: dict = {}
        for seed in seeds:
            x = simulated_tsa(rig, float(q), n_avg, seed, tooth, counter=counter,
                              response_cache=cache)
            ind = indicators(band_limit(x, max_order))
            for k in INDICATOR_KEYS:
                values[k][i] += ind[k] / len(seeds)
            done += 1
            if progress:
                progress(done, total)
    meta = {'rig_id': rig.rig_id, 'gearbox_name': rig.gearbox_name, 'n_avg': int(n_avg),
            'seeds': [int(s) for s in seeds], 'tooth': int(tooth),
            'te_mode': rig.model.te_mode, 'preset': rig.model.preset, 'chain': CHAIN_VERSION,
            'max_order': int(max_order)}
    return IndicatorCurves(depths=depths, values=values, metadata=meta)


def load_or_build_curves(rig, max_order: int, cache_dir: str | os.PathLike | None = None,
                         n_avg: int = DEFAULT_AVERAGED, depths: Sequence[float] = DEFAULT_DEPTHS,
                         seeds: Sequence[int] = DEFAULT_SEEDS, tooth: int = DEFAULT_TOOTH,
                         progress: Callable[[int, int], None] | None = None
                         ) -> IndicatorCurves:
    """The rig's curves from the on-disk cache, built and stored on a miss."""
    cache_dir = Path(cache_dir) if cache_dir else default_cache_dir()
    key = curves_key(rig, depths, n_avg, seeds, tooth, max_order)
    return cached_curves(cache_dir, key, lambda: build_curves(
        rig, max_order, depths, n_avg, seeds, tooth, progress))

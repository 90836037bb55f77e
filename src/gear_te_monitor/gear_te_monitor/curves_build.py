"""Building the indicator-vs-depth curves of a rig through the live chain (model.md 7).

For each crack depth ratio q on the grid, the gear model (gear_sim) gives the steady-state
response; synthetic encoders with the rig's counter turn it into interval streams; those
pass through the same TE speed (eq. 20) and TSA code as live data, and the five indicators
(eqs. 24-28) of the TSA are taken over several noise seeds, their mean, spread and residual
correlation stored with the curves (:func:`build_curves`). A seed's streams are computed
whole (``gear_sim.encoder.record``: the stream's noise draws, counts and stamps,
vectorised over the revolutions) and go through the TE speed in one call, bit-identical to
streaming them batch by batch; the steady state and the noise-free edge tables of a depth
are shared by its seeds. A build runs with one BLAS thread
(:mod:`gear_te_monitor.blas_threads`). Calibrated rigs are built by
:mod:`gear_te_monitor.curves_calibrated`; storing and caching is :mod:`gear_te_monitor.curves`.
Imports no ROS code.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gear_te_monitor.blas_threads import one_blas_thread
from gear_te_monitor.estimator import IndicatorCurves
from gear_te_monitor.indicators import INDICATOR_KEYS, indicators
from gear_te_monitor.te import te_speed_from_intervals
from gear_te_monitor.tsa import band_limit, tsa

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_sim.edges import EdgeTables
    from gear_sim.encoder import CounterSettings

SEED_SKIP = 2
"""The j-th seed of a build averages revolutions SEED_SKIP * j + 1 ... (model.md 7): the
indicators' noise depends on the window of revolutions (the gear turns on against the
pinion), e.g. S_r scatters 40 % more over revolutions 10-19 of a recording than over 1-10,
so the seeds sample windows as well as counter noise."""

#: Default depth grid q = 0, 0.05, ..., 1 (21 simulations, section 7).
DEFAULT_DEPTHS: NDArray[np.float64] = np.linspace(0.0, 1.0, 21)
DEFAULT_SEEDS = (101, 202, 303, 404, 505, 606, 707, 808, 909, 1010)
"""Noise seeds per depth (model.md 7): ten, each over its own window of revolutions
(:data:`SEED_SKIP`). The window part of a seed's noise is the same at every depth, so the
local quadratic does not average it away and the curve mean carries it as an error common to
every diagnosis: with five seeds the fit at q = 0.8 lay 0.7 measurement spreads below the
recordings' mean (a depth bias of +0.008 and 9/12 of the 90 % intervals over the truth at
0.8); with ten it lies within 0.1 of a spread (bias +0.001, 12/12 on seeds not tuned on),
for 0.9 s more build time (then 2.4 s for 21 depths; 1.3 s since chain-3; 0.8 s since a
seed's recording is computed whole, with one BLAS thread). The spread is
then good to about 12 % (9 dof per depth, 45 pooled over five depths)."""
DEFAULT_AVERAGED = 10
DEFAULT_TOOTH = 15
CHAIN_VERSION = 'chain-3'
# 2: seeds average over different windows of revolutions; 3: a seed's stream starts at its
# window (the same windows, other counter-noise draws; build 1.6x faster at n_avg 10)
"""Bump when the simulation chain changes, so cached curves are rebuilt (in :func:`curves_key`)."""

Progress = Callable[[int, int], None]
"""``progress(done, total)``: called after each simulation of a build."""


def _edge_tables(rig: Rig, depth: float, tooth: int, counter: CounterSettings,
                 cache: dict) -> EdgeTables:
    """Noise-free edge tables of ``rig`` with a ``depth`` crack on ``tooth``, cached.

    ``cache`` holds the steady state per (rig, crack) and the tables per (crack, graduation
    errors) under ``('edge_tables', rig.fingerprint())``, so each depth is solved once and
    its gear edges are solved once for all the seeds' windows.
    """
    from gear_sim.dynamics import steady_state
    from gear_sim.encoder import response_tables
    from gear_sim.stiffness import CrackSpec

    crack = CrackSpec(tooth, float(depth)) if depth > 0 else None
    key = (rig.fingerprint(), repr(crack))
    if key not in cache:
        cache[key] = steady_state(rig, crack)
    tables = cache.setdefault(('edge_tables', rig.fingerprint()), {})
    grad = ((counter.graduation_error, counter.graduation_seed)
            if counter.graduation_error > 0 else None)
    if (repr(crack), grad) not in tables:
        tables[repr(crack), grad] = response_tables(cache[key], rig.model.te_mode,
                                                    rig.encoder.lines, counter)
    return tables[repr(crack), grad]


def solve_seed_windows(rig: Rig, depth: float, n_avg: int, n_seeds: int, tooth: int,
                       counter: CounterSettings | None, cache: dict) -> None:
    """Solve the gear edges of every revolution the seeds of a depth replay, before they run.

    Seed j replays revolutions SEED_SKIP j .. SEED_SKIP j + n_avg + 1 (:func:`simulated_tsa`:
    its window and the revolution that closes it); their union is solved in Newton passes of
    several revolutions (``EdgeTables.solve_gear_revolutions``, the same times) first.
    """
    from gear_sim.encoder import CounterSettings

    counter = counter if counter is not None else CounterSettings.from_rig(rig)
    last = SEED_SKIP * (max(n_seeds, 1) - 1) + n_avg + 1
    _edge_tables(rig, depth, tooth, counter, cache).solve_gear_revolutions(range(last + 1))


def simulated_tsa(rig: Rig, depth: float, n_avg: int, seed: int, tooth: int = DEFAULT_TOOTH,
                  counter: CounterSettings | None = None,
                  response_cache: dict | None = None, skip: int = 0) -> np.ndarray:
    """TSA [m/s] of ``n_avg`` revolutions of simulated encoder data for a crack ``depth``.

    The encoders are those of a finite ``gear_sim.encoder.EncoderStream`` over revolutions
    ``skip`` .. ``skip + n_avg`` (one extra revolution: the stream starts between index
    pulses of the gear encoder), computed whole (``gear_sim.encoder.record``, bit-identical
    to the stream's batches) and passed through the live TE speed (eq. 20,
    :func:`gear_te_monitor.te.te_speed_from_intervals`, bit-identical to feeding the
    batches) and TSA; the TSA is that of the last ``n_avg`` revolutions.

    Args:
        rig: Rig description (model preset, te_mode, counter settings).
        depth: Crack depth ratio on ``tooth`` (0 = healthy).
        n_avg: Revolutions averaged (the live monitor's ``revolutions``).
        seed: Counter-noise seed.
        tooth: Cracked pinion tooth.
        counter: Counter settings; default the rig's (``gear_sim.encoder.CounterSettings``).
        response_cache: Dict reused across calls so each depth is solved once (it also
            holds the noise-free edge tables, which the seeds of one depth share).
        skip: Revolutions before the averaged ones (beyond the one every stream needs),
            so that the TSA covers another window of revolutions: the recording starts at
            revolution ``skip`` and holds only the ``n_avg + 1`` of its window.
    """
    from gear_sim.encoder import CounterSettings, record

    counter = counter if counter is not None else CounterSettings.from_rig(rig)
    cache = response_cache if response_cache is not None else {}
    tables = _edge_tables(rig, depth, tooth, counter, cache)
    rec = record(tables, n_avg + 1, seed, counter, first_revolution=int(skip))
    geom, lines = rig.geometry, rig.encoder.lines
    # The stamps matter: they put both encoders on one time base (a few microseconds of
    # misalignment visibly distort the TE speed at the mesh frequency).
    res = te_speed_from_intervals(rec.pinion_intervals, rec.gear_intervals, geom.rb1,
                                  geom.rb2, rec.pinion_first_index, rec.gear_first_index,
                                  rec.pinion_stamp_s, rec.gear_stamp_s, lines, lines)
    if res.te_speed.shape[0] < n_avg:
        raise RuntimeError(f'simulation gave {res.te_speed.shape[0]} of {n_avg} revolutions')
    return tsa(res.te_speed[-n_avg:])


@one_blas_thread()
def build_curves(rig: Rig, max_order: int, depths: Sequence[float] = DEFAULT_DEPTHS,
                 n_avg: int = DEFAULT_AVERAGED, seeds: Sequence[int] = DEFAULT_SEEDS,
                 tooth: int = DEFAULT_TOOTH,
                 progress: Progress | None = None,
                 counter: CounterSettings | None = None) -> IndicatorCurves:
    """Simulate the indicator curves of ``rig`` over ``depths`` (mean over ``seeds``).

    Besides the mean, the curves carry each indicator's seed-to-seed spread per depth (std,
    ddof 1) and the pooled correlation of the seed residuals (:func:`residual_correlation`),
    from which the estimator draws its interval (two seeds at least).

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
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError('build_curves needs at least one seed')
    samples = np.zeros((depths.size, len(seeds), len(INDICATOR_KEYS)))
    total, done = depths.size * len(seeds), 0
    for i, q in enumerate(depths):
        cache: dict = {}
        solve_seed_windows(rig, float(q), n_avg, len(seeds), tooth, counter, cache)
        for j, seed in enumerate(seeds):
            x = simulated_tsa(rig, float(q), n_avg, depth_seed(seed, i), tooth,
                              counter=counter, response_cache=cache, skip=SEED_SKIP * j)
            ind = indicators(band_limit(x, max_order))
            samples[i, j] = [ind[k] for k in INDICATOR_KEYS]
            done += 1
            if progress:
                progress(done, total)
    values = {k: samples[:, :, n].mean(axis=1) for n, k in enumerate(INDICATOR_KEYS)}
    spread, correlation = seed_statistics(samples)
    meta = curves_metadata(rig, n_avg, seeds, tooth, max_order)
    return IndicatorCurves(depths=depths, values=values, metadata=meta, spread=spread,
                           correlation=correlation, n_seeds=len(seeds))


def seed_statistics(samples: NDArray[np.float64]
                    ) -> tuple[dict[str, NDArray[np.float64]] | None, NDArray[np.float64] | None]:
    """Seed-to-seed spread (std, ddof 1) per indicator and depth, and the residual correlation.

    Args:
        samples: (depths, seeds, indicators) indicator values.

    Returns:
        (spread, correlation); both None with fewer than two seeds.
    """
    if samples.shape[1] < 2:
        return None, None
    spread = {k: samples[:, :, n].std(axis=1, ddof=1) for n, k in enumerate(INDICATOR_KEYS)}
    return spread, residual_correlation(samples)


def curves_metadata(rig: Rig, n_avg: int, seeds: Sequence[int], tooth: int,
                    max_order: int) -> dict[str, object]:
    """What a set of curves records about how it was built (``IndicatorCurves.metadata``)."""
    return {'rig_id': rig.rig_id, 'gearbox_name': rig.gearbox_name, 'n_avg': int(n_avg),
            'seeds': [int(s) for s in seeds], 'tooth': int(tooth),
            'te_mode': rig.model.te_mode, 'preset': rig.model.preset, 'chain': CHAIN_VERSION,
            'max_order': int(max_order)}


def depth_seed(seed: int, index: int) -> int:
    """The noise seed of ``seed`` at the ``index``-th depth of a build.

    Each depth draws its own noise: with one noise realisation at every depth the curve's
    error is a smooth function of q (biasing a whole range of depths alike, by 0.025 with
    5 seeds), which no fit across depths can remove; independent draws leave wiggles the
    monotone fit pools and smooths.
    """
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0])


def residual_correlation(samples: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """Correlation of the indicators' seed residuals, pooled over the depths.

    Args:
        samples: (depths, seeds, indicators) indicator values.

    Returns:
        (indicators, indicators) correlation of value minus its depth's mean; None when an
        indicator has no residual at all (noise-free chain).
    """
    res = samples - samples.mean(axis=1, keepdims=True)
    flat = res.reshape(-1, samples.shape[2])
    cov = flat.T @ flat
    scale = np.sqrt(np.diag(cov))
    if np.any(scale <= 0) or not np.all(np.isfinite(cov)):
        return None
    return np.clip(cov / np.outer(scale, scale), -1.0, 1.0)

"""Curves of a calibrated rig: the measured healthy TSA plus the model's crack response.

See :func:`build_calibrated_curves` (README "Calibration"): the rig's measured healthy state
maps to depth 0, the model at the calibrated parameters supplies the crack-induced change,
and the curves' spread carries both the measurement's noise and the fit's parameter
uncertainty (:func:`parameter_spread`). :func:`healthy_reference` moves the baseline to
another operating point. Imports no ROS code.
"""
from __future__ import annotations

from collections.abc import Sequence
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gear_te_monitor.blas_threads import one_blas_thread
from gear_te_monitor.curves_build import (
    DEFAULT_AVERAGED,
    DEFAULT_DEPTHS,
    DEFAULT_SEEDS,
    DEFAULT_TOOTH,
    SEED_SKIP,
    Progress,
    curves_metadata,
    depth_seed,
    seed_statistics,
    simulated_tsa,
    solve_seed_windows,
)
from gear_te_monitor.estimator import IndicatorCurves
from gear_te_monitor.indicators import INDICATOR_KEYS, indicators
from gear_te_monitor.tsa import band_limit

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_sim.encoder import CounterSettings

#: Depths at which the calibration's parameter uncertainty is propagated (interpolated between).
PARAMETER_SPREAD_DEPTHS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)


def parameter_spread(rig: Rig, healthy: NDArray[np.float64], depths: NDArray[np.float64],
                     max_order: int, tooth: int = DEFAULT_TOOTH,
                     response_cache: dict | None = None) -> dict[str, NDArray[np.float64]]:
    """How far each indicator's calibrated curve moves within the fit's one-sigma uncertainty.

    For each fitted parameter p (value v_p, uncertainty s_p; ``rig.calibration.parameters``)
    the crack-induced change is simulated again at v_p + s_p (noise-free chain), and the
    indicator shift against the calibrated curve, d_k,p(q), is summed in quadrature over the
    parameters: sigma_k(q) = sqrt(sum_p d_k,p(q)^2) (first-order propagation, parameters
    taken as independent). At q = 0 it is zero: the measured healthy state is depth 0 for
    any parameter value. Computed at :data:`PARAMETER_SPREAD_DEPTHS` and interpolated
    linearly to ``depths``, which keeps the cost to a few dozen simulations.

    Args:
        rig: A calibrated rig.
        healthy: The measured healthy TSA at the rig's operating point [m/s].
        depths: The curves' depth grid.
        max_order: Band limit of the chain in shaft orders.
        tooth: Cracked tooth of the simulated change.
        response_cache: Steady-state responses shared with the caller's build.

    Returns:
        Indicator -> sigma at each of ``depths`` (same units as the indicator).
    """
    from gear_sim.encoder import CounterSettings

    cal = rig.calibration
    grid = np.asarray(PARAMETER_SPREAD_DEPTHS)
    zero = {k: np.zeros(depths.size) for k in INDICATOR_KEYS}
    if cal is None:
        return zero
    ideal = CounterSettings.ideal()
    cache = response_cache if response_cache is not None else {}

    def curve(r: Rig) -> NDArray[np.float64]:
        m0 = simulated_tsa(r, 0.0, 1, 0, tooth, counter=ideal, response_cache=cache)
        out = np.zeros((grid.size, len(INDICATOR_KEYS)))
        for i, q in enumerate(grid):
            mq = m0 if q <= 0 else simulated_tsa(r, float(q), 1, 0, tooth, counter=ideal,
                                                 response_cache=cache)
            ind = indicators(band_limit(healthy + (mq - m0), max_order))
            out[i] = [ind[k] for k in INDICATOR_KEYS]
        return out

    base = curve(rig)
    var = np.zeros_like(base)
    for fp in cal.parameters:
        if not (math.isfinite(fp.uncertainty) and fp.uncertainty > 0):
            continue
        var += (curve(rig.with_values({fp.key: fp.value + fp.uncertainty})) - base) ** 2
    sigma = np.sqrt(var)
    return {k: np.interp(depths, grid, sigma[:, n]) for n, k in enumerate(INDICATOR_KEYS)}


def healthy_reference(rig: Rig, max_order: int | None = None) -> np.ndarray:
    """The healthy TSA [m/s] a calibrated rig's curves start from (depth 0).

    At the calibration's operating point it is the measured baseline itself. A rig moved to
    another speed or load (``rig.with_values``) transports it with the model: baseline +
    model(0, rig's point) - model(0, calibration's point), i.e. what the model does not
    explain (graduation error, run-out, noise) is kept as measured, in the angle domain, and
    the model supplies how the mesh response changes with the operating point.

    Args:
        rig: A rig with ``rig.calibration`` set.
        max_order: Unused (the TSA is returned unlimited; the caller band-limits).

    Raises:
        ValueError: The rig has no calibration.
    """
    from gear_sim.encoder import CounterSettings

    cal = rig.calibration
    if cal is None:
        raise ValueError(f'{rig.source}: the rig has no calibration section')
    base = np.asarray(cal.baseline_tsa, dtype=np.float64)
    op = rig.operation
    if (abs(op.pinion_speed_rpm / cal.pinion_speed_rpm - 1.0) <= CALIBRATED_OP_RTOL
            and abs(op.power / cal.power - 1.0) <= CALIBRATED_OP_RTOL):
        return base.copy()
    at_cal = rig.with_values({'operation.pinion_speed_rpm': cal.pinion_speed_rpm,
                              'operation.power': cal.power})
    ideal = CounterSettings.ideal()
    return base + simulated_tsa(rig, 0.0, 1, 0, counter=ideal) \
        - simulated_tsa(at_cal, 0.0, 1, 0, counter=ideal)


CALIBRATED_OP_RTOL = 1e-3
"""A rig within this relative distance of its calibration's speed and load uses the
measured baseline as it is (0.1 % of 1000 rpm moves the mesh response far less than the
healthy TSA's noise floor)."""


@one_blas_thread()
def build_calibrated_curves(rig: Rig, max_order: int, depths: Sequence[float] = DEFAULT_DEPTHS,
                            n_avg: int = DEFAULT_AVERAGED, seeds: Sequence[int] = DEFAULT_SEEDS,
                            tooth: int = DEFAULT_TOOTH, progress: Progress | None = None,
                            counter: CounterSettings | None = None) -> IndicatorCurves:
    """Curves that carry the rig's own healthy signal (calibrated rigs; README "Calibration").

    For each depth q the indicators (eqs. 24-28) are those of

        x(q) = x_healthy + [model(q) - model(0)],

    x_healthy the measured healthy TSA (:func:`healthy_reference`) and model(q) the TSA of
    the noise-free chain (ideal encoders through the same TE speed and TSA code,
    :func:`simulated_tsa`) at the calibrated parameters, band-limited as the monitor does.
    So the rig's measured healthy state maps to depth 0 exactly, whatever the model lacks,
    and the model supplies only the crack-induced change, which is what the calibration
    made it right for. The counter noise is in x_healthy already; the model's change is
    taken noise-free so it is not counted twice in the curve itself.

    The curves' seed spread (what the estimator's 90 % interval is made of) is that of the
    monitor's own measurement: for each seed, the counter noise of an ``n_avg``-revolution
    TSA at the calibrated parameters (the noisy chain minus the noise-free one at the same
    depth) is added to x(q), and the spread and residual correlation of the indicators over
    the seeds are stored with the curves (values stay those of x(q)). The calibration's
    parameter uncertainty is added to that spread in quadrature
    (:func:`parameter_spread`), so the interval covers both.

    Args:
        rig: A calibrated rig (``rig.calibration`` set).
        max_order: Band limit of the chain in shaft orders.
        depths: Crack depth ratios, increasing, ending at 1.
        n_avg: Revolutions of the monitor's TSA (recorded in the metadata; the baseline
            holds ``rig.calibration.baseline_revolutions``).
        seeds: Counter-noise seeds of the spread (at least two for an interval).
        tooth: Cracked tooth of the simulated change.
        progress: ``progress(done, total)`` after each depth.
        counter: Counter settings of the noise; default the rig's (the change itself is
            simulated with ideal encoders).
    """
    from gear_sim.encoder import CounterSettings

    cal = rig.calibration
    if cal is None:
        raise ValueError(f'{rig.source}: build_calibrated_curves needs a calibrated rig')
    depths = np.asarray(depths, dtype=np.float64)
    healthy = healthy_reference(rig)
    ideal = CounterSettings.ideal()
    seeds = [int(x) for x in seeds]
    cache: dict = {}
    model0 = simulated_tsa(rig, 0.0, 1, 0, tooth, counter=ideal, response_cache=cache)
    values = {k: np.zeros(depths.size) for k in INDICATOR_KEYS}
    samples = np.zeros((depths.size, len(seeds), len(INDICATOR_KEYS)))
    total = depths.size * (1 + len(seeds))
    for i, q in enumerate(depths):
        clean = model0 if q <= 0 else simulated_tsa(rig, float(q), 1, 0, tooth, counter=ideal,
                                                    response_cache=cache)
        x = healthy + (clean - model0)
        solve_seed_windows(rig, float(q), n_avg, len(seeds), tooth, counter, cache)
        ind = indicators(band_limit(x, max_order))
        for k in INDICATOR_KEYS:
            values[k][i] = ind[k]
        for j, seed in enumerate(seeds):
            noisy = simulated_tsa(rig, float(q), n_avg, depth_seed(seed, i), tooth,
                                  counter=counter, response_cache=cache, skip=SEED_SKIP * j)
            ind = indicators(band_limit(x + (noisy - clean), max_order))
            samples[i, j] = [ind[k] for k in INDICATOR_KEYS]
        if progress:
            progress((i + 1) * (1 + len(seeds)), total)
    spread, correlation = seed_statistics(samples)
    if spread is not None:
        param = parameter_spread(rig, healthy, depths, max_order, tooth, cache)
        spread = {k: np.hypot(spread[k], param[k]) for k in INDICATOR_KEYS}
    meta = dict(curves_metadata(rig, n_avg, seeds, tooth, max_order),
                method='calibrated-baseline', calibration_status=cal.status,
                baseline_sha256=cal.baseline_sha256)
    return IndicatorCurves(depths=depths, values=values, metadata=meta, spread=spread,
                           correlation=correlation, n_seeds=len(seeds))

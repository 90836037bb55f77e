"""Indicator-vs-depth curves of a rig: simulated, stored and cached (model.md 7).

This module is the one owner of the curves' life outside the inversion
(:mod:`gear_te_monitor.estimator` holds the data type and the inversion, no I/O):

* **Building.** For each crack depth ratio q on the grid, the gear model (gear_sim) gives the
  steady-state response; synthetic encoders with the rig's counter (clock, ppm offset,
  jitter) turn it into interval streams; those pass through the *same* TE speed (eq. 20)
  and TSA code as live data (:mod:`gear_te_monitor.te`, :mod:`gear_te_monitor.tsa`), and
  the five indicators (eqs. 24-28) of the TSA are averaged over several noise seeds. Curves
  built from point samples instead would underestimate the depth (model.md 7, [ref]: 0.75
  came out as 0.736). The indicators of a TSA do not depend on which tooth is cracked (a
  circular shift of the revolution), so one tooth is simulated. Each seed averages another
  window of revolutions (:data:`SEED_SKIP`), and the curves keep the seeds' spread per depth
  and the correlation of their residuals: the estimator's 90 % interval is made of them.
* **Storing.** :func:`save_curves` / :func:`load_curves`: one ``.npz`` file, written
  atomically, read back bit-identical.
* **Caching.** Curves are cached on disk keyed by everything they depend on
  (:func:`curves_key`, :func:`curves_cache_path`), so a second start is instant.
  :class:`CurvesSpec` names one set of curves and its cache entry; :func:`load_or_build_curves`
  is its short form.
* **Loading in the background.** :class:`CurvesLoader` builds or loads curves in a worker
  thread, one job at a time, and reports ready / failed (the ``monitor`` node's use).

Imports no ROS code.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import hashlib
import json
import math
import os
from pathlib import Path
import tempfile
import threading
import time
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from gear_te_monitor.estimator import IndicatorCurves, canonical_json
from gear_te_monitor.indicators import INDICATOR_KEYS, indicators
from gear_te_monitor.te import te_speed_revolutions
from gear_te_monitor.tsa import band_limit, tsa

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_sim.dynamics import Response
    from gear_sim.encoder import CounterSettings

SEED_SKIP = 2
"""The j-th seed of a build averages revolutions SEED_SKIP * j + 1 ... (model.md 7): the
indicators' noise depends on the window of revolutions (the gear turns on against the
pinion), e.g. S_r scatters 40 % more over revolutions 10-19 of a recording than over 1-10,
so the seeds sample windows as well as counter noise."""

#: Default depth grid q = 0, 0.05, ..., 1 (21 simulations, section 7).
DEFAULT_DEPTHS: NDArray[np.float64] = np.linspace(0.0, 1.0, 21)
DEFAULT_SEEDS = (101, 202, 303, 404, 505)
"""Noise seeds per depth: five, so that the stored seed-to-seed spread (4 dof per depth,
12 pooled over three depths) is good to about 20 % (model.md 7; three seeds gave 2 dof)."""
DEFAULT_AVERAGED = 10
DEFAULT_TOOTH = 15
CHAIN_VERSION = 'chain-2'  # 2: seeds average over different windows of revolutions
"""Bump when the simulation chain changes, so cached curves are rebuilt (in :func:`curves_key`)."""

#: Version of the curve-building code. Bump it whenever a change would alter the curves, so
#: that cached curves built by older code are not reused (it enters every cache file name).
# 2: seed spread and correlation; 3: also for calibrated rigs; 4: plus the parameter spread.
CURVES_CODE_VERSION = "4"

#: Layout version of the .npz file written by :func:`save_curves`.
_FILE_FORMAT = 1

Progress = Callable[[int, int], None]
"""``progress(done, total)``: called after each simulation of a build."""


# --------------------------------------------------------------------------- one file


def save_curves(curves: IndicatorCurves, path: str | os.PathLike[str]) -> Path:
    """Write the curves to an .npz file atomically (temporary file, then os.replace).

    Args:
        curves: The curves to write.
        path: Destination file. Its directory must exist.

    Returns:
        The destination path.
    """
    dest = Path(path)
    arrays: dict[str, NDArray[np.generic]] = {
        "format": np.array(_FILE_FORMAT),
        "depths": np.asarray(curves.depths),
        "metadata_json": np.array(canonical_json(dict(curves.metadata))),
    }
    for key in INDICATOR_KEYS:
        arrays[f"values_{key}"] = np.asarray(curves.values[key])
        if curves.spread is not None:
            arrays[f"spread_{key}"] = np.asarray(curves.spread[key])
    if curves.correlation is not None:
        arrays["correlation"] = np.asarray(curves.correlation)
    if curves.n_seeds:
        arrays["n_seeds"] = np.array(curves.n_seeds)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp_name, dest)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
    return dest


def load_curves(path: str | os.PathLike[str]) -> IndicatorCurves:
    """Read curves written by :func:`save_curves`.

    Args:
        path: The .npz file.

    Returns:
        The curves, bit-identical to those saved.

    Raises:
        ValueError: If the file is not a curves file of a known format.
        OSError: If the file cannot be read.
    """
    with np.load(Path(path), allow_pickle=False) as data:
        if "format" not in data.files or int(data["format"]) != _FILE_FORMAT:
            raise ValueError(f"{path}: not an indicator-curves file of format {_FILE_FORMAT}")
        try:
            values = {key: data[f"values_{key}"] for key in INDICATOR_KEYS}
            # Optional (files written before the spread was stored have none of them).
            spread = ({key: data[f"spread_{key}"] for key in INDICATOR_KEYS}
                      if f"spread_{INDICATOR_KEYS[0]}" in data.files else None)
            return IndicatorCurves(
                depths=data["depths"],
                values=values,
                metadata=json.loads(str(data["metadata_json"])),
                spread=spread,
                correlation=data["correlation"] if "correlation" in data.files else None,
                n_seeds=int(data["n_seeds"]) if "n_seeds" in data.files else 0,
            )
        except KeyError as exc:
            raise ValueError(f"{path}: missing array {exc}") from exc


# --------------------------------------------------------------------------- on-disk cache


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/gear_te_monitor`` (``~/.cache/gear_te_monitor`` by default)."""
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return Path(base) / 'gear_te_monitor'


def curves_key(rig: Rig, depths: Sequence[float], n_avg: int, seeds: Sequence[int],
               tooth: int, max_order: int) -> dict:
    """Everything the curves depend on: the cache key."""
    return {'rig': rig.fingerprint(), 'depths': [round(float(q), 12) for q in depths],
            'n_avg': int(n_avg), 'seeds': [int(s) for s in seeds], 'tooth': int(tooth),
            'max_order': int(max_order), 'chain': CHAIN_VERSION}


def default_curves_key(rig: Rig, max_order: int, n_avg: int = DEFAULT_AVERAGED) -> dict:
    """The cache key of :func:`load_or_build_curves` with its default depths, seeds, tooth."""
    return curves_key(rig, DEFAULT_DEPTHS, n_avg, DEFAULT_SEEDS, DEFAULT_TOOTH, max_order)


def _cache_payload(key_dict: Mapping[str, object]) -> dict[str, object]:
    """What the cache file name hashes and the file records: the key and the code version."""
    return {"code_version": CURVES_CODE_VERSION, "key": dict(key_dict)}


def curves_cache_path(cache_dir: str | os.PathLike[str], key_dict: Mapping[str, object]) -> Path:
    """Cache file for the curves described by ``key_dict``.

    The name holds the sha256 of the canonical JSON of the key together with
    :data:`CURVES_CODE_VERSION`. The key must hold everything the curves depend on: rig
    fingerprint, preset, te_mode, encoder chain settings (clock, ppm offset, jitter), n_avg,
    seeds and the depth grid.

    Args:
        cache_dir: Cache directory (need not exist yet).
        key_dict: JSON-serialisable description of the curves.

    Returns:
        ``cache_dir / "indicator_curves_<sha256>.npz"``.
    """
    digest = hashlib.sha256(canonical_json(_cache_payload(key_dict)).encode("ascii"))
    return Path(cache_dir) / f"indicator_curves_{digest.hexdigest()}.npz"


def save_cached_curves(
    curves: IndicatorCurves, cache_dir: str | os.PathLike[str], key_dict: Mapping[str, object]
) -> Path:
    """Store curves in the cache atomically, recording the key in their metadata.

    Args:
        curves: The curves to store.
        cache_dir: Cache directory; created if missing.
        key_dict: The key the curves were built for.

    Returns:
        The cache file written.
    """
    path = curves_cache_path(cache_dir, key_dict)
    path.parent.mkdir(parents=True, exist_ok=True)
    metadata = dict(curves.metadata)
    metadata["cache_key"] = _cache_payload(key_dict)
    save_curves(IndicatorCurves(curves.depths, curves.values, metadata, curves.spread,
                                curves.correlation, curves.n_seeds), path)
    return path


def load_cached_curves(
    cache_dir: str | os.PathLike[str], key_dict: Mapping[str, object]
) -> IndicatorCurves | None:
    """Load cached curves for ``key_dict`` if present.

    Args:
        cache_dir: Cache directory.
        key_dict: The key the curves must have been built for.

    Returns:
        The curves, or None when no file exists or the file records a different key.

    Raises:
        ValueError: If the cache file exists but is not a valid curves file.
    """
    path = curves_cache_path(cache_dir, key_dict)
    if not path.is_file():
        return None
    curves = load_curves(path)
    expected = json.loads(canonical_json(_cache_payload(key_dict)))
    if curves.metadata.get("cache_key") != expected:
        return None
    return curves


def cached_curves(
    cache_dir: str | os.PathLike[str],
    key_dict: Mapping[str, object],
    build: Callable[[], IndicatorCurves],
) -> IndicatorCurves:
    """Return cached curves for ``key_dict``, building and caching them on a miss.

    Args:
        cache_dir: Cache directory; created if missing.
        key_dict: Everything the curves depend on (see :func:`curves_cache_path`).
        build: Called without arguments on a cache miss to build the curves.

    Returns:
        The curves (from the cache, or freshly built and then stored).
    """
    curves = load_cached_curves(cache_dir, key_dict)
    if curves is not None:
        return curves
    return load_curves(save_cached_curves(build(), cache_dir, key_dict))


# --------------------------------------------------------------------------- building


def simulated_tsa(rig: Rig, depth: float, n_avg: int, seed: int, tooth: int = DEFAULT_TOOTH,
                  counter: CounterSettings | None = None,
                  response_cache: dict | None = None, skip: int = 0) -> np.ndarray:
    """TSA [m/s] of ``n_avg`` revolutions of simulated encoder data for a crack ``depth``.

    Args:
        rig: Rig description (model preset, te_mode, counter settings).
        depth: Crack depth ratio on ``tooth`` (0 = healthy).
        n_avg: Revolutions averaged (the live monitor's ``revolutions``).
        seed: Counter-noise seed.
        tooth: Cracked pinion tooth.
        counter: Counter settings; default the rig's (``gear_sim.encoder.CounterSettings``).
        response_cache: Dict reused across calls so each depth is solved once (it also
            holds the noise-free edge tables, which the seeds of one depth share).
        skip: Revolutions simulated before the averaged ones (beyond the one every stream
            needs), so that the TSA covers another window of revolutions.
    """
    from gear_sim.dynamics import steady_state
    from gear_sim.encoder import EncoderStream
    from gear_sim.stiffness import CrackSpec

    crack = CrackSpec(tooth, float(depth)) if depth > 0 else None
    cache = response_cache if response_cache is not None else {}

    def response(r: Rig, c: CrackSpec | None) -> Response:
        key = (r.fingerprint(), repr(c))
        if key not in cache:
            cache[key] = steady_state(r, c)
        return cache[key]

    # One extra revolution: the stream starts between index pulses of the gear encoder.
    tables = cache.setdefault(('edge_tables', rig.fingerprint()), {})
    stream = EncoderStream(rig, crack, batch_size=3600, revolutions=n_avg + 1 + int(skip),
                           seed=seed, counter=counter, response_fn=response,
                           tables_cache=tables)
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


# --------------------------------------------------------------------------- one cache entry


class DamagedCacheFile(ValueError):
    """A cache file exists under the curves' name but cannot be read as curves.

    Its message is that of the underlying error (``__cause__``); ``path`` is the file.
    """

    def __init__(self, path: Path, cause: BaseException) -> None:
        super().__init__(str(cause))
        self.path = path


@dataclass(frozen=True)
class CachedCurves:
    """Curves obtained through the cache.

    Attributes:
        curves: The curves, as read back from the cache file.
        path: The cache file.
        built: True when they were simulated now (a miss or a forced rebuild).
    """

    curves: IndicatorCurves
    path: Path
    built: bool


@dataclass(frozen=True, eq=False)
class CurvesSpec:
    """One set of curves (rig, chain, depth grid, seeds) and where it is cached.

    Attributes:
        rig: Rig description.
        max_order: Band limit of the chain in shaft orders (``MonitorSettings.max_order``).
        cache_dir: Cache directory; None = :func:`default_cache_dir`. Used as given (no ``~``
            expansion; the CLIs expand it).
        n_avg: Revolutions in each simulated TSA, as the monitor averages them.
        depths: Crack depth ratio grid.
        seeds: Noise seeds averaged per depth.
        tooth: Cracked tooth simulated.
    """

    rig: Rig
    max_order: int
    cache_dir: str | os.PathLike[str] | None = None
    n_avg: int = DEFAULT_AVERAGED
    depths: Sequence[float] = tuple(DEFAULT_DEPTHS.tolist())
    seeds: Sequence[int] = DEFAULT_SEEDS
    tooth: int = DEFAULT_TOOTH

    @property
    def directory(self) -> Path:
        """The cache directory in use."""
        return Path(self.cache_dir) if self.cache_dir else default_cache_dir()

    @property
    def key(self) -> dict:
        """The cache key (:func:`curves_key`)."""
        return curves_key(self.rig, self.depths, self.n_avg, self.seeds, self.tooth,
                          self.max_order)

    @property
    def path(self) -> Path:
        """The cache file of these curves (:func:`curves_cache_path`)."""
        return curves_cache_path(self.directory, self.key)

    @property
    def simulations(self) -> int:
        """Simulations a build runs: depths times seeds (the progress total).

        A calibrated rig (:func:`build_calibrated_curves`) adds the noise-free change per
        depth.
        """
        if self.rig.calibration is not None:
            return len(self.depths) * (1 + len(self.seeds))
        return len(self.depths) * len(self.seeds)

    def load(self) -> IndicatorCurves | None:
        """The cached curves, or None on a miss.

        Raises:
            DamagedCacheFile: The cache file exists but cannot be read as curves.
        """
        directory, key = self.directory, self.key
        try:
            return load_cached_curves(directory, key)
        except Exception as exc:  # noqa: BLE001 - np.load: ValueError, BadZipFile, EOFError...
            raise DamagedCacheFile(curves_cache_path(directory, key), exc) from exc

    def build_and_store(self, progress: Progress | None = None) -> IndicatorCurves:
        """Simulate the curves, replace the cache entry, and return them as read back.

        Raises:
            OSError: The cache directory cannot be created or written.
        """
        build = build_calibrated_curves if self.rig.calibration is not None else build_curves
        built = build(self.rig, self.max_order, self.depths, self.n_avg, self.seeds,
                      self.tooth, progress)
        return load_curves(save_cached_curves(built, self.directory, self.key))

    def get(self, progress: Progress | None = None, force: bool = False) -> CachedCurves:
        """The curves from the cache, simulated and stored on a miss (or when ``force``).

        Args:
            progress: ``progress(done, total)`` after each simulation of a build.
            force: Rebuild even when cached; the new curves replace the cached ones.

        Raises:
            DamagedCacheFile: The cache file exists but cannot be read (not when ``force``).
            OSError: The cache directory cannot be created or written.
        """
        cached = None if force else self.load()
        if cached is not None:
            return CachedCurves(cached, self.path, False)
        return CachedCurves(self.build_and_store(progress), self.path, True)


def load_or_build_curves(rig: Rig, max_order: int,
                         cache_dir: str | os.PathLike[str] | None = None,
                         n_avg: int = DEFAULT_AVERAGED, depths: Sequence[float] = DEFAULT_DEPTHS,
                         seeds: Sequence[int] = DEFAULT_SEEDS, tooth: int = DEFAULT_TOOTH,
                         progress: Progress | None = None) -> IndicatorCurves:
    """The rig's curves from the on-disk cache, built and stored on a miss.

    Short form of :meth:`CurvesSpec.get` (see :class:`CurvesSpec` for the arguments).
    """
    return CurvesSpec(rig, max_order, cache_dir, n_avg, depths, seeds, tooth).get(
        progress).curves


# --------------------------------------------------------------------------- background loader

LoaderState = Literal['none', 'building', 'ready', 'failed']
"""``none``: nothing requested; ``building``: a request is being loaded or built;
``ready`` / ``failed``: the latest request finished with curves / with an error."""


@dataclass(frozen=True)
class _Job:
    generation: int
    load: Callable[[], IndicatorCurves]
    on_ready: Callable[[IndicatorCurves, float], None] | None
    on_failed: Callable[[Exception], None] | None


class CurvesLoader:
    """Loads or builds curves in a background thread, at most one job at a time.

    Each :meth:`request` supersedes the earlier ones: while a job runs, a new request waits
    (only the newest waiting request is kept) and starts when the running job ends; the
    result of a superseded job is dropped (no callback, no state change). The state always
    describes the newest request.

    Args:
        clock: Monotonic seconds, for the duration reported to ``on_ready``.
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self._lock = threading.Lock()
        self._idle = threading.Condition(self._lock)
        self._state: LoaderState = 'none'
        self._generation = 0
        self._busy = False
        self._pending: _Job | None = None
        self.error: Exception | None = None
        """The newest request's error when it failed, else None."""

    @property
    def state(self) -> LoaderState:
        """What became of the newest request (see :data:`LoaderState`)."""
        with self._lock:
            return self._state

    @property
    def ready(self) -> bool:
        """True when the newest request gave curves."""
        return self.state == 'ready'

    def request(self, load: Callable[[], IndicatorCurves],
                on_ready: Callable[[IndicatorCurves, float], None] | None = None,
                on_failed: Callable[[Exception], None] | None = None) -> None:
        """Run ``load`` in the background, superseding any earlier request.

        Args:
            load: Returns the curves (e.g. ``lambda: spec.get().curves``); any exception it
                raises is a failure.
            on_ready: ``on_ready(curves, seconds)``, from the worker thread, *before* the
                state turns ``ready`` (so whoever sees ``ready`` sees the curves delivered).
            on_failed: ``on_failed(exc)``, from the worker thread, after the state turned
                ``failed``.
        """
        with self._lock:
            self._generation += 1
            job = _Job(self._generation, load, on_ready, on_failed)
            self._state, self.error = 'building', None
            if self._busy:
                self._pending = job
                return
            self._busy = True
        threading.Thread(target=self._work, args=(job,), name='curves', daemon=True).start()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until no job runs or waits; returns False on timeout."""
        with self._idle:
            return self._idle.wait_for(lambda: not self._busy, timeout)

    def _current(self, job: _Job) -> bool:
        with self._lock:
            return job.generation == self._generation

    def _work(self, job: _Job | None) -> None:
        """Worker thread: run jobs until none waits."""
        while job is not None:
            t0 = self._clock()
            error: Exception | None = None
            try:
                curves = job.load()
                if job.on_ready is not None and self._current(job):
                    job.on_ready(curves, self._clock() - t0)
            except Exception as exc:  # noqa: BLE001 - reported; the caller keeps running
                error = exc
            with self._lock:
                current = job.generation == self._generation
                if current:
                    self._state = 'failed' if error is not None else 'ready'
                    self.error = error
            try:
                if error is not None and current and job.on_failed is not None:
                    job.on_failed(error)
            finally:
                with self._lock:
                    job, self._pending = self._pending, None
                    if job is None:
                        self._busy = False
                        self._idle.notify_all()

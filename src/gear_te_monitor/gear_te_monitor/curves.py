"""Indicator-vs-depth curves of a rig: simulated, stored and cached (model.md 7).

This module is the one owner of the curves' life outside the inversion
(:mod:`gear_te_monitor.estimator` holds the data type and the inversion, no I/O):

* **Building** (:mod:`gear_te_monitor.curves_build`; calibrated rigs:
  :mod:`gear_te_monitor.curves_calibrated`; both re-exported here). For each crack depth
  ratio q on the grid, the gear model (gear_sim) gives the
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
* **Loading in the background.** :class:`CurvesLoader` builds or loads curves one job at a
  time, in a child process (the nodes' use: a build does not take the GIL from the live
  path) or in a worker thread, and reports ready / failed.

Imports no ROS code.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
import hashlib
import json
import multiprocessing
import os
from pathlib import Path
import pickle
import signal
import tempfile
import threading
import time
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from gear_te_monitor.curves_build import (
    CHAIN_VERSION,
    DEFAULT_AVERAGED,
    DEFAULT_DEPTHS,
    DEFAULT_SEEDS,
    DEFAULT_TOOTH,
    SEED_SKIP,
    Progress,
    build_curves,
    curves_metadata,
    depth_seed,
    residual_correlation,
    seed_statistics,
    simulated_tsa,
)
from gear_te_monitor.curves_calibrated import (
    CALIBRATED_OP_RTOL,
    PARAMETER_SPREAD_DEPTHS,
    build_calibrated_curves,
    healthy_reference,
    parameter_spread,
)
from gear_te_monitor.estimator import IndicatorCurves, canonical_json
from gear_te_monitor.indicators import INDICATOR_KEYS

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_te_monitor.operating_point import OperatingPoint

#: Version of the curve-building code. Bump it whenever a change would alter the curves, so
#: that cached curves built by older code are not reused (it enters every cache file name).
# 2: seed spread and correlation; 3: also for calibrated rigs; 4: plus the parameter spread;
# 5: each seed's stream starts at its window of revolutions (chain-3).
CURVES_CODE_VERSION = "5"

#: Layout version of the .npz file written by :func:`save_curves`.
_FILE_FORMAT = 1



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


def spec_at(rig: Rig, op: OperatingPoint, max_order: int,
            cache_dir: str | os.PathLike[str] | None = None,
            tsa_revolutions: int = DEFAULT_AVERAGED) -> CurvesSpec:
    """The curves the depth needs at ``op``: its speed and load, and its average.

    ``op.depth_revolutions`` (0: ``tsa_revolutions``, the monitor's TSA) is the curves'
    ``n_avg``; ``op.graduation_corrected`` builds the model's own curves without the
    calibration's baseline or a graduation error
    (:func:`gear_te_monitor.depth_average.graduation_free`). The one place the live monitor
    and ``diagnose`` (``cli.curves_for``) turn an operating point into a set of curves.

    Raises:
        OperatingPointError: ``op`` lies outside what the model can simulate.
    """
    from gear_te_monitor.depth_average import graduation_free
    from gear_te_monitor.operating_point import rig_at

    at = rig_at(graduation_free(rig) if op.graduation_corrected else rig, op)
    return CurvesSpec(at, max_order, cache_dir,
                      n_avg=int(op.depth_revolutions) or int(tsa_revolutions))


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


PENDING_SETTLE_S = 1.0
"""A request that waited for a running job starts once requests were quiet this long [s]."""


class BuildCancelled(Exception):
    """Raised inside a superseded job by :meth:`CurvesLoader.check_cancelled` (not an error)."""


@dataclass(frozen=True)
class _Job:
    generation: int
    load: Callable[[], IndicatorCurves]
    on_ready: Callable[[IndicatorCurves, float], None] | None
    on_failed: Callable[[Exception], None] | None


class CurvesProcessError(RuntimeError):
    """A job run in a child process failed there (or the child died).

    ``str()`` is the child's one-line error message; :attr:`kind` the exception's type name
    in the child (``''`` when the child ended without a result).
    """

    def __init__(self, message: str, kind: str = '') -> None:
        super().__init__(message)
        self.kind = kind


_worker = threading.local()
"""``loader``: the :class:`CurvesLoader` whose job runs in this thread (thread path)."""


def cancellation_point(_done: int = 0, _total: int = 0) -> None:
    """A :data:`Progress` callback: stop a superseded :class:`CurvesLoader` job here.

    Raises :class:`BuildCancelled` inside a superseded job of the thread path; a no-op
    anywhere else (a job in a child process is ended by terminating the child).
    """
    loader = getattr(_worker, 'loader', None)
    if loader is not None:
        loader.check_cancelled()


def curves_of(spec: CurvesSpec) -> IndicatorCurves:
    """The curves of ``spec`` from its cache, built and stored on a miss.

    ``functools.partial(curves_of, spec)`` is a picklable :meth:`CurvesLoader.request` job:
    the loader can run it in a child process, and in its thread path a superseded build
    stops after its next simulation (:func:`cancellation_point`).
    """
    return spec.get(cancellation_point).curves


CHILD_NICENESS = 10
"""Niceness a job's child process adds to its own, so the live path keeps the cores."""

_POLL_S = 0.05
"""How often the waiting thread looks for a result, a newer request or a closed loader [s]."""

_JOIN_S = 5.0
"""How long a child that delivered may take to exit before it is terminated [s]."""


def _curves_fields(curves: IndicatorCurves) -> tuple:
    """``IndicatorCurves(*fields)`` rebuilds ``curves`` (plain dicts: picklable, validated)."""
    return (np.asarray(curves.depths), {k: np.asarray(v) for k, v in curves.values.items()},
            json.loads(canonical_json(dict(curves.metadata))),
            None if curves.spread is None else {k: np.asarray(v)
                                                for k, v in curves.spread.items()},
            None if curves.correlation is None else np.asarray(curves.correlation),
            curves.n_seeds)


def _one_line(exc: BaseException) -> str:
    return ' '.join(str(exc).split()) or type(exc).__name__


def _child_main(conn: object, load: Callable[[], IndicatorCurves], niceness: int) -> None:
    """Body of a job's child process: run ``load`` and send its outcome through ``conn``.

    Sends ``('ready', fields)`` (:func:`_curves_fields`) or ``('failed', type name, line)``.
    Ignores SIGINT (a Ctrl-C reaches the whole process group; the parent decides) and exits
    when its parent is gone.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        os.nice(niceness)
    except OSError:
        pass
    parent = os.getppid()

    def watch_parent() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch_parent, name='parent-watch', daemon=True).start()
    try:
        msg: tuple = ('ready', _curves_fields(load()))
    except BaseException as exc:  # noqa: BLE001 - sent to the parent, which reports it
        msg = ('failed', type(exc).__name__, _one_line(exc))
    conn.send(msg)  # type: ignore[attr-defined]
    conn.close()  # type: ignore[attr-defined]


def _picklable(obj: object) -> bool:
    try:
        pickle.dumps(obj)
    except Exception:  # noqa: BLE001 - PicklingError, TypeError, AttributeError ...
        return False
    return True


class CurvesLoader:
    """Loads or builds curves in the background, at most one job at a time.

    Each :meth:`request` supersedes the earlier ones: while a job runs, a new request waits
    (only the newest waiting request is kept) and starts when the running job ends; the
    result of a superseded job is dropped (no callback, no state change). The state always
    describes the newest request. A running job that is superseded is cancelled, and a
    waiting request starts only once no newer one came for :data:`PENDING_SETTLE_S`, so a
    burst of requests runs the first job up to its cancellation and then only the newest
    (issue 11 item 6: nine ``revolutions`` changes no longer leave nine builds running to
    completion, nor start the abandoned ones in between).

    Where a job runs:

    * ``processes=True`` and a picklable job (e.g. ``functools.partial(curves_of, spec)``):
      in a child process (``spawn``: a process with DDS threads is never forked) at
      :data:`CHILD_NICENESS`; a worker thread only waits for it and rebuilds the curves it
      sends. A build's Python code then holds the child's GIL, not the node's (issue 10: in
      a thread it delayed the revolution path). A superseded job's child is terminated at
      once; :meth:`close` terminates a running one. The child's error arrives as a
      :class:`CurvesProcessError` with its one-line message.
    * Otherwise (``processes=False``, or a job that cannot be pickled, such as a closure
      over a node): in the worker thread; a superseded job stops at its next
      :meth:`check_cancelled` (a build calls it from its ``progress`` callback after each
      simulation, e.g. :func:`cancellation_point`).

    Args:
        clock: Monotonic seconds, for the duration reported to ``on_ready``.
        processes: Run picklable jobs in a child process.
        niceness: Added to the child's niceness (``os.nice``).
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic, processes: bool = False,
                 niceness: int = CHILD_NICENESS) -> None:
        self._clock = clock
        self.processes = processes
        self.niceness = niceness
        self._lock = threading.Lock()
        self._idle = threading.Condition(self._lock)
        self._state: LoaderState = 'none'
        self._generation = 0
        self._busy = False
        self._closed = False
        self._pending: _Job | None = None
        self._running: int | None = None  # generation of the running job
        self._requested_at = -float('inf')  # monotonic time of the newest request
        self._thread: threading.Thread | None = None
        self._child: multiprocessing.process.BaseProcess | None = None
        self.cancelled = 0
        """Jobs cancelled while running (superseded before they finished)."""
        self.error: Exception | None = None
        """The newest request's error when it failed, else None."""
        self.in_process = 0
        """Jobs run in a child process (the others ran in the worker thread)."""

    @property
    def state(self) -> LoaderState:
        """What became of the newest request (see :data:`LoaderState`)."""
        with self._lock:
            return self._state

    @property
    def ready(self) -> bool:
        """True when the newest request gave curves."""
        return self.state == 'ready'

    @property
    def child_pid(self) -> int | None:
        """Process id of the running job's child process, None when there is none."""
        with self._lock:
            return None if self._child is None else self._child.pid

    def request(self, load: Callable[[], IndicatorCurves],
                on_ready: Callable[[IndicatorCurves, float], None] | None = None,
                on_failed: Callable[[Exception], None] | None = None) -> None:
        """Run ``load`` in the background, superseding any earlier request.

        A no-op once :meth:`close` was called.

        Args:
            load: Returns the curves (e.g. ``functools.partial(curves_of, spec)``); any
                exception it raises is a failure.
            on_ready: ``on_ready(curves, seconds)``, from the worker thread, *before* the
                state turns ``ready`` (so whoever sees ``ready`` sees the curves delivered).
            on_failed: ``on_failed(exc)``, from the worker thread, after the state turned
                ``failed``.
        """
        with self._lock:
            if self._closed:
                return
            self._generation += 1
            job = _Job(self._generation, load, on_ready, on_failed)
            self._state, self.error = 'building', None
            self._requested_at = time.monotonic()
            if self._busy:
                self._pending = job
                self._idle.notify_all()
                return
            self._busy = True
            self._thread = threading.Thread(target=self._work, args=(job,), name='curves',
                                            daemon=True)
            self._thread.start()

    def check_cancelled(self) -> None:
        """From inside a running job: raise :class:`BuildCancelled` if it was superseded.

        A no-op outside a job and for the newest request (unless the loader was closed).
        """
        with self._lock:
            running = self._running
            cancelled = running is not None and (running != self._generation or self._closed)
        if cancelled and threading.current_thread() is self._thread:
            raise BuildCancelled(f'curves job {running} superseded')

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until no job runs or waits; returns False on timeout."""
        with self._idle:
            return self._idle.wait_for(lambda: not self._busy, timeout)

    def close(self, timeout: float | None = 10.0) -> bool:
        """Stop: drop a waiting request, terminate a running job's child, refuse new requests.

        A job in the worker thread stops at its next :meth:`check_cancelled`; the child of
        one in a process is terminated by the thread that waits for it (within 0.05 s).
        Returns False when the job had not ended after ``timeout`` seconds.
        """
        with self._lock:  # the waiting thread terminates its child within _POLL_S
            self._closed = True
            self._pending = None
            self._idle.notify_all()
        return self.wait(timeout)

    def _current(self, job: _Job) -> bool:
        with self._lock:
            return job.generation == self._generation and not self._closed

    def _in_process(self, job: _Job) -> IndicatorCurves:
        """Run ``job.load`` in a child process and return its curves (the worker thread)."""
        ctx = multiprocessing.get_context('spawn')
        receiver, sender = ctx.Pipe(duplex=False)
        child = ctx.Process(target=_child_main, args=(sender, job.load, self.niceness),
                            name=f'curves-{job.generation}', daemon=True)
        with self._lock:
            if self._closed or job.generation != self._generation:
                raise BuildCancelled(f'curves job {job.generation} superseded')
            self._child = child
            self.in_process += 1
        delivered = False
        try:
            child.start()
            sender.close()
            while not receiver.poll(_POLL_S):
                if not self._current(job):
                    raise BuildCancelled(f'curves job {job.generation} superseded')
                if not child.is_alive() and not receiver.poll(0):
                    raise CurvesProcessError(
                        f'curves build process ended with exit code {child.exitcode}')
            try:
                msg = receiver.recv()
            except EOFError:
                child.join(_JOIN_S)
                raise CurvesProcessError(
                    f'curves build process ended with exit code {child.exitcode}') from None
            delivered = True
        finally:
            receiver.close()
            if delivered:
                child.join(_JOIN_S)
            if child.is_alive():
                child.terminate()
            child.join(_JOIN_S)
            if child.is_alive():
                child.kill()
                child.join()
            with self._lock:
                self._child = None
        if msg[0] == 'ready':
            return IndicatorCurves(*msg[1])
        raise CurvesProcessError(msg[2], msg[1])

    def _work(self, job: _Job | None) -> None:
        """Worker thread: run jobs until none waits."""
        _worker.loader = self
        while job is not None:
            t0 = self._clock()
            error: Exception | None = None
            with self._lock:
                self._running = job.generation
            try:
                if self.processes and _picklable(job.load):
                    curves = self._in_process(job)
                else:
                    curves = job.load()
                if job.on_ready is not None and self._current(job):
                    job.on_ready(curves, self._clock() - t0)
            except BuildCancelled:
                with self._lock:
                    self.cancelled += 1
            except Exception as exc:  # noqa: BLE001 - reported; the caller keeps running
                error = exc
            with self._lock:
                current = job.generation == self._generation and not self._closed
                if current:
                    self._state = 'failed' if error is not None else 'ready'
                    self.error = error
            try:
                if error is not None and current and job.on_failed is not None:
                    job.on_failed(error)
            finally:
                with self._lock:  # a waiting request starts once requests settled
                    while self._pending is not None and (
                            wait := self._requested_at + PENDING_SETTLE_S - time.monotonic()) > 0:
                        self._idle.wait(wait)
                    job, self._pending = self._pending, None
                    if job is None:
                        self._busy, self._running = False, None
                        self._idle.notify_all()


__all__ = [
    "BuildCancelled",
    "CALIBRATED_OP_RTOL",
    "CHAIN_VERSION",
    "CURVES_CODE_VERSION",
    "CachedCurves",
    "CurvesLoader",
    "CurvesProcessError",
    "CurvesSpec",
    "DEFAULT_AVERAGED",
    "DEFAULT_DEPTHS",
    "DEFAULT_SEEDS",
    "DEFAULT_TOOTH",
    "DamagedCacheFile",
    "PARAMETER_SPREAD_DEPTHS",
    "Progress",
    "SEED_SKIP",
    "build_calibrated_curves",
    "build_curves",
    "cached_curves",
    "curves_cache_path",
    "curves_key",
    "cancellation_point",
    "curves_metadata",
    "curves_of",
    "default_cache_dir",
    "default_curves_key",
    "depth_seed",
    "healthy_reference",
    "load_cached_curves",
    "load_curves",
    "load_or_build_curves",
    "parameter_spread",
    "residual_correlation",
    "save_cached_curves",
    "save_curves",
    "seed_statistics",
    "simulated_tsa",
    "spec_at",
]

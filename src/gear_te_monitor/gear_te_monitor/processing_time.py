"""The live monitor's processing time per pinion revolution, diagnosis included (ROS-free).

The node reports what one revolution costs it (issue 10: p95 <= 5 ms; a revolution lasts
60 ms at 1000 rpm). A revolution's cost is

* its **feed**: the node's processing of every batch callback since the previous revolution
  completed, up to and including the batch that completed it (decoding, the chain's
  :meth:`~gear_te_monitor.pipeline.MonitorPipeline.feed`, the ``/gear/te_speed``
  publication when someone subscribes); a batch that completes k revolutions shares its time
  equally among them;
* plus its **diagnosis**: every diagnosis made after it completed and before the next
  revolution completed, with all its publishing, wherever it was triggered (the batch
  callback or the node's 50 ms timer: :class:`gear_te_monitor.update_policy.UpdatePolicy`
  holds an update back when the rate limit says so), shared equally among the revolutions
  completed by the same batch. In the composed ``monitor`` the update is the TSA snapshot,
  its hand-over to the diagnoser and the whole diagnosis with every publication and the
  history row, all in the same call (nothing of it runs in another thread).

A revolution's figure is final once the next revolution completes (until then a diagnosis
may still be due). :meth:`RevolutionCost.figures` gives the KeyValues: the median and p95 of
the last :data:`KEEP` revolutions with the diagnosis (``processing_ms_*``, the issue's
figure), of the feed alone (``processing_feed_ms_*``) and of the diagnoses alone
(``diagnosis_ms_*``, per diagnosis), and the median and p95 of the same per-revolution
total in CPU time of the node's thread (``processing_cpu_ms_*``): a wall-time tail far
above the CPU tail is time the node spent waiting for a core (other processes, its own
threads), not work. :class:`GcPauses` times the garbage collector's own pauses
(``gc.callbacks``) for the ``gc_*`` KeyValues, so a tail made by the collector shows as
such. Times are passed in [s] and reported in ms.
"""
from __future__ import annotations

from bisect import bisect_left, insort
from collections import deque
import gc
import time

KEEP = 200
"""Revolutions (and diagnoses) the figures are taken over."""


class RevolutionCost:
    """Per-revolution processing time of the live node (module docstring).

    Args:
        keep: Revolutions kept for the figures.
    """

    def __init__(self, keep: int = KEEP) -> None:
        self._wall = SortedWindow(keep)  # per revolution: feed + diagnosis [s]
        self._cpu = SortedWindow(keep)
        self._feed = SortedWindow(keep)  # per revolution: feed only [s]
        self._diag = SortedWindow(keep)  # per diagnosis [s]
        self._pending = [0.0, 0.0]  # feed (wall, cpu) of batches since the last revolution
        # The revolutions completed last, not yet final: their count, shared feed
        # (wall, cpu) and the diagnosis time (wall, cpu) since.
        self._open: tuple[int, float, float] | None = None
        self._open_diag = [0.0, 0.0]

    def batch(self, wall_s: float, cpu_s: float, revolutions: int) -> None:
        """One batch callback took ``wall_s`` (``cpu_s`` of CPU) and completed ``revolutions``."""
        self._pending[0] += wall_s
        self._pending[1] += cpu_s
        if revolutions <= 0:
            return
        self._close()
        self._open = (int(revolutions), self._pending[0], self._pending[1])
        self._pending = [0.0, 0.0]

    def diagnosis(self, wall_s: float, cpu_s: float) -> None:
        """A diagnosis with its publishing took ``wall_s`` (``cpu_s`` of CPU)."""
        self._diag.append(wall_s)
        if self._open is None:  # before any revolution (a FAULT, a reset): feed time
            self._pending[0] += wall_s
            self._pending[1] += cpu_s
            return
        self._open_diag[0] += wall_s
        self._open_diag[1] += cpu_s

    def _close(self) -> None:
        """Make the open revolutions' figures final."""
        if self._open is None:
            return
        n, wall, cpu = self._open
        for _ in range(n):
            self._feed.append(wall / n)
            self._wall.append((wall + self._open_diag[0]) / n)
            self._cpu.append((cpu + self._open_diag[1]) / n)
        self._open, self._open_diag = None, [0.0, 0.0]

    @property
    def revolutions(self) -> int:
        """Revolutions behind the figures."""
        return len(self._wall)

    def figures(self) -> dict[str, float]:
        """The KeyValues [ms] (module docstring); {} before a revolution is final."""
        if not self._wall:
            return {}

        def ms(values: SortedWindow) -> tuple[float, float]:
            """(median, p95) [ms]: linear interpolation (np.percentile's rule)."""
            return values.quantile(0.5) * 1e3, values.quantile(0.95) * 1e3

        wall, feed, cpu = ms(self._wall), ms(self._feed), ms(self._cpu)
        out = {'processing_ms_median': wall[0], 'processing_ms_p95': wall[1],
               'processing_feed_ms_median': feed[0], 'processing_feed_ms_p95': feed[1],
               'processing_cpu_ms_median': cpu[0], 'processing_cpu_ms_p95': cpu[1]}
        if self._diag:
            diag = ms(self._diag)
            out['diagnosis_ms_median'], out['diagnosis_ms_p95'] = diag
        return out


class SortedWindow:
    """The last ``keep`` values, also kept sorted, so that a quantile costs no sort.

    Each update reads the figures; sorting 4 x 200 values each time took about 0.1 ms.

    Args:
        keep: Values kept (the oldest leaves first).
    """

    def __init__(self, keep: int = KEEP) -> None:
        self._order: deque = deque()
        self._sorted: list[float] = []
        self._keep = int(keep)

    def append(self, value: float) -> None:
        """Add ``value``; the oldest leaves once ``keep`` are held."""
        if len(self._order) >= self._keep:
            del self._sorted[bisect_left(self._sorted, self._order.popleft())]
        self._order.append(value)
        insort(self._sorted, value)

    def __len__(self) -> int:
        return len(self._order)

    def __bool__(self) -> bool:
        return bool(self._order)

    def quantile(self, q: float) -> float:
        """Quantile ``q`` of the values held (:func:`_quantile`); NaN when empty."""
        return _quantile(self._sorted, q) if self._sorted else float('nan')


def _quantile(ordered: list[float], q: float) -> float:
    """Quantile ``q`` of sorted values, linear between neighbours (numpy's default)."""
    x = q * (len(ordered) - 1)
    i = int(x)
    frac = x - i
    if frac == 0.0 or i + 1 >= len(ordered):
        return float(ordered[i])
    return float(ordered[i] + (ordered[i + 1] - ordered[i]) * frac)


class GcPauses:
    """The garbage collector's pauses in this process, timed by ``gc.callbacks``.

    Args:
        keep: Pauses kept for the figures.
    """

    def __init__(self, keep: int = KEEP) -> None:
        self._pauses: deque = deque(maxlen=keep)  # (generation, seconds)
        self._t0 = 0.0
        self.count = 0
        gc.callbacks.append(self._callback)

    def _callback(self, phase: str, info: dict) -> None:
        if phase == 'start':
            self._t0 = time.perf_counter()
        elif self._t0:
            self._pauses.append((int(info.get('generation', -1)), time.perf_counter() - self._t0))
            self.count += 1

    def close(self) -> None:
        """Stop timing."""
        if self._callback in gc.callbacks:
            gc.callbacks.remove(self._callback)

    def figures(self) -> dict[str, float]:
        """The ``gc_*`` KeyValues: pauses since start, and over the last kept ones.

        ``gc_pauses``; ``gc_ms_max``, ``gc_ms_p95`` and ``gc_gen2_pauses`` (full
        collections, the long ones) of the last :data:`KEEP`.
        """
        out: dict[str, float] = {'gc_pauses': float(self.count)}
        if self._pauses:
            ms = sorted(d * 1e3 for _, d in self._pauses)
            out['gc_ms_max'] = ms[-1]
            out['gc_ms_p95'] = _quantile(ms, 0.95)
            out['gc_gen2_pauses'] = float(sum(1 for g, _ in self._pauses if g == 2))
        return out


class WarmFreeze:
    """Move what a warmed-up node holds out of the collector's way (``gc.freeze``).

    Curves, templates, caches and the node's own state are built once and live as long
    as the node; left in the young generations, every collection of the first and second
    generation walks them again (1-3 ms pauses every ~15 revolutions of the composed
    monitor, landing in whatever revolution runs then: the tail of issue 10). Once the
    node is warmed up (its first usable diagnosis, and again whenever the curves in use
    change) ``gc.freeze()`` moves every object tracked then to the permanent generation:
    the pauses fall to about 0.4 ms (bench_node_profile). No collection before it (a full
    one took 60-110 ms in the live node: a revolution missed): the cyclic garbage of that
    moment stays, once. Frozen objects are still freed by their reference counts; only
    cycles among them would stay (replaced curves are not cyclic).
    """

    def __init__(self) -> None:
        self._key: object = None
        self.freezes = 0

    def settle(self, key: object) -> bool:
        """Freeze when ``key`` (what the node holds now) differs from the last."""
        if key is None or key == self._key:
            return False
        self._key = key
        gc.freeze()
        self.freezes += 1
        return True

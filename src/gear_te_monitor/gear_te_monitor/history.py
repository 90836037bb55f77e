"""The live monitor's diagnosis history: an SQLite file and the trend reloaded from it.

Issue 13 item 4, model.md 7.1. Every diagnosis of the monitor (not COLLECTING) becomes one
row of the table ``diagnosis`` (the timeline's columns, :class:`TimelineRow`, plus the wall
time, the rig id and the calibration the diagnosis used). The onset (k of n persistence,
:mod:`gear_te_monitor.onset`) and the growth rate (:mod:`gear_te_monitor.growth_rate`) are
those of the offline timeline, computed incrementally by :class:`LiveTrend`; a restarted
monitor replays the stored rows into a new :class:`LiveTrend`, so its onset and trend
continue.

Written safely: WAL journal, ``synchronous=NORMAL`` and one transaction per row (a kill -9
loses at most the row being written and never corrupts the file; a power cut may also lose
the last committed rows), one writer (an exclusive ``flock`` on ``<file>.lock``, which the
kernel releases when the process dies). A file that is not an SQLite database, fails
``PRAGMA quick_check``, is not a history or belongs to another rig (``rig_id``) raises
:class:`HistoryError` with a one-line reason; nothing here ever deletes, truncates or
rewrites an existing file.

Units: ``time_s`` is rig time [s] (the encoders' time base, as in the timeline),
``wall_time`` Unix time [s], speeds in rpm, depths as ratios.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
import fcntl
import math
import os
from pathlib import Path
import sqlite3
import time
from typing import TYPE_CHECKING

from gear_msgs_py.estimate import INDICATOR_KEYS
from gear_rig.text import one_line
from gear_te_monitor.growth_rate import (
    DEFAULT_FRACTION,
    MIN_POINTS,
    GrowthRate,
    GrowthStream,
    row_point,
)
from gear_te_monitor.onset import DEFAULT_K, DEFAULT_N, Onset, OnsetTracker, onset_time
from gear_te_monitor.timeline import TimelineRow

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_te_monitor.pipeline import Analysis, MonitorPipeline

SCHEMA_VERSION = 1
DEFAULT_PARAM = 'default'
"""``history_db`` value meaning :func:`default_history_path`."""
SQLITE_MAGIC = b'SQLite format 3\x00'
_ROW_COLUMNS = ('time_s', 'revolution', 'state', 'tooth_id', 'depth_ratio', 'depth_low',
                'depth_high', *INDICATOR_KEYS, 'pinion_speed_rpm', 'pulse_loss', 'message')
COLUMNS = ('id', 'wall_time', *_ROW_COLUMNS, 'rig_id', 'calibration')
"""The exported columns, in order (CSV header, JSON row keys)."""
_REAL = {'wall_time', 'time_s', 'depth_ratio', 'depth_low', 'depth_high', *INDICATOR_KEYS,
         'pinion_speed_rpm', 'pulse_loss'}
_INT = {'id', 'revolution', 'tooth_id'}


class HistoryError(Exception):
    """The history file cannot be used (the message is one line; the file is untouched)."""


def default_history_path() -> Path:
    """``$XDG_STATE_HOME/gear_te_monitor/history.sqlite`` (``~/.local/state`` without it)."""
    base = os.environ.get('XDG_STATE_HOME') or os.path.join(os.path.expanduser('~'),
                                                            '.local', 'state')
    return Path(base) / 'gear_te_monitor' / 'history.sqlite'


def resolve_history_path(param: str) -> Path | None:
    """The file named by the ``history_db`` parameter: '' = off (None), 'default', a path."""
    if not param:
        return None
    return default_history_path() if param == DEFAULT_PARAM else Path(param).expanduser()


def calibration_label(rig: Rig) -> str:
    """The calibration a diagnosis used: ``none`` or ``<status>:<baseline sha256[:16]>``."""
    cal = rig.calibration
    return 'none' if cal is None else f'{cal.status}:{cal.baseline_sha256[:16]}'


def _check_file(path: Path) -> None:
    """Refuse a file that exists but is not an SQLite database (HistoryError)."""
    try:
        with path.open('rb') as fh:
            head = fh.read(len(SQLITE_MAGIC))
    except FileNotFoundError:
        return
    except OSError as exc:
        raise HistoryError(f'{path}: cannot be read ({exc.strerror})') from None
    if head and head != SQLITE_MAGIC:
        raise HistoryError(f'{path}: not an SQLite database (left as it is)')


def _connect(path: Path, read_only: bool) -> sqlite3.Connection:
    """A connection after the file passed ``quick_check`` and holds a history (or nothing)."""
    _check_file(path)
    if read_only and not path.exists():
        raise HistoryError(f'{path}: no such history file')
    uri = f'file:{path}?mode=ro' if read_only else f'file:{path}'
    con = None
    try:
        con = sqlite3.connect(uri, uri=True, timeout=5.0, isolation_level=None)
        check = con.execute('PRAGMA quick_check').fetchone()[0]
        if check != 'ok':
            raise HistoryError(f'{path}: corrupt (quick_check: {one_line(check)}; left as it is)')
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    except (sqlite3.DatabaseError, HistoryError) as exc:
        if con is not None:
            con.close()
        if isinstance(exc, HistoryError):
            raise
        raise HistoryError(f'{path}: corrupt or not a history ({exc}; left as it is)') from None
    if tables and not {'meta', 'diagnosis'} <= tables:
        con.close()
        raise HistoryError(f'{path}: an SQLite file but not a gear_te_monitor history '
                           f'(tables {sorted(tables)}; left as it is)')
    if read_only and not tables:
        con.close()
        raise HistoryError(f'{path}: an empty SQLite file, not a history')
    return con


def _meta(con: sqlite3.Connection) -> dict[str, str]:
    """The ``meta`` table as a mapping."""
    return dict(con.execute('SELECT key, value FROM meta').fetchall())


def _from_db(name: str, value: object) -> object:
    """A stored value back in the row's type (NULL is how SQLite keeps NaN)."""
    if name in _REAL:
        return math.nan if value is None else float(value)
    if name in _INT:
        return 0 if value is None else int(value)
    return '' if value is None else str(value)


class HistoryStore:
    """The one writer of a history file (module docstring). Use :meth:`open`."""

    def __init__(self, path: Path, con: sqlite3.Connection, lock_fd: int) -> None:
        """Use :meth:`open`."""
        self.path, self._con, self._lock_fd = path, con, lock_fd

    @classmethod
    def open(cls, path: str | os.PathLike[str], rig: Rig) -> HistoryStore:
        """Open (or create) the history of ``rig`` at ``path`` for writing.

        Raises:
            HistoryError: Another process writes it, it is not a history, it is corrupt, or
                it belongs to another rig; the file is left as it is.
        """
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            lock_fd = os.open(f'{path}.lock', os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise HistoryError(f'{path}: cannot be opened ({exc.strerror})') from None
        try:
            fcntl.flock(lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(lock_fd)
            raise HistoryError(f'{path}: in use by another monitor (one writer only)') from None
        try:
            con = _connect(path, read_only=False)
            try:
                cls._prepare(con, path, rig)
            except (HistoryError, sqlite3.Error):
                con.close()
                raise
        except sqlite3.Error as exc:
            os.close(lock_fd)
            raise HistoryError(f'{path}: cannot be used ({exc}; left as it is)') from None
        except HistoryError:
            os.close(lock_fd)
            raise
        return cls(path, con, lock_fd)

    @staticmethod
    def _prepare(con: sqlite3.Connection, path: Path, rig: Rig) -> None:
        """WAL mode, the schema on a new file, the rig check on an old one."""
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if tables:
            meta = _meta(con)
            if meta.get('rig_id') != rig.rig_id:
                raise HistoryError(f"{path}: belongs to rig {meta.get('rig_id')!r}, not "
                                   f'{rig.rig_id!r} (left as it is)')
            if meta.get('schema_version') != str(SCHEMA_VERSION):
                raise HistoryError(f"{path}: history schema {meta.get('schema_version')!r}, "
                                   f'this monitor writes {SCHEMA_VERSION}')
        con.execute('PRAGMA journal_mode=WAL')
        con.execute('PRAGMA synchronous=NORMAL')
        if tables:
            return
        cols = ', '.join(f'{c} {"REAL" if c in _REAL else "INTEGER" if c in _INT else "TEXT"}'
                         for c in COLUMNS[1:])
        con.execute('BEGIN')
        con.execute('CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)')
        con.execute(f'CREATE TABLE diagnosis (id INTEGER PRIMARY KEY, {cols})')
        con.executemany('INSERT INTO meta VALUES (?, ?)', [
            ('schema_version', str(SCHEMA_VERSION)), ('rig_id', rig.rig_id),
            ('gearbox_name', rig.gearbox_name), ('created', f'{time.time():.3f}')])
        con.execute('COMMIT')

    def append(self, row: TimelineRow, rig_id: str, calibration: str) -> None:
        """Store one diagnosis (its own transaction: committed when this returns)."""
        flat = row.flat()
        values = [time.time(), *(flat[c] for c in _ROW_COLUMNS), rig_id, calibration]
        marks = ', '.join('?' * len(values))
        self._con.execute(f'INSERT INTO diagnosis ({", ".join(COLUMNS[1:])}) VALUES ({marks})',
                          values)

    def rows(self) -> Iterator[TimelineRow]:
        """The stored diagnoses, oldest first."""
        return iter_rows(self._con)

    def close(self) -> None:
        """Close the database and release the writer's lock."""
        self._con.close()
        os.close(self._lock_fd)


def open_read_only(path: str | os.PathLike[str]) -> tuple[sqlite3.Connection, dict[str, str]]:
    """A read-only connection to a history and its ``meta`` (HistoryError if not one).

    Reading never blocks the writer (WAL) and never changes the file.
    """
    con = _connect(Path(path), read_only=True)
    try:
        return con, _meta(con)
    except sqlite3.Error as exc:
        con.close()
        raise HistoryError(f'{path}: cannot be read ({exc})') from None


def iter_records(con: sqlite3.Connection) -> Iterator[dict[str, object]]:
    """Every stored row as a mapping of :data:`COLUMNS`, oldest first."""
    cur = con.execute(f'SELECT {", ".join(COLUMNS)} FROM diagnosis ORDER BY id')
    for values in cur:
        yield {c: _from_db(c, v) for c, v in zip(COLUMNS, values)}


def iter_rows(con: sqlite3.Connection) -> Iterator[TimelineRow]:
    """Every stored row as a :class:`TimelineRow`, oldest first."""
    for r in iter_records(con):
        yield TimelineRow(r['time_s'], r['revolution'], r['state'], r['tooth_id'],
                          r['depth_ratio'], r['depth_low'], r['depth_high'],
                          {k: r[k] for k in INDICATOR_KEYS}, r['pinion_speed_rpm'],
                          r['pulse_loss'], r['message'])


class LiveTrend:
    """Onset and growth rate of a growing sequence of diagnoses (the timeline's rules).

    Keeps only what the rules need: the last n + 1 rows until the onset is confirmed
    (:class:`OnsetTracker`) and the finite crack depths per tooth, each tooth's in a
    :class:`~gear_te_monitor.growth_rate.GrowthStream` (the fit of
    :func:`points_growth_rate` from running sums, O(window) per diagnosis): hours of
    history cost a diagnosis little.
    """

    def __init__(self, k: int = DEFAULT_K, n: int = DEFAULT_N,
                 fraction: float = DEFAULT_FRACTION, min_points: int = MIN_POINTS) -> None:
        """Persistence k of n, growth over the last ``fraction`` with >= ``min_points``."""
        self.tracker = OnsetTracker(k, n)
        self.fraction, self.min_points = fraction, min_points
        self._recent: list[TimelineRow] = []
        self._points: dict[int, GrowthStream] = {}  # per tooth
        self.rows = 0
        self.last_time_s = -math.inf
        self.growth: GrowthRate | None = None

    @property
    def onset(self) -> Onset | None:
        """The confirmed onset, None before."""
        return self.tracker.onset

    def add(self, row: TimelineRow) -> bool:
        """Take one diagnosis; False (ignored) when it is not later than the last one."""
        if not row.time_s > self.last_time_s:
            return False
        self.rows += 1
        self.last_time_s = row.time_s
        if self.tracker.onset is None:
            self._recent.append(row)
            del self._recent[:-(self.tracker.n + 1)]
            self.tracker.update(self._recent)
        point = row_point(row)
        if point is not None:
            self._points.setdefault(row.tooth_id, GrowthStream(
                self.fraction, self.min_points)).append(*point)
        onset = self.tracker.onset
        if onset is not None:
            points = self._points.get(onset.tooth_id)
            self.growth = None if points is None else points.fit()
        return True

    @property
    def growth_per_hour(self) -> float:
        """The growth rate for CrackEstimate.growth_rate_per_hour [1/h]; NaN when unknown."""
        return math.nan if self.growth is None else self.growth.per_hour


def live_row(a: Analysis, pipeline: MonitorPipeline) -> TimelineRow | None:
    """The history row of a live diagnosis; None while COLLECTING or before any revolution.

    Stamped like the timeline's rows: the rig time at the end of the last averaged
    revolution [s], its revolution number, the recent pulse loss.
    """
    rev = pipeline.last_revolution
    if rev is None:
        return None
    end_s = rev.start_time_s + 2.0 * math.pi / rev.mean_speed_rad_s
    return live_row_at(a, end_s, rev.revolution, pipeline.health.recent_pulse_loss)


def live_row_at(a: Analysis, end_s: float, revolution: int,
                pulse_loss: float) -> TimelineRow | None:
    """The history row of a diagnosis whose newest revolution ended at rig time ``end_s``.

    None while COLLECTING or without a revolution (``end_s`` NaN): the diagnoser's form of
    :func:`live_row`, from the TSA snapshot's ``last_revolution*`` fields.
    """
    if a.estimate.state_name == 'collecting' or not math.isfinite(end_s):
        return None
    return TimelineRow.from_analysis(a, end_s, revolution, pulse_loss)


class HistoryRecorder:
    """What the monitor node calls: the trend of its diagnoses, stored when history is on.

    Args:
        param: The ``history_db`` parameter ('' = off, 'default', a path).
        rig: The monitor's rig (its id guards the file, its calibration is recorded).
        log: ``log(level, line)`` for the one line that says history is on or off and why.
    """

    def __init__(self, param: str, rig: Rig, log: Callable[[str, str], None]) -> None:
        """Open the history and replay its rows into the trend (module docstring)."""
        self.rig, self.log = rig, log
        self.calibration = calibration_label(rig)
        self.trend = LiveTrend()
        self.store: HistoryStore | None = None
        self._went_back = False
        path = resolve_history_path(param)
        if path is None:
            log('info', "history off (history_db '')")
            return
        try:
            store = HistoryStore.open(path, rig)
        except HistoryError as exc:
            log('error', f'history off: {exc}')
            return
        try:
            for row in store.rows():
                self.trend.add(row)
        except sqlite3.Error as exc:
            store.close()
            self.trend = LiveTrend()
            log('error', f'history off: {path}: rows unreadable ({exc}; left as it is)')
            return
        self.store = store
        onset = self.trend.onset
        said = 'none' if onset is None else f'{onset.time_s:.1f} s, tooth {onset.tooth_id}'
        log('info', f'history {path}: {self.trend.rows} rows reloaded, onset {said}')

    def record_analysis(self, a: Analysis, pipeline: MonitorPipeline) -> None:
        """Record a live diagnosis (:func:`live_row`) and put the trend on its estimate."""
        self._record_row(a, live_row(a, pipeline))

    def record_snapshot_analysis(self, a: Analysis, end_s: float, revolution: int,
                                 pulse_loss: float) -> None:
        """:meth:`record_analysis` for a diagnosis of a TSA snapshot (:func:`live_row_at`)."""
        self._record_row(a, live_row_at(a, end_s, revolution, pulse_loss))

    def _record_row(self, a: Analysis, row: TimelineRow | None) -> None:
        if row is not None:
            self.record(row)
        a.estimate.onset_time = onset_time(self.trend.onset)
        a.estimate.growth_rate_per_hour = self.trend.growth_per_hour
        g = self.trend.growth
        a.estimate.growth_rate_low = math.nan if g is None else g.low
        a.estimate.growth_rate_high = math.nan if g is None else g.high

    def record(self, row: TimelineRow) -> bool:
        """Add one diagnosis to the trend and the file; False if not later than the last.

        A failing write (disk full, file removed) turns history off with one log line; the
        trend in memory goes on.
        """
        last = self.trend.last_time_s
        if not self.trend.add(row):
            if row.time_s < last - 1.0 and not self._went_back:  # not a repeated revolution
                self._went_back = True
                self.log('error', f'history: rig time went back from {last:.1f} s to '
                                  f'{row.time_s:.1f} s (a new encoder time base?); no rows are '
                                  'recorded before it passes the last stored time; set a '
                                  'new history_db for a new time base')
            return False
        if self.store is not None:
            try:
                self.store.append(row, self.rig.rig_id, self.calibration)
            except sqlite3.Error as exc:
                self.log('error', f'history off: {self.store.path}: write failed ({exc})')
                self.store.close()
                self.store = None
        return True

    def close(self) -> None:
        """Close the file (the node's shutdown)."""
        if self.store is not None:
            self.store.close()
            self.store = None

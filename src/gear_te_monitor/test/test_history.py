"""The monitor's diagnosis history (gear_te_monitor.history) and the ``history`` CLI."""
import hashlib
import json
import math
import os
from pathlib import Path
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

from gear_rig.rig import load_rig
from gear_te_monitor.growth_rate import timeline_growth_rate
from gear_te_monitor.history import (
    HistoryError,
    HistoryRecorder,
    HistoryStore,
    LiveTrend,
    default_history_path,
    resolve_history_path,
)
from gear_te_monitor.history_cli import main as history_main
from gear_te_monitor.onset import find_onset
from gear_te_monitor.timeline import TimelineRow

RATE = 9.0
KEYS = ('crest_factor', 'impulse_factor', 'clearance_factor', 's_r', 's_alpha')


def grown_rows(n=400, seed=0):
    """Diagnoses every 0.6 s: healthy with two false alarms, then tooth 15 growing 9/h."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        t = 100.0 + 0.6 * i
        truth = max(0.0, RATE / 3600.0 * (t - 100.0))
        if truth < 0.2:
            state, tooth, depth = 'healthy', 0, math.nan
            if i in (20, 50):  # false alarms on another tooth
                state, tooth = 'crack', 3
        else:
            state, tooth = 'crack', 15
            depth = truth + 0.02 * rng.standard_normal() if truth > 0.32 else math.nan
        rows.append(TimelineRow(t, 1000 + 10 * i, state, tooth, depth, depth - 0.05,
                                depth + 0.05 if math.isfinite(depth) else 0.32,
                                {k: 1.0 + 0.01 * j + 1e-3 * i for j, k in enumerate(KEYS)},
                                1000.0 + 0.1 * rng.standard_normal(), 1e-4 * (i % 3), 'msg'))
    return rows


def same_row(a, b):
    fa, fb = a.flat(), b.flat()
    assert fa.keys() == fb.keys()
    for k in fa:
        if isinstance(fa[k], float) and math.isnan(fa[k]):
            assert math.isnan(fb[k]), k
        else:
            assert fa[k] == fb[k], k


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class Log:
    def __init__(self):
        self.lines = []

    def __call__(self, level, text):
        self.lines.append((level, text))

    def errors(self):
        return [t for lv, t in self.lines if lv == 'error']


@pytest.fixture(scope='module')
def rig():
    return load_rig()


def test_store_round_trip_keeps_every_column_nan_included(tmp_path, rig):
    rows = grown_rows(60)
    store = HistoryStore.open(tmp_path / 'h.sqlite', rig)
    for r in rows:
        store.append(r, rig.rig_id, 'none')
    store.close()
    store = HistoryStore.open(tmp_path / 'h.sqlite', rig)
    back = list(store.rows())
    store.close()
    assert len(back) == len(rows)
    for a, b in zip(rows, back):
        same_row(a, b)
    con = sqlite3.connect(tmp_path / 'h.sqlite')
    assert con.execute('PRAGMA journal_mode').fetchone()[0] == 'wal'
    assert con.execute('SELECT DISTINCT rig_id, calibration FROM diagnosis').fetchall() == [
        (rig.rig_id, 'none')]
    con.close()


def test_restart_reloads_the_onset_and_the_trend_as_the_offline_timeline_has_them(tmp_path,
                                                                                 rig):
    rows = grown_rows()
    path = str(tmp_path / 'h.sqlite')
    first = HistoryRecorder(path, rig, Log())
    for r in rows[:200]:  # the monitor is restarted after the onset, before the end
        assert first.record(r)
    assert first.trend.onset is not None
    first.close()
    log = Log()
    second = HistoryRecorder(path, rig, log)
    assert second.store is not None and not log.errors()
    a, b = second.trend.onset, first.trend.onset
    assert (a.time_s, a.tooth_id, a.revolution) == (b.time_s, b.tooth_id, b.revolution)
    assert any('200 rows reloaded' in t for _, t in log.lines)
    assert not second.record(rows[199])  # a row not later than the last is not stored twice
    for r in rows[200:]:
        second.record(r)
    second.close()
    offline = find_onset(rows)
    live = second.trend.onset
    assert (live.time_s, live.tooth_id, live.revolution) == (
        offline.time_s, offline.tooth_id, offline.revolution)
    assert live.tooth_id == 15  # the false alarms on tooth 3 (1 of 4) did not confirm
    g_off = timeline_growth_rate(rows, offline.tooth_id)
    assert second.trend.growth == g_off
    assert abs(g_off.per_hour - RATE) < 0.15 * RATE  # the synthetic truth (issue 13: 15 %)
    con = sqlite3.connect(path)
    assert con.execute('SELECT COUNT(*) FROM diagnosis').fetchone()[0] == len(rows)
    con.close()


def test_a_second_writer_is_refused_and_the_first_keeps_writing(tmp_path, rig):
    path = str(tmp_path / 'h.sqlite')
    first = HistoryRecorder(path, rig, Log())
    first.record(grown_rows(1)[0])
    log = Log()
    second = HistoryRecorder(path, rig, log)
    assert second.store is None
    assert len(log.errors()) == 1 and 'in use by another monitor' in log.errors()[0]
    assert first.record(grown_rows(2)[1])
    first.close()
    third = HistoryRecorder(path, rig, Log())  # the lock went with the first writer
    assert third.store is not None and third.trend.rows == 2
    third.close()


def test_another_rigs_history_is_refused_untouched(tmp_path, rig):
    path = tmp_path / 'h.sqlite'
    store = HistoryStore.open(path, rig)
    store.append(grown_rows(1)[0], rig.rig_id, 'none')
    store.close()
    before = sha(path)
    other = rig.with_values(rig_id='rig_b')
    with pytest.raises(HistoryError, match="belongs to rig 'rezaei"):
        HistoryStore.open(path, other)
    log = Log()
    rec = HistoryRecorder(str(path), other, log)
    assert rec.store is None and 'history off' in log.errors()[0]
    assert rec.record(grown_rows(1)[0])  # the trend still runs, in memory
    assert sha(path) == before


@pytest.mark.parametrize('damage', ['text', 'pages'])
def test_a_corrupt_file_turns_history_off_and_is_kept(tmp_path, rig, damage):
    path = tmp_path / 'h.sqlite'
    if damage == 'text':
        path.write_text('my notes, not a database\n')
    else:  # a real history whose table pages were overwritten
        store = HistoryStore.open(path, rig)
        for r in grown_rows(300):
            store.append(r, rig.rig_id, 'none')
        store.close()
        data = bytearray(path.read_bytes())
        assert len(data) > 8 * 4096
        data[4096:4 * 4096] = b'\xa5' * (3 * 4096)
        path.write_bytes(bytes(data))
    before = sha(path)
    log = Log()
    rec = HistoryRecorder(str(path), rig, log)
    assert rec.store is None
    assert len(log.errors()) == 1
    assert 'history off' in log.errors()[0] and '\n' not in log.errors()[0]
    assert sha(path) == before and not Path(f'{path}-wal').exists()
    assert history_main([str(path)]) == 2


def test_resolve_path_default_and_off(tmp_path, monkeypatch):
    monkeypatch.setenv('XDG_STATE_HOME', str(tmp_path))
    assert default_history_path() == tmp_path / 'gear_te_monitor' / 'history.sqlite'
    assert resolve_history_path('default') == default_history_path()
    assert resolve_history_path('') is None
    monkeypatch.delenv('XDG_STATE_HOME')
    assert default_history_path() == Path.home() / '.local/state/gear_te_monitor/history.sqlite'


WRITER = '''
import sys
from gear_msgs_py.estimate import INDICATOR_KEYS
from gear_rig.rig import load_rig
from gear_te_monitor.history import HistoryStore
from gear_te_monitor.timeline import TimelineRow
rig = load_rig()
store = HistoryStore.open(sys.argv[1], rig)
i = 0
while True:
    row = TimelineRow(float(i), i, 'healthy', 0, float('nan'), float('nan'), 0.3,
                      dict.fromkeys(INDICATOR_KEYS, 1.0), 1000.0, 0.0, 'x' * 200)
    store.append(row, rig.rig_id, 'none')
    i += 1
    if i % 50 == 0:
        print(i, flush=True)
'''


def test_kill_9_while_writing_leaves_a_sound_file_with_every_committed_row(tmp_path, py_env):
    path = tmp_path / 'h.sqlite'
    proc = subprocess.Popen([sys.executable, '-c', WRITER, str(path)], env=py_env,
                            stdout=subprocess.PIPE, text=True)
    seen = 0
    deadline = time.monotonic() + 30.0
    while seen < 1000 and time.monotonic() < deadline:
        seen = int(proc.stdout.readline() or 0) or seen
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    proc.stdout.close()
    assert seen >= 1000
    con = sqlite3.connect(path)
    assert con.execute('PRAGMA integrity_check').fetchone()[0] == 'ok'
    count = con.execute('SELECT COUNT(*) FROM diagnosis').fetchone()[0]
    con.close()
    assert count >= seen  # every row reported committed is there
    store = HistoryStore.open(path, load_rig())  # the killed writer's lock is gone
    assert len(list(store.rows())) == count
    store.close()


def test_history_cli_exports_and_summarises(tmp_path, rig, capsys):
    rows = grown_rows()
    path = tmp_path / 'h.sqlite'
    rec = HistoryRecorder(str(path), rig, Log())
    for r in rows:
        rec.record(r)
    rec.close()
    out_json, out_csv = tmp_path / 'h.json', tmp_path / 'h.csv'
    assert history_main([str(path), '--out', str(out_json)]) == 0
    line = capsys.readouterr().out
    onset = find_onset(rows)
    assert f'{len(rows)} rows' in line and f'onset {onset.time_s:.1f} s on tooth 15' in line
    doc = json.loads(out_json.read_text())
    assert doc['summary']['rows'] == len(rows) and doc['meta']['rig_id'] == rig.rig_id
    assert doc['summary']['onset']['time_s'] == onset.time_s
    g = timeline_growth_rate(rows, 15)
    assert doc['summary']['growth_rate']['per_hour'] == pytest.approx(g.per_hour, rel=1e-12)
    assert doc['rows'][0]['depth_ratio'] is None and doc['rows'][-1]['state'] == 'crack'
    assert history_main([str(path), '--out', str(out_csv)]) == 0
    lines = out_csv.read_text().splitlines()
    assert len(lines) == len(rows) + 1 and lines[0].startswith('id,wall_time,time_s,')
    # An existing output is refused without --force and left as it was.
    before = sha(out_csv)
    assert history_main([str(path), '--out', str(out_csv)]) == 2
    assert 'exists; use --force' in capsys.readouterr().err
    assert sha(out_csv) == before
    assert history_main([str(path), '--out', str(out_csv), '--force']) == 0


@pytest.mark.parametrize('args,why', [
    (['missing.sqlite'], 'no such history file'),
    (['h.sqlite', '--out', 'x.txt'], 'must end in .csv or .json'),
    (['notes.txt'], 'not an SQLite database'),
    (['other.sqlite'], 'not a gear_te_monitor history'),
    (['h.sqlite', '--rig', 'rig_b.yaml'], "belongs to rig 'rezaei2021-table1', not 'rig_b'"),
])
def test_history_cli_bad_input_is_one_line_exit_2(tmp_path, rig, capsys, monkeypatch, args,
                                                  why):
    monkeypatch.chdir(tmp_path)
    HistoryStore.open(tmp_path / 'h.sqlite', rig).close()
    (tmp_path / 'notes.txt').write_text('not a db')
    (tmp_path / 'rig_b.yaml').write_text(rig.with_values(rig_id='rig_b').to_yaml())
    con = sqlite3.connect(tmp_path / 'other.sqlite')
    con.execute('CREATE TABLE t (x)')
    con.commit()
    con.close()
    assert history_main(args) == 2
    err = capsys.readouterr().err
    assert why in err and err.count('\n') == 1, err


def test_a_new_time_base_is_said_once_and_not_mixed_into_the_trend(tmp_path, rig):
    log = Log()
    rec = HistoryRecorder(str(tmp_path / 'h.sqlite'), rig, log)
    rows = grown_rows(20)
    for r in rows[10:]:
        rec.record(r)
    for r in rows[:10]:  # the counter restarted: its times lie before the stored ones
        assert not rec.record(r)
    assert len(log.errors()) == 1 and 'rig time went back' in log.errors()[0]
    assert rec.trend.rows == 10
    rec.close()


def test_live_trend_ignores_rows_not_later_than_the_last():
    trend = LiveTrend()
    r = grown_rows(2)
    assert trend.add(r[1]) and not trend.add(r[0]) and not trend.add(r[1])
    assert trend.rows == 1

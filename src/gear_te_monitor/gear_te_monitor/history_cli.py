"""``history``: export and summarise the monitor's diagnosis history (gear_te_monitor.history).

``history [DB] [--out FILE.csv|FILE.json] [--force] [--rig FILE]``: DB defaults to the
monitor's default file ($XDG_STATE_HOME or ~/.local/state, then
``gear_te_monitor/history.sqlite``). The
summary (rows, rig, span of rig time, onset, growth rate) goes to stdout; ``--out`` writes
every row (columns :data:`gear_te_monitor.history.COLUMNS`; the JSON adds ``meta`` and the
``summary`` with ``onset`` and ``growth_rate`` as ``diagnose --timeline`` writes them).
The file is read only (a running monitor keeps writing it); the onset and growth rate are
recomputed from the rows by the monitor's own :class:`gear_te_monitor.history.LiveTrend`.
An existing output is refused without ``--force``; a file that is not a history, is
corrupt, does not exist or (with ``--rig``) belongs to another rig: one line, exit 2.
"""
from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path
import sys

from gear_te_monitor.cli import (
    CliError,
    Parser,
    json_text,
    load_rig_or_fail,
    replace_text,
    run_main,
)
from gear_te_monitor.history import (
    COLUMNS,
    HistoryError,
    LiveTrend,
    default_history_path,
    iter_records,
    iter_rows,
    open_read_only,
)

PROG = 'history'
SUFFIXES = ('.csv', '.json')


def build_parser() -> Parser:
    """The command line."""
    p = Parser(prog=PROG, description=__doc__.split('\n\n')[0])
    p.add_argument('db', nargs='?', default=None,
                   help=f'history file (default {default_history_path()})')
    p.add_argument('--out', metavar='FILE', default=None,
                   help='write every row to FILE (.csv or .json)')
    p.add_argument('--force', action='store_true', help='replace an existing --out file')
    p.add_argument('--rig', metavar='FILE', default=None,
                   help='rig YAML the history must belong to (its rig_id); default: any')
    return p


def _out_path(text: str | None, force: bool, db: Path) -> Path | None:
    """The checked ``--out`` path (CliError when it cannot or may not be written)."""
    if text is None:
        return None
    out = Path(text).expanduser()
    if out.suffix.lower() not in SUFFIXES:
        raise CliError(f'--out {out}: the file name must end in .csv or .json')
    if out.exists() and out.resolve() == db.resolve():
        raise CliError(f'--out {out}: refusing to overwrite the history itself')
    if out.is_dir():
        raise CliError(f'--out {out}: is a directory')
    if out.exists() and not force:
        raise CliError(f'--out {out}: exists; use --force to replace it')
    if not out.parent.is_dir():
        raise CliError(f'--out {out}: directory {out.parent} does not exist')
    return out


def summary(records: list[dict[str, object]], trend: LiveTrend, meta: dict[str, str]) -> dict:
    """Rows, rig, span [s of rig time and Unix time], onset and growth rate of a history."""
    times = [float(r['time_s']) for r in records]
    walls = [float(r['wall_time']) for r in records]
    return {'rows': len(records), 'rig_id': meta.get('rig_id'),
            'gearbox_name': meta.get('gearbox_name'),
            'span_s': [min(times), max(times)] if times else None,
            'wall_span': [min(walls), max(walls)] if walls else None,
            'onset': None if trend.onset is None else trend.onset.to_json_dict(),
            'growth_rate': None if trend.growth is None else trend.growth.to_json_dict()}


def _summary_line(db: Path, s: dict) -> str:
    """The one-paragraph summary printed on stdout."""
    span = 'no rows' if s['span_s'] is None else (
        f"rig time {s['span_s'][0]:.1f}-{s['span_s'][1]:.1f} s "
        f"({(s['span_s'][1] - s['span_s'][0]) / 3600.0:.2f} h)")
    o = s['onset']
    onset = 'onset none' if o is None else (
        f"onset {o['time_s']:.1f} s on tooth {o['tooth_id']} (depth {o['depth_ratio']:.3g})")
    g = s['growth_rate']
    growth = 'growth rate unknown' if g is None else (
        f"growth {g['per_hour']:.4g}/h [{g['low']:.4g}, {g['high']:.4g}] over "
        f"{g['points']} estimates")
    return f"{PROG}: {db}: {s['rows']} rows, rig {s['rig_id']}, {span}; {onset}; {growth}"


def _csv_text(records: list[dict[str, object]]) -> str:
    """The rows as CSV (header :data:`COLUMNS`; NaN as ``nan``)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator='\n')
    w.writeheader()
    w.writerows(records)
    return buf.getvalue()


def _run(args: argparse.Namespace) -> int:
    """Read the history, print its summary, write ``--out``."""
    db = Path(args.db).expanduser() if args.db else default_history_path()
    out = _out_path(args.out, args.force, db)
    try:
        con, meta = open_read_only(db)
    except HistoryError as exc:
        raise CliError(str(exc)) from None
    try:
        records = list(iter_records(con))
        trend = LiveTrend()
        for row in iter_rows(con):
            trend.add(row)
    except Exception as exc:  # noqa: BLE001 - sqlite3 errors while reading the rows
        raise CliError(f'{db}: rows unreadable ({exc})') from None
    finally:
        con.close()
    if args.rig is not None:
        rig = load_rig_or_fail(args.rig)
        if meta.get('rig_id') != rig.rig_id:
            raise CliError(f"{db}: belongs to rig {meta.get('rig_id')!r}, not {rig.rig_id!r} "
                           f'({args.rig})')
    s = summary(records, trend, meta)
    if out is not None:
        text = (_csv_text(records) if out.suffix.lower() == '.csv'
                else json_text({'meta': meta, 'summary': s, 'rows': records}))
        try:
            replace_text(out, text)
        except OSError as exc:
            raise CliError(f'--out {out}: cannot write ({exc.strerror})') from None
    print(_summary_line(db, s) + (f'; rows written to {out}' if out else ''), file=sys.stdout)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point (exit 0, 2 on bad input with one line on stderr)."""
    return run_main(PROG, _run, build_parser(), argv)


if __name__ == '__main__':
    sys.exit(main())

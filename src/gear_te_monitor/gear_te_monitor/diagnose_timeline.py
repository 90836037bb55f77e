"""``diagnose --timeline STEP``: the endurance outputs of the diagnose CLI.

* ``--timeline STEP``: a diagnosis every STEP (revolutions, or seconds with an ``s`` suffix:
  ``10``, ``5s``) over the whole recording (:mod:`gear_te_monitor.timeline`); the JSON then
  describes the last diagnosis and adds ``onset`` (:mod:`gear_te_monitor.onset`: k of n
  consecutive crack diagnoses on one tooth), ``growth_rate``
  (:mod:`gear_te_monitor.growth_rate`) and ``timeline`` (step, rows, persistence rule).
* ``--timeline-out FILE``: every row, as CSV (``.csv``) or JSON (``.json``).
* ``--mcap-out FILE``: the monitor's topics over time (:mod:`gear_te_monitor.mcap_out`);
  without ``--timeline`` the step is the N revolutions averaged. Each ``/gear/crack`` carries
  the trend known at its time: ``onset_time`` (NaN before the onset is confirmed) and
  ``growth_rate_per_hour`` (NaN until there are enough depth estimates).
* ``--figures DIR``: with a timeline, the trend figure ``timeline.png`` (depth with its
  interval over time, state bands, onset marked) instead of the single-diagnosis figures.
* ``--force``: replace an existing ``--timeline-out`` / ``--mcap-out`` file; without it an
  existing file is refused (exit 2, one line) and nothing is written.

A STEP shorter than the average or longer than the recording exits 2 with one line.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable
import csv
import io
import math
from pathlib import Path
import sys
import time
from typing import TYPE_CHECKING

from gear_te_monitor.cli import (
    CliError,
    StagedJson,
    json_safe,
    json_text,
    progress_bar,
    replace_text,
)

if TYPE_CHECKING:
    from gear_io.sources import Recording
    from gear_rig.rig import Rig
    from gear_te_monitor.pipeline import Analysis, MonitorPipeline, MonitorSettings
    from gear_te_monitor.timeline import CurvesAt, Timeline, TimelineStep

TIMELINE_SUFFIXES = ('.csv', '.json')
PROG = 'diagnose'

JsonOf = Callable[['MonitorPipeline', 'Analysis', int, int, float, list], dict]
"""``json_of(pipeline, analysis, revolutions, batches, seconds, figures)``: the diagnose JSON
of one analysis (``gear_te_monitor.diagnose`` passes its own, so this module does not import
it)."""


def add_timeline_arguments(p: argparse.ArgumentParser) -> None:
    """The endurance flags of ``diagnose``."""
    p.add_argument('--timeline', metavar='STEP', default=None,
                   help='diagnose every STEP over the whole recording: revolutions (10) or '
                        'seconds with an s suffix (5s); adds onset and growth_rate to the JSON')
    p.add_argument('--timeline-out', metavar='FILE', default=None,
                   help='write the timeline rows to FILE (.csv or .json)')
    p.add_argument('--mcap-out', metavar='FILE', default=None,
                   help='write /gear/crack, /gear/diagnosis, /gear/tsa, /gear/moving_average '
                        'over time to FILE (.mcap)')
    p.add_argument('--force', action='store_true',
                   help='replace an existing --timeline-out / --mcap-out file')


def wants_timeline(args: argparse.Namespace) -> bool:
    """True when the run is a timeline (any endurance flag given)."""
    return bool(args.timeline or args.timeline_out or args.mcap_out)


def _outputs(args: argparse.Namespace, bag: Path) -> tuple[Path | None, Path | None]:
    """The checked ``--timeline-out`` and ``--mcap-out`` paths (CliError if unusable)."""
    outs = []
    for flag, text, suffixes in (('--timeline-out', args.timeline_out, TIMELINE_SUFFIXES),
                                 ('--mcap-out', args.mcap_out, ('.mcap',))):
        if text is None:
            outs.append(None)
            continue
        out = Path(text).expanduser()
        if out.suffix.lower() not in suffixes:
            raise CliError(f'{flag} {out}: the file name must end in {" or ".join(suffixes)}')
        if bag.exists() and ((bag.is_dir() and out.resolve().is_relative_to(bag.resolve()))
                             or out.resolve() == bag.resolve()):
            raise CliError(f'{flag} {out}: refusing to write into the recording {bag}')
        if out.is_dir():
            raise CliError(f'{flag} {out}: is a directory')
        if out.exists() and not args.force:
            raise CliError(f'{flag} {out}: exists; use --force to replace it')
        if not out.parent.is_dir() or not _writable(out.parent):
            raise CliError(f'{flag} {out}: cannot write into {out.parent}')
        outs.append(out)
    return outs[0], outs[1]


def _writable(d: Path) -> bool:
    """True when files can be created in directory ``d``."""
    import os

    return os.access(d, os.W_OK | os.X_OK)


def _step(args: argparse.Namespace, rig: Rig, settings: MonitorSettings,
          record_s: float | None) -> TimelineStep:
    """The checked STEP (CliError when it does not fit the average or the record)."""
    from gear_te_monitor.timeline import StepError, TimelineStep, parse_step

    try:
        step = (parse_step(args.timeline) if args.timeline
                else TimelineStep(float(settings.revolutions), 'rev'))
    except StepError as exc:
        raise CliError(str(exc)) from None
    problem = step.problem(settings.revolutions, rig.operation.pinion_speed_rpm, record_s)
    if problem:
        raise CliError(problem)
    return step


def timeline_csv(tl: Timeline) -> str:
    """The rows as CSV text (columns :data:`~gear_te_monitor.timeline.TIMELINE_COLUMNS`)."""
    from gear_te_monitor.timeline import TIMELINE_COLUMNS

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=TIMELINE_COLUMNS, lineterminator='\n')
    w.writeheader()
    for row in tl.rows:
        w.writerow({k: ('' if isinstance(v, float) and v != v else v)
                    for k, v in row.flat().items()})
    return buf.getvalue()


def endurance_json(tl: Timeline, onset: object, growth: object) -> dict:
    """The keys the timeline adds to the diagnose JSON."""
    from gear_te_monitor.onset import DEFAULT_K, DEFAULT_N

    return {
        'onset': onset.to_json_dict() if onset is not None else None,
        'growth_rate': growth.to_json_dict() if growth is not None else None,
        'timeline': {'step': str(tl.step), 'rows': len(tl.rows),
                     'persistence': {'k': DEFAULT_K, 'n': DEFAULT_N},
                     'revolutions': tl.revolutions},
    }


def run_endurance(args: argparse.Namespace, bag: Path, rec: Recording, rig: Rig,
                  settings: MonitorSettings, curves_at: CurvesAt, show: bool | None,
                  batches: Iterable, json_of: JsonOf) -> int:
    """Run the timeline and write the JSON, timeline file, mcap and trend figure."""
    from gear_te_monitor.growth_rate import GrowthStream, row_point, timeline_growth_rate
    from gear_te_monitor.onset import OnsetTracker, find_onset, onset_time
    from gear_te_monitor.timeline import TimelineRunner

    t_start = time.perf_counter()
    timeline_out, mcap_path = _outputs(args, bag)
    step = _step(args, rig, settings, rec.info.duration_s)
    mcap = None
    if mcap_path is not None:
        from gear_te_monitor.mcap_out import McapOutput

        mcap = McapOutput(mcap_path, rig, rig.encoder.lines)
    try:
        runner = TimelineRunner(rig, settings, step, curves_at)
        tracker = OnsetTracker()
        growth: dict[int, GrowthStream] = {}  # per tooth: timeline_growth_rate so far
        with progress_bar(rec.info.message_count or None, f'{PROG} timeline', 'batch',
                          show) as bar:
            for item in batches:
                rows = runner.feed(item[1] if isinstance(item, tuple) else item)
                if mcap is not None and rows:
                    # /gear/crack carries the trend so far, as the live monitor's would
                    for row in rows:
                        point = row_point(row)
                        stream = growth.setdefault(row.tooth_id, GrowthStream())
                        if point is not None and point[0] > stream.last_time_s:
                            stream.append(*point)
                    so_far = tracker.update(runner.rows)
                    est = runner.last.estimate
                    est.onset_time = onset_time(so_far)
                    rate = (growth[so_far.tooth_id].fit()
                            if so_far is not None and so_far.tooth_id in growth else None)
                    est.growth_rate_per_hour = rate.per_hour if rate is not None else math.nan
                    est.growth_rate_low = rate.low if rate is not None else math.nan
                    est.growth_rate_high = rate.high if rate is not None else math.nan
                    mcap.add(runner.last, rows[-1].time_s, runner.pipeline.counters())
                bar.update(1)
        tl = runner.result()
        onset = find_onset(tl.rows)
        growth = timeline_growth_rate(tl.rows, onset.tooth_id) if onset is not None else None
        if tl.last is None:
            raise CliError(f'{bag}: too short for a timeline: {tl.revolutions} complete '
                           f'revolutions, {settings.revolutions} needed')
        figures = []
        if args.figures:
            from gear_te_monitor.figures_timeline import write_trend_figure

            fig_dir = Path(args.figures).expanduser()
            try:
                fig_dir.mkdir(parents=True, exist_ok=True)
                figures = [write_trend_figure(fig_dir / 'timeline.png', tl, onset, growth)]
            except OSError as exc:
                raise CliError(f'{fig_dir}: cannot write the figures '
                               f'({exc.strerror or exc})') from None
        payload = json_of(tl.pipeline, tl.last, tl.revolutions, tl.batches,
                          time.perf_counter() - t_start, figures)
        payload.update(endurance_json(tl, onset, growth))
        payload['timing_s']['total'] = time.perf_counter() - t_start
        write_timeline(tl, step, onset, growth, timeline_out)
        if mcap is not None:
            mcap.commit()
            mcap = None
    finally:
        if mcap is not None:
            mcap.discard()
    return report_timeline(tl, step, onset, growth, args.json, payload)


def write_timeline(tl: Timeline, step: object, onset: object, growth: object,
                   timeline_out: Path | None) -> None:
    """``--timeline-out``: the rows as CSV or JSON (by extension), onset and growth beside."""
    if timeline_out is None:
        return
    if timeline_out.suffix.lower() == '.csv':
        text = timeline_csv(tl)
    else:
        text = json_text({'step': str(step), 'columns': list(json_safe(
            [*tl.rows[0].flat()] if tl.rows else [])),
            'rows': [json_safe(r.flat()) for r in tl.rows],
            **endurance_json(tl, onset, growth)})
    replace_text(timeline_out, text)


def report_timeline(tl: Timeline, step: object, onset: object, growth: object,
                    json_arg: str, payload: dict, source: str = '') -> int:
    """Write the JSON (``-``: stdout), print the one-line result; the exit code.

    ``source``: what was diagnosed, for the line (e.g. " of /gear/tsa"). 0 when the last
    diagnosis is healthy or a crack, else 2.
    """
    to_stdout = json_arg == '-'
    json_path = Path(json_arg).expanduser()
    if to_stdout:
        sys.stdout.write(json_text(payload))
    else:
        StagedJson(json_path, payload).commit()
    where = 'stdout' if to_stdout else str(json_path)
    o = (f'onset {onset.time_s:.1f} s on tooth {onset.tooth_id}' if onset is not None
         else 'no onset')
    g = (f', growth {growth.per_hour:.3g}/h ({growth.low:.3g}-{growth.high:.3g})'
         if growth is not None else '')
    print(f'{PROG}: timeline of {len(tl.rows)} diagnoses{source} every {step}: {o}{g}; last: '
          f'{tl.last.message} (JSON {where})',
          file=sys.stderr if to_stdout else sys.stdout)
    return 0 if tl.last.estimate.state_name in ('healthy', 'crack') else 2

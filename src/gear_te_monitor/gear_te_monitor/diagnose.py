"""``diagnose``: the monitor's analysis run offline over a recording, JSON and figures out.

Usage (contract)::

    diagnose BAG --json FILE [--figures DIR] [--rig FILE] [--revolutions N] [--power W]
             [--curves-cache DIR] [--no-progress]
             [--timeline STEP] [--timeline-out FILE] [--mcap-out FILE] [--force]

``--timeline`` (a diagnosis every STEP revolutions, or seconds with an ``s`` suffix, over
the whole recording; the JSON adds ``onset`` and ``growth_rate``), ``--timeline-out`` and
``--mcap-out``: :mod:`gear_te_monitor.diagnose_timeline`.

``--json -`` writes the JSON to stdout (the one-line result then goes to stderr).

BAG is anything :func:`gear_io.sources.open_recording` reads: a rosbag2
directory (mcap or sqlite3 storage), a bare ``.mcap`` file, or a CSV/NPZ DAQ export. Every
batch goes through :class:`gear_te_monitor.pipeline.MonitorPipeline`, the live node's own
chain, as fast as it can; the diagnosis is that of the TSA over the last N complete
revolutions (N = ``--revolutions``, default 10, as in the paper). The depth curves are those of the
recording's operating point (:mod:`gear_te_monitor.operating_point`): the pipeline measures
the pinion speed over the averaged revolutions, the curves are simulated at that speed's bin
and at the load (``--power W``, default the rig's ``operation.power``) once (with a progress
bar) and cached per operating point, then the final TSA is analysed: one pass over the data.

Exit status and output:

* 0: a diagnosis, state ``healthy`` or ``crack``; the JSON is written and the result is
  printed as one line (``crack on pinion tooth 15, depth ratio 0.81 (0.76-0.86)``) on
  stdout, or on stderr with ``--json -``.
* 2 with one line on stderr, the JSON written: the recording is readable but gives no
  diagnosis. State ``collecting``: too short (the line says how many complete revolutions it
  had and how many are needed); state ``fault``: broken input (mismatched encoder lines, a
  speed ratio that contradicts the teeth counts, persistent pulse loss). A script that only
  checks the exit status therefore never mistakes "no diagnosis" for "healthy".
* 2 with one line on stderr, the JSON written without a depth: the recording's speed lies
  outside what the gear model can simulate curves for.
* 2 with one line on stderr, nothing written: bad arguments, an unreadable rig file, a
  missing/corrupt/truncated recording, a recording without both encoder topics, input no rig
  can produce or too coarse to carry the TE (:mod:`gear_te_monitor.plausibility`: intervals
  implying a speed outside 1..20000 rpm, intervals stored as float16), an output path inside
  the recording (nothing is ever written into the bag), or an output that cannot be written.

The outputs appear together or not at all: the figures are rendered into a private
directory and the JSON into a temporary file, and only then put in place. After a run the
figures folder holds exactly this run's figures (an earlier run's figure this run does not
draw is removed; files with other names are left alone), and every file's mode follows the
umask.

Progress goes to stderr: a bar on a terminal, else (a log, a CI job) a line at the start,
every few seconds and at the end of the replay, of a curves simulation and of the figure
writing (:mod:`gear_te_monitor.progress`); ``--no-progress`` silences both.

JSON keys: the contract's (state, tooth_id, zone_start_deg, zone_end_deg, depth_ratio, depth,
indicators, revolutions, pinion_speed_rpm; NaN written as null) plus ``operating_point``
(``{pinion_speed_rpm, power_w}`` of the curves used, null when none), ``message``,
``depth_interval`` ([low, high], the 90 % interval; [0, resolution] below the curves'
resolution, [end, null] beyond them), ``depth_flags`` (per indicator: ok, low, high, flat,
invalid), ``depth_mean_all`` (the five-indicator mean; also as ``depth_ratio_all5``),
``depth_status`` (estimate, below, beyond, none), ``depth_resolution``, ``localiser``
(observed edges, runner-up tooth, scores), ``metrics`` (gearConditionMetrics),
``counters`` (input quality), ``revolutions_complete``/``revolutions_needed``,
``recording``, ``rig``, ``curves_cache``, ``figures`` and ``timing_s``.
"""
from __future__ import annotations

import argparse
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
import math
import os
from pathlib import Path
import sys
import time
from typing import TYPE_CHECKING

from gear_te_monitor.cli import (
    CliError,
    Parser,
    StagedJson,
    add_cache_argument,
    add_operating_point_arguments,
    add_rig_argument,
    curves_for,
    json_text,
    load_rig_or_fail,
    positive_int,
    progress_bar,
    run_main,
)

if TYPE_CHECKING:
    from gear_io.sources import Recording, RecordingInfo
    from gear_msgs_py.batch import EncoderBatch
    from gear_rig.rig import Rig
    from gear_te_monitor.estimator import IndicatorCurves
    from gear_te_monitor.operating_point import OperatingPoint
    from gear_te_monitor.pipeline import Analysis, MonitorPipeline, MonitorSettings

CurvesAt = Callable[['OperatingPoint'], 'tuple[IndicatorCurves, Path | None]']
"""``curves_at(op) -> (curves, cache file)``: the curves of one operating point."""

PROG = 'diagnose'
DEFAULT_REVOLUTIONS = 10
STDOUT = Path('-')
"""``--json -``: the JSON goes to stdout."""


def build_parser() -> Parser:
    """The command-line interface."""
    p = Parser(prog=PROG, description='Run the gear TE monitor offline over a recording and '
               'write its diagnosis as JSON (and, with --figures, the paper\'s figures).')
    p.add_argument('bag', metavar='BAG',
                   help='rosbag2 directory (mcap or sqlite3), bare .mcap, or .csv/.npz DAQ file')
    p.add_argument('--json', metavar='FILE', required=True,
                   help='diagnosis JSON to write; - = stdout (the one-line result then goes '
                        'to stderr)')
    p.add_argument('--figures', metavar='DIR', default=None,
                   help='write PNG figures (paper Figs 5-7, 9-11) into DIR')
    add_rig_argument(p)
    p.add_argument('--revolutions', metavar='N', type=positive_int, default=DEFAULT_REVOLUTIONS,
                   help='revolutions averaged in the TSA, the last N of the recording '
                        f'(default {DEFAULT_REVOLUTIONS})')
    add_operating_point_arguments(p, speed=False)
    add_cache_argument(p)
    from gear_te_monitor.diagnose_timeline import add_timeline_arguments

    add_timeline_arguments(p)
    p.add_argument('--no-progress', action='store_true',
                   help='no progress on stderr (default: a bar on a terminal, else a line '
                        'every few seconds)')
    return p


@dataclass
class Replay:
    """What :func:`replay` produced: the final analysis and what led to it.

    ``curves`` / ``curves_path`` / ``operating_point``: the depth curves the analysis used
    (None when none did) and their operating point.
    """

    pipeline: MonitorPipeline
    analysis: Analysis
    revolutions_complete: int = 0
    last_revolutions: list = field(default_factory=list)
    batches: int = 0
    seconds: float = 0.0
    curves: IndicatorCurves | None = None
    curves_path: Path | None = None
    operating_point: OperatingPoint | None = None


def replay(batches: Iterable[EncoderBatch | tuple[str, EncoderBatch]], rig: Rig,
           settings: MonitorSettings, curves: IndicatorCurves | None = None, total: int = 0,
           progress: bool | None = None, curves_at: CurvesAt | None = None) -> Replay:
    """Feed every batch through a :class:`MonitorPipeline` and diagnose its final TSA.

    With ``curves_at``, the depth curves are those of the measured operating point: after
    the last batch the pipeline's :meth:`~MonitorPipeline.operating_point` (the measured
    speed's bin at ``settings.power_w``) is passed to ``curves_at`` and the final TSA is
    analysed with what it returns. Not called when no revolution completed or the speed is
    outside the model's range (the analysis then says why it has no depth).

    The pipeline's input-health checks (persistent pulse loss) look at the last few
    diagnosis points, so they are sampled after every completed revolution as the live node
    with ``update_every = 1`` would; the full analysis runs once, at the end.

    Args:
        batches: ``EncoderBatch`` objects, or ``(encoder_id, batch)`` pairs, in recorded order.
        rig: Rig description.
        settings: :class:`gear_te_monitor.pipeline.MonitorSettings`.
        curves: Indicator curves simulated at the rig file's operating point (used only while
            the measured speed is in their bin); ignored with ``curves_at``.
        total: Number of batches, for the progress bar (0: unknown).
        progress: Progress bar: None = when stderr is a terminal.
        curves_at: ``curves_at(op) -> (curves, cache file)`` for the measured operating point.

    Returns:
        The :class:`Replay`; ``last_revolutions`` are the TeRevolution objects behind the TSA.
    """
    from gear_te_monitor.operating_point import speed_problem
    from gear_te_monitor.pipeline import MonitorPipeline

    t0 = time.perf_counter()
    pipe = MonitorPipeline(rig, settings, None if curves_at is not None else curves)
    last: deque = deque(maxlen=settings.revolutions)
    complete = n = 0
    restarts = pipe.source_restarts
    with progress_bar(total or None, 'diagnose', 'batch', progress) as bar:
        for item in batches:
            batch = item[1] if isinstance(item, tuple) else item
            revs = pipe.feed(batch)
            n += 1
            if pipe.source_restarts != restarts:  # averaging restarted with the source
                restarts = pipe.source_restarts
                last.clear()
                complete = 0
            if revs:
                complete += len(revs)
                last.extend(revs)
                pipe.fault_reason()
            if n % 16 == 0:
                bar.update(16)
        bar.update(n % 16)
    path = None
    pipe.finish()  # the last revolution is averaged before the curves are chosen
    op = pipe.operating_point()
    if curves_at is not None and op is not None and speed_problem(op.pinion_speed_rpm) is None:
        t_feed = time.perf_counter()
        got, path = curves_at(op)
        pipe.set_curves(got, op)
        t0 += time.perf_counter() - t_feed  # ``seconds`` is the pipeline's time only
    analysis = pipe.evaluate()
    used, used_op, _ = pipe.depth_curves()
    return Replay(pipe, analysis, complete, list(last), n, time.perf_counter() - t0,
                  used, path if used is not None else None, used_op)


def _inside(path: Path, root: Path) -> bool:
    """True when ``path`` lies inside ``root`` (both resolved)."""
    try:
        path.resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def _check_outputs(bag: Path, json_path: Path, figures: Path | None) -> None:
    """Refuse any output inside the recording (or replacing it)."""
    for what, out in (('--json', json_path), ('--figures', figures)):
        if out is None or out == STDOUT or not bag.exists():
            continue
        if (bag.is_dir() and _inside(out, bag)) or out.resolve() == bag.resolve():
            raise CliError(f'{what} {out}: refusing to write into the recording {bag}')


def _deg(x: float) -> float:
    """Radians to degrees, as a plain float."""
    return math.degrees(float(x))


def diagnosis_json(run: Replay, rig: Rig, settings: MonitorSettings,
                   recording_info: RecordingInfo | None = None,
                   curves_path: str | os.PathLike[str] | None = None,
                   figures: list | None = None) -> dict:
    """The diagnose JSON object (contract keys first, then the extended ones)."""
    from gear_msgs_py.estimate import INDICATOR_KEYS

    a = run.analysis
    est = a.estimate
    out = {
        'state': est.state_name,
        'tooth_id': int(est.tooth_id),
        'zone_start_deg': est.zone_start_deg,
        'zone_end_deg': est.zone_end_deg,
        'depth_ratio': est.depth_ratio,
        'depth': {k: getattr(est, 'depth_' + k) for k in INDICATOR_KEYS},
        'indicators': {k: getattr(est, k) for k in INDICATOR_KEYS},
        'revolutions': int(est.revolutions),
        'pinion_speed_rpm': est.pinion_speed_rpm,
        'operating_point': (run.operating_point.to_json_dict()
                            if run.operating_point is not None else None),
        'runner_up_tooth': int(est.runner_up_tooth),
        'tooth_confidence': est.tooth_confidence,
        'message': a.message,
        'revolutions_complete': run.revolutions_complete,
        'revolutions_needed': settings.revolutions,
    }
    if a.depth is not None:
        ext = a.depth.to_json_dict(extended=True)
        for key in ('depth_interval', 'depth_flags', 'depth_mean_all', 'depth_ratio_all5',
                    'depth_status', 'depth_resolution'):
            out[key] = ext[key]
        if est.state_name != 'crack':  # what the curves say although no zone was found
            out['depth_unlocalised'] = a.depth.to_json_dict()['depth']
    loc = a.localiser
    if loc is not None:
        out['localiser'] = {
            'detected': bool(loc.detected), 'alpha1_deg': _deg(loc.alpha1),
            'alpha2_deg': _deg(loc.alpha2), 'narrow': bool(loc.narrow),
            'score': loc.score, 'runner_up': int(loc.runner_up),
            'runner_up_score': loc.runner_up_score, 'peak_angle_deg': _deg(loc.peak_angle),
            'peak_mm_s': 1e3 * loc.peak, 'baseline_mm_s': 1e3 * loc.baseline,
            'spread_mm_s': 1e3 * loc.spread,
        }
    if a.tooth_scores is not None:
        out['tooth'] = tooth_json(a)
    cal = rig.calibration
    out['calibration'] = {'status': 'none' if cal is None else cal.status,
                          'residual': None if cal is None else cal.residual}
    if a.detection is not None:
        out['detection'] = a.detection.to_json_dict()
    if a.depth_average is not None:  # which TSA the depth inverts (depth_average)
        out['depth_average'] = a.depth_average.to_json_dict()
    out['metrics'] = dict(a.metrics)
    out['counters'] = run.pipeline.counters()
    if recording_info is not None:
        out['recording'] = {
            'path': str(recording_info.path), 'kind': recording_info.kind,
            'storage': recording_info.storage, 'encoder_topics': recording_info.encoder_topics,
            'batches': run.batches, 'duration_s': recording_info.duration_s}
    out['rig'] = {'rig_id': rig.rig_id, 'gearbox_name': rig.gearbox_name,
                  'source': rig.source}
    if curves_path is not None:
        out['curves_cache'] = str(curves_path)
    out['figures'] = [str(f) for f in figures or []]
    out['timing_s'] = {'pipeline': run.seconds}
    return out


def tooth_json(a: Analysis) -> dict:
    """The tooth decision behind the JSON's tooth_id (docs/model.md 6.1).

    ``status`` decided | ambiguous | undecided, the per-tooth ``scores`` (normalised
    correlations with the model's signature, index k-1 for tooth k), their ``noise``
    (std of one score under noise alone), the winner's ``z`` (score / noise) and ``fit``
    (score / the score of a perfect fit in this noise), why not decided, and
    ``signature_shift_deg``: the rotation within half a pitch of the best tooth that fits
    best (a wrong ``encoder.index_offset_deg`` shows here; README).

    ``named_by``: ``detection`` when the long average's detection found the crack and the
    JSON's ``tooth_id`` / ``runner_up_tooth`` / ``tooth_confidence`` come from its
    whitened per-tooth statistic (``z_per_tooth``, same index; ``gear_te_monitor.crack_call``),
    else ``scores``.
    """
    from gear_te_monitor.tooth_scores import signature_shift

    s, d, det = a.tooth_scores, a.tooth, a.detection
    by_detection = (det is not None and det.detected and det.tooth_z is not None
                    and not (d is not None and d.misfit))
    return {'status': d.status if d is not None else None, 'best': s.best,
            'runner_up': s.runner_up, 'scores': [float(v) for v in s.scores],
            'noise': s.noise, 'z': s.z, 'fit': s.fit, 'confidence': s.confidence,
            'signature_shift_deg': math.degrees(signature_shift(a.tsa, s.template, s.best)),
            'reason': d.reason if d is not None else '',
            'named_by': 'detection' if by_detection else 'scores',
            'z_per_tooth': ([float(v) for v in det.tooth_z] if det is not None
                            and det.tooth_z is not None else None)}


def _open(bag: Path) -> Recording:
    """Open the recording; it must hold both encoders (else :class:`CliError`)."""
    from gear_io.sources import RecordingError, open_recording

    try:
        rec = open_recording(bag)
    except RecordingError as exc:
        raise CliError(str(exc)) from None
    missing = [e for e in ('pinion', 'gear') if e not in rec.info.encoder_topics]
    if missing:
        have = ', '.join(f'{e} on {t}' for e, t in rec.info.encoder_topics.items())
        raise CliError(f'{bag}: no {" or ".join(missing)} encoder data (found {have}); the TE '
                       'needs both shaft encoders')
    return rec


def _batches(rec: Recording, rig: Rig) -> Iterator[tuple[str, EncoderBatch]]:
    """The recording's batches; a read error or implausible input becomes a :class:`CliError`.

    Implausible input (:mod:`gear_te_monitor.plausibility`: a speed no rig runs at, intervals
    stored too coarsely for the TE) is refused before any output is written.
    """
    from gear_io.sources import RecordingError
    from gear_te_monitor.plausibility import ImplausibleInput, plausible_batches

    try:
        yield from plausible_batches(rec.batches(), rec.info, rig)
    except (RecordingError, ImplausibleInput) as exc:
        raise CliError(str(exc)) from None


def _run(args: argparse.Namespace) -> int:
    """Replay the recording, write the JSON (and figures); the exit status."""
    from gear_te_monitor.operating_point import speed_problem
    from gear_te_monitor.pipeline import MonitorSettings

    t_start = time.perf_counter()
    bag = Path(args.bag).expanduser()
    json_path = Path(args.json).expanduser()
    to_stdout = json_path == STDOUT
    where = 'stdout' if to_stdout else str(json_path)
    fig_dir = Path(args.figures).expanduser() if args.figures else None
    _check_outputs(bag, json_path, fig_dir)
    rig = load_rig_or_fail(args.rig)
    settings = MonitorSettings(revolutions=args.revolutions,
                               power_w=0.0 if args.power is None else args.power)
    show = False if args.no_progress else None

    def curves_at(op: OperatingPoint) -> tuple[IndicatorCurves, Path]:
        curves, path, _ = curves_for(rig, settings.max_order(rig.pinion.teeth),
                                     settings.revolutions, args.cache_dir, show, op=op)
        return curves, path

    tsa = _tsa_recording(bag)
    if tsa is not None:  # a recording of gear/tsa alone: the diagnoser stage (issue 14)
        return _run_tsa(args, bag, tsa, rig, settings, curves_at, where, to_stdout, t_start)
    rec = _open(bag)

    from gear_te_monitor.diagnose_timeline import run_endurance, wants_timeline

    if wants_timeline(args):  # --timeline / --timeline-out / --mcap-out (endurance)
        def json_of(pipe: MonitorPipeline, a: Analysis, revolutions: int, batches: int,
                    seconds: float, figures: list) -> dict:
            used, used_op, _ = pipe.depth_curves()
            run = Replay(pipe, a, revolutions, [], batches, seconds, used, None, used_op)
            return diagnosis_json(run, rig, settings, rec.info, None, figures)

        return run_endurance(args, bag, rec, rig, settings, curves_at, show,
                             _batches(rec, rig), json_of)
    run = replay(_batches(rec, rig), rig, settings, total=rec.info.message_count, progress=show,
                 curves_at=curves_at)
    curves, curves_path = run.curves, run.curves_path

    state = run.analysis.estimate.state_name
    # Every output is prepared aside first (figures rendered into a private directory, the
    # JSON into a temporary file), then all are put in place: a failure on any of them
    # leaves nothing new behind.
    staged_figures = None
    if fig_dir is not None:
        from gear_te_monitor.figures import StagedFigures

        try:
            with progress_bar(None, f'{PROG}: figures', 'figure', show) as bar:
                staged_figures = StagedFigures(fig_dir, run, rig, settings, curves)
                bar.update(len(staged_figures.names))
        except OSError as exc:
            raise CliError(f'{fig_dir}: cannot write the figures '
                           f'({exc.strerror or exc})') from None
    try:
        figures = staged_figures.paths if staged_figures is not None else []
        payload = diagnosis_json(run, rig, settings, rec.info, curves_path, figures)
        payload['timing_s']['total'] = time.perf_counter() - t_start
        staged_json = None if to_stdout else StagedJson(json_path, payload)
    except BaseException:
        if staged_figures is not None:
            staged_figures.discard()
        raise
    if staged_figures is not None:
        try:
            staged_figures.commit()
        except OSError as exc:
            if staged_json is not None:
                staged_json.discard()
            staged_figures.discard()
            raise CliError(f'{fig_dir}: cannot write the figures '
                           f'({exc.strerror or exc})') from None
    if staged_json is not None:
        staged_json.commit()
    else:
        sys.stdout.write(json_text(payload))
        sys.stdout.flush()
    if state == 'collecting':
        print(f'{PROG}: {bag}: too short: {run.revolutions_complete} complete revolutions, '
              f'{settings.revolutions} needed (--revolutions {settings.revolutions}); state '
              f'collecting written to {where}', file=sys.stderr)
        return 2
    if state == 'fault':
        print(f'{PROG}: {bag}: {run.analysis.message}; state fault written to {where}',
              file=sys.stderr)
        return 2
    wanted = run.pipeline.operating_point()
    problem = speed_problem(wanted.pinion_speed_rpm) if wanted is not None else None
    if problem:
        print(f'{PROG}: {bag}: {problem}: no depth; state {state} written to {where}',
              file=sys.stderr)
        return 2
    figs = f', {len(figures)} figures in {fig_dir}' if fig_dir is not None else ''
    print(f'{run.analysis.message} (JSON {where}{figs})',
          file=sys.stderr if to_stdout else sys.stdout)
    return 0


def _tsa_recording(bag: Path) -> object | None:
    """The bag's gear/tsa messages when it holds them and no encoder data, else None."""
    from gear_io.tsa_reader import read_tsa_recording

    try:
        return read_tsa_recording(bag)
    except Exception:  # noqa: BLE001 - not a TSA recording: the encoder path reports
        return None


def _run_tsa(args: argparse.Namespace, bag: Path, tsa: object, rig: Rig,
             settings: MonitorSettings, curves_at: CurvesAt, where: str, to_stdout: bool,
             t_start: float) -> int:
    """Diagnose the last TSA of a gear/tsa recording (:mod:`gear_te_monitor.diagnose_tsa`)."""
    from gear_te_monitor.diagnose_timeline import wants_timeline
    from gear_te_monitor.diagnose_tsa import (
        NoContext,
        SnapshotCounters,
        diagnose_snapshot,
        last_usable,
        snapshots,
    )

    if args.figures or args.mcap_out:
        raise CliError(f'{bag}: a recording of gear/tsa alone: --figures and --mcap-out need '
                       'the encoder recording')
    try:
        snaps = snapshots(tsa)
    except NoContext as exc:
        raise CliError(str(exc)) from None
    if wants_timeline(args):
        return _run_tsa_timeline(args, bag, tsa, snaps, rig, settings, curves_at, t_start)
    snap = last_usable(snaps)
    t0 = time.perf_counter()
    a, used_op, path = diagnose_snapshot(snap, rig, settings, curves_at)
    run = Replay(SnapshotCounters(snap), a, snap.revolutions, [], len(snaps),  # type: ignore[arg-type]
                 time.perf_counter() - t0, None, path, used_op)
    payload = diagnosis_json(run, rig, settings, None, path, [])
    payload['recording'] = {'path': str(bag), 'kind': 'tsa', 'tsa_topic': tsa.topic,
                            'tsa_messages': len(snaps)}
    payload['timing_s']['total'] = time.perf_counter() - t_start
    if to_stdout:
        sys.stdout.write(json_text(payload))
        sys.stdout.flush()
    else:
        StagedJson(Path(args.json).expanduser(), payload).commit()
    state = a.estimate.state_name
    if state in ('collecting', 'fault'):
        print(f'{PROG}: {bag}: {a.message}; state {state} written to {where}', file=sys.stderr)
        return 2
    print(f'{a.message} (JSON {where})', file=sys.stderr if to_stdout else sys.stdout)
    return 0


def _run_tsa_timeline(args: argparse.Namespace, bag: Path, tsa: object, snaps: list,
                      rig: Rig, settings: MonitorSettings, curves_at: CurvesAt,
                      t_start: float) -> int:
    """``--timeline`` / ``--timeline-out`` of a gear/tsa recording (each TSA's diagnosis)."""
    from gear_te_monitor.diagnose_timeline import (
        _outputs,
        _step,
        endurance_json,
        report_timeline,
        write_timeline,
    )
    from gear_te_monitor.diagnose_tsa import SnapshotCounters, tsa_timeline
    from gear_te_monitor.growth_rate import timeline_growth_rate
    from gear_te_monitor.onset import find_onset
    from gear_te_monitor.timeline import Timeline

    timeline_out, _ = _outputs(args, bag)
    step = _step(args, rig, settings, None)
    rows, last, snap, used_op = tsa_timeline(snaps, rig, settings, curves_at, step)
    if last is None or not rows:
        raise CliError(f'{bag}: no diagnosable TSA for a timeline ({len(snaps)} TSAs)')
    tl = Timeline(rows, SnapshotCounters(snap), step, len(snaps),  # type: ignore[arg-type]
                  snap.last_revolution + 1, last)
    onset = find_onset(rows)
    growth = timeline_growth_rate(rows, onset.tooth_id) if onset is not None else None
    run = Replay(SnapshotCounters(snap), last, snap.revolutions, [], len(snaps),  # type: ignore[arg-type]
                 time.perf_counter() - t_start, None, None, used_op)
    payload = diagnosis_json(run, rig, settings, None, None, [])
    payload['recording'] = {'path': str(bag), 'kind': 'tsa', 'tsa_topic': tsa.topic,
                            'tsa_messages': len(snaps)}
    payload.update(endurance_json(tl, onset, growth))
    payload['timing_s']['total'] = time.perf_counter() - t_start
    write_timeline(tl, step, onset, growth, timeline_out)
    return report_timeline(tl, step, onset, growth, args.json, payload, f' of {tsa.topic}')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 diagnosis, 2 bad input or no diagnosis)."""
    return run_main(PROG, _run, build_parser(), argv)


if __name__ == '__main__':
    sys.exit(main())

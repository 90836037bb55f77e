"""``calibrate``: fit the rig model to a healthy recording, write a calibrated rig file.

Usage (contract)::

    calibrate HEALTHY_RECORDING --out CAL.yaml [--rig BASE.yaml] [--json REPORT.json]
              [--force] [--revolutions N]

The recording (anything :func:`gear_io.sources.open_recording` reads) goes through the
monitor's chain (:func:`gear_te_monitor.calibration.healthy_baseline`); the model's
unknowns are fitted to its TSA (:func:`gear_te_monitor.calibration.fit_rig`), and
``CAL.yaml`` is written (:mod:`gear_te_monitor.calibration_file`): a complete rig file that
every ``--rig`` flag and ``rig`` parameter accepts, with a ``calibration:`` section, and
beside it ``CAL.baseline.npz``, the measured healthy TSA it refers to. ``--json`` writes a
report whose top-level keys are those of the section (plus ``rig_file``, ``baseline_path``,
``candidates``, ``evaluations``, ``speed_spread``, ``timing_s``).

Exit status: 0 written (also for ``status: poor``, which adds one ``warning`` line on
stderr saying what did not fit); 2 with one line on stderr for bad arguments, an unreadable
rig or recording, an existing ``--out`` without ``--force``, and a recording that cannot be
calibrated from (cracked, too short, speed outside the range, input faults, input no rig
can produce or stored too coarsely: :mod:`gear_te_monitor.plausibility`).
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import sys
import time

from gear_te_monitor.cli import (
    CliError,
    Parser,
    add_rig_argument,
    load_rig_or_fail,
    positive_int,
    run_main,
    write_json,
)

PROG = 'calibrate'
DEFAULT_REVOLUTIONS = 10


def build_parser() -> Parser:
    """The command-line interface."""
    p = Parser(prog=PROG, description='Fit the rig model to a healthy recording and write a '
               'calibrated rig file (with its healthy baseline beside it).')
    p.add_argument('recording', metavar='HEALTHY_RECORDING',
                   help='healthy recording: rosbag2 directory, .mcap, or .csv/.npz DAQ file')
    p.add_argument('--out', metavar='CAL.yaml', required=True,
                   help='calibrated rig file to write (CAL.baseline.npz is written beside it)')
    add_rig_argument(p)
    p.add_argument('--json', metavar='REPORT.json', default=None, help='report to write')
    p.add_argument('--force', action='store_true', help='replace an existing --out')
    p.add_argument('--revolutions', metavar='N', type=positive_int,
                   default=DEFAULT_REVOLUTIONS,
                   help='the monitor\'s average; the recording needs at least N complete '
                        f'revolutions (default {DEFAULT_REVOLUTIONS})')
    return p


def _run(args: argparse.Namespace) -> int:
    from gear_io.sources import RecordingError, open_recording
    from gear_rig.rig import RigError
    from gear_te_monitor.calibration import CalibrationError, fit_rig, healthy_baseline
    from gear_te_monitor.calibration_file import baseline_path_for, write_calibrated_rig
    from gear_te_monitor.plausibility import ImplausibleInput, plausible_batches

    t0 = time.perf_counter()
    rec_path = Path(args.recording).expanduser()
    out = Path(args.out).expanduser()
    if out.suffix.lower() not in ('.yaml', '.yml'):
        raise CliError(f'--out {out}: the calibrated rig file must end in .yaml or .yml')
    if out.is_dir():
        raise CliError(f'--out {out}: is a directory, expected a file')
    if not out.parent.is_dir():
        raise CliError(f'--out {out}: directory {out.parent} does not exist')
    bl_path = baseline_path_for(out)
    if not args.force:
        for p in (out, bl_path):
            if p.exists():
                raise CliError(f'{p} exists; not overwriting it (use --force)')
    rig = load_rig_or_fail(args.rig)
    try:
        rec = open_recording(rec_path)
    except RecordingError as exc:
        raise CliError(str(exc)) from None
    missing = [e for e in ('pinion', 'gear') if e not in rec.info.encoder_topics]
    if missing:
        raise CliError(f'{rec_path}: no {" or ".join(missing)} encoder data; the TE needs '
                       'both shaft encoders')
    try:
        baseline = healthy_baseline(plausible_batches(rec.batches(), rec.info, rig), rig,
                                    args.revolutions)
    except (RecordingError, ImplausibleInput) as exc:
        raise CliError(str(exc)) from None
    except CalibrationError as exc:
        raise CliError(f'{rec_path}: {exc}') from None
    t_chain = time.perf_counter() - t0
    result = fit_rig(baseline, rig)
    try:
        yml, blp, section = write_calibrated_rig(out, result, baseline, rec_path, rig.source)
    except OSError as exc:
        raise CliError(f'{out}: cannot write ({exc.strerror or exc})') from None
    except RigError as exc:
        raise CliError(f'{out}: written but does not load back ({exc})') from None
    total = time.perf_counter() - t0
    if args.json:
        report = dict(section)
        report.update({'rig_file': str(yml), 'baseline_path': str(blp),
                       'candidates': result.candidates, 'evaluations': result.evaluations,
                       'speed_spread': baseline.speed_spread,
                       'timing_s': {'chain': t_chain, 'total': total}})
        write_json(args.json, report)
    if result.status == 'poor':
        print(f'{PROG}: warning: {result.warning}', file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 written, 2 bad input)."""
    return run_main(PROG, _run, build_parser(), argv)


if __name__ == '__main__':
    sys.exit(main())

"""``estimate_depth``: crack depth ratio per indicator from given indicator values.

Usage (contract)::

    estimate_depth --crest-factor X --impulse-factor X --clearance-factor X --s-r X
                   --s-alpha X [--rig FILE] [--curves-cache DIR] [--revolutions N]
                   [--speed-rpm S] [--power W] --json FILE [--no-progress]

Inverts the rig's indicator-vs-depth curves (model.md 7; built and cached on first use, with
a progress bar) at the operating point of the measurement (``--speed-rpm`` / ``--power``,
default the rig file's; JSON ``operating_point``) for each of the five indicators of
eqs. 24-28. JSON: ``depth`` (one entry per indicator), ``depth_ratio`` (the combined
estimate, :func:`~gear_te_monitor.estimator.estimate_depth`; null below the curves'
resolution or beyond them), plus ``depth_interval`` ([low, high], 90 %), ``depth_flags``
(ok, low: below the indicator's resolution, high: beyond its curve's end, flat, invalid),
``depth_mean_all`` (= ``depth_ratio_all5``), ``depth_status``, ``depth_resolution``,
``indicators`` (the given values) and ``curves_cache``. NaN is written as null. The one-line
result goes to stdout. Exit 0 on success, 2 with one line on stderr on bad arguments (every
value must be a finite number), an unreadable rig or an unusable cache.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import math
import sys

from gear_te_monitor.cli import (
    Parser,
    add_cache_argument,
    add_operating_point_arguments,
    add_rig_argument,
    cli_operating_point,
    curves_for,
    finite_float,
    load_rig_or_fail,
    positive_int,
    run_main,
    write_json,
)
from gear_te_monitor.indicators import INDICATOR_KEYS

PROG = 'estimate_depth'


def build_parser() -> Parser:
    """The command-line interface."""
    p = Parser(prog=PROG, description='Estimate the crack depth ratio from measured values '
               'of the five indicators (paper eqs. 24-28, Table 2).')
    for key in INDICATOR_KEYS:
        p.add_argument('--' + key.replace('_', '-'), dest=key, metavar='X', type=finite_float,
                       required=True, help=f'measured {key.replace("_", " ")}')
    add_rig_argument(p)
    add_cache_argument(p)
    p.add_argument('--revolutions', metavar='N', type=positive_int, default=10,
                   help='revolutions averaged in the measured TSA (selects the curves; '
                        'default 10)')
    add_operating_point_arguments(p)
    p.add_argument('--json', metavar='FILE', required=True, help='result JSON to write')
    p.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    return p


def _run(args: argparse.Namespace) -> int:
    """Invert the curves for the given indicators; print and write the result."""
    from gear_te_monitor.estimator import estimate_depth
    from gear_te_monitor.pipeline import MonitorSettings

    rig = load_rig_or_fail(args.rig)
    settings = MonitorSettings(revolutions=args.revolutions)
    op = cli_operating_point(rig, args.speed_rpm, args.power)
    curves, path, _ = curves_for(rig, settings.max_order(rig.pinion.teeth),
                                 settings.revolutions, args.cache_dir,
                                 False if args.no_progress else None, op=op)
    measured = {k: getattr(args, k) for k in INDICATOR_KEYS}
    est = estimate_depth(curves, measured)
    payload = est.to_json_dict(extended=True)
    payload['indicators'] = measured
    payload['curves_cache'] = str(path)
    payload['operating_point'] = op.to_json_dict()
    write_json(args.json, payload)
    per = ', '.join(f'{k} {est.depth[k]:.3f}' + ('' if est.flags[k] == 'ok'
                                                 else f' ({est.flags[k]})')
                    for k in INDICATOR_KEYS)
    if math.isfinite(est.depth_ratio):
        ratio = f'depth ratio {est.depth_ratio:.3f}'
        if math.isfinite(est.depth_low) and math.isfinite(est.depth_high):
            ratio += f' ({est.depth_low:.3f}-{est.depth_high:.3f})'
    elif est.status == 'below':
        ratio = f'depth below {est.depth_high:.3f}'
    elif est.status == 'beyond':
        ratio = f'depth beyond the model curves (>= {est.depth_low:.3f})'
    else:
        ratio = 'no depth estimate'
    print(f'{ratio}; {per}')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    return run_main(PROG, _run, build_parser(), argv)


if __name__ == '__main__':
    sys.exit(main())

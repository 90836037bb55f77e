"""``curves``: build and cache the estimator's indicator-vs-depth curves of a rig.

Usage::

    curves [--rig FILE] [--revolutions N] [--speed-rpm S] [--power W] [--cache-dir DIR]
           [--json FILE] [--force] [--no-progress]

The curves are simulated with gear_sim through the live chain (encoders, TE speed, TSA over
N revolutions, band limit; :mod:`gear_te_monitor.curves`) for q = 0, 0.05, ..., 1 and stored
in the cache the ``monitor`` node and ``diagnose`` read, keyed by everything they depend on,
the operating point included (``--speed-rpm`` / ``--power``, default the rig file's).
A cached set is reused unless ``--force``. Prints the cache file and a table of the curves
on stdout; ``--json`` writes ``{"depths": [...], "values": {indicator: [...]}}``, ``spread`` (the
seed-to-seed std per indicator and depth, or null) plus the
cache file and the curves' metadata. Exit 0 on success, 2 with one line on stderr on bad
arguments, an unreadable rig or an unusable cache directory.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import os
import sys
from typing import TYPE_CHECKING

from gear_te_monitor.cli import (
    Parser,
    add_cache_argument,
    add_operating_point_arguments,
    add_rig_argument,
    cli_operating_point,
    curves_for,
    load_rig_or_fail,
    positive_int,
    run_main,
    write_json,
)
from gear_te_monitor.indicators import INDICATOR_KEYS

if TYPE_CHECKING:
    from gear_te_monitor.estimator import IndicatorCurves

PROG = 'curves'
SHORT = {'crest_factor': 'CF', 'impulse_factor': 'IF', 'clearance_factor': 'CLF',
         's_r': 'S_r', 's_alpha': 'S_alpha'}


def build_parser() -> Parser:
    """The command-line interface."""
    p = Parser(prog=PROG, description='Simulate and cache the indicator-vs-crack-depth curves '
               'the monitor inverts for the depth (paper Fig. 11).')
    add_rig_argument(p)
    p.add_argument('--revolutions', metavar='N', type=positive_int, default=10,
                   help='revolutions in each TSA, as the monitor averages them (default 10)')
    add_operating_point_arguments(p)
    add_cache_argument(p, '--cache-dir')
    p.add_argument('--json', metavar='FILE', default=None,
                   help='also write the curves as JSON')
    p.add_argument('--force', action='store_true', help='rebuild even when cached')
    p.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    return p


def curves_table(curves: IndicatorCurves) -> str:
    """The curves as a fixed-width text table, one row per depth."""
    head = f'{"q":>5} ' + ' '.join(f'{SHORT[k]:>9}' for k in INDICATOR_KEYS)
    rows = [head]
    for i, q in enumerate(curves.depths):
        rows.append(f'{q:5.2f} ' + ' '.join(f'{curves.values[k][i]:9.4f}'
                                             for k in INDICATOR_KEYS))
    return '\n'.join(rows)


def curves_json(curves: IndicatorCurves, path: str | os.PathLike[str]) -> dict:
    """JSON object of the curves: depths, values per indicator, cache file, metadata."""
    return {'depths': list(curves.depths),
            'values': {k: list(curves.values[k]) for k in INDICATOR_KEYS},
            'spread': (None if curves.spread is None
                       else {k: list(curves.spread[k]) for k in INDICATOR_KEYS}),
            'cache_file': str(path), 'metadata': dict(curves.metadata)}


def _run(args: argparse.Namespace) -> int:
    """Build or load the curves, print the cache file and the table."""
    from gear_te_monitor.pipeline import MonitorSettings

    rig = load_rig_or_fail(args.rig)
    settings = MonitorSettings(revolutions=args.revolutions)
    op = cli_operating_point(rig, args.speed_rpm, args.power)
    curves, path, built = curves_for(rig, settings.max_order(rig.pinion.teeth),
                                     settings.revolutions, args.cache_dir,
                                     False if args.no_progress else None, args.force, op=op)
    if args.json:
        payload = curves_json(curves, path)
        payload['operating_point'] = op.to_json_dict()
        write_json(args.json, payload)
    print(f'{"built" if built else "cached"} indicator curves for {rig.gearbox_name} '
          f'at {op.label()} ({settings.revolutions} revolutions averaged): {path}')
    print(curves_table(curves))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    return run_main(PROG, _run, build_parser(), argv)


if __name__ == '__main__':
    sys.exit(main())

"""The Foxglove layout of a rig, ``dashboards/gear_rig.foxglove.json``, made from the topic table.

The layout is written in the layout-file format that Foxglove's "Import layout" and
Lichtblick read (``configById``: panel id -> config, ``layout``: a binary split tree of panel
ids). Topic names come from :mod:`gear_msgs_py.topics` (resolved in a namespace, so
``python -m gear_foxglove.layout --namespace /rig_a OUT`` gives a rig's own layout), so the
file cannot name a topic the suite does not publish; ``tests/test_dashboard_layouts.py``
checks the shipped file equals :func:`foxglove_layout` and that every message path in it is
a field of its topic's message type.

Panels: the ``/diagnostics`` summary and the detail of the selected status, the state
(COLLECTING / HEALTHY / CRACK / FAULT, CrackEstimate's constants) as an indicator, the depth
ratio as a gauge (0..1, the crack depth over the tooth's critical depth, docs/model.md
section 2) and over time with its 90 % interval, the tooth over time, the five indicators
(paper eqs. 24-28) over time, and the TSA and the moving average (paper eq. 21) against
their sample index (``angle_start_deg + i * angle_step_deg`` is the pinion angle). The TSA
plot takes only the ``gear/tsa`` messages whose ``context.status`` is ok (a message-path
filter, ``/gear/tsa{context.status==1}.values``): while COLLECTING or FAULT the TSA has no
values, and the plot keeps the last usable one, as the dashboard does.

Run ``python -m gear_foxglove.layout dashboards/gear_rig.foxglove.json`` after changing it.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable
import json
from pathlib import Path
import sys
from typing import Any

from gear_msgs_py.topics import (
    CRACK_TOPIC,
    DIAGNOSTICS_TOPIC,
    MOVING_AVERAGE_TOPIC,
    TSA_TOPIC,
    resolved,
)
from gear_msgs_py.tsa_snapshot import STATUS_OK

STATES = (('0', 'COLLECTING', '#808080'), ('1', 'HEALTHY', '#2e9e44'),
          ('2', 'CRACK', '#d62728'), ('3', 'FAULT', '#ff7f0e'))
"""CrackEstimate.state values (gear_msgs/CrackEstimate constants): label and colour."""
INDICATOR_FIELDS = ('crest_factor', 'impulse_factor', 'clearance_factor', 's_r', 's_alpha')


def _series(path: str, label: str) -> dict[str, Any]:
    return {'value': path, 'enabled': True, 'timestampMethod': 'receiveTime', 'label': label}


def _time_plot(paths: list[tuple[str, str]], title: str, **extra: Any) -> dict[str, Any]:
    return {'paths': [_series(p, label) for p, label in paths], 'foxglovePanelTitle': title,
            'xAxisVal': 'timestamp', 'showLegend': True, 'legendDisplay': 'floating',
            'showXAxisLabels': True, 'showYAxisLabels': True, 'isSynced': True,
            'followingViewWidth': 300, **extra}


def _index_plot(path: str, title: str) -> dict[str, Any]:
    return {'paths': [_series(path, title)], 'foxglovePanelTitle': title, 'xAxisVal': 'index',
            'showLegend': False, 'showXAxisLabels': True, 'showYAxisLabels': True,
            'isSynced': False}


def _split(direction: str, first: Any, second: Any, percent: float) -> dict[str, Any]:
    return {'direction': direction, 'first': first, 'second': second,
            'splitPercentage': percent}


def foxglove_layout(namespace: str = '/') -> dict[str, Any]:
    """The layout of the rig whose topics live in ``namespace`` (module docstring)."""
    crack = resolved(CRACK_TOPIC, namespace)
    tsa = resolved(TSA_TOPIC, namespace)
    moving_average = resolved(MOVING_AVERAGE_TOPIC, namespace)
    config = {
        'DiagnosticSummary!gear_summary': {
            'topicToRender': DIAGNOSTICS_TOPIC, 'minLevel': 0, 'pinnedIds': [],
            'hardwareIdFilter': '', 'sortByLevel': True},
        'DiagnosticStatusPanel!gear_detail': {
            'topicToRender': DIAGNOSTICS_TOPIC, 'splitFraction': 0.5, 'numericPrecision': 4},
        'Indicator!gear_state': {
            'path': f'{crack}.state', 'style': 'background', 'fontSize': 36,
            'fallbackColor': '#404040', 'fallbackLabel': 'no estimate',
            'foxglovePanelTitle': 'state',
            'rules': [{'operator': '=', 'rawValue': value, 'color': color, 'label': label}
                      for value, label, color in STATES]},
        'Gauge!gear_depth': {
            'path': f'{crack}.depth_ratio', 'minValue': 0, 'maxValue': 1,
            'colorMode': 'colormap', 'colorMap': 'red-yellow-green', 'reverse': True,
            'foxglovePanelTitle': 'depth ratio'},
        'Plot!gear_depth_time': _time_plot(
            [(f'{crack}.depth_ratio', 'depth ratio'), (f'{crack}.depth_low', '90 % low'),
             (f'{crack}.depth_high', '90 % high')], 'depth ratio over time',
            minYValue=0, maxYValue=1),
        'Plot!gear_tooth_time': _time_plot(
            [(f'{crack}.tooth_id', 'tooth'), (f'{crack}.runner_up_tooth', 'runner-up')],
            'cracked tooth over time'),
        'Plot!gear_indicators_time': _time_plot(
            [(f'{crack}.{name}', name) for name in INDICATOR_FIELDS], 'indicators over time'),
        'Plot!gear_tsa': _index_plot(f'{tsa}{{context.status=={STATUS_OK}}}.values',
                                     'TSA (sample index)'),
        'Plot!gear_moving_average': _index_plot(f'{moving_average}.values',
                                                'moving average (sample index)'),
    }
    left = _split('column', 'Indicator!gear_state',
                  _split('column', 'Gauge!gear_depth',
                         _split('column', 'DiagnosticSummary!gear_summary',
                                'DiagnosticStatusPanel!gear_detail', 40), 35), 15)
    middle = _split('column', 'Plot!gear_depth_time',
                    _split('column', 'Plot!gear_tooth_time', 'Plot!gear_indicators_time', 40),
                    40)
    right = _split('column', 'Plot!gear_tsa', 'Plot!gear_moving_average', 50)
    return {'configById': config, 'globalVariables': {}, 'userNodes': {},
            'playbackConfig': {'speed': 1},
            'layout': _split('row', left, _split('row', middle, right, 50), 30)}


def layout_text(namespace: str = '/') -> str:
    """:func:`foxglove_layout` as the file holds it (indented JSON, a final newline)."""
    return json.dumps(foxglove_layout(namespace), indent=2) + '\n'


def write_layout_main(prog: str, what: str, suffix: str, text: Callable[[str], str],
                      argv: list[str] | None = None) -> int:
    """The layout writers' command line: ``OUT [--namespace NS]``; exit 2 with one line.

    Args:
        prog: Program name for the usage line.
        what: The layout's kind ("Foxglove", "PlotJuggler").
        suffix: The file's suffix, for the help.
        text: The layout's text for a namespace.
        argv: Arguments (None: the process's).
    """
    parser = argparse.ArgumentParser(prog=prog, description=f'Write the {what} layout of a rig.')
    parser.add_argument('out', help=f'layout file to write ({suffix})')
    parser.add_argument('--namespace', default='/', help="the rig's namespace (default /)")
    args = parser.parse_args(argv)
    try:
        Path(args.out).write_text(text(args.namespace))
    except OSError as err:
        print(f'cannot write {args.out}: {err.strerror or err}', file=sys.stderr)
        return 2
    return 0


def main(argv: list[str] | None = None) -> int:
    """Write the Foxglove layout file; exit 2 with one line when it cannot be written."""
    return write_layout_main('python -m gear_foxglove.layout', 'Foxglove', '.json', layout_text,
                             argv)


if __name__ == '__main__':
    sys.exit(main())

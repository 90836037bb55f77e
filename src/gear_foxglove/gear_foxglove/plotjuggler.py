"""A PlotJuggler layout of the ``/gear/crack`` scalars (dashboards/gear_crack.plotjuggler.xml).

PlotJuggler's ROS 2 topic subscriber names each numeric field of a message
``<topic>/<field>``; the layout plots the depth ratio with its 90 % interval, the tooth and
the runner-up, the five indicators (paper eqs. 24-28) and the pinion speed over time, and
starts the subscriber on ``/gear/crack`` (resolved in a namespace, from
:mod:`gear_msgs_py.topics`). ``tests/test_dashboard_layouts.py`` keeps the shipped file equal to
:func:`plotjuggler_layout` and every curve a numeric field of ``gear_msgs/CrackEstimate``.

Run ``python -m gear_foxglove.plotjuggler dashboards/gear_crack.plotjuggler.xml`` after
changing it; in PlotJuggler: *File -> Load layout*, then start the ROS 2 topic subscriber.
"""
from __future__ import annotations

import sys
import xml.etree.ElementTree as ET

from gear_msgs_py.topics import CRACK_TOPIC, resolved

PLOTS = (
    ('depth ratio', ('depth_ratio', 'depth_low', 'depth_high')),
    ('tooth', ('tooth_id', 'runner_up_tooth')),
    ('indicators', ('crest_factor', 'impulse_factor', 'clearance_factor', 's_r', 's_alpha')),
    ('pinion speed [rpm]', ('pinion_speed_rpm',)),
)
"""(dock title, CrackEstimate fields) of each plot, top to bottom."""
COLOURS = ('#1f77b4', '#d62728', '#2ca02c', '#ff7f0e', '#9467bd')
SUBSCRIBER = 'ROS2 Topic Subscriber'


def _sub(element: ET.Element, tag: str, **attrs: str) -> ET.Element:
    return ET.SubElement(element, tag, {k: str(v) for k, v in attrs.items()})


def plotjuggler_layout(namespace: str = '/') -> str:
    """The layout XML for the rig whose topics live in ``namespace`` (module docstring)."""
    crack = resolved(CRACK_TOPIC, namespace)
    root = ET.Element('root')
    tabs = _sub(root, 'tabbed_widget', name='Main Window', parent='main_window')
    tab = _sub(tabs, 'Tab', tab_name='gear crack', containers='1')
    splitter = _sub(_sub(tab, 'Container'), 'DockSplitter', orientation='-',
                    count=str(len(PLOTS)), sizes=';'.join([f'{1 / len(PLOTS):.3f}'] * len(PLOTS)))
    for title, fields in PLOTS:
        plot = _sub(_sub(splitter, 'DockArea', name=title), 'plot', mode='TimeSeries',
                    style='Lines', flip_x='false', flip_y='false')
        _sub(plot, 'range', left='0', right='1', bottom='0', top='1')
        _sub(plot, 'limitY')
        for field, colour in zip(fields, COLOURS):
            _sub(plot, 'curve', name=f'{crack}/{field}', color=colour)
    _sub(tabs, 'currentTabIndex', index='0')
    _sub(root, 'use_relative_time_offset', enabled='1')
    plugin = _sub(_sub(root, 'Plugins'), 'plugin', ID=SUBSCRIBER)
    for tag, value in (('use_header_stamp', 'false'), ('discard_large_arrays', 'true'),
                       ('max_array_size', '100'), ('boolean_strings_to_number', 'true'),
                       ('remove_suffix_from_strings', 'true'), ('selected_topics', crack)):
        _sub(plugin, tag, value=value)
    _sub(root, 'previouslyLoaded_Datafiles')
    _sub(root, 'previouslyLoaded_Streamer', name=SUBSCRIBER)
    _sub(root, 'customMathEquations')
    _sub(root, 'snippets')
    ET.indent(root, space=' ')
    return "<?xml version='1.0' encoding='UTF-8'?>\n" + ET.tostring(root, 'unicode') + '\n'


def main(argv: list[str] | None = None) -> int:
    """Write the PlotJuggler layout file; exit 2 with one line when it cannot be written."""
    from gear_foxglove.layout import write_layout_main

    return write_layout_main('python -m gear_foxglove.plotjuggler', 'PlotJuggler', '.xml',
                             plotjuggler_layout, argv)


if __name__ == '__main__':
    sys.exit(main())

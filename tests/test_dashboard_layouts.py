"""The shipped Foxglove layout is the generator's and names only real topics and fields.

``dashboards/gear_rig.foxglove.json`` is parsed; every topic it names must be one the suite
publishes (the contract's topic table, as the foxglove node advertises it), every message
path a field of that topic's message type (with its type: numbers for plots and gauges, an
array of numbers for the index plots), the indicator's rules the CrackEstimate state
constants, and the split tree must place each configured panel exactly once.
"""
import json
from pathlib import Path

import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

from gear_foxglove.channels import BRIDGED_TOPICS  # noqa: E402
from gear_foxglove.layout import STATES, layout_text  # noqa: E402
from gear_msgs_py.topics import resolved  # noqa: E402
from gear_msgs_py.tsa_snapshot import STATUS_OK  # noqa: E402
from gear_msgs_py.typestore import CRACK_ESTIMATE, gear_typestore  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
LAYOUT = REPO / 'dashboards' / 'gear_rig.foxglove.json'
NUMERIC = {'bool', 'byte', 'char', 'int8', 'uint8', 'int16', 'uint16', 'int32', 'uint32',
           'int64', 'uint64', 'float32', 'float64'}
PANEL_TYPES = {'DiagnosticSummary', 'DiagnosticStatusPanel', 'Indicator', 'Gauge', 'Plot'}
TOPIC_TYPES = {resolved(b.topic): b.typename for b in BRIDGED_TOPICS}


def field_type(typename: str, fields: list[str]) -> tuple[str, bool]:
    """(leaf base type, is a sequence/array) of ``typename``.``fields``; KeyError if absent."""
    store = gear_typestore()
    for i, name in enumerate(fields):
        kind, desc = dict(store.fielddefs[typename][1])[name]
        if kind.name == 'NAME':
            typename = desc
            continue
        if kind.name in ('SEQUENCE', 'ARRAY'):
            assert i == len(fields) - 1, f'{name}: indexing into arrays is not used here'
            return desc[0][1][0], True
        assert i == len(fields) - 1, f'{name} is a {desc[0]}, not a message'
        return desc[0], False
    return typename, False


def split_path(path: str) -> tuple[str, list[str]]:
    """A message path ``/topic{filter}.field.sub`` as (topic, fields), the topic one we publish.

    Each filter ``{a.b==value}`` on the topic's message must name a numeric field of it.
    """
    head, _, rest = path.partition('.') if '{' not in path else path.partition('}.')
    topic, *filters = head.split('{')
    assert topic in TOPIC_TYPES, f'{path}: {topic} is not a topic of the suite'
    for f in filters:
        field, _, value = f.rstrip('}').partition('==')
        base, is_array = field_type(TOPIC_TYPES[topic], field.split('.'))
        assert base in NUMERIC and not is_array, f'{path}: filter on a {base}'
        assert value.lstrip('-').isdigit(), path
    return topic, rest.split('.') if rest else []


def leaves(tree):
    if isinstance(tree, str):
        return [tree]
    assert set(tree) == {'direction', 'first', 'second', 'splitPercentage'}, tree
    assert tree['direction'] in ('row', 'column') and 0 < tree['splitPercentage'] < 100
    return leaves(tree['first']) + leaves(tree['second'])


@pytest.fixture(scope='module')
def layout():
    return json.loads(LAYOUT.read_text())


def test_shipped_layout_is_the_generators():
    assert LAYOUT.read_text() == layout_text(), (
        'dashboards/gear_rig.foxglove.json is out of date: run '
        'python -m gear_foxglove.layout dashboards/gear_rig.foxglove.json')


def test_every_panel_is_placed_once_and_of_a_known_type(layout):
    placed = leaves(layout['layout'])
    assert sorted(placed) == sorted(layout['configById']), placed
    assert {pid.split('!')[0] for pid in placed} <= PANEL_TYPES


def test_every_message_path_is_a_field_of_its_topics_type(layout):
    checked = 0
    for pid, config in layout['configById'].items():
        kind = pid.split('!')[0]
        if kind in ('DiagnosticSummary', 'DiagnosticStatusPanel'):
            assert TOPIC_TYPES[config['topicToRender']] == 'diagnostic_msgs/msg/DiagnosticArray'
            checked += 1
            continue
        paths = [config['path']] if 'path' in config else [s['value'] for s in config['paths']]
        for path in paths:
            topic, fields = split_path(path)
            base, is_array = field_type(TOPIC_TYPES[topic], fields)
            assert base in NUMERIC, f'{pid}: {path} is a {base}'
            assert is_array == (config.get('xAxisVal') == 'index'), f'{pid}: {path}'
            checked += 1
    assert checked >= 15


def test_the_issues_panels_are_there(layout):
    """Diagnostics summary and detail, state, depth gauge and time plot, index plots."""
    cfg = layout['configById']
    kinds = [pid.split('!')[0] for pid in cfg]
    assert {'DiagnosticSummary', 'DiagnosticStatusPanel', 'Indicator', 'Gauge'} <= set(kinds)
    gauge = next(c for pid, c in cfg.items() if pid.startswith('Gauge!'))
    assert gauge['path'] == '/gear/crack.depth_ratio'
    assert (gauge['minValue'], gauge['maxValue']) == (0, 1)  # depth ratio: 0 .. critical depth
    time_paths = {s['value'] for c in cfg.values() if c.get('xAxisVal') == 'timestamp'
                  for s in c['paths']}
    assert '/gear/crack.depth_ratio' in time_paths
    index_paths = {s['value'] for c in cfg.values() if c.get('xAxisVal') == 'index'
                   for s in c['paths']}
    # The TSA's only when usable (empty values while COLLECTING or FAULT, issue 14).
    assert index_paths == {f'/gear/tsa{{context.status=={STATUS_OK}}}.values',
                           '/gear/moving_average.values'}


def test_state_indicator_rules_are_the_messages_constants(layout):
    indicator = next(c for pid, c in layout['configById'].items() if pid.startswith('Indicator!'))
    assert indicator['path'] == '/gear/crack.state'
    consts = {name: value for name, _, value in gear_typestore().fielddefs[CRACK_ESTIMATE][0]}
    rules = {r['label']: int(r['rawValue']) for r in indicator['rules']}
    assert rules == {label: consts[label] for _, label, _ in STATES}
    assert set(rules) == {'COLLECTING', 'HEALTHY', 'CRACK', 'FAULT'}


def test_a_namespaced_layout_names_that_rigs_topics():
    rig_a = json.loads(layout_text('/rig_a'))
    paths = [c.get('path') or c.get('topicToRender') or c['paths'][0]['value']
             for c in rig_a['configById'].values()]
    assert all(p.startswith(('/rig_a/gear/', '/diagnostics')) for p in paths), paths


PLOTJUGGLER = REPO / 'dashboards' / 'gear_crack.plotjuggler.xml'


def test_plotjuggler_layout_is_the_generators_and_plots_crack_estimate_numbers():
    import xml.etree.ElementTree as ET

    from gear_foxglove.plotjuggler import plotjuggler_layout

    text = PLOTJUGGLER.read_text()
    assert text == plotjuggler_layout(), (
        'dashboards/gear_crack.plotjuggler.xml is out of date: run '
        'python -m gear_foxglove.plotjuggler dashboards/gear_crack.plotjuggler.xml')
    root = ET.fromstring(text)
    curves = [c.get('name') for c in root.iter('curve')]
    assert len(curves) >= 10
    for name in curves:
        topic, _, field = name.rpartition('/')
        assert topic == '/gear/crack', name
        base, is_array = field_type(CRACK_ESTIMATE, [field])
        assert base in NUMERIC and not is_array, name
    subscriber = root.find("Plugins/plugin[@ID='ROS2 Topic Subscriber']")
    assert subscriber.find('selected_topics').get('value') == '/gear/crack'
    assert '/rig_a/gear/crack/depth_ratio' in plotjuggler_layout('/rig_a')

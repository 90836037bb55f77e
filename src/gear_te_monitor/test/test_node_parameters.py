"""Parameter files in both layouts (issue 14 item 3): each row reaches the node that owns it.

Real processes on the test's own ROS domain (conftest): ``monitor`` with a ``monitor:`` or
``/**`` section, ``te_tsa`` + ``diagnoser`` from one file with a section each and ``/**``
shared rows, and the shipped ``config/*.yaml`` in their nodes. A row a node does not own is
one WARN line naming it (rclpy alone drops it silently), never silence.
"""
from pathlib import Path
import re

import pytest
import yaml

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

from ros_params import get_parameters  # noqa: E402 (tests/tools, on sys.path by conftest)

from gear_te_monitor.node_parameters import (  # noqa: E402
    DIAGNOSER_PARAMETERS,
    TE_TSA_PARAMETERS,
    monitor_parameters,
)

REPO = Path(__file__).resolve().parents[3]
SHARE = REPO / 'install' / 'gear_te_monitor' / 'share' / 'gear_te_monitor' / 'config'
RIG = REPO / 'install' / 'gear_rig' / 'share' / 'gear_rig' / 'rigs' / 'table1.yaml'


def params_file(path: Path, sections: dict) -> Path:
    """Write a ROS parameter file: {section: {name: value}}."""
    path.write_text(yaml.safe_dump({k: {'ros__parameters': v} for k, v in sections.items()}))
    return path


def ignored_line(err: str, node: str) -> str | None:
    """The WARN line of ``node`` naming the overrides it ignores, if any."""
    m = re.search(rf'\[WARN\].*\[{node}\]: ignored, not parameters of {node}: (.*)', err)
    return m.group(1) if m else None


def logged(err: str, node: str, text: str) -> bool:
    """Whether ``node``'s logger wrote ``text`` (rcutils' ``[level] [time] [name]: text``)."""
    return any(f'[{node}]: ' in ln and text in ln for ln in err.splitlines())


@pytest.mark.parametrize('section', ['monitor', '/**'])
def test_monitor_params_file_routes_each_row_to_its_owner(processes, ros_node, tmp_path,
                                                           section):
    f = params_file(tmp_path / 'monitor.yaml', {section: {
        'revolutions': 4, 'update_every': 2,                          # te_tsa's (both)
        'detect_sigma': 7.5, 'history_db': '', 'build_curves': False,  # diagnoser's
        'no_such_parameter': 3}})
    proc = processes.node('gear_te_monitor', 'monitor', '--ros-args', '--params-file', f)
    names = ['revolutions', 'update_every', 'detect_sigma', 'history_db', 'build_curves']
    assert get_parameters(ros_node, '/monitor', names) == {
        'revolutions': 4, 'update_every': 2, 'detect_sigma': 7.5, 'history_db': '',
        'build_curves': False}
    # The diagnoser's copy of its rows (update_every is not one of them).
    assert get_parameters(ros_node, '/monitor_diagnoser', [n for n in names if n in
                                                            DIAGNOSER_PARAMETERS]) == {
        'revolutions': 4, 'detect_sigma': 7.5, 'history_db': '', 'build_curves': False}
    rc, _, err = processes.stop(proc)
    assert rc == 0, err
    assert logged(err, 'monitor', 'averaging 4 revolutions'), err           # te_tsa stage
    assert logged(err, 'monitor_diagnoser', "history off (history_db '')"), err  # diagnoser
    assert ignored_line(err, 'monitor') == 'no_such_parameter (see --help)', err
    assert ignored_line(err, 'monitor_diagnoser') is None, err  # routed, not its own file
    assert '[ERROR]' not in err, err


def test_two_processes_take_their_own_sections_and_the_shared_rows(processes, ros_node,
                                                                    tmp_path):
    f = params_file(tmp_path / 'two.yaml', {
        '/**': {'rig': str(RIG), 'stale_timeout_s': 2.5},
        'te_tsa': {'revolutions': 4, 'update_every': 2, 'max_pulse_loss': 0.02,
                   'detect_sigma': 9.0},  # the diagnoser's, in the wrong section
        'diagnoser': {'revolutions': 4, 'detect_sigma': 7.5, 'history_db': '',
                      'build_curves': False}})
    te = processes.node('gear_te_monitor', 'te_tsa', '--ros-args', '--params-file', f)
    dg = processes.node('gear_te_monitor', 'diagnoser', '--ros-args', '--params-file', f)
    assert get_parameters(ros_node, '/te_tsa', ['rig', 'stale_timeout_s', 'revolutions',
                                                'update_every', 'max_pulse_loss']) == {
        'rig': str(RIG), 'stale_timeout_s': 2.5, 'revolutions': 4, 'update_every': 2,
        'max_pulse_loss': 0.02}
    assert get_parameters(ros_node, '/diagnoser', ['rig', 'stale_timeout_s', 'revolutions',
                                                   'detect_sigma', 'history_db']) == {
        'rig': str(RIG), 'stale_timeout_s': 2.5, 'revolutions': 4, 'detect_sigma': 7.5,
        'history_db': ''}
    rc_dg, _, err_dg = processes.stop(dg)
    rc_te, _, err_te = processes.stop(te)
    assert rc_te == rc_dg == 0, (err_te, err_dg)
    assert logged(err_te, 'te_tsa', 'averaging 4 revolutions'), err_te
    assert logged(err_dg, 'diagnoser', "history off (history_db '')"), err_dg
    assert ignored_line(err_te, 'te_tsa') == "detect_sigma (diagnoser's) (see --help)", err_te
    assert ignored_line(err_dg, 'diagnoser') is None, err_dg


@pytest.mark.parametrize('exe,table', [('monitor', tuple(monitor_parameters())),
                                       ('te_tsa', TE_TSA_PARAMETERS),
                                       ('diagnoser', DIAGNOSER_PARAMETERS)])
def test_shipped_config_file_loads_in_its_node(processes, ros_node, exe, table):
    path = SHARE / f'{exe}.yaml'
    values = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    assert set(values) == set(table), path
    # No curve simulation in a test: build_curves off after the file (a later -p wins).
    extra = ['-p', 'build_curves:=false'] if 'build_curves' in table else []
    proc = processes.node('gear_te_monitor', exe, '--ros-args', '--params-file', path, *extra)
    got = get_parameters(ros_node, f'/{exe}', list(table))
    assert got == {**values, **({'build_curves': False} if extra else {})}
    rc, _, err = processes.stop(proc)
    assert rc == 0, err
    assert '[ERROR]' not in err and '[WARN]' not in err, err


@pytest.mark.parametrize('exe,table', [('monitor', tuple(monitor_parameters())),
                                       ('te_tsa', TE_TSA_PARAMETERS),
                                       ('diagnoser', DIAGNOSER_PARAMETERS)])
def test_readme_parameter_table_names_each_nodes_own(exe, table):
    # README "Node parameters": the row of each node names exactly what it declares.
    text = (REPO / 'README.md').read_text()
    row = next(ln for ln in text.splitlines() if ln.startswith(f'| `{exe}` |'))
    named = set(re.findall(r'`([a-z][a-z0-9_]*)`', row.split('|')[2]))
    assert named - {'default', 'te_tsa', 'diagnoser'} == set(table), row


def test_a_renamed_monitor_keeps_its_diagnoser_apart(ros_domain):
    # A global -r __node:=x renames every node of the process: the composed diagnoser must
    # not become a second x (two nodes of one name share their parameter services).
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from gear_te_monitor.monitor_node import MonitorNode

    ctx = Context()
    rclpy.init(args=['--ros-args', '-r', '__node:=mon', '-r', '__ns:=/rig_r',
                     '-p', 'detect_sigma:=7.5'], context=ctx, domain_id=ros_domain)
    try:
        node = MonitorNode(context=ctx, parameter_overrides=[
            Parameter('build_curves', value=False), Parameter('history_db', value='')])
        assert node.get_fully_qualified_name() == '/rig_r/mon'
        assert node.diagnoser.get_fully_qualified_name() == '/rig_r/mon_diagnoser'
        assert node.diagnoser.get_parameter('detect_sigma').value == 7.5
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize('exe', ['monitor', 'te_tsa', 'diagnoser'])
@pytest.mark.parametrize('value,needle', [
    (4.5, "expecting type 'INTEGER'"), (0, 'bad parameter revolutions: ')])
def test_a_bad_row_in_a_params_file_is_one_error_line_and_exit_2(processes, tmp_path, exe,
                                                                 value, needle):
    f = params_file(tmp_path / 'bad.yaml', {'/**': {'revolutions': value}})
    proc = processes.node('gear_te_monitor', exe, '--ros-args', '--params-file', f)
    proc.wait(60)  # it ends by itself
    rc, _, err = processes.stop(proc)
    errors = [ln for ln in err.splitlines() if '[ERROR]' in ln]
    assert rc == 2 and len(errors) == 1 and needle in errors[0], err

"""ROS habits (issue 12 items 4-5): namespaces, --help, parameter files, /diagnostics.

Real processes and real DDS on the test's own domain (conftest), every process stopped with
SIGINT/SIGTERM and waited for.
"""
from pathlib import Path
import subprocess
import time

import pytest
import yaml

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')

from ros_params import get_parameters  # noqa: E402 (tests/tools)

from gear_msgs_py.diagnosis import ESSENTIAL_KEYS, OK, WARN  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
NODES = {('gear_sim', 'sim'): 'gear_sim.sim_node',
         ('gear_encoder_bridge', 'replay'): 'gear_encoder_bridge.replay_node',
         ('gear_encoder_bridge', 'live'): 'gear_encoder_bridge.live_node',
         ('gear_te_monitor', 'monitor'): 'gear_te_monitor.monitor_node',
         ('gear_te_monitor', 'te_tsa'): 'gear_te_monitor.te_tsa_node',
         ('gear_te_monitor', 'diagnoser'): 'gear_te_monitor.diagnoser_node',
         ('gear_dashboard', 'dashboard'): 'gear_dashboard.dashboard_node',
         ('gear_dashboard', 'foxglove'): 'gear_foxglove.foxglove_node'}
CLIS = (('gear_sim', 'make_bag'), ('gear_te_monitor', 'diagnose'), ('gear_te_monitor', 'curves'),
        ('gear_te_monitor', 'estimate_depth'), ('gear_te_monitor', 'calibrate'),
        ('gear_te_monitor', 'history'))


def node_parameters(module: str) -> dict:
    """The parameter table a node declares (the one its ``--help`` prints)."""
    import importlib

    mod = importlib.import_module(module)
    for table in ('monitor_parameters', 'te_tsa_parameters', 'diagnoser_parameters'):
        if hasattr(mod, table):
            return getattr(mod, table)()
    if hasattr(mod, 'sim_parameters'):
        return mod._help_parameters()
    return mod.PARAMETERS


def config_file(pkg: str, name: str) -> Path:
    """A node's parameter file as installed (share/<pkg>/config/<name>.yaml)."""
    return REPO / 'install' / pkg / 'share' / pkg / 'config' / f'{name}.yaml'


@pytest.mark.parametrize('pkg,exe', [*NODES, *CLIS])
def test_help_prints_usage_and_exits_0_without_starting(pkg, exe, executable, ros_env):
    out = subprocess.run([str(executable(pkg, exe)), '--help'], env=ros_env, text=True,
                         capture_output=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith('usage:'), out.stdout[:200]
    # Nothing started: a node would log its start ("[INFO] ... monitor: ...") on stderr.
    assert '[INFO]' not in out.stderr and '[ERROR]' not in out.stderr, out.stderr
    if (pkg, exe) in NODES:
        from rclpy.parameter import Parameter

        table = node_parameters(NODES[pkg, exe])
        lines = out.stdout.splitlines()
        for name, (default, desc) in table.items():
            line = next((ln for ln in lines if ln.startswith(f'  {name} (')), None)
            assert line is not None, f'{name} missing from {exe} --help'
            assert desc.description in line
            if not isinstance(default, Parameter.Type):
                assert f'default {default!r}' in line, line
            for r in (*desc.floating_point_range, *desc.integer_range):
                assert f'{r.from_value:g}' in line or str(r.from_value) in line, line


@pytest.mark.parametrize('pkg,exe', list(NODES))
def test_config_file_holds_every_parameter_at_its_default(pkg, exe):
    from rclpy.parameter import Parameter

    path = config_file(pkg, exe)
    doc = yaml.safe_load(path.read_text())
    values = doc['/**']['ros__parameters']
    table = {n: d for n, (d, _) in node_parameters(NODES[pkg, exe]).items()
             if not isinstance(d, Parameter.Type)}  # no default: not in the file
    assert set(values) == set(table), path
    for name, default in table.items():
        assert values[name] == default and type(values[name]) is type(default), name


def test_aggregator_yaml_groups_the_suites_status_names():
    from gear_msgs_py.diagnosis import status_name

    doc = yaml.safe_load(config_file('gear_te_monitor', 'diagnostic_aggregator').read_text())
    params = doc['analyzers']['ros__parameters']
    prefixes = {a['path']: a['find_and_remove_prefix'][0] for a in params.values()
                if isinstance(a, dict)}
    for ns in ('/', '/rig_a'):
        assert status_name('g', ns).startswith(prefixes['Crack monitors'])
        assert status_name('live', ns, 'gear_encoder_bridge: ').startswith(
            prefixes['Encoder links'])
    assert all(a['type'] == 'diagnostic_aggregator/GenericAnalyzer'
               for a in params.values() if isinstance(a, dict))


def test_params_file_configures_a_namespaced_monitor(processes, ros_node, tmp_path,
                                                     curves_cache_dir):
    override = tmp_path / 'rig_p.yaml'
    override.write_text(yaml.safe_dump({'/rig_p/monitor': {'ros__parameters': {
        'revolutions': 4, 'stale_timeout_s': 2.5, 'curves_cache': str(curves_cache_dir)}}}))
    processes.node('gear_te_monitor', 'monitor', '--ros-args', '-r', '__ns:=/rig_p',
                   '--params-file', config_file('gear_te_monitor', 'monitor'),
                   '--params-file', override)
    got = get_parameters(ros_node, '/rig_p/monitor',
                         ['revolutions', 'stale_timeout_s', 'max_update_hz', 'detect_sigma'])
    # The node-specific file wins over the shipped /** one where both set a value.
    assert got == {'revolutions': 4, 'stale_timeout_s': 2.5, 'max_update_hz': 20.0,
                   'detect_sigma': 6.0}


class RigListener:
    """Everything a rig's monitor publishes, from the test node (root namespace)."""

    def __init__(self, ros_node, namespaces):
        from diagnostic_msgs.msg import DiagnosticArray
        from gear_msgs.msg import CrackEstimate

        from gear_msgs_py.diagnosis import parse_status
        from gear_msgs_py.estimate import crack_estimate_from_msg
        from gear_msgs_py.topics import (
            CRACK_QOS,
            CRACK_TOPIC,
            DIAGNOSIS_QOS,
            DIAGNOSIS_TOPIC,
            DIAGNOSTICS_TOPIC,
            resolved,
        )

        self.crack = {ns: [] for ns in (*namespaces, '/')}
        self.diagnosis = {ns: [] for ns in (*namespaces, '/')}
        self.diagnostics = []  # (arrival time, parsed status)
        for ns in self.crack:
            ros_node.create_subscription(
                CrackEstimate, resolved(CRACK_TOPIC, ns),
                lambda m, ns=ns: self.crack[ns].append(crack_estimate_from_msg(m)), CRACK_QOS)
            ros_node.create_subscription(
                DiagnosticArray, resolved(DIAGNOSIS_TOPIC, ns),
                lambda m, ns=ns: self.diagnosis[ns].extend(
                    (time.monotonic(), parse_status(s)) for s in m.status), DIAGNOSIS_QOS)
        ros_node.create_subscription(
            DiagnosticArray, DIAGNOSTICS_TOPIC,
            lambda m: self.diagnostics.extend(
                (time.monotonic(), parse_status(s)) for s in m.status), DIAGNOSIS_QOS)

    def settled(self, ns: str, level: int, n: int = 3) -> bool:
        """The last ``n`` /diagnostics statuses of ``ns`` have ``level`` and depth curves."""
        mine = [s for _, s in self.diagnostics if s['namespace'] == ns]
        return len(mine) >= n and all(
            s['level'] == level and s['values'].get('curves_ready') == 1 for s in mine[-n:])


def test_two_rigs_on_one_domain_each_under_its_namespace(processes, ros_node, curves_cache_dir):
    """rig_a (tooth 15 cracked, 0.8) and rig_b (healthy), one domain, one /diagnostics."""
    rigs = {'/rig_a': ('15', '0.8'), '/rig_b': ('15', '0.0')}
    seen = RigListener(ros_node, list(rigs))
    for ns in rigs:
        processes.node('gear_te_monitor', 'monitor', '--ros-args', '-r', f'__ns:={ns}',
                       '-p', f'curves_cache:={curves_cache_dir}')
    # The encoders start once this node hears each monitor (it publishes at least once a
    # second): the collecting phase lasts 0.6 s, less than discovery takes on a loaded machine.
    assert ros_node.spin_until(lambda: all(seen.diagnosis[ns] for ns in rigs), timeout=60)
    for ns, (tooth, depth) in rigs.items():
        processes.node('gear_sim', 'sim', '--ros-args', '-r', f'__ns:={ns}',
                       '-p', f'crack_tooth:={tooth}', '-p', f'crack_depth:={depth}',
                       '-p', f'seed:={len(ns) + ord(ns[-1])}')
    ok = ros_node.spin_until(lambda: seen.settled('/rig_a', WARN) and seen.settled('/rig_b', OK),
                             timeout=120)
    assert ok, [(s['name'], s['message']) for _, s in seen.diagnostics[-6:]]

    # Each monitor's outputs land under its own namespace, none in the root namespace.
    a, b = seen.crack['/rig_a'][-1], seen.crack['/rig_b'][-1]
    assert a.tooth_id == 15 and abs(a.depth_ratio - 0.8) <= 0.07, a
    assert b.tooth_id == 0 and b.state == 1, b  # HEALTHY
    assert not seen.crack['/'] and not seen.diagnosis['/']
    # /diagnostics shows both, with distinct names that carry the namespace.
    names = {s['namespace']: s['name'] for _, s in seen.diagnostics}
    assert names['/rig_a'] == 'gear_te_monitor: rezaei2021_table1 (/rig_a)'
    assert names['/rig_b'] == 'gear_te_monitor: rezaei2021_table1 (/rig_b)'
    # COLLECTING is level OK ("collecting k/10 revolutions"), never STALE.
    collecting = [s for ns in rigs for _, s in seen.diagnosis[ns]
                  if s['message'].startswith('collecting')]
    assert collecting and all(s['level'] == OK for s in collecting), collecting[:3]
    assert any('/10 revolutions' in s['message'] for s in collecting)

    # Rate contract: /diagnostics once a second per rig with the essential KeyValues, while
    # /gear/diagnosis carries every update (a revolution is 60 ms at 1000 rpm).
    window = 6.0
    n0 = {ns: len(seen.diagnosis[ns]) for ns in rigs}
    t0 = time.monotonic()
    ros_node.spin_until(lambda: False, timeout=window)
    t1 = time.monotonic()
    for ns in rigs:
        diags = [s for t, s in seen.diagnostics if t0 <= t < t1 and s['namespace'] == ns]
        assert 0.5 * window <= len(diags) <= 1.5 * window + 1, (ns, len(diags))
        assert all(set(s['values']) <= set(ESSENTIAL_KEYS) for s in diags)
        assert {'state', 'tooth_id', 'depth_ratio', 'revolutions'} <= set(diags[-1]['values'])
        updates = len(seen.diagnosis[ns]) - n0[ns]
        assert updates >= 2 * len(diags), (ns, updates, len(diags))


def test_encoder_stamps_share_the_nodes_clock_and_rig_time_stays_in_rig_stamp(
        processes, ros_node):
    from gear_msgs.msg import EncoderIntervals

    from gear_msgs_py.codecs import time_to_stamp
    from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS

    got = []
    ros_node.create_subscription(
        EncoderIntervals, ENCODER_TOPICS['pinion'],
        lambda m: got.append((time.time(), time_to_stamp(m.header.stamp),
                              time_to_stamp(m.rig_stamp), float(sum(m.intervals)))),
        ENCODER_QOS)
    processes.node('gear_sim', 'sim', '--ros-args', '-p', 'rate:=2.0')
    assert ros_node.spin_until(lambda: len(got) >= 20, timeout=60)
    for received, header, _, _ in got:
        # Wall time, like every other stamp (not 1970): published before it was received,
        # and within a few seconds of it on a busy machine.
        assert 0.0 <= received - header < 5.0, (received, header)
    rig = [g[2] for g in got]
    # Model time starts at 0 and is continuous: each batch starts where the last one ended
    # (to the stamps' resolution: each is rounded to the nanosecond, +-0.5 ns).
    assert 0.0 <= rig[0] < 60.0
    for (_, _, t0, span), t1 in zip(got, rig[1:]):
        assert t1 == pytest.approx(t0 + span, abs=1.01e-9)

"""``dashboard`` node: the live browser dashboard on http://127.0.0.1:8080 (issue 12 item 1).

Finds every monitored rig on ``/diagnostics`` (each monitor's status name carries its
namespace, gear_msgs_py.diagnosis.status_name) or from the ``rigs`` parameter, subscribes to
that rig's ``gear/crack``, ``gear/diagnosis``, ``gear/tsa`` and ``gear/moving_average``, and
shows the rigs side by side: banner, pinion picture, depth trend, TSA and moving average with
the zone and the thresholds, speed, pulse loss and the encoder link. The node only decodes
messages into :class:`gear_dashboard.rig_view.Rigs`; the page (:mod:`gear_dashboard.page`)
runs on the Bokeh server's own thread (:mod:`gear_dashboard.server`).
"""
from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from gear_msgs.msg import AngleSignal
from gear_msgs.msg import CrackEstimate as CrackEstimateMsg
from rclpy.node import Node

from gear_dashboard.page import make_document
from gear_dashboard.pinion import pinion_outline
from gear_dashboard.rig_view import Rigs, Signal, link_from_status
from gear_dashboard.server import DashboardServer, HostError, PortInUse, check_host
from gear_msgs_py.codecs import angle_signal_angles_deg, angle_signal_values
from gear_msgs_py.diagnosis import STATUS_PREFIX, parse_status
from gear_msgs_py.estimate import crack_estimate_from_msg
from gear_msgs_py.topics import (
    CRACK_QOS,
    CRACK_TOPIC,
    DIAGNOSIS_QOS,
    DIAGNOSIS_TOPIC,
    DIAGNOSTICS_TOPIC,
    MOVING_AVERAGE_QOS,
    MOVING_AVERAGE_TOPIC,
    TSA_QOS,
    TSA_TOPIC,
    resolved,
)
from gear_rig.geometry import contact_zones
from gear_rig.rig import RigError, default_rig_path, load_rig
from gear_runtime.node_main import Parameters, declare_all, descriptor, run_node

BRIDGE_PREFIX = 'gear_encoder_bridge: '

PARAMETERS: Parameters = {
    'host': ('127.0.0.1', descriptor(
        'Listening address of the page; loopback by default, a non-loopback address also '
        'needs allow_remote:=true (the page has no login) and is logged', read_only=True)),
    'port': (8080, descriptor('TCP port of the page (0 = any free port, logged)',
                              read_only=True, int_range=(0, 65535))),
    'allow_remote': (False, descriptor(
        'Serve on a non-loopback host (asked for explicitly)', read_only=True)),
    'rig': ('', descriptor(
        'Rig file (YAML) for the pinion picture (teeth and contact zones); empty = the '
        "paper's Table 1 rig", read_only=True)),
    'rigs': (['/'], descriptor(
        'Namespaces of rigs to show from the start; more are found on /diagnostics',
        read_only=True)),
    'stale_after_s': (3.0, descriptor(
        'A rig whose monitor said nothing for this long shows STALE [s]', read_only=True,
        float_range=(0.1, 3600.0))),
    'poll_s': (0.1, descriptor(
        'How often each open page looks for new data [s]', read_only=True,
        float_range=(0.02, 10.0))),
}


class DashboardNode(Node):
    """Decodes the monitors' messages into the rig views and serves the page."""

    def __init__(self) -> None:
        super().__init__('dashboard')
        declare_all(self, PARAMETERS)
        p = {n: self.get_parameter(n).value for n in PARAMETERS}
        remote = check_host(p['host'], bool(p['allow_remote']))
        rig = load_rig(p['rig'] or default_rig_path())
        self.rigs = Rigs(float(p['stale_after_s']))
        self._subscribed: set[str] = set()
        self._subs: list[Any] = []
        t0 = time.monotonic()
        build = make_document(self.rigs, pinion_outline(contact_zones(rig.geometry)),
                              time.monotonic, t0, float(p['poll_s']))
        self.server = DashboardServer(build, p['host'], int(p['port']), remote)
        self.server.start()
        if remote:
            self.get_logger().warning(f'serving on the non-loopback address {p["host"]}: '
                                      'anyone who can reach it sees the page (allow_remote)')
        self.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                 DIAGNOSIS_QOS)
        for ns in p['rigs']:
            if ns:
                self._watch('/' + ns.strip('/'))
        self.get_logger().info(f'dashboard: {self.server.url} (rig {rig.gearbox_name}, '
                               f'{rig.pinion.teeth} teeth)')

    def _watch(self, ns: str) -> None:
        """Subscribe to one rig's topics (once per namespace)."""
        if ns in self._subscribed:
            return
        self._subscribed.add(ns)
        with_ns = lambda f: (lambda msg: f(ns, msg))  # noqa: E731
        self._subs += [
            self.create_subscription(CrackEstimateMsg, resolved(CRACK_TOPIC, ns),
                                     with_ns(self._on_crack), CRACK_QOS),
            self.create_subscription(DiagnosticArray, resolved(DIAGNOSIS_TOPIC, ns),
                                     with_ns(self._on_diagnosis), DIAGNOSIS_QOS),
            self.create_subscription(AngleSignal, resolved(TSA_TOPIC, ns),
                                     with_ns(self._on_signal), TSA_QOS),
            self.create_subscription(AngleSignal, resolved(MOVING_AVERAGE_TOPIC, ns),
                                     with_ns(self._on_signal), MOVING_AVERAGE_QOS)]
        self.get_logger().info(f'watching the rig in {ns}')

    def _statuses(self, msg: DiagnosticArray) -> list[dict]:
        out = []
        for status in msg.status:
            try:
                out.append(parse_status(status))
            except ValueError as err:
                self.get_logger().warning(f'{status.name}: {err}', throttle_duration_sec=10.0)
        return out

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for s in self._statuses(msg):
            if s['name'].startswith(STATUS_PREFIX):
                self._watch(s['namespace'])
                self.rigs.update(s['namespace'], 'on_status', s, now)
            elif s['name'].startswith(BRIDGE_PREFIX):
                self.rigs.update(s['namespace'], 'on_link', link_from_status(s))

    def _on_diagnosis(self, ns: str, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for s in self._statuses(msg):
            if s['name'].startswith(STATUS_PREFIX):
                self.rigs.update(ns, 'on_status', s, now)

    def _on_crack(self, ns: str, msg: CrackEstimateMsg) -> None:
        try:
            est = crack_estimate_from_msg(msg)
            self.rigs.update(ns, 'on_crack', est, time.monotonic())
        except (KeyError, ValueError) as err:
            self.get_logger().warning(f'{ns} gear/crack: {err}', throttle_duration_sec=10.0)

    def _on_signal(self, ns: str, msg: AngleSignal) -> None:
        try:
            sig = Signal(angle_signal_angles_deg(msg), angle_signal_values(msg), msg.unit,
                         int(msg.revolutions))
            self.rigs.update(ns, 'on_signal', msg.name, sig, time.monotonic())
        except ValueError as err:
            self.get_logger().warning(f'{ns} {msg.name}: {err}', throttle_duration_sec=10.0)

    def stop(self) -> None:
        """Stop the page's server."""
        self.server.stop()


def main(args: list[str] | None = None) -> int:
    """Run the dashboard until Ctrl-C (Jazzy idiom, :mod:`gear_runtime.node_main`)."""
    return run_node(DashboardNode, 'dashboard', (RigError, HostError, PortInUse, OSError), args,
                    parameters=lambda: PARAMETERS, summary=__doc__.split('\n\n')[0])

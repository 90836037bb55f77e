"""The ``foxglove`` node: the suite's topics over the Foxglove WebSocket protocol.

Usage::

    ros2 run gear_dashboard foxglove                      # ws://127.0.0.1:8765
    ros2 run gear_dashboard foxglove --ros-args -r __ns:=/rig_a -p port:=8766
    ros2 run gear_dashboard foxglove --ros-args -p host:=0.0.0.0   # the network: logged

Then open Foxglove (or Lichtblick) -> Open connection -> Foxglove WebSocket ->
``ws://127.0.0.1:8765`` and load ``dashboards/gear_rig.foxglove.json``. On a real Jazzy
install the C++ ``foxglove_bridge`` does the same for every topic; this node is for machines
without it (README, "Foxglove").

Every topic of :data:`gear_foxglove.channels.BRIDGED_TOPICS` is advertised at start under
its resolved name (relative names in this node's namespace, so ``__ns`` moves a bridge with
its rig) with its ``ros2msg`` schema. A ROS subscription (raw: the CDR bytes go to the client
untouched, nothing is deserialised) exists only while a client watches the channel; for a
latched topic (``gear/crack``, ``gear/tsa``, ``gear/moving_average``) it is made anew when a
client joins, so the newcomer gets the latest value at once. Sending never blocks: the
SDK's per-client queue drops a slow client's oldest messages (``client_backlog``), so
neither the other clients nor the publishers wait for it.
"""
from __future__ import annotations

from functools import partial
import sys
from typing import Any

from rclpy.node import Node

from gear_foxglove.channels import (
    BRIDGED_TOPICS,
    BridgedTopic,
    FoxgloveConfigError,
    check_host,
    message_class,
)
from gear_foxglove.server import FoxgloveServer
from gear_runtime.node_main import descriptor, run_node

DEFAULT_PORT = 8765
SYNC_PERIOD_S = 0.1
"""How often the node matches its ROS subscriptions to the clients' subscriptions [s]."""

_descriptor = partial(descriptor, read_only=True)

PARAMETERS = {
    'host': ('127.0.0.1', _descriptor(
        'Address to listen on: an IP literal or localhost (default loopback only; another '
        'address, e.g. 0.0.0.0, serves the network and is logged at start)')),
    'port': (DEFAULT_PORT, _descriptor(
        'TCP port of the WebSocket server (0 = any free port, logged)', int_range=(0, 65535))),
    'client_backlog': (256, _descriptor(
        'Messages queued per client; a client that falls further behind loses its oldest '
        'messages (nobody else waits for it)', int_range=(1, 100_000))),
}

SUMMARY = ('Foxglove WebSocket bridge (foxglove-sdk): serves the gear/* topics and /diagnostics '
           'with their ros2msg schemas (cdr payloads) on ws://HOST:PORT.')


class FoxgloveNode(Node):
    """Serves :data:`BRIDGED_TOPICS` over the Foxglove WebSocket protocol (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('foxglove', **kwargs)
        for name, (default, desc) in PARAMETERS.items():
            self.declare_parameter(name, default, desc)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        if not check_host(p['host']):  # asked for explicitly (the default is loopback): said
            self.get_logger().warning(
                f'host {p["host"]} is not loopback: every machine that reaches this address '
                f'can watch the rig on port {p["port"]}')
        self.server = FoxgloveServer(p['host'], p['port'], p['client_backlog'])
        self._topics: dict[int, tuple[BridgedTopic, str]] = {}
        for bridged in BRIDGED_TOPICS:
            resolved = self.resolve_topic_name(bridged.topic)
            self._topics[self.server.advertise(resolved, bridged.typename)] = (bridged, resolved)
        self._subs: dict[int, tuple[Any, frozenset[int]]] = {}  # channel id -> (sub, clients)
        self._seen_version = -1
        self.forwarded = {resolved: 0 for _, resolved in self._topics.values()}
        self.create_timer(SYNC_PERIOD_S, self._sync)
        url = f'ws://{p["host"]}:{self.server.port}'
        self.get_logger().info(
            f'serving {url} (Foxglove WebSocket, foxglove.sdk.v1): '
            + ', '.join(sorted(self.forwarded)))

    def _sync(self) -> None:
        """Subscribe to the watched topics, unsubscribe from the others (timer)."""
        version = self.server.watchers.version
        if version == self._seen_version:
            return
        self._seen_version = version
        watched = self.server.watchers.watched()
        for cid in set(self._subs) - set(watched):
            self.destroy_subscription(self._subs.pop(cid)[0])
        for cid, clients in watched.items():
            bridged, resolved = self._topics[cid]
            old = self._subs.get(cid)
            if old is not None and (old[1] >= clients or not bridged.latched):
                self._subs[cid] = (old[0], clients)
                continue
            if old is not None:  # a newcomer on a latched topic: resubscribe for the latest
                self.destroy_subscription(old[0])
            sub = self.create_subscription(
                message_class(bridged.typename), resolved, partial(self._forward, resolved),
                bridged.qos, raw=True)
            self._subs[cid] = (sub, clients)

    def _forward(self, topic: str, data: bytes) -> None:
        """A raw ROS message in: its CDR bytes out to the channel's clients."""
        self.server.log(topic, data, self.get_clock().now().nanoseconds)
        self.forwarded[topic] += 1

    def stop(self) -> None:
        """Close the server (idempotent) and log what was forwarded."""
        server, self.server = self.server, None
        if server is None:
            return
        server.stop()
        if self.context.ok():
            sent = ', '.join(f'{t} {n}' for t, n in sorted(self.forwarded.items()) if n)
            self.get_logger().info(f'stopped; messages forwarded: {sent or "none"}')


def main(args: list[str] | None = None) -> int:
    """Run the foxglove node (Jazzy idiom, see :mod:`gear_runtime.node_main`); exit code."""
    return run_node(FoxgloveNode, 'foxglove', (FoxgloveConfigError,), args,
                    parameters=lambda: PARAMETERS, summary=SUMMARY)


if __name__ == '__main__':
    sys.exit(main())

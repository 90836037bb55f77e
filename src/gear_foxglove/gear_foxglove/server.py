"""The Foxglove WebSocket server of the bridge: foxglove-sdk channels and who watches them.

:class:`FoxgloveServer` starts the SDK's server (``foxglove.start_server``, protocol
``foxglove.sdk.v1``, the Foxglove WebSocket protocol under its current name) in its own
:class:`foxglove.Context`, advertises one channel per topic (``cdr`` payloads, ``ros2msg``
schemas) and forwards bytes to it. The SDK queues outgoing messages per client
(``message_backlog_size``) and drops the oldest data message of a client whose queue is
full, so a slow or stalled client loses messages itself while every other client, and the
publishers upstream, go on at full rate.

:class:`Watchers` is the server listener: it counts the clients subscribed to each channel
(called from the SDK's threads) so the node subscribes to a ROS topic only while somebody
watches it. No rclpy here.
"""
from __future__ import annotations

import threading
from typing import Any

from gear_foxglove.channels import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    FoxgloveConfigError,
    ros2msg_schema,
)

SERVER_NAME = 'gear_foxglove'


class Watchers:
    """Clients subscribed per channel id, updated from the SDK's threads (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._clients: dict[int, set[int]] = {}
        self.version = 0
        """Incremented on every change, so a poller sees that something changed."""

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """SDK callback: ``client`` subscribed to ``channel``."""
        with self._lock:
            self._clients.setdefault(channel.id, set()).add(client.id)
            self.version += 1

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """SDK callback: ``client`` unsubscribed from ``channel`` (or disconnected)."""
        with self._lock:
            self._clients.get(channel.id, set()).discard(client.id)
            self.version += 1

    def watched(self) -> dict[int, frozenset[int]]:
        """The clients subscribed now, per channel id (channels nobody watches left out)."""
        with self._lock:
            return {cid: frozenset(c) for cid, c in self._clients.items() if c}


class FoxgloveServer:
    """The SDK's WebSocket server with one ``cdr``/``ros2msg`` channel per topic.

    Args:
        host: Address to listen on (validated by :func:`gear_foxglove.channels.check_host`).
        port: TCP port; 0 takes a free one (:attr:`port` tells which).
        backlog: Outgoing messages queued per client before its oldest are dropped.

    Raises:
        FoxgloveConfigError: The port is in use or the address cannot be bound (one line).
    """

    def __init__(self, host: str, port: int, backlog: int) -> None:
        import foxglove

        self._foxglove = foxglove
        self.context = foxglove.Context()
        self.watchers = Watchers()
        try:
            self._server = foxglove.start_server(
                name=SERVER_NAME, host=host, port=port, context=self.context,
                server_listener=self.watchers, message_backlog_size=backlog)
        except RuntimeError as err:
            reason = str(err).removeprefix('FoxgloveError: ')
            if 'in use' in reason:
                raise FoxgloveConfigError(
                    f'port {port} on {host} is in use (another bridge or foxglove_bridge?): '
                    f'choose another with -p port:=N') from None
            raise FoxgloveConfigError(f'cannot listen on {host}:{port}: {reason}') from None
        self.port = self._server.port
        self._channels: dict[str, Any] = {}

    def advertise(self, topic: str, typename: str) -> int:
        """Add the channel ``topic`` (resolved ROS name) of type ``typename``; its id."""
        schema = self._foxglove.Schema(name=typename, encoding=SCHEMA_ENCODING,
                                       data=ros2msg_schema(typename).encode())
        channel = self._foxglove.Channel(topic, schema=schema, message_encoding=MESSAGE_ENCODING,
                                         context=self.context)
        self._channels[topic] = channel
        return channel.id()

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Send ``data`` (CDR bytes) on ``topic`` to every subscribed client (never blocks)."""
        self._channels[topic].log(data, log_time=log_time_ns)

    def stop(self) -> None:
        """Close every client connection and the listening socket."""
        for channel in self._channels.values():
            channel.close()
        self._server.stop()

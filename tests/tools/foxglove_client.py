"""A small Foxglove WebSocket protocol client for tests and benches (over ``websockets``).

It follows the protocol spec (foxglove/ws-protocol, ``docs/spec.md``): the server sends a
JSON ``serverInfo`` and ``advertise`` (channels: id, topic, encoding, schemaName,
schemaEncoding, schema); the client sends ``subscribe`` (subscription id -> channel id); data
arrives as binary frames: opcode 0x01, uint32 subscription id, uint64 log time [ns], payload
(all little-endian). foxglove-sdk servers speak it under the subprotocol name
``foxglove.sdk.v1`` (the same protocol, renamed); older servers under
``foxglove.websocket.v1``: both are offered.

Payloads of ``cdr`` channels with ``ros2msg`` schemas are decoded with a rosbags typestore
built from the advertised schema text alone (nothing from this workspace's ``.msg`` files),
which is what a Foxglove client does.
"""
from __future__ import annotations

from dataclasses import dataclass
import json
import re
import struct
import subprocess
import time
from typing import Any

SUBPROTOCOLS = ('foxglove.sdk.v1', 'foxglove.websocket.v1')
MESSAGE_DATA = 0x01
SERVING = re.compile(r'serving (ws://[^ ]+:\d+) ')


def bridge_url(proc: subprocess.Popen, timeout: float = 30.0) -> str:
    """The URL a ``foxglove`` node logs at start (read from its stderr, a text pipe).

    Start the node with ``-p port:=0`` (a free port) and read the port it took from here.
    """
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        seen.append(line)
        if m := SERVING.search(line):
            return m.group(1)
    raise AssertionError(f'no "serving ws://" line; rc {proc.poll()}: {"".join(seen)[-2000:]}')


@dataclass
class Message:
    """One data message: its channel's topic, the server's log time [ns] and the payload."""

    topic: str
    log_time_ns: int
    data: bytes
    received: float  # time.monotonic() at arrival [s]


class FoxgloveClient:
    """Connects, reads the advertisements, subscribes, receives and decodes messages."""

    def __init__(self, url: str, timeout: float = 10.0, max_queue: int | None = 16,
                 **connect_options: Any) -> None:
        from websockets.sync.client import connect

        self.ws = connect(url, subprotocols=list(SUBPROTOCOLS), open_timeout=timeout,
                          max_queue=max_queue, max_size=None, proxy=None, legacy=True,
                          **connect_options)
        self.subprotocol = self.ws.subprotocol
        self.server_info: dict = {}
        self.channels: dict[str, dict] = {}   # topic -> advertised channel
        self._subs: dict[int, str] = {}       # subscription id -> topic
        self._stores: dict[str, Any] = {}
        deadline = time.monotonic() + timeout
        while not self.server_info or not self.channels:
            self._handle(self.ws.recv(timeout=max(0.01, deadline - time.monotonic())))

    def _handle(self, frame: str | bytes) -> Message | None:
        if isinstance(frame, bytes):
            if frame[0] != MESSAGE_DATA:
                return None
            sub_id, log_time = struct.unpack_from('<IQ', frame, 1)
            return Message(self._subs[sub_id], log_time, frame[13:], time.monotonic())
        op = json.loads(frame)
        if op['op'] == 'serverInfo':
            self.server_info = op
        elif op['op'] == 'advertise':
            self.channels.update({ch['topic']: ch for ch in op['channels']})
        elif op['op'] == 'unadvertise':
            ids = set(op['channelIds'])
            self.channels = {t: ch for t, ch in self.channels.items() if ch['id'] not in ids}
        return None

    def subscribe(self, *topics: str) -> None:
        """Subscribe to ``topics`` (advertised names)."""
        subs = []
        for topic in topics:
            sub_id = len(self._subs) + 1
            self._subs[sub_id] = topic
            subs.append({'id': sub_id, 'channelId': self.channels[topic]['id']})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def receive(self, timeout: float) -> Message | None:
        """The next data message, or None after ``timeout`` seconds without one."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return None
            msg = self._handle(frame)
            if msg is not None:
                return msg
        return None

    def decode(self, msg: Message) -> Any:
        """The payload decoded with a typestore made from the channel's advertised schema."""
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        from gear_msgs_py.typestore import deserialize_cdr

        ch = self.channels[msg.topic]
        assert ch['encoding'] == 'cdr' and ch['schemaEncoding'] == 'ros2msg', ch
        name = ch['schemaName']
        if name not in self._stores:
            store = get_typestore(Stores.EMPTY)
            store.register(get_types_from_msg(ch['schema'], name))
            self._stores[name] = store
        return deserialize_cdr(msg.data, name, self._stores[name])

    def close(self) -> None:
        """Close the connection."""
        self.ws.close()

"""The SDK server wrapper driven by a protocol client.

Advertise, subscribe, data, a port in use, and a stalled client that costs the sender and the
other clients nothing.
"""
import socket
import time

from foxglove_client import FoxgloveClient  # tests/tools, on sys.path by conftest
import pytest

from gear_foxglove.channels import FoxgloveConfigError, ros2msg_schema
from gear_foxglove.server import FoxgloveServer
from gear_msgs_py.typestore import ANGLE_SIGNAL, CRACK_ESTIMATE, gear_typestore


@pytest.fixture
def server():
    srv = FoxgloveServer('127.0.0.1', 0, backlog=32)
    srv.advertise('/gear/crack', CRACK_ESTIMATE)
    srv.advertise('/gear/tsa', ANGLE_SIGNAL)
    yield srv
    srv.stop()


def crack_bytes(tooth: int) -> bytes:
    store = gear_typestore()
    cls = store.types[CRACK_ESTIMATE]
    names = [n for n, _ in store.fielddefs[CRACK_ESTIMATE][1]]
    values = {n: 0 for n in names}
    values['header'] = store.types['std_msgs/msg/Header'](
        stamp=store.types['builtin_interfaces/msg/Time'](sec=1, nanosec=2), frame_id='')
    values.update(state=2, tooth_id=tooth, depth_ratio=0.8)
    return bytes(store.serialize_cdr(cls(**values), CRACK_ESTIMATE))


def until(predicate, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


def test_client_sees_schemas_subscribes_and_decodes(server):
    client = FoxgloveClient(f'ws://127.0.0.1:{server.port}')
    try:
        assert client.subprotocol in ('foxglove.sdk.v1', 'foxglove.websocket.v1')
        ch = client.channels['/gear/crack']
        assert (ch['encoding'], ch['schemaEncoding'], ch['schemaName']) == (
            'cdr', 'ros2msg', CRACK_ESTIMATE)
        assert ch['schema'] == ros2msg_schema(CRACK_ESTIMATE)
        assert server.watchers.watched() == {}
        client.subscribe('/gear/crack')
        assert until(lambda: len(server.watchers.watched()) == 1)
        server.log('/gear/tsa', b'not watched', 1)  # nobody subscribed: not sent
        server.log('/gear/crack', crack_bytes(15), 123_456_789)
        msg = client.receive(timeout=5.0)
        assert msg is not None and msg.topic == '/gear/crack' and msg.log_time_ns == 123_456_789
        decoded = client.decode(msg)
        assert (decoded.state, decoded.tooth_id, decoded.depth_ratio) == (2, 15, 0.8)
        assert client.receive(timeout=0.3) is None
    finally:
        client.close()
    assert until(lambda: server.watchers.watched() == {})  # a disconnect unsubscribes


def test_port_in_use_is_one_line_naming_it():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(FoxgloveConfigError) as err:
            FoxgloveServer('127.0.0.1', port, backlog=8)
    text = str(err.value)
    assert f'port {port} on 127.0.0.1 is in use' in text and '\n' not in text


def test_a_stalled_client_neither_blocks_the_sender_nor_starves_another_client(server):
    """A client that reads nothing slows neither log() nor the other client.

    The healthy client gets (nearly) every message, the stalled one only what fits its
    backlog and socket buffers (its oldest were dropped).
    """
    stalled = FoxgloveClient(f'ws://127.0.0.1:{server.port}', max_queue=1)
    healthy = FoxgloveClient(f'ws://127.0.0.1:{server.port}')
    try:
        for c in (stalled, healthy):
            c.subscribe('/gear/tsa')
        assert until(lambda: len(next(iter(server.watchers.watched().values()), ())) == 2)
        payload = b'\x00\x01\x00\x00' + bytes(256 * 1024)  # a large AngleSignal-sized frame
        n = 400  # 100 MB to the stalled client: far beyond any socket buffer
        got = []
        for i in range(n):  # a send that waited for the stalled client would never return
            server.log('/gear/tsa', payload, i)
            while (m := healthy.receive(timeout=0.0005)) is not None:
                got.append(m.log_time_ns)
        while (m := healthy.receive(timeout=2.0)) is not None:
            got.append(m.log_time_ns)
        # The healthy client reads as fast as it can: it loses at most its own backlog's
        # worth when it falls behind, never because the other client stalls.
        assert len(got) >= n - 32 and got == sorted(got), (len(got), n)
        stalled_got = 0
        while stalled.receive(timeout=0.5) is not None:
            stalled_got += 1
        assert stalled_got < n / 2, stalled_got  # it lost messages, the others did not
    finally:
        stalled.close()
        healthy.close()

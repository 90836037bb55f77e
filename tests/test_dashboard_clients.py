"""A stalled or vanished page costs a live page nothing (issue 12, bad input).

The dashboard node runs as a process; this test's own node publishes what a monitor
publishes per update (tests/tools/fake_monitor) at 20 updates/s. Two bad clients: a Bokeh
session whose websocket is never read (a stalled browser or network: small receive buffer,
the server's writes back up) and one that connects and vanishes without a close. A real
headless Chromium page must go on showing the updates within the latency target (0.5 s).
"""
import fcntl
import socket
import struct
import termios
import time

from browser_page import read_page, wait_http  # tests/tools (conftest)
from fake_monitor import WATCH_JS, FakeMonitor
from free_port import free_port
import numpy as np
import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')


def bokeh_session_socket(port: int) -> object:
    """A websocket Bokeh session on the page that this side never reads."""
    websocket = pytest.importorskip('websocket', reason='websocket-client is not installed')
    from bokeh.util.token import generate_jwt_token, generate_session_id

    token = generate_jwt_token(generate_session_id())
    return websocket.create_connection(
        f'ws://127.0.0.1:{port}/ws', subprotocols=['bokeh', token],
        origin=f'http://127.0.0.1:{port}', sockopt=((socket.SOL_SOCKET, socket.SO_RCVBUF, 4096),))


def unread_bytes(ws: object) -> int:
    """Bytes waiting in the socket's receive queue (sent by the server, never read)."""
    buf = fcntl.ioctl(ws.sock.fileno(), termios.FIONREAD, struct.pack('i', 0))
    return struct.unpack('i', buf)[0]


def test_a_stalled_and_a_vanished_client_do_not_slow_a_live_page(processes, ros_node,
                                                                 browser):
    port = free_port()
    url = f'http://127.0.0.1:{port}/'
    dash = processes.node('gear_dashboard', 'dashboard', '--ros-args', '-p', f'port:={port}')
    fake = FakeMonitor(ros_node)
    wait_http(url)
    stalled = bokeh_session_socket(port)
    vanished = bokeh_session_socket(port)
    vanished.sock.close()  # gone without a websocket close
    browser.get(url)
    ok = ros_node.spin_until(lambda: fake.publish() and read_page(browser) is not None, 30)
    assert ok, 'the page never showed the rig'
    browser.execute_script(WATCH_JS, '/')
    first = fake.count + 1
    t0 = time.monotonic()
    next_t = t0
    while time.monotonic() - t0 < 8.0:
        fake.publish()
        next_t += 0.05
        ros_node.spin_until(lambda t=next_t: time.monotonic() >= t, 1.0)
    time.sleep(1.0)
    seen = browser.execute_script('return window.__seen;')
    lat = np.array([seen[str(n)] - fake.sent[n] for n in range(first, fake.count + 1)
                    if str(n) in seen])
    assert dash.poll() is None, 'the dashboard died'
    # The stalled session was sent data it never read, so its connection really backed up.
    assert unread_bytes(stalled) > 0
    # The live page: at least one update in four shown (it draws the latest every 0.1 s),
    # and each within the 0.5 s target (median; p95 within twice that on a loaded machine).
    assert lat.size >= 0.25 * (fake.count + 1 - first), (lat.size, fake.count + 1 - first)
    assert np.median(lat) <= 0.5 and np.percentile(lat, 95) <= 1.0, np.percentile(lat, [50, 95])
    stalled.sock.close()

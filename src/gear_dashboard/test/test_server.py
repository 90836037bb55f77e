"""The dashboard's server: loopback by default, a taken port is one line."""
from __future__ import annotations

import socket
import urllib.request

import pytest

from gear_dashboard.server import DashboardServer, HostError, PortInUse, check_host


def test_loopback_by_default_and_remote_only_when_asked() -> None:
    assert check_host('127.0.0.1', False) is False
    assert check_host('localhost', False) is False
    assert check_host('::1', False) is False
    with pytest.raises(HostError, match='allow_remote'):
        check_host('0.0.0.0', False)
    assert check_host('0.0.0.0', True) is True
    with pytest.raises(HostError, match='not an IP address'):
        check_host('rig-pc.local', True)


def _build(doc) -> None:  # noqa: ANN001 - a Bokeh Document
    from bokeh.models import Div

    doc.add_root(Div(text='hello'))


def test_serves_bokehjs_locally_and_a_taken_port_is_one_line() -> None:
    server = DashboardServer(_build, '127.0.0.1', 0)
    server.start()
    try:
        with urllib.request.urlopen(server.url, timeout=10) as r:
            page = r.read().decode()
        assert '/static/js/bokeh.min.js' in page and 'cdn' not in page.lower()
        with urllib.request.urlopen(server.url + 'static/js/bokeh.min.js', timeout=10) as r:
            assert r.status == 200 and len(r.read()) > 100_000
        other = DashboardServer(_build, '127.0.0.1', server.port)
        with pytest.raises(PortInUse) as err:
            other.start()
        assert str(err.value) == (f'port {server.port} on 127.0.0.1 is in use (another '
                                  'dashboard? choose one with -p port:=N)')
    finally:
        server.stop()
    with socket.socket() as s:  # stopped: nobody listens on the port any more
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(('127.0.0.1', server.port))

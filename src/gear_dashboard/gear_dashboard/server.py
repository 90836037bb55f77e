"""The Bokeh server of the dashboard, on its own thread and event loop.

Bokeh's server (tornado) serves the page and BokehJS from the installed ``bokeh`` wheel
(``/static``), so the page needs no internet. It runs on a thread of its own so the ROS
executor and the page never wait for each other; the only shared state is
:class:`gear_dashboard.rig_view.Rigs` behind its lock.
"""
from __future__ import annotations

import asyncio
from collections.abc import Callable
import ipaddress
import queue
import threading

from bokeh.application import Application
from bokeh.application.handlers.function import FunctionHandler
from bokeh.document import Document


class HostError(ValueError):
    """A host that is not loopback without allow_remote, or not an address."""


def check_host(host: str, allow_remote: bool) -> bool:
    """Validate the listening address; True when it is not loopback (the node logs that).

    Raises:
        HostError: For a name that is not an IP address or ``localhost``, or for a
            non-loopback address without ``allow_remote`` (the page has no login).
    """
    if host == 'localhost':
        return False
    try:
        addr = ipaddress.ip_address(host)
    except ValueError:
        raise HostError(f'host {host!r}: not an IP address (e.g. 127.0.0.1)') from None
    if addr.is_loopback:
        return False
    if not allow_remote:
        raise HostError(f'host {host}: not a loopback address; the page has no login, so '
                        'serving it to the network needs allow_remote:=true')
    return True


class PortInUse(OSError):
    """The dashboard's port is taken."""


class DashboardServer:
    """A Bokeh server for one application function on ``host:port``, in a thread.

    Args:
        build: The Bokeh application function (:func:`gear_dashboard.page.make_document`).
        host: Listening address.
        port: TCP port (0 = any free port; :attr:`port` tells which).
        remote: Accept browsers from any origin (a non-loopback host).
    """

    def __init__(self, build: Callable[[Document], None], host: str, port: int,
                 remote: bool = False) -> None:
        self._build = build
        self.host = host
        self.port = port
        self._remote = remote
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address."""
        host = f'[{self.host}]' if ':' in self.host else self.host
        return f'http://{host}:{self.port}/'

    def start(self, timeout_s: float = 30.0) -> None:
        """Bind and serve; returns once listening.

        Raises:
            PortInUse: The port is taken (one line naming host and port).
        """
        ready: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._run, args=(ready,), daemon=True,
                                        name='dashboard-http')
        self._thread.start()
        result = ready.get(timeout=timeout_s)
        if isinstance(result, BaseException):
            self._thread.join(5.0)
            if isinstance(result, OSError) and result.errno in (98, 48, 10048):
                raise PortInUse(f'port {self.port} on {self.host} is in use '
                                '(another dashboard? choose one with -p port:=N)') from None
            raise result

    def _run(self, ready: queue.Queue) -> None:
        from bokeh.server.server import Server
        from tornado.ioloop import IOLoop

        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        self._loop = loop
        try:
            origins = ['*'] if self._remote else sorted({f'{h}:{self.port}' for h in (
                'localhost', '127.0.0.1', self.host) if ':' not in h})
            server = Server({'/': Application(FunctionHandler(self._build))},
                            io_loop=IOLoop.current(), address=self.host, port=self.port,
                            allow_websocket_origin=origins if self.port else ['*'],
                            check_unused_sessions_milliseconds=2000,
                            unused_session_lifetime_milliseconds=5000)
            server.start()
        except BaseException as err:  # noqa: BLE001 - handed to start(), which raises it
            ready.put(err)
            loop.close()
            return
        self._server = server
        self.port = server.port
        ready.put(True)
        try:
            loop.run_forever()
        finally:
            server.stop()
            loop.close()

    def stop(self) -> None:
        """Stop serving and join the thread."""
        if self._loop is not None and self._loop.is_running():
            self._loop.call_soon_threadsafe(self._loop.stop)
        if self._thread is not None:
            self._thread.join(5.0)

"""The dashboard node as users start it: bad input is one line and exit 2 (real processes)."""
from __future__ import annotations

import socket
import time
import urllib.request

import pytest

pytest.importorskip('gear_msgs.msg', reason='gear_msgs is not built (run make build)')


def errors(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.strip()]


def test_a_port_in_use_is_one_line_naming_it_and_exit_2(processes) -> None:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        port = s.getsockname()[1]
        proc = processes.node('gear_dashboard', 'dashboard', '--ros-args', '-p', f'port:={port}')
        proc.wait(30)
        rc, out, err = proc.returncode, *proc.communicate()
    assert rc == 2
    lines = errors(err)
    assert len(lines) == 1 and f'port {port} on 127.0.0.1 is in use' in lines[0], err
    assert 'Traceback' not in err + out


def test_a_non_loopback_host_must_be_asked_for_and_is_logged(processes) -> None:
    proc = processes.node('gear_dashboard', 'dashboard', '--ros-args', '-p', 'host:=0.0.0.0')
    proc.wait(30)
    rc, out, err = proc.returncode, *proc.communicate()
    assert rc == 2 and len(errors(err)) == 1 and 'allow_remote:=true' in err, err
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    proc = processes.node('gear_dashboard', 'dashboard', '--ros-args', '-p', 'host:=0.0.0.0',
                          '-p', 'allow_remote:=true', '-p', f'port:={port}')
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f'http://127.0.0.1:{port}/', timeout=2) as r:
                assert r.status == 200
                break
        except OSError:
            time.sleep(0.3)
    rc, out, err = processes.stop(proc)
    assert 'non-loopback address 0.0.0.0' in out + err, out + err
    assert f'dashboard: http://0.0.0.0:{port}/' in out + err

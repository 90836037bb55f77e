"""Shared pytest fixtures: isolated ROS domains and processes that are always stopped.

Every test that talks DDS gets its own ``ROS_DOMAIN_ID`` (locked per machine by
``tests/tools/ros_domains.py``, from 60..101) and runs with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` so nothing leaves this machine; processes it
starts are stopped with terminate/wait (never SIGKILL first, so Fast DDS cleans its shared
memory).
"""
from collections.abc import Iterator
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)

REPO = Path(__file__).resolve().parent
sys.path.insert(0, str(REPO / 'tests' / 'tools'))
from ros_domains import acquire  # noqa: E402


@pytest.fixture(autouse=True)
def state_home(tmp_path_factory, monkeypatch) -> Path:
    """Every test's own ``XDG_STATE_HOME`` (the monitor's default history file's home).

    So a monitor started by a test never writes the user's state directory, and two tests
    never share a history (gear_te_monitor.history).
    """
    path = tmp_path_factory.mktemp('state')
    monkeypatch.setenv('XDG_STATE_HOME', str(path))
    return path


@pytest.fixture
def ros_domain() -> Iterator[int]:
    """A ROS domain id this test holds alone on this machine (``tests/tools/ros_domains``).

    Locked for the test's duration (an exclusive lock file per domain, range 60..101, never
    the demo's 42), so a concurrent test run, bench or demo never shares it.
    """
    lease = acquire()
    try:
        yield lease.domain
    finally:
        lease.release()


@pytest.fixture
def ros_env(ros_domain) -> dict:
    """Environment for child processes: this test's domain, localhost discovery only."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(ros_domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture
def py_env() -> dict:
    """Environment for ``python -m`` children that import this checkout's sources."""
    env = dict(os.environ)
    src = [str(p.parent) for p in sorted((REPO / 'src').glob('*/setup.py'))]
    env['PYTHONPATH'] = os.pathsep.join(src + [env.get('PYTHONPATH', '')])
    return env


def installed_executable(pkg: str, exe: str) -> Path:
    """``install/<pkg>/lib/<pkg>/<exe>`` of the colcon build, as ``ros2 run`` resolves it."""
    return REPO / 'install' / pkg / 'lib' / pkg / exe


@pytest.fixture(scope='session')
def executable():
    """:func:`installed_executable` as a fixture, for tests that cannot import this module.

    (``from conftest import ...`` finds whichever ``conftest.py`` comes first on sys.path.)
    """
    return installed_executable


class Processes:
    """Starts child processes and stops all of them at teardown."""

    def __init__(self, env: dict):
        self.env = env
        self.procs = []

    def start(self, argv, **kw) -> subprocess.Popen:
        """Start ``argv`` with the test's ROS environment; stdout/stderr are captured."""
        kw.setdefault('stdout', subprocess.PIPE)
        kw.setdefault('stderr', subprocess.PIPE)
        kw.setdefault('text', True)
        proc = subprocess.Popen([str(a) for a in argv], env=kw.pop('env', self.env),
                                start_new_session=True, **kw)
        self.procs.append(proc)
        return proc

    def node(self, pkg: str, exe: str, *args, **kw) -> subprocess.Popen:
        """Start an installed executable (like ``ros2 run pkg exe args``)."""
        return self.start([installed_executable(pkg, exe), *args], **kw)

    def python(self, *args, **kw) -> subprocess.Popen:
        """Start ``python args`` with this interpreter."""
        return self.start([sys.executable, *args], **kw)

    @staticmethod
    def stop(proc: subprocess.Popen, timeout: float = 10.0):
        """SIGINT, then SIGTERM, then (last resort) SIGKILL; returns (rc, out, err)."""
        if proc.poll() is None:
            for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0)):
                proc.send_signal(sig)
                try:
                    proc.wait(wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
            else:
                proc.kill()
        out, err = proc.communicate()
        return proc.returncode, out, err

    def stop_all(self):
        """Stop every started process, newest first."""
        for proc in reversed(self.procs):
            self.stop(proc)


@pytest.fixture
def processes(ros_env):
    """Start processes on the test's ROS domain; all are stopped at teardown."""
    procs = Processes(ros_env)
    yield procs
    procs.stop_all()


@pytest.fixture
def ros_node(ros_domain):
    """An rclpy node in a fresh context on the test's domain, spun by the caller."""
    rclpy = pytest.importorskip('rclpy')
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    node = rclpy.create_node(f'test_node_{ros_domain}', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)

    def spin_until(predicate, timeout: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            if predicate():
                return True
        return predicate()

    node.spin_until = spin_until
    yield node
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


@pytest.fixture(scope='session')
def curves_cache_dir(tmp_path_factory):
    """A cache directory holding the default rig's depth curves (built once per session).

    Both sets a monitor at the rig's speed asks for: the TSA's 10 revolutions and, once its
    long average holds a hunting period, that period's (depth_average.PERIOD). Built here,
    a live test's monitor finds them instead of building the period set in the background
    while the test measures its diagnoses (8-17 s of a core on a loaded machine).
    """
    from gear_rig.rig import load_rig
    from gear_te_monitor.curves import load_or_build_curves
    from gear_te_monitor.detection import hunting_period
    from gear_te_monitor.pipeline import MonitorSettings

    rig = load_rig()
    settings = MonitorSettings()
    path = tmp_path_factory.mktemp('curves_cache')
    for n_avg in (settings.revolutions, hunting_period(rig.geometry.N1, rig.geometry.N2)):
        load_or_build_curves(rig, settings.max_order(rig.pinion.teeth), path, n_avg=n_avg)
    return path


@pytest.fixture(scope='session')
def default_curves(curves_cache_dir):
    """The default rig's depth curves for the monitor's default settings (from that cache)."""
    from gear_rig.rig import load_rig
    from gear_te_monitor.curves import load_or_build_curves
    from gear_te_monitor.pipeline import MonitorSettings

    rig, settings = load_rig(), MonitorSettings()
    return load_or_build_curves(rig, settings.max_order(rig.pinion.teeth), curves_cache_dir,
                                n_avg=settings.revolutions)


@pytest.fixture
def diagnosis_log(ros_node):
    """Every DiagnosticStatus received on /gear/diagnosis, parsed, in arrival order."""
    from diagnostic_msgs.msg import DiagnosticArray

    from gear_msgs_py.diagnosis import parse_status
    from gear_msgs_py.topics import DIAGNOSIS_QOS, DIAGNOSIS_TOPIC

    got = []
    ros_node.create_subscription(DiagnosticArray, DIAGNOSIS_TOPIC,
                                 lambda m: got.extend(parse_status(s) for s in m.status),
                                 DIAGNOSIS_QOS)
    return got


@pytest.fixture
def start_monitor(processes, curves_cache_dir):
    """Start the installed monitor node with the session's curves cache and more params."""
    def start(*params):
        args = ['--ros-args', '-p', f'curves_cache:={curves_cache_dir}']
        for p in params:
            args += ['-p', p]
        return processes.node('gear_te_monitor', 'monitor', *args)
    return start

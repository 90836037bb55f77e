"""The ``main()`` shared by the suite's nodes (Jazzy idiom, graceful stop), and descriptors.

Each node's parameters are one table (:data:`Parameters`: name -> (default, descriptor)):
the node declares it (:func:`declare_all`) and ``--help`` prints it (:func:`parameters_help`,
via :func:`run_node`), so the help text cannot drift from the declarations.

The Jazzy idiom (``rclpy.init``; ``try: spin`` / ``except (KeyboardInterrupt,
ExternalShutdownException)`` / ``finally: destroy_node(); rclpy.try_shutdown()``) is kept, with
one refinement: SIGINT and SIGTERM first ask the node to stop (its worker thread finishes the
message in hand, waits for nothing more, and logs a summary) while the context is still
valid, so a Ctrl-C ends with a final log line and no "context is invalid" noise. A second
signal interrupts at once.
"""
from __future__ import annotations

import atexit
from collections.abc import Callable, Mapping, Sequence
import os
from pathlib import Path
import shutil
import signal
import stat
import sys
import tempfile
import threading
from types import FrameType
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.exceptions import InvalidParameterValueException, ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

Parameters = Mapping[str, tuple[Any, ParameterDescriptor]]
"""A node's parameter declarations: name -> (default value or ``Parameter.Type``,
descriptor). The node declares them (:func:`declare_all`) and ``--help`` prints them
(:func:`parameters_help`): one table, one source of truth."""


def descriptor(description: str, *, read_only: bool = False,
               float_range: tuple[float, float] | None = None,
               int_range: tuple[int, int] | None = None, **kw: Any) -> ParameterDescriptor:
    """A ParameterDescriptor with a description and, optionally, a float or integer range."""
    d = ParameterDescriptor(description=description, read_only=read_only, **kw)
    if float_range is not None:
        d.floating_point_range = [FloatingPointRange(
            from_value=float(float_range[0]), to_value=float(float_range[1]), step=0.0)]
    if int_range is not None:
        d.integer_range = [IntegerRange(
            from_value=int(int_range[0]), to_value=int(int_range[1]), step=1)]
    return d


def declare_all(node: Any, parameters: Parameters) -> None:
    """Declare every parameter of ``parameters`` on ``node``, in the table's order."""
    for name, (default, desc) in parameters.items():
        node.declare_parameter(name, default, desc)


def undeclared_overrides(node: Any) -> list[str]:
    """Names given to ``node`` (``--params-file``, ``-p``) that it does not declare.

    rclpy keeps every override meant for a node (its ``/**`` and ``<node name>:`` sections,
    ``-p``) and uses one only when the node declares that name; the others are dropped
    without a word (``Node(allow_undeclared_parameters=False)``, the default; there is no
    public accessor, so this reads the node's ``_parameter_overrides``). Call it once the
    node has declared everything.
    """
    overrides = getattr(node, '_parameter_overrides', None) or {}
    return sorted(n for n in overrides if not node.has_parameter(n))


def warn_undeclared_overrides(node: Any,
                              owner: Callable[[str], str] | None = None) -> list[str]:
    """Log one WARN line naming the overrides ``node`` ignores (:func:`undeclared_overrides`).

    ``owner(name)`` says which node declares a name ('' for none), for the line's hints.

    Returns:
        The ignored names.
    """
    names = undeclared_overrides(node)
    if names:
        def hint(name: str) -> str:
            who = owner(name) if owner is not None else ''
            return f'{name} ({who}\'s)' if who else name

        node.get_logger().warning(
            f'ignored, not parameters of {node.get_name()}: '
            f'{", ".join(hint(n) for n in names)} (see --help)')
    return names


_TYPE_NAMES = {bool: 'bool', int: 'int', float: 'float', str: 'string'}


def _type_name(default: Any) -> str:
    """The ROS parameter type of a default (a value, or a ``Parameter.Type`` for none)."""
    if isinstance(default, Parameter.Type):
        return default.name.lower()
    if isinstance(default, (list, tuple)):
        inner = {_TYPE_NAMES.get(type(v), 'string') for v in default}
        return f'{inner.pop() if len(inner) == 1 else "string"}_array'
    return _TYPE_NAMES.get(type(default), type(default).__name__)


def _range_text(desc: ParameterDescriptor) -> str:
    """``[lo, hi]`` from a descriptor's float or integer range, '' when it has none."""
    if desc.floating_point_range:
        r = desc.floating_point_range[0]
        return f'[{r.from_value:g}, {r.to_value:g}]'
    if desc.integer_range:
        r = desc.integer_range[0]
        return f'[{r.from_value}, {r.to_value}]'
    return ''


def parameters_help(executable: str, summary: str, parameters: Parameters) -> str:
    """The ``--help`` text of a node: usage, what it is, and every parameter.

    One line per parameter: name, type, range (when it has one), default, then the
    descriptor's description and whether it is read-only (set at start only).
    """
    lines = [f'usage: {executable} [--help] [--ros-args -p NAME:=VALUE ... '
             f'--params-file FILE -r __ns:=/NAMESPACE ...]', '', summary.strip(), '',
             'parameters (name, type, range, default: description):']
    for name, (default, desc) in parameters.items():
        default_text = 'none' if isinstance(default, Parameter.Type) else repr(default)
        bits = [_type_name(default), _range_text(desc), f'default {default_text}']
        note = ' (read-only: set at start)' if desc.read_only else ''
        lines.append(f'  {name} ({", ".join(b for b in bits if b)}): {desc.description}{note}')
    return '\n'.join(lines) + '\n'


def wants_help(args: Sequence[str] | None) -> bool:
    """Whether the command line (before any ``--ros-args``) asks for ``-h``/``--help``."""
    argv = list(sys.argv[1:] if args is None else args)
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    return '-h' in argv or '--help' in argv


FASTDDS_WRITER_PROFILE = '''<?xml version="1.0" encoding="UTF-8" ?>
<!-- gear_encoder_bridge: reliable writers send a heartbeat every 10 ms while data is
     unacknowledged, so Publisher.wait_for_all_acked returns as soon as readers have the data
     (Fast DDS's default period is 3 s, and piggybacked heartbeats do not reliably reach a
     reader that has a second writer in the same participant). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="gear_encoder_bridge_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>10000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
'''
PROFILE_ENV = ('FASTDDS_DEFAULT_PROFILES_FILE', 'FASTRTPS_DEFAULT_PROFILES_FILE')


def _private_base() -> str | None:
    """``$XDG_RUNTIME_DIR`` if it is a real directory of ours with mode 0700, else None."""
    base = os.environ.get('XDG_RUNTIME_DIR')
    if not base:
        return None
    try:
        st = os.lstat(base)
    except OSError:
        return None
    if (not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid()
            or stat.S_IMODE(st.st_mode) & 0o077):
        return None
    return base


def write_private_profile(text: str = FASTDDS_WRITER_PROFILE) -> Path:
    """Write a Fast DDS profiles file that only this user can have written.

    The file lives in a fresh directory made by :func:`tempfile.mkdtemp` (mode 0700, an
    unpredictable name, created atomically, so nobody else can own it or have planted
    anything in it) under ``$XDG_RUNTIME_DIR`` when that is a private directory of ours,
    else under the temp directory; the file itself is created exclusively
    (``O_CREAT | O_EXCL | O_NOFOLLOW``, mode 0600). Both are removed when the process exits.

    Returns:
        The profiles file's path.
    """
    folder = tempfile.mkdtemp(prefix='gear_encoder_bridge-', dir=_private_base())
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    path = Path(folder) / 'fastdds_writer.xml'
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC,
                 0o600)
    with os.fdopen(fd, 'w', encoding='utf-8') as fh:
        fh.write(text)
    return path


def use_fast_acknowledgements() -> str:
    """Give this process's Fast DDS writers a 10 ms heartbeat (call before ``rclpy.init``).

    The replay's flow control waits for acknowledgements, which a reliable reader sends in
    reply to heartbeats. Nothing is changed if the RMW is not Fast DDS or the user already
    chose a profiles file. The profile is written by :func:`write_private_profile` (a
    private directory per process, never a predictable shared path).

    Returns:
        What was done, for the log.
    """
    rmw = os.environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    if not rmw.startswith('rmw_fastrtps'):
        return f'{rmw}: default acknowledgement timing'
    for var in PROFILE_ENV:
        if os.environ.get(var):
            return f'Fast DDS profiles from {var}={os.environ[var]} (kept)'
    try:
        path = write_private_profile()
    except OSError as exc:
        return (f'Fast DDS writers: default heartbeat (cannot write a private profiles '
                f'file: {exc.strerror or type(exc).__name__})')
    for var in PROFILE_ENV:
        os.environ[var] = str(path)
    return f'Fast DDS writers: 10 ms heartbeat ({path})'


def one_line(err: BaseException) -> str:
    """An error as one line; rclpy's parameter errors get the parameter's name first."""
    text = ' '.join(str(err).split())
    if isinstance(err, InvalidParameterValueException) and 'Reason: ' in text:
        reason, _, name = text.split('Reason: ', 1)[1].rpartition(': ')
        return f'bad parameter {name}: {reason}'
    return text


def run_node(factory: Callable[[], object], name: str,
             user_errors: tuple[type[BaseException], ...], args: list[str] | None = None,
             fast_acks: bool = False, events: bool = False,
             parameters: Callable[[], Parameters] | None = None, summary: str = '') -> int:
    """Create, start and spin a node until it is done or stopped.

    With ``-h``/``--help`` on the command line (before ``--ros-args``) nothing is started:
    :func:`parameters_help` of ``parameters()`` is printed to stdout and the exit code is 0.

    Args:
        factory: Builds the node; it may have ``start()``, ``stop()``, ``done`` and
            ``exit_code`` (a node without them runs until a signal), and ``companions``:
            more nodes of the same process, spun by the same executor (its
            ``destroy_node`` destroys them). Overrides it does not declare are one WARN
            line (:func:`warn_undeclared_overrides`, with its ``parameter_owner(name)``
            when it has one), not silence.
        name: Logger name for errors raised while building the node.
        user_errors: Exceptions that mean bad input (one ERROR line, exit code 2).
        args: Command-line arguments for ``rclpy.init``.
        fast_acks: Apply :func:`use_fast_acknowledgements` first.
        events: Spin with rclpy's EventsExecutor (several times the message rate of the
            SingleThreadedExecutor on a busy subscription, ros-env.md).
        parameters: Gives the node's parameter table (the one it declares) for ``--help``.
        summary: What the node is, for ``--help``.

    Returns:
        The process exit code: the node's, 2 for bad input, 0 after a signal or ``--help``.
    """
    if parameters is not None and wants_help(args):
        sys.stdout.write(parameters_help(name, summary, parameters()))
        return 0
    ack_note = use_fast_acknowledgements() if fast_acks else ''
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    code = 0
    try:
        node = factory()
        warn_undeclared_overrides(node, getattr(node, 'parameter_owner', None))
        if ack_note:
            node.get_logger().debug(ack_note)
        if events:
            from rclpy.experimental import EventsExecutor

            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        executor.add_node(node)
        for other in getattr(node, 'companions', ()):  # nodes composed in this process
            executor.add_node(other)
        getattr(node, 'start', lambda: None)()
        while not getattr(node, 'done', False) and rclpy.ok():
            if stop.is_set():
                getattr(node, 'stop', lambda: None)()
                break
            executor.spin_once(timeout_sec=0.1)
        code = getattr(node, 'exit_code', 0) or 0
    except (*user_errors, ParameterException) as err:
        rclpy.logging.get_logger(name).error(one_line(err))
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            getattr(node, 'stop', lambda: None)()
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return code

"""What the ``diagnose``, ``curves`` and ``estimate_depth`` CLIs share (ROS-free).

* :class:`Parser`: argparse whose errors are one line on stderr and exit 2 (contract).
* :class:`CliError`: raised anywhere below ``main``; :func:`run_main` prints its one line
  and exits 2. Any other exception is an internal error: one line, exit 1, no traceback
  (set ``GEAR_TE_MONITOR_DEBUG=1`` to see it).
* :func:`load_rig_or_fail`, :func:`curves_for`: the rig and its cached indicator curves,
  built with a progress bar on a cache miss, at an operating point (:func:`rig_at_or_fail`;
  ``--power`` / ``--speed-rpm``: :func:`add_operating_point_arguments`).
* :func:`progress_bar`: a tqdm bar on a terminal, progress lines in a log
  (:mod:`gear_te_monitor.progress`).
* :func:`write_json`: NaN and infinities become ``null``; numpy scalars become numbers; the
  file is replaced atomically and its mode follows the umask. :class:`StagedJson` is its
  two-step form, for a CLI that puts several outputs in place together.
"""
from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
import json
import math
import os
from pathlib import Path
import sys
import tempfile
from typing import TYPE_CHECKING, NoReturn

from gear_te_monitor.progress import LineProgress

if TYPE_CHECKING:
    from tqdm import tqdm

    from gear_rig.rig import Rig
    from gear_te_monitor.estimator import IndicatorCurves
    from gear_te_monitor.operating_point import OperatingPoint

DEBUG_ENV = 'GEAR_TE_MONITOR_DEBUG'


class CliError(Exception):
    """A user-facing failure: bad argument, unreadable input. The message is one line."""


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr with exit status 2."""

    def error(self, message: str) -> NoReturn:  # noqa: D102 - argparse API
        self.exit(2, f'{self.prog}: error: {" ".join(message.split())} (see --help)\n')


def one_line(text: object) -> str:
    """Collapse whitespace and bound the length, so a message is one readable line.

    The suite's one rule for echoed input (:func:`gear_rig.text.one_line`).
    """
    from gear_rig.text import one_line as bounded

    return bounded(text)


def positive_int(text: str) -> int:
    """Argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'{value} must be >= 1')
    return value


def finite_float(text: str) -> float:
    """Argparse type: a finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'{text!r} is not a finite number')
    return value


def _operating_number(text: str, problem: Callable[[float], str | None]) -> float:
    """A number that ``problem`` accepts (it returns None or the reason it is refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    reason = problem(value)
    if reason:
        raise argparse.ArgumentTypeError(reason)
    return value


def power_arg(text: str) -> float:
    """Argparse type: a transmitted power [W] the curves can be simulated at."""
    from gear_te_monitor.operating_point import power_problem

    return _operating_number(text, power_problem)


def speed_arg(text: str) -> float:
    """Argparse type: a pinion speed [rpm] the curves can be simulated at."""
    from gear_te_monitor.operating_point import speed_problem

    return _operating_number(text, speed_problem)


def add_operating_point_arguments(parser: argparse.ArgumentParser, speed: bool = True) -> None:
    """``--power W`` (and, with ``speed``, ``--speed-rpm S``): the curves' operating point."""
    parser.add_argument('--power', metavar='W', type=power_arg, default=None,
                        help="transmitted power the curves are simulated at [W] "
                             "(default: the rig's operation.power)")
    if speed:
        parser.add_argument('--speed-rpm', metavar='S', type=speed_arg, default=None,
                            help="pinion speed the curves are simulated at [rpm], rounded to "
                                 "the monitor's speed bin (default: the rig's "
                                 "operation.pinion_speed_rpm)")


def cli_operating_point(rig: Rig, speed_rpm: float | None, power_w: float | None
                        ) -> OperatingPoint:
    """The operating point of ``--speed-rpm`` / ``--power`` (None: the rig's value).

    A given speed is rounded to its bin (:func:`gear_te_monitor.operating_point.speed_bin`),
    as the monitor and ``diagnose`` round a measured one, so they share the cache entry.
    """
    from gear_te_monitor.operating_point import OperatingPoint, speed_bin

    return OperatingPoint(
        float(rig.operation.pinion_speed_rpm if speed_rpm is None else speed_bin(speed_rpm)),
        float(rig.operation.power if power_w is None else power_w))


def rig_at_or_fail(rig: Rig, op: OperatingPoint) -> Rig:
    """``rig`` at the operating point ``op`` (:func:`gear_te_monitor.operating_point.rig_at`).

    Raises:
        CliError: The model cannot simulate curves at ``op``.
    """
    from gear_te_monitor.operating_point import OperatingPointError, rig_at

    try:
        return rig_at(rig, op)
    except OperatingPointError as exc:
        raise CliError(one_line(exc)) from None


def run_main(prog: str, body: Callable[[argparse.Namespace], int], parser: Parser,
             argv: Sequence[str] | None) -> int:
    """Parse ``argv`` and run ``body(args)``, mapping failures to one stderr line.

    Returns:
        The exit status: body's, 2 on :class:`CliError` or a usage error, 130 on Ctrl-C, 1 on
        an internal error.
    """
    try:
        args = parser.parse_args(None if argv is None else [str(a) for a in argv])
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2, already printed)
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    try:
        return body(args)
    except CliError as exc:
        print(f'{prog}: {one_line(exc)}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'{prog}: interrupted', file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the contract: never a traceback
        if os.environ.get(DEBUG_ENV):
            raise
        print(f'{prog}: internal error ({type(exc).__name__}: {one_line(exc)}); '
              f'set {DEBUG_ENV}=1 for the traceback', file=sys.stderr)
        return 1


def add_rig_argument(parser: argparse.ArgumentParser) -> None:
    """``--rig FILE`` (contract: every CLI)."""
    parser.add_argument('--rig', metavar='FILE', default=None,
                        help="rig description YAML (default: the paper's Table 1 rig)")


def add_cache_argument(parser: argparse.ArgumentParser, flag: str = '--curves-cache') -> None:
    """The curves cache directory option."""
    parser.add_argument(flag, metavar='DIR', default=None, dest='cache_dir',
                        help='indicator-curves cache directory '
                             '(default: $XDG_CACHE_HOME/gear_te_monitor)')


def load_rig_or_fail(path: str | None) -> Rig:
    """The rig of ``--rig`` (None: the default rig); a bad file is a :class:`CliError`."""
    from gear_rig.rig import RigError, load_rig

    try:
        return load_rig(path)
    except (RigError, OSError) as exc:
        raise CliError(one_line(exc)) from None


def progress_bar(total: int | None, desc: str, unit: str,
                 enabled: bool | None) -> tqdm | LineProgress:
    """Progress on stderr: a tqdm bar on a terminal, else log lines (``enabled`` None).

    ``enabled`` None: a bar when stderr is a terminal, a :class:`LineProgress` (a line at the
    start, every few seconds and at the end) when it is not (a log file, a CI job); True: a
    bar; False: nothing (``--no-progress``).
    """
    from tqdm import tqdm

    if enabled is None and not sys.stderr.isatty():
        return LineProgress(total, desc, unit, sys.stderr)
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not enabled
                if enabled is not None else False, leave=False, dynamic_ncols=True)


def curves_for(rig: Rig, max_order: int, n_avg: int, cache_dir: str | None,
               progress: bool | None = None, force: bool = False,
               op: OperatingPoint | None = None) -> tuple[IndicatorCurves, Path, bool]:
    """The rig's indicator curves from the cache, simulated (with a progress bar) on a miss.

    Args:
        rig: Rig description (its ``operation`` is the curves' operating point unless
            ``op`` is given).
        max_order: Band limit of the chain (``MonitorSettings.max_order``).
        n_avg: Revolutions averaged, as the monitor's TSA averages them (an ``op`` with a
            ``depth_revolutions`` of its own overrides it).
        cache_dir: Cache directory (``~`` expanded); None =
            :func:`gear_te_monitor.curves.default_cache_dir`.
        progress: Progress bar: None = when stderr is a terminal.
        force: Rebuild even when cached (the new curves replace the cached ones).
        op: Operating point to simulate at (:func:`rig_at_or_fail`), with the depth's
            average (:func:`gear_te_monitor.curves.spec_at`); None = the rig's. Each
            operating point has its own cache entry (the rig fingerprint keys it).

    Returns:
        (curves, cache_file, built): ``built`` is True when they were simulated now.

    Raises:
        CliError: The cache directory cannot be created or written, or holds a damaged file,
            or the model cannot simulate curves at ``op``.
    """
    from gear_te_monitor.curves import CurvesSpec, DamagedCacheFile, spec_at

    directory = Path(cache_dir).expanduser() if cache_dir else None
    if op is not None:
        rig_at_or_fail(rig, op)  # one line on an operating point the model cannot run
        spec = spec_at(rig, op, max_order, directory, n_avg)
        rig = spec.rig
    else:
        spec = CurvesSpec(rig, max_order, directory, n_avg=n_avg)
    cache = spec.directory
    if cache.exists() and not cache.is_dir():
        raise CliError(f'{cache}: curves cache is not a directory')
    try:
        cached = None if force else spec.load()
    except DamagedCacheFile as exc:
        raise CliError(f'{exc.path}: damaged curves cache file ({one_line(exc)}); '
                       'delete it or rebuild with "curves --force"') from None
    if cached is not None:
        return cached, spec.path, False
    try:
        with progress_bar(spec.simulations, 'simulating indicator curves', 'run',
                          progress) as bar:
            def step(done: int, _total: int) -> None:
                bar.update(done - bar.n)

            curves = spec.build_and_store(step)
    except ValueError as exc:  # the model's solver (e.g. numpy's LinAlgError) at this point
        raise CliError(f'the gear model cannot simulate curves at '
                       f'{rig.operation.pinion_speed_rpm:g} rpm, {rig.operation.power:g} W '
                       f'({one_line(exc)})') from None
    except OSError as exc:
        raise CliError(f'{cache}: cannot use the curves cache '
                       f'({exc.strerror or one_line(exc)})') from None
    return curves, spec.path, True


def json_safe(obj: object) -> object:
    """``obj`` with NaN/inf as None, numpy scalars and arrays as plain numbers and lists."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def umask() -> int:
    """The process umask (read by setting it and restoring it at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def json_text(payload: dict) -> str:
    """The JSON text of ``payload`` as the CLIs write it (:func:`json_safe`, indented)."""
    return json.dumps(json_safe(payload), indent=2, allow_nan=False) + '\n'


class StagedJson:
    """A JSON file written beside its destination, put in place only by :meth:`commit`.

    The temporary file (``mkstemp``, same directory) gets the mode a plain ``open`` would
    give, ``0o666 & ~umask``, so the result follows the umask like any other output. A
    caller that writes several outputs stages all of them first and commits them together.
    """

    def __init__(self, path: str | os.PathLike[str], payload: dict) -> None:
        """Write ``payload`` (via :func:`json_safe`) to a temporary file beside ``path``.

        Raises:
            CliError: ``path`` names a directory or its directory is not writable.
        """
        dest = Path(path).expanduser()
        self.dest = dest
        text = json_text(payload)
        if dest.is_dir():
            raise CliError(f'{dest}: --json names a directory, expected a file')
        try:
            fd, tmp = tempfile.mkstemp(prefix=f'.{dest.name}.', suffix='.tmp',
                                       dir=dest.parent if str(dest.parent) else '.')
        except OSError as exc:
            raise self._error(exc) from None
        self.tmp: Path | None = Path(tmp)
        try:
            os.fchmod(fd, 0o666 & ~umask())
            with os.fdopen(fd, 'w', encoding='utf-8') as fh:
                fh.write(text)
        except OSError as exc:
            self.discard()
            raise self._error(exc) from None

    def _error(self, exc: OSError) -> CliError:
        """The one-line error for a failure to write the JSON."""
        return CliError(f'{self.dest}: cannot write the JSON ({exc.strerror or one_line(exc)})')

    def commit(self) -> Path:
        """Move the file into place (atomically replacing an old one); its path.

        Raises:
            CliError: The rename failed (the temporary file is removed).
        """
        if self.tmp is None:
            raise RuntimeError('StagedJson committed twice or after discard')
        try:
            os.replace(self.tmp, self.dest)
        except OSError as exc:
            self.discard()
            raise self._error(exc) from None
        self.tmp = None
        return self.dest

    def discard(self) -> None:
        """Remove the temporary file (nothing happens to the destination)."""
        if self.tmp is not None:
            self.tmp.unlink(missing_ok=True)
            self.tmp = None


def write_json(path: str | os.PathLike[str], payload: dict) -> Path:
    """Write ``payload`` (via :func:`json_safe`) to ``path`` atomically, mode per the umask.

    Raises:
        CliError: The file cannot be written.
    """
    return StagedJson(path, payload).commit()


def replace_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (a temporary file beside it, then a rename).

    The file's mode follows the umask; on any failure the temporary file is removed and
    ``path`` is untouched.
    """
    fd, tmp = tempfile.mkstemp(prefix=f'.{path.name}.', suffix='.part', dir=path.parent)
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as f:
            f.write(text)
        os.chmod(tmp, 0o666 & ~umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise

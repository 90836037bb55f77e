"""Shared fixtures of the gear_te_monitor tests.

One curves cache for the whole session, and the TE-speed tests' clean and exact data sets on
the synthetic rig of ``te_synth``.
"""
import os
from pathlib import Path
import sys

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]
SRC_PATHS = [str(p.parent) for p in sorted((REPO / 'src').glob('*/setup.py'))]


def cli_env() -> dict:
    """Environment for CLI subprocesses: this source tree ahead of any installed copy."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(SRC_PATHS + [env.get('PYTHONPATH', '')])
    env.pop('GEAR_TE_MONITOR_DEBUG', None)
    return env


def run_cli(module: str, *args, timeout: float = 300, env: dict | None = None):
    """Run ``python -m gear_te_monitor.<module> args`` in a subprocess (``env``: more vars)."""
    import subprocess

    return subprocess.run([sys.executable, '-m', f'gear_te_monitor.{module}',
                           *map(str, args)], capture_output=True, text=True,
                          env={**cli_env(), **(env or {})}, timeout=timeout)


def one_line_error(result) -> str:
    """Assert exit 2 with exactly one stderr line and no traceback; return the line."""
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert len(lines) == 1, result.stderr
    assert 'Traceback' not in result.stderr
    return lines[0]


@pytest.fixture(scope='session')
def curves_build(tmp_path_factory):
    """The default rig's curves, built once by the ``curves`` CLI into a session cache.

    Returns:
        (cache_dir, completed process of the building run).
    """
    cache = tmp_path_factory.mktemp('curves_cache')
    result = run_cli('curves_cli', '--cache-dir', cache, '--no-progress')
    assert result.returncode == 0, result.stderr
    return cache, result


@pytest.fixture(scope='session')
def curves_cache(curves_build):
    """Directory holding the default rig's cached curves (10 revolutions averaged)."""
    return curves_build[0]


@pytest.fixture(scope='session')
def cli():
    """``cli(module, *args)``: run a gear_te_monitor CLI module in a subprocess."""
    return run_cli


@pytest.fixture(scope='session')
def error_line():
    """``error_line(result)``: assert a one-line exit-2 failure and return the line."""
    return one_line_error


sys.path.insert(0, str(Path(__file__).parent))
from te_synth import Synth, clean_data, exact_data  # noqa: E402

from gear_te_monitor import te as TE  # noqa: E402


@pytest.fixture(scope="session")
def clean() -> tuple[Synth, list, list, dict[int, np.ndarray]]:
    return clean_data()


@pytest.fixture(scope="session")
def exact() -> tuple[Synth, dict[int, np.ndarray], TE.TeResult]:
    return exact_data()

"""The replay's Fast DDS profile goes to a private, freshly made directory, never a shared path.

A local user who creates the old predictable folder ``$TMPDIR/gear_encoder_bridge-<uid>``
first (or plants symlinks in it) must neither receive our writes nor choose the file that
``FASTDDS_DEFAULT_PROFILES_FILE`` points at.
"""
import os
from pathlib import Path
import stat
import subprocess
import sys
import tempfile

import pytest

from gear_runtime.node_main import FASTDDS_WRITER_PROFILE, PROFILE_ENV, use_fast_acknowledgements


@pytest.fixture
def fresh_env(monkeypatch, tmp_path):
    """Fast DDS, no profiles file chosen, the temp directory at ``tmp_path/tmp``."""
    tmp = tmp_path / 'tmp'
    tmp.mkdir()
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp))
    monkeypatch.setenv('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    monkeypatch.delenv('XDG_RUNTIME_DIR', raising=False)
    for var in PROFILE_ENV:
        monkeypatch.delenv(var, raising=False)
    return tmp


def _check_private(path: Path):
    folder = path.parent
    st = os.lstat(folder)
    assert stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid()
    assert stat.S_IMODE(st.st_mode) == 0o700
    fst = os.lstat(path)
    assert stat.S_ISREG(fst.st_mode) and fst.st_uid == os.getuid()
    assert stat.S_IMODE(fst.st_mode) & 0o077 == 0
    assert path.read_text() == FASTDDS_WRITER_PROFILE


def test_planted_folder_and_symlinks_are_not_used(fresh_env, tmp_path):
    victim = tmp_path / 'victim.txt'
    victim.write_text('do not touch')
    planted = fresh_env / f'gear_encoder_bridge-{os.getuid()}'
    planted.mkdir()
    planted.chmod(0o777)
    (planted / 'fastdds_writer.xml').symlink_to(victim)
    (planted / f'fastdds_writer.{os.getpid()}.tmp').symlink_to(victim)
    note = use_fast_acknowledgements()
    assert '10 ms heartbeat' in note
    path = Path(os.environ['FASTDDS_DEFAULT_PROFILES_FILE'])
    assert os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(path)
    assert path.parent != planted and path.parent.parent == fresh_env
    _check_private(path)
    assert victim.read_text() == 'do not touch'


def test_each_process_gets_its_own_folder(fresh_env):
    use_fast_acknowledgements()
    first = Path(os.environ.pop('FASTDDS_DEFAULT_PROFILES_FILE'))
    os.environ.pop('FASTRTPS_DEFAULT_PROFILES_FILE')
    use_fast_acknowledgements()
    second = Path(os.environ['FASTDDS_DEFAULT_PROFILES_FILE'])
    assert first.parent != second.parent
    _check_private(first)
    _check_private(second)


def test_runtime_dir_used_when_private(fresh_env, tmp_path, monkeypatch):
    run = tmp_path / 'run'
    run.mkdir(mode=0o700)
    run.chmod(0o700)
    monkeypatch.setenv('XDG_RUNTIME_DIR', str(run))
    use_fast_acknowledgements()
    path = Path(os.environ['FASTDDS_DEFAULT_PROFILES_FILE'])
    assert path.parent.parent == run
    _check_private(path)
    run.chmod(0o777)  # not private any more: the temp directory instead
    for var in PROFILE_ENV:
        os.environ.pop(var)
    use_fast_acknowledgements()
    assert Path(os.environ['FASTDDS_DEFAULT_PROFILES_FILE']).parent.parent == fresh_env


def test_folder_removed_when_the_process_exits(tmp_path, py_env):
    env = {k: v for k, v in py_env.items() if k not in PROFILE_ENV}
    env.update(RMW_IMPLEMENTATION='rmw_fastrtps_cpp', TMPDIR=str(tmp_path))
    env.pop('XDG_RUNTIME_DIR', None)
    code = ('import os\n'
            'from gear_runtime.node_main import use_fast_acknowledgements\n'
            'use_fast_acknowledgements()\n'
            'print(os.environ["FASTDDS_DEFAULT_PROFILES_FILE"])\n')
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()).parent.parent == tmp_path
    assert list(tmp_path.iterdir()) == []

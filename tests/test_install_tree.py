"""The colcon install tree holds what `ros2 run` and the ament index resolve."""
import os
from pathlib import Path
import re
import subprocess

import pytest

REPO = Path(__file__).resolve().parents[1]
INSTALL = REPO / 'install'
PACKAGES = ('gear_msgs', 'gear_msgs_py', 'gear_runtime', 'gear_rig', 'gear_io', 'gear_sim',
            'gear_encoder_bridge', 'gear_te_monitor', 'gear_dashboard',
            'gear_foxglove')
CONTRACT_EXECUTABLES = {
    'gear_sim': ('sim', 'make_bag'),
    'gear_encoder_bridge': ('replay', 'live'),
    'gear_te_monitor': ('monitor', 'diagnose', 'curves', 'estimate_depth', 'calibrate',
                        'history', 'te_tsa', 'diagnoser'),  # te_tsa, diagnoser: issue 14
    'gear_dashboard': ('dashboard', 'foxglove'),
}

pytestmark = pytest.mark.skipif(not INSTALL.is_dir(), reason='no install tree (run make build)')


def declared_entry_points(pkg: str) -> dict:
    """``{exe: module}`` from the package's setup.py console_scripts."""
    text = (REPO / 'src' / pkg / 'setup.py').read_text()
    return dict(re.findall(r'["\'](\w+) = ([\w.]+):main["\']', text))


@pytest.mark.parametrize('pkg', PACKAGES)
def test_ament_index_marker(pkg):
    marker = INSTALL / pkg / 'share' / 'ament_index' / 'resource_index' / 'packages' / pkg
    assert marker.is_file()
    assert (INSTALL / pkg / 'share' / pkg / 'package.xml').is_file()


def test_every_declared_executable_is_a_contract_one_with_a_module():
    """No executable beyond the contract's, and each one's module exists."""
    for pkg, exes in CONTRACT_EXECUTABLES.items():
        declared = declared_entry_points(pkg)
        assert set(declared) <= set(exes), f'{pkg}: {set(declared) - set(exes)} not in contract'
        for exe, module in declared.items():
            # the module's own package (gear_dashboard installs gear_foxglove's node)
            path = REPO / 'src' / module.split('.')[0] / (module.replace('.', '/') + '.py')
            assert path.is_file(), f'{pkg} {exe}: entry point module {module} does not exist'


@pytest.mark.parametrize('pkg,exe', [(p, e) for p, es in CONTRACT_EXECUTABLES.items()
                                     for e in es])
def test_contract_executable_installed(pkg, exe):
    assert exe in declared_entry_points(pkg), f'{pkg} declares no {exe} entry point'
    path = INSTALL / pkg / 'lib' / pkg / exe
    assert path.is_file() and os.access(path, os.X_OK)


def test_ros2run_resolves_and_reports_unknown_names():
    run = REPO / 'scripts' / 'ros2run'
    r = subprocess.run([run, 'gear_sim', 'no_such_exe'], capture_output=True, text=True)
    assert r.returncode == 2 and "no executable 'no_such_exe'" in r.stderr
    r = subprocess.run([run, 'no_such_pkg', 'x'], capture_output=True, text=True)
    assert r.returncode == 2 and "package 'no_such_pkg' not found" in r.stderr
    r = subprocess.run([run], capture_output=True, text=True)
    assert r.returncode == 2 and 'usage' in r.stderr

"""Every import of a package's modules is declared in its package.xml (ROS packaging rule)."""
import ast
from pathlib import Path
import re
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
PY_PACKAGES = ('gear_msgs_py', 'gear_runtime', 'gear_rig', 'gear_io', 'gear_sim',
               'gear_encoder_bridge', 'gear_te_monitor')
ROSDEP_KEYS = {  # import name -> the package.xml key it needs
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'serial': 'python3-serial', 'tqdm': 'python3-tqdm',
    'rosbags': 'python3-rosbags-pip', 'mcap': 'python3-mcap-pip',
    'mcap_ros2': 'python3-mcap-ros2-support-pip',
}


def imports_of(pkg: str) -> set:
    names = set()
    for path in (REPO / 'src' / pkg / pkg).rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names - set(sys.stdlib_module_names) - {pkg, '__future__'}


@pytest.mark.parametrize('pkg', PY_PACKAGES)
def test_imports_are_declared(pkg):
    xml = (REPO / 'src' / pkg / 'package.xml').read_text()
    declared = set(re.findall(r'<(?:exec_|build_)?depend>([\w-]+)</', xml))
    missing = sorted(name for name in imports_of(pkg)
                     if ROSDEP_KEYS.get(name, name) not in declared)
    assert not missing, f'{pkg}/package.xml does not declare: {missing}'

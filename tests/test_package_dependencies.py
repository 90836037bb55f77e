"""The package graph: every import declared in package.xml, and the layers of ARCHITECTURE.md.

Two rules: a package imports only what its package.xml declares (ROS packaging rule), and the
suite's own packages depend only downwards, shared ROS-free libraries below the nodes (the
bridge needs no simulator at run time, the monitor no bridge). Within the packages, module
imports executed at run time (``if TYPE_CHECKING:`` blocks excluded) form no cycle.
"""
import ast
from pathlib import Path
import re
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
PY_PACKAGES = ('gear_msgs_py', 'gear_runtime', 'gear_rig', 'gear_io', 'gear_sim',
               'gear_encoder_bridge', 'gear_te_monitor', 'gear_dashboard',
               'gear_foxglove')
ROSDEP_KEYS = {  # import name -> the package.xml key it needs
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib', 'serial': 'python3-serial', 'tqdm': 'python3-tqdm',
    'bokeh': 'python3-bokeh', 'tornado': 'python3-tornado',
    'rosbags': 'python3-rosbags-pip', 'mcap': 'python3-mcap-pip',
    'mcap_ros2': 'python3-mcap-ros2-support-pip', 'foxglove': 'python3-foxglove-sdk-pip',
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


#: The suite's packages and the suite packages each may depend on (ARCHITECTURE.md).
LAYERS = {
    'gear_msgs_py': {'gear_msgs'},
    'gear_runtime': {'gear_msgs', 'gear_msgs_py'},
    'gear_rig': set(),
    'gear_io': {'gear_msgs', 'gear_msgs_py', 'gear_rig'},
    'gear_sim': {'gear_msgs', 'gear_msgs_py', 'gear_runtime', 'gear_rig', 'gear_io'},
    'gear_encoder_bridge': {'gear_msgs', 'gear_msgs_py', 'gear_runtime', 'gear_io'},
    'gear_te_monitor': {'gear_msgs', 'gear_msgs_py', 'gear_runtime', 'gear_rig', 'gear_io',
                        'gear_sim'},
    'gear_foxglove': {'gear_msgs', 'gear_msgs_py', 'gear_runtime'},
    # The dashboard reads the monitor's messages only: no signal chain, no simulator;
    # it also installs the Foxglove bridge's executable (contract: gear_dashboard).
    'gear_dashboard': {'gear_msgs', 'gear_msgs_py', 'gear_runtime', 'gear_rig',
                       'gear_foxglove'},
}


def suite_dependencies(pkg: str, tags: str = '(?:exec_|build_)?depend') -> set:
    xml = (REPO / 'src' / pkg / 'package.xml').read_text()
    return {d for d in re.findall(rf'<{tags}>([\w-]+)</', xml) if d.startswith('gear_')}


def test_layers_cover_every_package():
    pkgs = {p.parent.name for p in (REPO / 'src').glob('*/package.xml')} - {'gear_msgs'}
    assert pkgs == set(LAYERS) and set(PY_PACKAGES) == set(LAYERS)


@pytest.mark.parametrize('pkg', PY_PACKAGES)
def test_package_depends_only_downwards(pkg):
    imported = {n for n in imports_of(pkg) if n.startswith('gear_')}
    declared = suite_dependencies(pkg)
    assert imported <= LAYERS[pkg], f'{pkg} imports {sorted(imported - LAYERS[pkg])}'
    assert declared <= LAYERS[pkg], f'{pkg}/package.xml declares {sorted(declared - LAYERS[pkg])}'


def test_layers_are_acyclic():
    order = []
    pending = dict(LAYERS)
    while pending:
        ready = [p for p, deps in pending.items() if deps - {'gear_msgs'} <= set(order)]
        assert ready, f'cycle among {sorted(pending)}'
        order += ready
        for p in ready:
            del pending[p]


def test_bridge_needs_no_simulator_at_run_time():
    assert 'gear_sim' not in imports_of('gear_encoder_bridge')
    assert 'gear_sim' not in suite_dependencies('gear_encoder_bridge', r'\w*depend')
    assert 'gear_encoder_bridge' not in suite_dependencies('gear_te_monitor', r'\w*depend')


def _runtime_imports(tree: ast.AST) -> set:
    """Modules imported when the code runs (function bodies included, TYPE_CHECKING not)."""
    out = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and 'TYPE_CHECKING' in ast.unparse(child.test):
                for stmt in child.orelse:
                    visit_one(stmt)
            else:
                visit_one(child)

    def visit_one(node: ast.AST) -> None:
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
            out.update(f'{node.module}.{a.name}' for a in node.names)
        visit(node)

    visit(tree)
    return out


def test_no_module_import_cycle():
    modules = {}
    for pkg in PY_PACKAGES:
        for path in (REPO / 'src' / pkg / pkg).rglob('*.py'):
            rel = path.relative_to(REPO / 'src' / pkg).with_suffix('')
            modules['.'.join(rel.parts).removesuffix('.__init__')] = path
    graph = {m: {i for i in _runtime_imports(ast.parse(p.read_text())) if i in modules} - {m}
             for m, p in modules.items()}
    state, stack = {}, []

    def dfs(u: str) -> None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            assert state.get(v) != 1, 'import cycle: ' + ' -> '.join(stack[stack.index(v):] + [v])
            if v not in state:
                dfs(v)
        stack.pop()
        state[u] = 2

    for m in sorted(graph):
        if m not in state:
            dfs(m)

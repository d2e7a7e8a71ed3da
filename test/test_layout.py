"""The layers of the package as a rule: arrows point down, no circle, offline needs no rclpy."""

import ast
import pathlib
import subprocess
import sys

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / 'gear_twin'
LAYERS = {'core': 0, 'io': 1, 'asset': 1, 'offline': 2, 'nodes': 2, 'testing': 3, 'cli': 4,
          'demo': 4}
"""Layer of each subpackage (and top-level module): a module may import its own subpackage
and the layers below; ``io`` and ``asset``, ``offline`` and ``nodes`` sit side by side and
import neither."""
ASSET_MAY_IMPORT = ('gear_twin.core.params', 'gear_twin.core.geometry', 'gear_twin.core.streams')
"""The asset emulator's only imports from the core: not the twin's kernel (core.integrate,
core.stepper) nor anything built on it, so a test of the twin against the asset compares two
independent integrations."""
ROS = ('rclpy', 'std_msgs', 'diagnostic_msgs', 'rcl_interfaces', 'rosgraph_msgs', 'std_srvs',
       'sensor_msgs', 'ament_index_python', 'launch', 'launch_ros')
MODULES = sorted(PACKAGE.rglob('*.py'))


def _module_name(path):
    parts = ['gear_twin'] + list(path.relative_to(PACKAGE).with_suffix('').parts)
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def _type_checking_nodes(tree):
    """Return the ids of the nodes inside ``if TYPE_CHECKING:`` blocks (no import at run time)."""
    inside = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and 'TYPE_CHECKING' in ast.unparse(node.test):
            inside.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return inside


def _imports(path):
    """Yield (absolute module name, at module level) of every run-time import in ``path``."""
    tree = ast.parse(path.read_text())
    package = _module_name(path).split('.')
    if path.name != '__init__.py':
        package = package[:-1]
    module_level = {id(n) for n in tree.body}
    typing_only = _type_checking_nodes(tree)
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            module = '.'.join(base + ([node.module] if node.module else []))
            # ``from . import common`` names a module; ``from .x import name`` names x.
            names = [f'{module}.{a.name}' if _is_module(f'{module}.{a.name}') else module
                     for a in node.names]
        else:
            continue
        yield from ((n, id(node) in module_level) for n in names)


def _is_module(name):
    rel = pathlib.Path(*name.split('.')[1:])
    return (PACKAGE / rel).with_suffix('.py').exists() or (PACKAGE / rel / '__init__.py').exists()


def _room(name):
    """Return the subpackage (or top-level module) of ``gear_twin.<room>...``, or None."""
    parts = name.split('.')
    return parts[1] if len(parts) > 1 and parts[0] == 'gear_twin' else None


@pytest.mark.parametrize('path', MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_import_points_down_or_within_its_room(path):
    room = _room(_module_name(path))
    if room not in LAYERS:
        return                                   # gear_twin/__init__.py
    for name, _ in _imports(path):
        other = _room(name)
        if other is None or other == room or other == '__version__':
            continue
        assert other in LAYERS, f'{path.name} imports {name}'
        assert LAYERS[other] < LAYERS[room], f'{path.relative_to(PACKAGE)} imports {name}'


@pytest.mark.parametrize('path', [p for p in MODULES if _room(_module_name(p)) == 'core'],
                         ids=lambda p: p.name)
def test_core_imports_no_ros(path):
    for name, _ in _imports(path):
        assert not name.startswith(ROS), f'{path.name} imports {name}'


@pytest.mark.parametrize('path', [p for p in MODULES
                                  if _room(_module_name(p)) in ('io', 'offline', 'cli')],
                         ids=lambda p: str(p.relative_to(PACKAGE)))
def test_io_offline_and_cli_import_no_ros_at_module_level(path):
    for name, at_top in _imports(path):
        assert not (at_top and name.startswith(ROS)), f'{path} imports {name} at module level'


@pytest.mark.parametrize('path', [p for p in MODULES if _room(_module_name(p)) == 'asset'],
                         ids=lambda p: p.name)
def test_the_asset_shares_no_code_with_the_twins_kernel(path):
    for name, _ in _imports(path):
        assert not name.startswith(ROS), f'{path.name} imports {name}'
        if _room(name) not in (None, 'asset'):
            assert name in ASSET_MAY_IMPORT, f'{path.name} imports {name}'


def test_the_import_graph_has_no_circle():
    graph = {}
    for path in MODULES:
        graph[_module_name(path)] = {n for n, _ in _imports(path)
                                     if n.startswith('gear_twin.') and n != _module_name(path)}
    state, stack = {}, []

    def visit(module):
        state[module] = 'open'
        stack.append(module)
        for other in sorted(graph.get(module, ())):
            if other not in graph:
                continue
            if state.get(other) == 'open':
                circle = stack[stack.index(other):] + [other]
                raise AssertionError('import circle: ' + ' -> '.join(circle))
            if other not in state:
                visit(other)
        stack.pop()
        state[module] = 'done'
    for module in sorted(graph):
        if module not in state:
            visit(module)


def test_the_runtime_is_the_bottom_of_nodes_and_imports_only_the_standard_library():
    names = {n for n, _ in _imports(PACKAGE / 'nodes' / 'runtime.py')}
    at_top = {n for n, top in _imports(PACKAGE / 'nodes' / 'runtime.py') if top}
    assert not any(n.startswith('gear_twin') for n in names), names
    assert all(n.split('.')[0] in sys.stdlib_module_names for n in at_top), at_top


def test_params_is_the_leaf_of_the_core():
    names = {n for n, _ in _imports(PACKAGE / 'core' / 'params.py')}
    assert not any(n.startswith('gear_twin') for n in names), names


def test_offline_work_runs_without_rclpy(tmp_path):
    """Replay, the .rrd export, sweeps and calibration import with rclpy unavailable."""
    code = ('import sys; sys.modules["rclpy"] = None\n'
            'import gear_twin.offline.reanalyse, gear_twin.offline.reproduce\n'
            'import gear_twin.offline.campaign, gear_twin.offline.regime_map\n'
            'import gear_twin.io.rerun_log, gear_twin.cli, gear_twin.cli.commands\n'
            'assert "rclpy" not in [m for m in sys.modules if sys.modules[m] is not None]\n')
    subprocess.run([sys.executable, '-c', code], check=True, cwd=tmp_path)


def test_the_command_loads_nothing_heavy_before_it_knows_the_subcommand(tmp_path):
    """``gear-twin sim`` installs its signal handler before numpy, numba and rclpy load."""
    code = ('import sys, gear_twin.cli\n'
            'heavy = {"numpy", "numba", "rclpy", "scipy"} & set(sys.modules)\n'
            'assert not heavy, heavy\n')
    subprocess.run([sys.executable, '-c', code], check=True, cwd=tmp_path)

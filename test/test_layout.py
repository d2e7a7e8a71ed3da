"""The layers of the package as a rule: arrows point down, offline work needs no rclpy."""

import ast
import pathlib
import subprocess
import sys

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parent.parent / 'gear_twin'
LAYERS = {'core': 0, 'io': 1, 'offline': 2, 'nodes': 2, 'testing': 3}
"""Layer of each subpackage: a module may import its own layer and the ones below."""
ROS = ('rclpy', 'std_msgs', 'diagnostic_msgs', 'rcl_interfaces', 'rosgraph_msgs', 'std_srvs',
       'sensor_msgs', 'ament_index_python', 'launch', 'launch_ros')


def _imports(path, top_level_only):
    """Yield (absolute module name, at module level) of every import in ``path``."""
    tree = ast.parse(path.read_text())
    package = ['gear_twin'] + list(path.relative_to(PACKAGE).parent.parts)
    module_level = {id(n) for n in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            names = ['.'.join(base + ([node.module] if node.module else []))]
        else:
            continue
        at_top = id(node) in module_level
        if at_top or not top_level_only:
            yield from ((n, at_top) for n in names)


def _modules(subpackage):
    return sorted((PACKAGE / subpackage).rglob('*.py'))


@pytest.mark.parametrize('path', _modules('core'), ids=lambda p: p.name)
def test_core_imports_nothing_above_it_and_no_ros(path):
    for name, _ in _imports(path, top_level_only=False):
        assert not name.startswith(ROS), f'{path.name} imports {name}'
        if name.startswith('gear_twin.'):
            assert name.split('.')[1] == 'core', f'core/{path.name} imports {name}'


@pytest.mark.parametrize('path', _modules('io') + _modules('offline'), ids=lambda p: p.name)
def test_io_and_offline_import_no_ros_at_module_level(path):
    layer = LAYERS[path.relative_to(PACKAGE).parts[0]]
    for name, at_top in _imports(path, top_level_only=False):
        if at_top:
            assert not name.startswith(ROS), f'{path} imports {name} at module level'
        if name.startswith('gear_twin.') and name.split('.')[1] in LAYERS:
            below = LAYERS[name.split('.')[1]]
            assert below < layer or name.split('.')[1] == path.relative_to(PACKAGE).parts[0], \
                f'{path} imports {name} from a layer above or beside it'


def test_params_is_the_leaf_of_the_core():
    names = {n for n, _ in _imports(PACKAGE / 'core' / 'params.py', top_level_only=False)}
    assert not any(n.startswith('gear_twin') for n in names), names


def test_offline_work_runs_without_rclpy(tmp_path):
    """Replay, the .rrd export, sweeps and calibration import with rclpy unavailable."""
    code = ('import sys; sys.modules["rclpy"] = None\n'
            'import gear_twin.offline.reanalyse, gear_twin.offline.reproduce\n'
            'import gear_twin.offline.campaign, gear_twin.offline.regime_map\n'
            'import gear_twin.io.rerun_log, gear_twin.cli\n'
            'assert "rclpy" not in [m for m in sys.modules if sys.modules[m] is not None]\n')
    subprocess.run([sys.executable, '-c', code], check=True, cwd=tmp_path)

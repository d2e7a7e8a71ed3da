"""
twin.launch.py's composition without launch.

``nodes.launching.twin_specs`` from the launch arguments as text is what ``twin.launch.py``
hands to launch_ros.

Each twin reports under its own ``hardware_id``: the ``hardware_id`` argument, else the
namespace's name; in the root namespace with no argument the parameter file's value stays.
"""

import ast
import os

from gear_twin.nodes.launching import TWIN_ARGUMENTS, twin_specs

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_each_namespace_gets_its_own_hardware_id():
    left = twin_specs({'namespace': 'left', 'time_scale': '0.004'})
    right = twin_specs({'namespace': '/right/', 'time_scale': '0.004'})
    assert [s.parameters['hardware_id'] for s in left] == ['left', 'left']
    assert [s.parameters['hardware_id'] for s in right] == ['right', 'right']
    assert [s.fully_qualified_name for s in right] == ['/right/gear_sim', '/right/gear_monitor']


def test_the_hardware_id_argument_wins_and_the_root_keeps_the_file_value():
    named = twin_specs({'namespace': 'left', 'hardware_id': 'gearbox_7', 'time_scale': '1'})
    assert [s.parameters['hardware_id'] for s in named] == ['gearbox_7', 'gearbox_7']
    assert named[0].parameters['time_scale'] == 1.0
    root = twin_specs({'namespace': '', 'hardware_id': '', 'time_scale': '0.004'})
    assert all('hardware_id' not in s.parameters for s in root)
    given = twin_specs({'namespace': '', 'hardware_id': 'bench', 'omega': ' 2.7 ',
                        'backlash': ''})
    assert given[0].parameters == {'omega': 2.7, 'hardware_id': 'bench'}


def test_the_launch_file_declares_every_argument_twin_specs_reads():
    """twin.launch.py is parsed (launch is not on PyPI): one DeclareLaunchArgument per name."""
    with open(os.path.join(ROOT, 'launch', 'twin.launch.py')) as f:
        tree = ast.parse(f.read())
    declared = {node.args[0].value for node in ast.walk(tree)
                if isinstance(node, ast.Call) and getattr(node.func, 'id', '') ==
                'DeclareLaunchArgument'}
    assert set(TWIN_ARGUMENTS) <= declared, declared
    assert 'hardware_id' in declared

"""
Sim + monitor with config/params.yaml: ``ros2 launch gear_twin twin.launch.py``.

``params_file:=...`` picks another parameter file; ``time_scale:=1.0`` (or ``1``: the value is
passed as a double) runs in physical time; ``omega:=2.7`` / ``backlash:=0.5`` set the sim's
forcing frequency (/ omega_n) and half backlash (/ b_c) over the parameter file's (empty, the
default: the file's value); ``namespace:=left`` moves the twin (topics, nodes and status names);
``hardware_id:=gearbox_7`` names the plant in both nodes' /diagnostics statuses (empty, the
default: the namespace's name, ``left``; in the root namespace the parameter file's).
A value out of range (``core.params.FIELD_INFO``) stops the launch before any node starts. The
composition is ``gear_twin.nodes.launching.twin_specs`` (``nodes.fleet.twin``), a plain function
of the arguments. The launch shuts down when the sim exits.
``sigterm_timeout`` (launch's setting, 60 s here: ``nodes.fleet.LAUNCH_SIGTERM_TIMEOUT_S``) lets
a first start finish compiling.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration

from gear_twin.nodes.fleet import LAUNCH_SIGTERM_TIMEOUT_S
from gear_twin.nodes.launching import node_actions, TWIN_ARGUMENTS, twin_specs


def _twin(context):
    value = lambda name: LaunchConfiguration(name).perform(context)   # noqa: E731
    specs = twin_specs({name: value(name) for name in TWIN_ARGUMENTS})
    # the parameter file first: the explicit launch arguments win
    return node_actions(specs, [value('params_file').strip()])


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory('gear_twin'), 'config',
                                  'params.yaml')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file for gear_sim and gear_monitor'),
        DeclareLaunchArgument('time_scale', default_value='0.004',
                              description='simulated seconds per wall-clock second (double)'),
        DeclareLaunchArgument('omega', default_value='',
                              description='forcing frequency / omega_n of the sim (double; '
                                          'empty: the parameter file\'s)'),
        DeclareLaunchArgument('backlash', default_value='',
                              description='half backlash / b_c of the sim (double; empty: the '
                                          'parameter file\'s)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the twin (empty: the root)'),
        DeclareLaunchArgument('hardware_id', default_value='',
                              description='hardware_id of both nodes\' /diagnostics statuses '
                                          '(empty: the namespace\'s name; in the root '
                                          'namespace the parameter file\'s)'),
        DeclareLaunchArgument('sigterm_timeout', default_value=str(LAUNCH_SIGTERM_TIMEOUT_S),
                              description='s from SIGINT to SIGTERM (launch default 5: too short '
                                          'for a first start that compiles the kernels)'),
        OpaqueFunction(function=_twin),
    ])

"""
Sim + monitor with config/params.yaml: ``ros2 launch gear_twin twin.launch.py``.

``params_file:=...`` picks another parameter file; ``time_scale:=1.0`` (or ``1``: the value is
passed as a double) runs in physical time; ``namespace:=left`` moves the twin (topics, nodes
and status names). The launch shuts down when the sim exits. ``sigterm_timeout`` (launch's
setting, 60 s here: ``nodes.fleet.LAUNCH_SIGTERM_TIMEOUT_S``) lets a first start finish compiling.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from gear_twin.nodes.fleet import LAUNCH_SIGTERM_TIMEOUT_S


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory('gear_twin'), 'config',
                                  'params.yaml')
    params_file = LaunchConfiguration('params_file')
    namespace = LaunchConfiguration('namespace')
    time_scale = ParameterValue(LaunchConfiguration('time_scale'), value_type=float)
    sim = Node(package='gear_twin', executable='sim', name='gear_sim', namespace=namespace,
               output='screen', parameters=[params_file, {'time_scale': time_scale}])
    monitor = Node(package='gear_twin', executable='monitor', name='gear_monitor',
                   namespace=namespace, output='screen', parameters=[params_file])
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file for gear_sim and gear_monitor'),
        DeclareLaunchArgument('time_scale', default_value='0.004',
                              description='simulated seconds per wall-clock second (double)'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of the twin (empty: the root)'),
        DeclareLaunchArgument('sigterm_timeout', default_value=str(LAUNCH_SIGTERM_TIMEOUT_S),
                              description='s from SIGINT to SIGTERM (launch default 5: too short '
                                          'for a first start that compiles the kernels)'),
        sim, monitor,
        RegisterEventHandler(OnProcessExit(target_action=sim, on_exit=[
            EmitEvent(event=Shutdown(reason='gear_sim exited'))])),
    ])

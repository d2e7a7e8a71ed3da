"""
Sim + monitor with config/params.yaml: ``ros2 launch gear_twin twin.launch.py``.

``params_file:=...`` picks another parameter file; ``time_scale:=1.0`` runs in physical time.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    default_params = os.path.join(get_package_share_directory('gear_twin'), 'config',
                                  'params.yaml')
    params_file = LaunchConfiguration('params_file')
    time_scale = LaunchConfiguration('time_scale')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='parameter file for gear_sim and gear_monitor'),
        DeclareLaunchArgument('time_scale', default_value='0.004',
                              description='simulated seconds per wall-clock second'),
        Node(package='gear_twin', executable='sim', name='gear_sim', output='screen',
             parameters=[params_file, {'time_scale': time_scale}]),
        Node(package='gear_twin', executable='monitor', name='gear_monitor', output='screen',
             parameters=[params_file]),
    ])

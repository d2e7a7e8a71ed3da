"""
A fleet: ``ros2 launch gear_twin fleet.launch.py count:=4``.

N twins (sim + monitor in namespaces gear_1..gear_N, omega from ``omegas:='2.3,2.5'`` or spread
over ``omega_min``..``omega_max``) and one recorder for all (``record:=false``: none). The
composition is ``gear_twin.nodes.fleet.compose``, the one ``gear-twin fleet --count N`` starts
without launch. The launch shuts down when any sim exits; ``sigterm_timeout`` as in
twin.launch.py.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration

from gear_twin.nodes.fleet import compose, DEFAULT_OMEGA_RANGE, LAUNCH_SIGTERM_TIMEOUT_S
from gear_twin.nodes.launching import node_actions


def _fleet(context):
    value = lambda name: LaunchConfiguration(name).perform(context)   # noqa: E731
    omegas = [float(w) for w in value('omegas').replace(',', ' ').split()]
    sim = {'time_scale': float(value('time_scale'))}
    specs = compose(int(value('count')), omegas or None,
                    (float(value('omega_min')), float(value('omega_max'))), sim,
                    record=value('record').lower() in ('true', '1'))
    return node_actions(specs)


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('count', default_value='2', description='number of twins'),
        DeclareLaunchArgument('omegas', default_value='',
                              description="omega per twin, e.g. '2.3,2.5' (or one for all)"),
        DeclareLaunchArgument('omega_min', default_value=str(DEFAULT_OMEGA_RANGE[0]),
                              description='lowest omega of an even spread'),
        DeclareLaunchArgument('omega_max', default_value=str(DEFAULT_OMEGA_RANGE[1]),
                              description='highest omega of an even spread'),
        DeclareLaunchArgument('time_scale', default_value='0.004',
                              description='every sim\'s time_scale (double)'),
        DeclareLaunchArgument('record', default_value='true',
                              description='one gear_recorder for the whole fleet'),
        DeclareLaunchArgument('sigterm_timeout', default_value=str(LAUNCH_SIGTERM_TIMEOUT_S),
                              description='s from SIGINT to SIGTERM (launch default 5: too short '
                                          'for a first start that compiles the kernels)'),
        OpaqueFunction(function=_fleet),
    ])

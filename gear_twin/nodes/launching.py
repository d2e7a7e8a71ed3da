"""
launch_ros actions for ``nodes.fleet``'s ``NodeSpec``s: the one conversion both launch files use.

launch and launch_ros come with a ROS 2 install (they are not on PyPI), so they are imported
when the launch file calls ``node_actions``, not when this module is imported.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Iterable

if TYPE_CHECKING:
    from .fleet import NodeSpec


def node_actions(specs: Iterable[NodeSpec], parameter_files: Iterable[str] = ()) -> list[Any]:
    """
    Return the launch actions that start ``specs`` (``fleet.NodeSpec``s), in their order.

    Each node gets ``parameter_files`` first, then its spec's parameters (so those win). Every
    sim is followed by a handler that shuts the whole launch down when that sim exits.
    """
    from launch.actions import EmitEvent, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch_ros.actions import Node

    actions = []
    for spec in specs:
        node = Node(package='gear_twin', executable=spec.executable, name=spec.name,
                    namespace=spec.namespace, output='screen',
                    parameters=list(parameter_files) + ([spec.parameters] if spec.parameters
                                                        else []),
                    arguments=list(spec.arguments))
        actions.append(node)
        if spec.executable == 'sim':
            actions.append(RegisterEventHandler(OnProcessExit(target_action=node, on_exit=[
                EmitEvent(event=Shutdown(reason=f'{spec.fully_qualified_name} exited'))])))
    return actions

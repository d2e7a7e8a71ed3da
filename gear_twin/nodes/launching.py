"""
launch_ros actions for ``nodes.fleet``'s ``NodeSpec``s, and twin.launch.py's composition.

``node_actions`` is the one conversion both launch files use; ``twin_specs`` is twin.launch.py's
composition from its launch arguments.

launch and launch_ros come with a ROS 2 install (they are not on PyPI), so they are imported
when the launch file calls ``node_actions``, not when this module is imported; ``twin_specs``
needs neither, so it is tested without launch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Iterable, Mapping

from .fleet import twin

if TYPE_CHECKING:
    from .fleet import NodeSpec

TWIN_OVERRIDES = ('time_scale', 'omega', 'backlash')
"""gear_sim parameters that a non-empty twin.launch.py argument of the same name sets."""
TWIN_ARGUMENTS = ('namespace', 'hardware_id') + TWIN_OVERRIDES
"""The twin.launch.py arguments ``twin_specs`` reads (``params_file`` goes to ``node_actions``)."""


def twin_specs(arguments: Mapping[str, str]) -> list[NodeSpec]:
    """
    Return twin.launch.py's ``NodeSpec``s (``fleet.twin``) from its launch arguments (text).

    ``namespace``: the twin's ('' the root). ``hardware_id``: the /diagnostics hardware_id of
    both nodes; empty: the namespace's name (``left`` for ``/left``, as ``fleet.compose`` names
    its twins), so that twins in different namespaces report as different plants; empty in the
    root namespace: none given (the parameter file's value stays). ``TWIN_OVERRIDES`` set the
    sim's parameter of that name when not empty (doubles: text such as '1' becomes 1.0).
    """
    value = {name: str(arguments.get(name, '') or '').strip() for name in TWIN_ARGUMENTS}
    sim = {name: value[name] for name in TWIN_OVERRIDES if value[name]}
    hardware_id = value['hardware_id'] or value['namespace'].strip('/') or None
    return twin(value['namespace'] or '/', sim, hardware_id=hardware_id)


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

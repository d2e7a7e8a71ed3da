"""
ROS 2 nodes of gear_twin: ``sim`` (node gear_sim) and ``monitor`` (node gear_monitor).

Thin wiring over ``gear_twin.core``; each module runs as ``python -m gear_twin.nodes.<name>``.
"""

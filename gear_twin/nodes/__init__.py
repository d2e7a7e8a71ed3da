"""
ROS 2 nodes of gear_twin, thin wiring over ``gear_twin.core`` and ``gear_twin.io``.

``sim`` (gear_sim), ``monitor`` (gear_monitor), ``record`` (gear_recorder), ``viz`` (gear_viz)
and ``play`` (the ``replay`` executable: republishes a recording); ``common`` holds what they
share (QoS, descriptors, ``run``).Each module runs as
``python -m gear_twin.nodes.<name>``.
"""

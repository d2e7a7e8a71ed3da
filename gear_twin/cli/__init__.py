"""
The ``gear-twin`` command: the source's study, calibration, replay, and the ROS executables.

``gear-twin sim|monitor|record|viz|play|fleet ARGS`` runs that executable exactly as
``ros2 run gear_twin NAME ARGS`` does (``nodes.runtime.execute``: every argument,
``--ros-args`` and ``--help`` included, goes to it). Every other subcommand is offline work
(``cli.commands``). Only the standard library and ``nodes.runtime`` are imported before the
subcommand is known, so an executable's signal handler goes in before numpy, numba and rclpy
load.
"""

import sys

from ..nodes.runtime import execute, EXECUTABLES


def main(argv=None):
    """Entry point of ``gear-twin``; ``argv`` without the program name; returns the status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in EXECUTABLES:
        return execute(argv[0], [f'gear-twin {argv[0]}'] + argv[1:])
    from .commands import main as offline_main
    return offline_main(argv)

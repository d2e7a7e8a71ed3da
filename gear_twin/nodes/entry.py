"""
Console-script entry points: a node's SIGINT / SIGTERM handler goes in before its imports.

A node module imports numpy, numba, scipy and rclpy: 0.4-2 s, and about 30 s on a first start,
while numba compiles the kernels. A SIGINT in that time (a quick Ctrl-C, or ``ros2 launch``
stopping every node because one failed at once) ended the import with a KeyboardInterrupt
traceback and exit -2 ("process has died" in launch; found with the real jazzy launch). Here a
handler that only records the signal is installed first, then the node module is imported:
a signal during the imports ends the executable with exit 0 and no output, and one after them
is taken over by ``common.run`` (exit 0, nothing spun). Only the standard library is imported
here, so the window left is the interpreter's own start.
"""

import importlib
import signal
import sys

ROS_COMMANDS = {'sim': 'run the simulation node (ros2 run gear_twin sim)',
                'monitor': 'run the regime monitor node (ros2 run gear_twin monitor)',
                'record': 'record the twin\'s topics to MCAP (ros2 run gear_twin record)',
                'viz': 'stream the twin to a Rerun viewer (ros2 run gear_twin viz)',
                'fleet': 'N twins in namespaces gear_1..gear_N and one recorder (as '
                         'ros2 launch gear_twin fleet.launch.py)'}
"""``gear-twin`` subcommands that run a ROS node: every argument after the name goes to it."""
EARLY = []
"""The signal received before ``common.run`` installed its handler, if any."""


def _record(signum, frame):
    if not EARLY:
        EARLY.append(signum)


def _run(module, args=None):
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _record)
    node = importlib.import_module(f'gear_twin.nodes.{module}')
    if EARLY:
        return 0
    return node.main() if args is None else node.main(args)


def _executable(module):
    """Return the console-script function that runs ``gear_twin.nodes.<module>``."""
    def main():
        return _run(module)
    main.__doc__ = f'Run gear_twin.nodes.{module} with the early signal handler.'
    return main


sim, monitor, record, viz, fleet = map(_executable, ('sim', 'monitor', 'record', 'viz', 'fleet'))
replay = _executable('play')
"""``replay`` republishes a recording (``nodes.play``)."""


def gear_twin():
    """``gear-twin``: the ROS subcommands as the node executables, the rest through the CLI."""
    argv = sys.argv[1:]
    if argv and argv[0] in ROS_COMMANDS:
        return _run(argv[0], [f'gear-twin {argv[0]}'] + argv[1:])
    from ..cli import main
    return main(argv)

"""
The process runtime of every gear_twin executable: signals, start-up errors, the spin loop.

The bottom of ``gear_twin.nodes``: it imports only the standard library at module level, so an
executable can install its signal handler before the node module imports numpy, numba, scipy
and rclpy (0.4-2 s, and about 30 s on a first start while numba compiles the kernels).

- ``execute(name)`` runs executable ``name`` (``EXECUTABLES``): the scripts that
  ``ros2 run gear_twin NAME`` starts and ``gear-twin NAME`` both come here. A SIGINT / SIGTERM
  during the node module's imports ends the executable with exit 0 and no output.
- ``run(node_factory)`` is the ``main`` of every node: it builds the node, spins it until a
  signal or its ``finished`` future, and turns a bad start-up parameter into one line and
  exit status 2. Repeated signals while shutting down (a terminal's Ctrl-C reaches the whole
  process group, ``ros2 launch`` forwards a second SIGINT) are ignored.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from typing import TYPE_CHECKING, Any, Callable, Iterable, Optional, Sequence

if TYPE_CHECKING:
    from rclpy.node import Node

EXECUTABLES = {
    'sim': ('gear_twin.nodes.sim', 'run the simulation node (ros2 run gear_twin sim)'),
    'observer': ('gear_twin.nodes.observer', 'the state observer (ros2 run gear_twin observer)'),
    'monitor': ('gear_twin.nodes.monitor',
                'run the regime monitor node (ros2 run gear_twin monitor)'),
    'record': ('gear_twin.nodes.record',
               "record the twin's topics to MCAP (ros2 run gear_twin record)"),
    'viz': ('gear_twin.nodes.viz', 'stream the twin to a Rerun viewer (ros2 run gear_twin viz)'),
    'play': ('gear_twin.nodes.play', 'republish a recording to its topics with /clock, like '
                                     'ros2 bag play (ros2 run gear_twin play)'),
    'fleet': ('gear_twin.nodes.fleet', 'N twins in namespaces gear_1..gear_N and one recorder '
                                       '(as ros2 launch gear_twin fleet.launch.py)'),
    'asset': ('gear_twin.nodes.asset', 'run an emulated gear rig publishing the asset interface '
                                       '(ros2 run gear_twin asset)'),
}
"""Executable name -> (module whose ``main(argv)`` it runs, one-line help)."""

_EARLY = []
"""The signal received before ``run`` (or the fleet supervisor) took over, if any."""

SHUTDOWN_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _record_early(signum, frame):
    if not _EARLY:
        _EARLY.append(signum)


def early_signal() -> Optional[int]:
    """Return the SIGINT / SIGTERM received while the executable imported, or None."""
    return _EARLY[0] if _EARLY else None


def execute(name: str, args: Optional[Sequence[str]] = None) -> int:
    """
    Run executable ``name`` of ``EXECUTABLES``; return its exit status.

    ``args``: the full argv (program name first; default ``sys.argv``). The signal handler
    that only records a signal goes in before the node module is imported.
    """
    module, _ = EXECUTABLES[name]
    for sig in SHUTDOWN_SIGNALS:
        signal.signal(sig, _record_early)
    node = importlib.import_module(module)
    if _EARLY:
        ignore_signals_for_good()
        return 0
    return node.main(args)


def ignore_signals_for_good() -> None:
    """
    Ignore SIGINT and SIGTERM until the process exits.

    Python's finalisation restores SIG_DFL where a Python handler was set: a signal during
    the interpreter's exit would end it with -SIGINT.
    """
    for sig in SHUTDOWN_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def _ignore(signum, frame):
    pass


def _quiet_signals():
    """
    Ignore SIGINT and SIGTERM from now on (the node is shutting down).

    With a Python handler that does nothing, not SIG_IGN: a signal that arrived just before
    would otherwise be reported by Python as "ignored due to race condition".
    """
    for sig in SHUTDOWN_SIGNALS:
        signal.signal(sig, _ignore)


class _Stop:
    """
    SIGINT / SIGTERM: the first signal asks the spin loop to stop, later ones are ignored.

    No exception is raised asynchronously, so a signal at any moment (node
    construction, ``destroy_node``, a second Ctrl-C forwarded by ``ros2 launch``) leaves no
    half-built object and no traceback.
    """

    def __init__(self):
        self.signal = early_signal()
        self.wake = None          # the executor to wake, once it exists
        for sig in SHUTDOWN_SIGNALS:
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum, frame):
        _quiet_signals()
        if self.signal is None:
            self.signal = signum
            if self.wake is not None:
                self.wake.wake()

    def __bool__(self):
        return self.signal is not None


class StartupError(Exception):
    """A node cannot start (bad parameter, unusable output path): one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) and ROS arguments described in ``--help``."""

    def error(self, message):
        self.exit(2, f'{self.prog}: error: {message}\n')


ROS_ARGS_HELP = ('ROS arguments follow --ros-args: -p NAME:=VALUE sets a parameter, '
                 '--params-file FILE reads a parameter file, -r __ns:=/NAMESPACE moves the '
                 'node and its topics, -r __node:=NAME renames it.')


def node_parser(prog: str, doc: Optional[str]) -> argparse.ArgumentParser:
    """Return the option parser of a node executable: ``--help`` and no options of its own."""
    lines = (doc or '').strip().splitlines()
    return _Parser(prog=prog, description=lines[0].replace('``', '').strip() if lines else None,
                   epilog=ROS_ARGS_HELP)


def run(node_factory: Callable[[list[Any]], Node], args: Optional[Sequence[str]] = None,
        parser: Optional[argparse.ArgumentParser] = None,
        overrides: Optional[Callable[[argparse.Namespace], Iterable[Any]]] = None) -> int:
    """
    Run a node executable: the ``main`` of every gear_twin node.

    The node is spun until SIGINT / SIGTERM or until its ``finished`` future (if it has one)
    completes.

    Parameters
    ----------
    node_factory : callable
        Builds the node from the list of parameter overrides (``rclpy.parameter.Parameter``).
    args : sequence of str, optional
        The full argv (program name first; default ``sys.argv``).
    parser : argparse.ArgumentParser, optional
        Parses the arguments outside ``--ros-args`` (default: ``node_parser``, i.e.
        ``--help`` only).
    overrides : callable, optional
        Turns the parsed options into parameter overrides that win over ``-p``.

    Returns
    -------
    int
        The exit status: 0 on a signal at any moment (repeated signals while shutting down
        included), no traceback; 2 with one line on stderr for a bad start-up parameter or
        option; else the node's ``exit_code``.

    """
    stop = _Stop()
    import numba
    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, \
        InvalidParameterValueException, ParameterException
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    from rclpy.impl.implementation_singleton import rclpy_implementation

    argv = list(sys.argv if args is None else args)
    prog = os.path.basename(argv[0]) if argv and argv[0] else 'gear_twin'
    if parser is None:
        parser = node_parser(prog, sys.modules[node_factory.__module__].__doc__)
    try:
        plain_args = remove_ros_args(args=argv)[1:]
    except rclpy_implementation.UnknownROSArgsError as exc:
        print(f'{prog}: cannot start: unknown ROS arguments: {exc}', file=sys.stderr)
        ignore_signals_for_good()
        return 2
    except rclpy_implementation.RCLInvalidROSArgsError as exc:
        # rcl's message ends with its source locations (", at .../arguments.c:1325").
        print(f'{prog}: cannot start: {str(exc).split(", at /")[0]}', file=sys.stderr)
        ignore_signals_for_good()
        return 2
    options = parser.parse_args(plain_args)    # --help, bad options: exit
    # Single-lane steppers gain nothing from threads, and a parallel region waits for a worker
    # thread that a busy machine may not schedule for milliseconds.
    numba.set_num_threads(1)
    startup_errors = (ParameterException, InvalidParameterTypeException,
                      InvalidParameterValueException, StartupError, ValueError, TypeError,
                      OSError)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    context = rclpy.get_default_context()
    node, code = None, 0
    try:
        executor = SingleThreadedExecutor(context=context)
        stop.wake = executor
        try:
            if stop:                            # stopped before the node was built
                return code
            node = node_factory(list(overrides(options)) if overrides is not None else [])
        except startup_errors as exc:
            if not stop:
                # A bad parameter override or configuration at start-up: one line, no traceback.
                print(f'{prog}: cannot start: {exc}', file=sys.stderr)
                code = 2
            return code
        executor.add_node(node)
        finished = getattr(node, 'finished', None)
        while not stop and context.ok() and not (finished is not None and finished.done()):
            executor.spin_once(timeout_sec=0.1)
        if not stop:
            code = getattr(node, 'exit_code', 0)
    except ExternalShutdownException:
        pass
    finally:
        _quiet_signals()
        try:
            if node is not None:
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
            ignore_signals_for_good()
    return code

"""
A fleet of twins: N sim + monitor pairs in namespaces ``gear_1 .. gear_N`` and one recorder.

``twin`` is one twin's composition (node names, namespace, parameters) and ``compose`` the
fleet's, one ``twin`` per namespace: pure functions with no ROS or launch import.
``launch/twin.launch.py`` and ``launch/fleet.launch.py`` turn their ``NodeSpec``s into launch_ros
``Node`` actions, ``gear-twin fleet --count N`` (``main``) starts the same processes without
launch and stops them all on SIGINT / SIGTERM (or when a sim exits, as the launch file does):
sims and monitors first, the recorder last, so that it records to the end and closes its file.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import math
import os
import signal
import subprocess
import sys
import time
from typing import Any, Iterable, Mapping, Optional, Sequence

from ..core.params import FIELD_INFO
from ..io.children import die_with_parent
from . import runtime

NAMESPACE_PREFIX = 'gear_'
DEFAULT_OMEGA_RANGE = (2.3, 3.0)
"""omega spread over the seed's chaotic band into its period-1 range (README, "The model")."""
LAUNCH_SIGTERM_TIMEOUT_S = 60
"""The launch files' ``sigterm_timeout`` (launch's own setting; its default is 5 s): a node
stops within 0.1 s of a SIGINT once it runs, but one still being built (about 30 s on a first
start, while numba compiles and caches the kernels) stops only after that, and launch's default
5 s to SIGTERM plus 10 s to SIGKILL would kill it (as the real jazzy launch does)."""
STOP_TIMEOUT_S = float(LAUNCH_SIGTERM_TIMEOUT_S)
"""How long ``gear-twin fleet`` waits for its nodes after the SIGINTs before it kills them: as
long as launch, for the same reason. A Ctrl-C during a first start (4 nodes compiling at once
on 2 cores take over 80 s) must not kill the sims and monitors before their kernels are cached,
or the next start compiles again."""


@dataclass(frozen=True)
class NodeSpec:
    """One process of the fleet: which executable, under which name and namespace, with what."""

    executable: str          # setup.py console script / gear_twin.nodes module: sim, monitor ...
    name: str                # node name
    namespace: str           # absolute, '/' for the root
    parameters: dict[str, Any] = field(default_factory=dict)
    arguments: tuple[str, ...] = ()    # the executable's own options (before --ros-args)

    @property
    def module(self) -> str:
        """Return the module the executable runs: ``gear_twin.nodes.<executable>``."""
        return f'gear_twin.nodes.{self.executable}'

    @property
    def fully_qualified_name(self) -> str:
        """Return the node's name with its namespace, e.g. ``/gear_1/gear_sim``."""
        return self.namespace.rstrip('/') + '/' + self.name

    def ros_args(self) -> list[str]:
        """Return ``--ros-args`` with the namespace, node name and parameters of this node."""
        args = ['--ros-args', '-r', f'__node:={self.name}']
        if self.namespace != '/':
            args += ['-r', f'__ns:={self.namespace}']
        for name, value in self.parameters.items():
            args += ['-p', f'{name}:={yaml_value(value)}']
        return args

    def command(self, python: Optional[str] = None) -> list[str]:
        """Return the argv that runs this node (``python -m gear_twin.nodes.<x> ...``)."""
        return [python or sys.executable, '-m', self.module, *self.arguments, *self.ros_args()]


def yaml_value(value: Any) -> str:
    """
    Return ``value`` as a ``-p name:=value`` literal that rcl reads back with the same type.

    >>> [yaml_value(v) for v in (2, 2.0, 1e-05, True, 'twin', [1.0, 2.0])]
    ['2', '2.0', '1.0e-05', 'true', 'twin', '[1.0, 2.0]']
    """
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        text = repr(value)
        mantissa, e, exponent = text.partition('e')
        return (mantissa if '.' in mantissa else mantissa + '.0') + e + exponent
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(yaml_value(v) for v in value) + ']'
    return str(value)


def omegas_for(count: int, omegas: Optional[Sequence[float]] = None,
               omega_range: Optional[tuple[float, float]] = None) -> list[float]:
    """
    Return the ``count`` forcing frequencies of the fleet's twins (nondimensional omega).

    ``omegas`` (one per twin, or one for all), else ``omega_range`` (low, high) spread evenly,
    ends included (default ``DEFAULT_OMEGA_RANGE``). ValueError for a count below 1, a wrong
    number of omegas or one outside ``core.params.FIELD_INFO``'s range.
    """
    if count < 1:
        raise ValueError(f'count must be >= 1, got {count}')
    low, high = FIELD_INFO['omega'][1]
    if omegas:
        values = [float(w) for w in omegas]
        if len(values) == 1:
            values *= count
        if len(values) != count:
            raise ValueError(f'give one omega or {count} (one per twin), got {len(values)}')
    else:
        lo, hi = omega_range or DEFAULT_OMEGA_RANGE
        values = [lo + (hi - lo) * i / (count - 1) if count > 1 else lo for i in range(count)]
    for w in values:
        if not low <= w <= high:
            raise ValueError(f'omega must be in [{low:g}, {high:g}], got {w:g}')
    return values


SIM_DOUBLES = ('time_scale',) + tuple(name for name, (_, rng) in FIELD_INFO.items() if rng)
"""gear_sim parameters of type double: ``twin`` passes them as floats (rcl rejects an integer
for a double parameter: ``time_scale:=1`` from a launch command line must arrive as 1.0)."""


def _double(name, value):
    """Return ``value`` (a number or its text, e.g. a launch argument) as a finite float."""
    try:
        if isinstance(value, bool):
            raise ValueError
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(number):
        raise ValueError(f'{name} must be finite, got {value!r}')
    rng = FIELD_INFO[name][1] if name in FIELD_INFO else None
    if rng and not rng[0] <= number <= rng[1]:
        raise ValueError(f'{name} must be in [{rng[0]:g}, {rng[1]:g}], got {number:g}')
    return number


def twin(namespace: str = '/', sim_parameters: Optional[Mapping[str, Any]] = None,
         monitor_parameters: Optional[Mapping[str, Any]] = None,
         hardware_id: Optional[str] = None) -> list[NodeSpec]:
    """
    Return the two ``NodeSpec``s of one twin: ``gear_sim`` and ``gear_monitor``, in start order.

    ``namespace``: '' or '/' the root, 'left' or '/left' the namespace ``/left`` (made absolute).
    ``sim_parameters`` / ``monitor_parameters``: ROS parameters of the nodes, on top of whatever
    parameter file the caller also gives (a name left out keeps the file's or the node's value).
    The sim's double parameters (``SIM_DOUBLES``: ``time_scale``, simulated s per wall-clock s,
    and the model fields of ``core.params.FIELD_INFO``, nondimensional: ``omega`` = forcing
    frequency / omega_n, ``backlash`` = half backlash / b_c, ...) may be numbers or their text
    and become floats; a model field outside its ``FIELD_INFO`` range raises ValueError naming
    it. ``hardware_id`` (the /diagnostics statuses' hardware_id) goes to both nodes when given.
    """
    ns = '/' + namespace.strip('/')
    sim = {name: _double(name, value) if name in SIM_DOUBLES else value
           for name, value in (sim_parameters or {}).items()}
    monitor = dict(monitor_parameters or {})
    if hardware_id is not None:
        sim['hardware_id'] = monitor['hardware_id'] = hardware_id
    return [NodeSpec('sim', 'gear_sim', ns, sim), NodeSpec('monitor', 'gear_monitor', ns, monitor)]


def compose(count: int, omegas: Optional[Sequence[float]] = None,
            omega_range: Optional[tuple[float, float]] = None,
            sim_parameters: Optional[Mapping[str, Any]] = None,
            monitor_parameters: Optional[Mapping[str, Any]] = None, record: bool = True,
            record_arguments: Iterable[str] = (),
            prefix: str = NAMESPACE_PREFIX) -> list[NodeSpec]:
    """
    Return the fleet's ``NodeSpec``s, in start order.

    Per twin i = 1..count, ``twin``'s ``gear_sim`` and ``gear_monitor`` in namespace
    ``/<prefix>i`` (omega from ``omegas_for``, ``hardware_id`` = the namespace's name), then one
    ``gear_recorder`` in the root namespace recording every twin (its default selection) when
    ``record``. ``sim_parameters`` / ``monitor_parameters`` apply to every twin.
    """
    specs = []
    for i, omega in enumerate(omegas_for(count, omegas, omega_range), start=1):
        ns = f'/{prefix}{i}'
        specs += twin(ns, dict(sim_parameters or {}, omega=omega), monitor_parameters,
                      hardware_id=ns.strip('/'))
    if record:
        specs.append(NodeSpec('record', 'gear_recorder', '/', {}, tuple(record_arguments)))
    return specs


def _child_signals():
    # SIGINT ignored until the node's runtime.run installs its handler: a SIGINT while the child
    # still imports ends nothing (no KeyboardInterrupt traceback); _stop repeats it. SIGTERM
    # when the supervisor dies, even by SIGKILL (the children run in sessions of their own).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent()


def supervise(specs: Iterable[NodeSpec], python: Optional[str] = None,
              stop_timeout_s: float = STOP_TIMEOUT_S) -> int:
    """
    Start every spec as a process; stop them all on SIGINT / SIGTERM or when a sim exits.

    Children run in their own sessions (a terminal's Ctrl-C reaches this process only) and
    get one SIGINT each: first sims and monitors, then the recorder. Returns 0 when a signal
    stopped a fleet whose processes all exited 0, else the first non-zero exit status.
    """
    early = runtime.early_signal()
    stop = [early] if early is not None else []     # a signal that came during the imports

    def on_signal(signum, frame):
        stop.append(signum)
    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    procs = []
    try:
        for spec in specs:
            procs.append((spec, subprocess.Popen(spec.command(python), preexec_fn=_child_signals,
                                                 start_new_session=True)))
        print(f'gear-twin fleet: {len(procs)} processes: '
              + ', '.join(s.fully_qualified_name for s, _ in procs), flush=True)
        reason = None
        while reason is None:
            if stop:
                reason = 'signal'
            for spec, proc in procs:
                if spec.executable == 'sim' and proc.poll() is not None:
                    reason = f'{spec.fully_qualified_name} exited ({proc.returncode})'
                    break
            time.sleep(0.1)
        if reason != 'signal':
            print(f'gear-twin fleet: {reason}: stopping the fleet', file=sys.stderr, flush=True)
        first = [(s, p) for s, p in procs if s.executable != 'record']
        last = [(s, p) for s, p in procs if s.executable == 'record']
        codes = _stop(first, stop_timeout_s) + _stop(last, stop_timeout_s)
    finally:
        for spec, proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for s, handler in previous.items():
            signal.signal(s, handler)
    failed = [c for c in codes if c != 0]
    return failed[0] if failed else 0


def _stop(procs, timeout_s, repeat_s=1.0):
    """SIGINT every process (again every ``repeat_s``: one still starting ignores it)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and any(p.poll() is None for _, p in procs):
        for _, proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        end = min(deadline, time.monotonic() + repeat_s)
        while time.monotonic() < end and any(p.poll() is None for _, p in procs):
            time.sleep(0.05)
    codes = []
    for spec, proc in procs:
        if proc.poll() is None:
            print(f'gear-twin fleet: {spec.fully_qualified_name} did not stop: killed',
                  file=sys.stderr, flush=True)
            proc.kill()
        codes.append(proc.wait())
    return codes


def parser(prog: str = 'gear-twin fleet') -> argparse.ArgumentParser:
    """Return the option parser of ``gear-twin fleet``."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.strip().splitlines()[0])
    p.add_argument('--count', type=int, default=2, help='number of twins (default 2)')
    p.add_argument('--omegas', type=float, nargs='+', default=None,
                   help='omega of each twin (or one for all)')
    p.add_argument('--omega-range', type=float, nargs=2, default=None, metavar=('LO', 'HI'),
                   help='spread omega evenly over [LO, HI] (default %g %g)'
                        % DEFAULT_OMEGA_RANGE)
    p.add_argument('--time-scale', type=float, default=None,
                   help="every sim's time_scale (default: the sim's, 0.004)")
    p.add_argument('--samples-per-period', type=int, default=None,
                   help="every sim's samples_per_period")
    p.add_argument('--no-record', action='store_true', help='no recorder')
    p.add_argument('--output', default=None, help="the recorder's --output")
    return p


def main(args: Optional[Sequence[str]] = None) -> int:
    """
    Run ``gear-twin fleet``; return its exit status (2 for bad options).

    ``args`` the full argv (program name first; default ``sys.argv``).
    """
    argv = list(sys.argv if args is None else args)
    options = parser(os.path.basename(argv[0]) if argv else 'gear-twin fleet').parse_args(
        argv[1:])
    sim = {}
    if options.time_scale is not None:
        sim['time_scale'] = options.time_scale
    if options.samples_per_period is not None:
        sim['samples_per_period'] = options.samples_per_period
    try:
        specs = compose(options.count, options.omegas, options.omega_range, sim,
                        record=not options.no_record,
                        record_arguments=('--output', options.output) if options.output else ())
    except ValueError as exc:
        print(f'gear-twin fleet: error: {exc}', file=sys.stderr)
        return 2
    return supervise(specs)


if __name__ == '__main__':
    sys.exit(main())

"""
The main job: sim + monitor + recorder for a bounded time, a live omega ramp through the regimes.

``./run demo`` (or ``python -m gear_twin.demo [--duration S] [--out DIR]``). The sim starts at
omega 3.0 (period-1 in the seed preset, after a chaotic start-up transient of 200-400 periods)
at time_scale 0.01 (forcing at ~57 Hz of wall time); after 30 % of the run a live parameter change
starts a ramp of omega down to 2.3 (chaotic) over half the run.
The monitor's regime alerts are printed as they arrive on /diagnostics; the recorder writes a
rosbag2 directory (MCAP). At the end the recording is re-analysed offline (``gear-twin replay``),
compared window by window with what the live monitor published, and exported to Rerun
(``.rrd``); the paths and the commands to look at them are printed.
"""

import argparse
import math
import os
import random
import signal
import subprocess
import sys
import time

from .core import streams

STATUS_NAME = streams.status_name('gear_monitor', streams.REGIME_TASK)
RAMP = (3.0, 2.3)
"""omega from period-1 into chaos in the seed preset."""
TIME_SCALE = 0.01


def _shown(value):
    """Return a status number as the demo prints it ('?' when absent)."""
    return '?' if value is None else f'{value:.6g}'


def _warm_kernels():
    """Compile (or load from numba's cache) the kernels once, before three processes need them."""
    from .core.presets import preset
    from .core.stepper import GearStepper
    s = GearStepper(preset(), 256)
    s.enable_tangent()
    s.advance(1)


def _start(module, ros_args, env, log_path):
    log = open(log_path, 'w')
    return subprocess.Popen([sys.executable, '-m', module, *ros_args], env=env, stdout=log,
                            stderr=subprocess.STDOUT), log


def _stop(proc, timeout=20.0):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def _watch(duration, domain, warmup, ramp):
    """
    Print the monitor's alerts (changes on /diagnostics) for ``duration`` s; start the ramp.

    After ``warmup`` s the omega ramp is started live, through /gear_sim's set_parameters
    service (what ``ros2 param set`` does). Returns the alerts as (s, level, regime).
    """
    os.environ['ROS_DOMAIN_ID'] = domain
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from .nodes.common import DIAGNOSTICS_QOS, LEVEL_NAMES
    rclpy.init()
    node = rclpy.create_node('gear_twin_demo')
    params = AsyncParameterClient(node, 'gear_sim')
    start = time.monotonic()
    last, alerts = {}, []
    ramp_future = None

    def stamp():
        return f'[{time.monotonic() - start:6.1f} s]'

    def on_diag(msg):
        for st in msg.status:
            key = (st.level, st.message)
            if last.get(st.name) == key:
                continue
            last[st.name] = key
            if st.name == STATUS_NAME:
                try:
                    values = streams.RegimeStatus.from_message(st)
                except ValueError:
                    values = streams.RegimeStatus()
                shown = f' (period {values.period})' if values.period is not None else ''
                alerts.append((time.monotonic() - start, LEVEL_NAMES[st.level], st.message))
                print(f'{stamp()} ALERT {LEVEL_NAMES[st.level]:5s} {st.message}{shown}  '
                      f'omega={_shown(values.omega)} lambda1={_shown(values.lle)}', flush=True)
            elif st.name.startswith('gear_sim') and st.level == DiagnosticStatus.ERROR:
                print(f'{stamp()} SIM {st.message}', flush=True)

    node.create_subscription(DiagnosticArray, streams.DIAGNOSTICS_TOPIC, on_diag,
                             DIAGNOSTICS_QOS)
    try:
        while time.monotonic() - start < duration:
            rclpy.spin_once(node, timeout_sec=0.1)
            if ramp_future is None and time.monotonic() - start >= warmup \
                    and params.services_are_ready():
                ramp_future = params.set_parameters([
                    Parameter('ramp_start', value=RAMP[0]), Parameter('ramp_end', value=RAMP[1]),
                    Parameter('ramp_duration', value=float(ramp)),
                    Parameter('ramp_parameter', value='omega')])
                print(f'{stamp()} live change: omega ramps {RAMP[0]:g} -> {RAMP[1]:g} over '
                      f'{ramp:g} s (set_parameters on /gear_sim)', flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return alerts


def main(argv=None):
    ap = argparse.ArgumentParser(prog='gear_twin.demo', description=__doc__.splitlines()[1])
    ap.add_argument('--duration', type=float, default=45.0, help='wall-clock seconds (>= 15)')
    ap.add_argument('--out', default='out/demo', help='output directory')
    ap.add_argument('--omega', type=float, default=None,
                    help='hold this omega instead of the ramp (sample-point recordings)')
    ap.add_argument('--backlash', type=float, default=1.0, help='half backlash b')
    ap.add_argument('--samples-per-period', type=int, default=32,
                    help='published samples per forcing period (must divide 256)')
    ap.add_argument('--name', default=None, help='recording name (default twin_<date-time>)')
    ap.add_argument('--no-rerun', action='store_true', help='skip the .rrd export')
    args = ap.parse_args(argv)
    if not args.duration >= 15.0:
        ap.error('--duration must be >= 15 s')
    if args.samples_per_period < 1 or 256 % args.samples_per_period:
        ap.error('--samples-per-period must divide 256')
    for name in ('omega', 'backlash'):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            ap.error(f'--{name} must be a positive number')
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    name = args.name or f'twin_{time.strftime("%Y_%m_%d-%H_%M_%S")}'
    bag = os.path.join(out, name)
    domain = os.environ.get('ROS_DOMAIN_ID') or str(random.randint(1, 100))
    env = dict(os.environ, ROS_DOMAIN_ID=domain)
    print(f'gear_twin demo: {args.duration:g} s, ROS_DOMAIN_ID={domain}, output in {out}')
    print('compiling / loading the numerical kernels ...', flush=True)
    _warm_kernels()
    start_omega = RAMP[0] if args.omega is None else args.omega
    warmup = 0.3 * args.duration if args.omega is None else math.inf
    ramp = 0.5 * args.duration
    sim_args = ['--ros-args', '-p', f'time_scale:={TIME_SCALE!r}',
                '-p', f'omega:={float(start_omega)!r}',
                '-p', f'backlash:={float(args.backlash)!r}',
                '-p', f'samples_per_period:={args.samples_per_period}']
    procs = {}
    logs = []
    try:
        for node, module, pargs in (
                ('recorder', 'gear_twin.nodes.record', ['--output', bag]),
                ('monitor', 'gear_twin.nodes.monitor', []),
                ('sim', 'gear_twin.nodes.sim', sim_args)):
            procs[node], log = _start(module, pargs, env, os.path.join(out, f'{node}.log'))
            logs.append(log)
        print(f'sim at omega {start_omega:g}, b {args.backlash:g}; alerts as the monitor raises '
              'them:', flush=True)
        _watch(args.duration, domain, warmup, ramp)
    finally:
        codes = {node: _stop(procs[node]) for node in ('sim', 'monitor', 'recorder')
                 if node in procs}
        for log in logs:
            log.close()
    print(f'exit codes: {codes}')
    from .offline.reanalyse import format_table, replay
    result = replay(bag)
    print(f'\nrecording: {bag} ({result.report.messages} messages)')
    print(f'offline re-analysis ({result.windows} windows, {result.wall_seconds:.2f} s for '
          f'{result.log_seconds:.1f} s of recording):')
    print(format_table(result))
    both, same = result.window_agreement()
    print(f'windows analysed both live (recorded /gear/regime) and offline: {both}, with the '
          f'same regime: {same}')
    if not args.no_rerun:
        rrd = bag + '.rrd'
        from .io.rerun_log import log_recording
        log_recording(bag, rrd)
        print(f'\nRerun recording: {rrd}')
        print('look at it:   ./run rerun ' + os.path.relpath(rrd))
    print('replay it:    ./run gear-twin replay ' + os.path.relpath(bag))
    print('republish it: ./run gear-twin play ' + os.path.relpath(bag))
    return 0 if all(code == 0 for code in codes.values()) else 1


if __name__ == '__main__':
    sys.exit(main())

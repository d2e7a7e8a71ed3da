"""
The main job: sim + monitor + recorder for a bounded time, a live omega ramp through the regimes.

``./run demo`` (or ``python -m gear_twin.demo [--duration S] [--out DIR]``). The sim ramps omega
from 2.7 (period-1 in the seed preset) down to 2.2 (chaotic) over most of the run; the monitor's
regime alerts are printed as they arrive on /diagnostics; the recorder writes a rosbag2 directory
(MCAP). At the end the recording is re-analysed offline (``gear-twin replay``) and exported to
Rerun (``.rrd``), and the paths and commands to look at them are printed.
"""

import argparse
import os
import random
import signal
import subprocess
import sys
import time

STATUS_NAME = 'gear_monitor: regime'


def _warm_kernels():
    """Compile (or load from numba's cache) the kernels once, before three processes need them."""
    from .core.params import preset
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


def _watch(duration, env_domain):
    """Print the monitor's alerts (level changes on /diagnostics) for ``duration`` seconds."""
    os.environ['ROS_DOMAIN_ID'] = env_domain
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import ExternalShutdownException
    from .nodes.common import DIAGNOSTICS_QOS, LEVEL_NAMES
    rclpy.init()
    node = rclpy.create_node('gear_twin_demo')
    start = time.monotonic()
    last = {}

    def on_diag(msg):
        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            key = (st.level, st.message)
            if st.name == STATUS_NAME and last.get(st.name) != key:
                last[st.name] = key
                omega = values.get('omega', '?')
                lle = values.get('lle', '?')
                period = values.get('period', '')
                print(f'[{time.monotonic() - start:6.1f} s] ALERT {LEVEL_NAMES[st.level]:5s} '
                      f'{st.message}{f" (period {period})" if period not in ("", "None") else ""}'
                      f'  omega={omega} lambda1={lle}', flush=True)
            elif st.name.startswith('gear_sim') and st.level >= 2 and last.get(st.name) != key:
                last[st.name] = key
                print(f'[{time.monotonic() - start:6.1f} s] SIM {st.message}', flush=True)

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, DIAGNOSTICS_QOS)
    try:
        while time.monotonic() - start < duration:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None):
    ap = argparse.ArgumentParser(prog='gear_twin.demo', description=__doc__.splitlines()[1])
    ap.add_argument('--duration', type=float, default=45.0, help='wall-clock seconds (>= 15)')
    ap.add_argument('--out', default='out/demo', help='output directory')
    args = ap.parse_args(argv)
    if not args.duration >= 15.0:
        ap.error('--duration must be >= 15 s')
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    stamp = time.strftime('%Y_%m_%d-%H_%M_%S')
    bag = os.path.join(out, f'twin_{stamp}')
    domain = os.environ.get('ROS_DOMAIN_ID') or str(random.randint(1, 100))
    env = dict(os.environ, ROS_DOMAIN_ID=domain)
    print(f'gear_twin demo: {args.duration:g} s, ROS_DOMAIN_ID={domain}, output in {out}')
    print('compiling / loading the numerical kernels ...', flush=True)
    _warm_kernels()
    ramp = max(args.duration - 12.0, 5.0)
    sim_args = ['--ros-args', '-p', 'ramp_parameter:=omega', '-p', 'ramp_start:=2.7',
                '-p', 'ramp_end:=2.2', '-p', f'ramp_duration:={ramp:g}']
    procs = {}
    logs = []
    try:
        for name, module, pargs in (
                ('recorder', 'gear_twin.nodes.record', ['--output', bag]),
                ('monitor', 'gear_twin.nodes.monitor', []),
                ('sim', 'gear_twin.nodes.sim', sim_args)):
            procs[name], log = _start(module, pargs, env, os.path.join(out, f'{name}.log'))
            logs.append(log)
        print(f'sim: omega ramps 2.7 -> 2.2 over {ramp:g} s; alerts as the monitor raises them:',
              flush=True)
        _watch(args.duration, domain)
    finally:
        codes = {name: _stop(procs[name]) for name in ('sim', 'monitor', 'recorder')
                 if name in procs}
        for log in logs:
            log.close()
    print(f'exit codes: {codes}')
    from .replay import format_table, replay
    result = replay(bag)
    print(f'\nrecording: {bag} ({result.report.messages} messages)')
    print(f'offline re-analysis ({result.windows} windows, {result.wall_seconds:.2f} s for '
          f'{result.log_seconds:.1f} s of recording):')
    print(format_table(result))
    rrd = os.path.join(out, f'twin_{stamp}.rrd')
    from .io.rerun_log import log_recording
    log_recording(bag, rrd)
    print(f'\nRerun recording: {rrd}')
    print('look at it:   ./run rerun ' + os.path.relpath(rrd))
    print('replay it:    ./run gear-twin replay ' + os.path.relpath(bag))
    print('republish it: ./run gear-twin replay ' + os.path.relpath(bag) + ' --publish')
    return 0 if all(code == 0 for code in codes.values()) else 1


if __name__ == '__main__':
    sys.exit(main())

"""
The main job: a twin following a machine through a speed ramp into chaos, for a bounded time.

``./run demo`` (or ``python -m gear_twin.demo [--duration S] [--out DIR]``). The machine is the
asset emulator (``gear_asset``: its own DOP853 integration of the seed equations, publishing
only what a rig would, with sensor noise at 30 dB SNR, at time_scale 0.004) with a hidden
backlash 5 % above the twin's prior; its shaft speed ramps from omega 3.0 (period-1) to 2.52
(chaotic) over half the run, from 30 % of it. ``gear_observer`` follows the shaft and estimates
the state and the backlash from the transmission error alone; ``gear_monitor`` analyses the
observer's estimate as it would the sim's. The alerts (regime, stability, observer) are printed
as they arrive on /diagnostics, with the backlash estimate; the recorder writes a rosbag2
directory (MCAP) of the twin's and the asset's topics. At the end the recording is re-analysed
offline (``gear-twin replay``), compared window by window with what the live monitor published,
and exported to Rerun (``.rrd``: the estimate over the asset's true state, the backlash
estimate over the hidden one); the paths and the commands to look at them are printed.

``--self-contained``: the twin watches its own sim instead (sim + monitor + recorder): the sim
starts at omega 3.0 at time_scale 0.01 (forcing at ~57 Hz of wall time); after 30 % of the run
a live parameter change starts a ramp of omega down to 2.3 (chaotic) over half the run.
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
"""omega from period-1 into chaos in the seed preset (the self-contained sim)."""
TIME_SCALE = 0.01
ASSET_RAMP = (3.0, 2.52)
"""The asset's shaft speed, as omega: from period-1 into the chaotic band."""
ASSET_TIME_SCALE = 0.004
"""The asset's time scale (forcing at ~23 Hz of wall time at omega 3.0): the observer's
transmission-error updates (~1 ms per sample) keep up with room to spare."""
HIDDEN_BACKLASH_FACTOR = 1.05
"""The asset's backlash over the twin's prior: the observer must find it."""
SHOWN = {streams.status_name('gear_monitor', streams.STABILITY_TASK): 'STABILITY',
         streams.status_name('gear_observer', streams.OBSERVER_TASK): 'OBSERVER',
         streams.status_name('gear_asset', streams.ASSET_TASK): 'ASSET'}
"""The other statuses the demo prints on every change of level or message (and their tag)."""


def _shown(value):
    """Return a status number as the demo prints it ('?' when absent)."""
    return '?' if value is None else f'{value:.6g}'


def _warm_kernels(observer):
    """
    Compile (or load from numba's cache) the kernels once, before the processes need them.

    ``observer``: also the state observer's (the demo runs ``gear_observer``).
    """
    from .core.asset_observer import compile_kernels
    from .core.geometry import MEASURED_CHANNELS
    from .core.presets import preset
    from .core.stepper import GearStepper, SERIAL_BELOW
    s = GearStepper(preset(), 256)
    s.enable_tangent()
    s.advance(1)
    GearStepper([preset()] * SERIAL_BELOW, 256).advance(1)  # the parallel kernels (Floquet's)
    if observer:
        compile_kernels(preset(), MEASURED_CHANNELS[2:])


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
    Print the alerts (changes on /diagnostics) for ``duration`` s; start the sim's ramp.

    ``ramp``: after ``warmup`` s the sim's omega ramp is started live over ``ramp`` s, through
    /gear_sim's set_parameters service (what ``ros2 param set`` does); None: no sim (the asset
    ramps by itself). Returns the last status values of the observer (empty without one).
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
    params = AsyncParameterClient(node, 'gear_sim') if ramp is not None else None
    start = time.monotonic()
    last, observer = {}, {}
    ramp_future = None

    def stamp():
        return f'[{time.monotonic() - start:6.1f} s]'

    def on_diag(msg):
        for st in msg.status:
            if SHOWN.get(st.name) == 'OBSERVER':
                observer.clear()
                observer.update({kv.key: kv.value for kv in st.values})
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
                print(f'{stamp()} ALERT {LEVEL_NAMES[st.level]:5s} {st.message}{shown}  '
                      f'omega={_shown(values.omega)} lambda1={_shown(values.lle)}', flush=True)
            elif st.name in SHOWN:
                values = {kv.key: kv.value for kv in st.values}
                shown = f" (backlash {values['backlash']} +- {values.get('backlash_std', '?')})" \
                    if SHOWN[st.name] == 'OBSERVER' and 'backlash' in values else ''
                print(f'{stamp()} {SHOWN[st.name]:9s} {LEVEL_NAMES[st.level]:5s} {st.message}'
                      f'{shown}', flush=True)
            elif st.name.startswith('gear_sim') and st.level == DiagnosticStatus.ERROR:
                print(f'{stamp()} SIM {st.message}', flush=True)

    node.create_subscription(DiagnosticArray, streams.DIAGNOSTICS_TOPIC, on_diag,
                             DIAGNOSTICS_QOS)
    shown_at = 0.0
    try:
        while time.monotonic() - start < duration:
            rclpy.spin_once(node, timeout_sec=0.1)
            if 'backlash' in observer and time.monotonic() - shown_at >= 10.0:
                shown_at = time.monotonic()
                print(f"{stamp()} backlash estimate {observer['backlash']} +- "
                      f"{observer.get('backlash_std', '?')} b_c, omega "
                      f"{observer.get('omega', '?')}", flush=True)
            if params is not None and ramp_future is None \
                    and time.monotonic() - start >= warmup and params.services_are_ready():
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
    return observer


def main(argv=None):
    ap = argparse.ArgumentParser(prog='gear_twin.demo', description=__doc__.splitlines()[1])
    ap.add_argument('--duration', type=float, default=60.0, help='wall-clock seconds (>= 15)')
    ap.add_argument('--out', default='out/demo', help='output directory')
    ap.add_argument('--self-contained', action='store_true',
                    help='the twin watches its own sim (sim + monitor + recorder), no asset')
    ap.add_argument('--omega', type=float, default=None,
                    help='hold this omega instead of the ramp (sample-point recordings)')
    ap.add_argument('--backlash', type=float, default=1.0,
                    help="half backlash b: the sim's, or the observer's prior (the asset's is "
                         f'{HIDDEN_BACKLASH_FACTOR:g} times it)')
    ap.add_argument('--samples-per-period', type=int, default=32,
                    help="the sim's published samples per forcing period (must divide 256)")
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
    _warm_kernels(observer=not args.self_contained)
    ramp = 0.5 * args.duration
    if args.self_contained:
        start_omega = RAMP[0] if args.omega is None else args.omega
        warmup = 0.3 * args.duration if args.omega is None else math.inf
        nodes = (('recorder', 'gear_twin.nodes.record', ['--output', bag]),
                 ('monitor', 'gear_twin.nodes.monitor', []),
                 ('sim', 'gear_twin.nodes.sim', [
                     '--ros-args', '-p', f'time_scale:={TIME_SCALE!r}',
                     '-p', f'omega:={float(start_omega)!r}',
                     '-p', f'backlash:={float(args.backlash)!r}',
                     '-p', f'samples_per_period:={args.samples_per_period}']))
        intro = f'sim at omega {start_omega:g}, b {args.backlash:g}'
    else:
        hidden = HIDDEN_BACKLASH_FACTOR * args.backlash
        speed = (['-p', f'omega:={float(args.omega)!r}'] if args.omega is not None else [
            '-p', 'speed_profile:=ramp',
            '-p', f'speed_values:=[{ASSET_RAMP[0]!r}, {ASSET_RAMP[1]!r}]',
            '-p', f'speed_start_s:={0.3 * args.duration!r}',
            '-p', f'speed_duration_s:={ramp!r}'])
        nodes = (('recorder', 'gear_twin.nodes.record', ['--output', bag]),
                 ('monitor', 'gear_twin.nodes.monitor', []),
                 ('observer', 'gear_twin.nodes.observer', [
                     '--ros-args', '-p', f'backlash:={float(args.backlash)!r}']),
                 ('asset', 'gear_twin.nodes.asset', [
                     '--ros-args', '-p', f'time_scale:={ASSET_TIME_SCALE!r}',
                     '-p', f'backlash:={hidden!r}', '-p', 'snr_db:=30.0',
                     '-p', f'omega:={ASSET_RAMP[0]!r}', *speed]))
        intro = (f'asset at omega {ASSET_RAMP[0]:g}' + (
            f' (held at {args.omega:g})' if args.omega is not None else
            f', ramping to {ASSET_RAMP[1]:g} from {0.3 * args.duration:g} s over {ramp:g} s')
            + f', hidden backlash {hidden:g} b_c; the observer starts from {args.backlash:g}')
    procs = {}
    logs = []
    try:
        for node, module, pargs in nodes:
            procs[node], log = _start(module, pargs, env, os.path.join(out, f'{node}.log'))
            logs.append(log)
        print(f'{intro}; alerts as they are raised:', flush=True)
        observer = _watch(args.duration, domain, warmup if args.self_contained else 0.0,
                          ramp if args.self_contained and args.omega is None else None)
    finally:
        codes = {node: _stop(procs[node]) for node, _, _ in reversed(nodes) if node in procs}
        for log in logs:
            log.close()
    print(f'exit codes: {codes}')
    if not args.self_contained:
        print(f"backlash estimate {observer.get('backlash', '?')} +- "
              f"{observer.get('backlash_std', '?')} b_c against the hidden {hidden:g}")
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

"""
Offline re-analysis speed: ``gear-twin replay`` in forcing periods analysed per second.

Run: ./run python bench/bench_replay.py [LOG ...]
The logs: the sample logs in bags/ (recorded at time_scale 0.01, ~2 forcing periods per batch;
the ramp changes omega every batch) and a physical-rate recording written here (time_scale 1:
the sim's 50 Hz batches of ~96 periods at omega 2.52, 2 s). Forcing periods = the /gear/state
rows analysed / samples_per_period; the time: the whole ``replay`` call (reading, decoding,
windows, classification; the kernels already compiled), best of 3, on one core. Also in x real
time (the recording's wall-clock span / the time the re-analysis took).
Goal: >= 50 000 forcing periods per second on every log.

Where the time goes (one more run, timed by wrapping the compiled calls the shadow stepper
makes): the integration kernel (``integrate.batch.advance_serial``: every received period
integrated once with its tangent vectors, as the live monitor does), the step-map builds
(``step_maps_serial`` and ``block_maps_serial``: one per parameter set, so one per omega of a
ramp), and the rest (reading, decoding, ingest checks, window analysis). The kernel and the
map builds are the live monitor's own work on the same stream (bit-identical windows), so
periods / (kernel + maps) bounds the rate of this design. Beside them, the shadow kernel
alone on one trajectory with and without step maps (``stage_bound``): without them (the stage
evaluation, which rounds differently from the live monitor's windows) no map is built, so
that rate bounds a replay of a log whose parameters change every batch by any rounding.
"""

import contextlib
import time

import glob
import json
import os
import sys
import tempfile

import numpy as np

from gear_twin.core import stepper, streams
from gear_twin.core.presets import preset
from gear_twin.core.stepper import GearStepper
from gear_twin.offline.reanalyse import replay

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GOAL = 50000
OMEGA_N = 11952.311850403963      # rad/s: the seed's, as in the sample logs
STEPS, SPP, PUBLISH_HZ = 256, 16, 50.0


def physical_rate_log(path, seconds=2.0, omega=2.52, transient=300):
    """Write a recording of the seed at ``omega`` as the sim publishes it at time_scale 1."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from gear_twin.io.bag import McapLogWriter
    from gear_twin.io.batch import batch_message
    p = preset().with_changes(omega=omega)
    periods_per_s = omega * OMEGA_N / (2 * np.pi)
    periods = int(seconds * periods_per_s)
    s = GearStepper(p, STEPS)
    s.advance_periods(transient)
    start = s.state
    res = s.advance_periods(periods, record_every=STEPS // SPP)
    cycles = np.concatenate([[transient], res.record_steps / STEPS])
    rows = np.empty((cycles.size, len(streams.STATE)))
    rows[:, streams.STATE['t']] = cycles * 2 * np.pi / omega
    rows[:, streams.STATE['z1']:streams.STATE['z6'] + 1] = np.concatenate(
        [start[None], res.records[:, :, 0]])
    rows[:, streams.STATE['cycle']] = cycles
    rows[:, streams.STATE['omega']] = omega
    rows[:, streams.STATE['backlash']] = p.backlash
    text = json.dumps({'params': p.as_dict(), 'steps_per_period': STEPS,
                       'samples_per_period': SPP, 'epoch': 0, 'since_cycle': 0.0,
                       'time_scale': 1.0, 'omega_n_rad_s': OMEGA_N})
    per_batch = int(round(periods_per_s * SPP / PUBLISH_HZ))
    t0 = 1_700_000_000 * 10 ** 9
    with McapLogWriter(path) as writer:
        writer.add_topic('/gear/params', 'std_msgs/msg/String')
        writer.add_topic('/gear/state', streams.BATCH_TYPE)
        writer.write('/gear/params', serialize_message(String(data=text)), t0)
        for k, a in enumerate(range(0, rows.shape[0], per_batch)):
            msg = batch_message(streams.STATE.channels, rows[a:a + per_batch])
            t = t0 + int((k + 1) * 1e9 / PUBLISH_HZ)
            writer.write('/gear/state', serialize_message(msg), t)
    return path


def stage_bound(omega=2.52, periods=2000, transient=300):
    """Return {use_step_maps: periods per s} of ``GearStepper.shadow`` on the seed, best of 3."""
    p = preset().with_changes(omega=omega)
    out = {}
    for maps in (True, False):
        s = GearStepper(p, STEPS, use_step_maps=maps, serial=True)
        s.advance_periods(transient)
        section = s.advance_periods(periods, record_every=STEPS).records[:, :, 0]
        s.shadow(section[:10], transient)                     # compiled, tangents on
        best = np.inf
        for _ in range(3):
            t = time.perf_counter()
            s.shadow(section, transient)
            best = min(best, time.perf_counter() - t)
        out[maps] = periods / best
    return out


@contextlib.contextmanager
def timed_kernels():
    """Yield {'kernel': s, 'maps': s, 'builds': n}, filled while the body runs."""
    spent = {'kernel': 0.0, 'maps': 0.0, 'builds': 0}
    names = {'advance_serial': 'kernel', 'step_maps_serial': 'maps',
             'block_maps_serial': 'maps'}
    saved = {name: getattr(stepper, name) for name in names}

    def wrap(name, f):
        def timed(*args):
            t = time.perf_counter()
            try:
                return f(*args)
            finally:
                spent[names[name]] += time.perf_counter() - t
                spent['builds'] += name == 'step_maps_serial'
        return timed

    for name, f in saved.items():
        setattr(stepper, name, wrap(name, f))
    try:
        yield spent
    finally:
        for name, f in saved.items():
            setattr(stepper, name, f)


def main(paths):
    with tempfile.TemporaryDirectory() as tmp:
        paths = paths or sorted(glob.glob(os.path.join(ROOT, 'bags', '*'))) + [
            physical_rate_log(os.path.join(tmp, 'physical_rate_omega_2.52.mcap'))]
        replay(paths[0])                               # compile / load the kernels
        rates, bounds = [], []
        for path in paths:
            best = min((replay(path) for _ in range(3)), key=lambda r: r.wall_seconds)
            rate = best.periods / best.wall_seconds
            rates.append(rate)
            print(f'{os.path.basename(path)}: {best.report.messages} messages, '
                  f'{best.state_rows} state rows = {best.periods:.0f} forcing periods, '
                  f'{best.windows} windows, analysed in {best.wall_seconds:.3f} s = '
                  f'{rate:.0f} periods/s ({best.log_seconds / best.wall_seconds:.0f}x real '
                  'time)')
            if not best.report.ok:
                print(f'  warning: {best.report}')
            with timed_kernels() as spent:
                run = replay(path)
            compiled = spent['kernel'] + spent['maps']
            bounds.append(run.periods / compiled)
            print(f'  of {run.wall_seconds * 1e3:.1f} ms: kernel {spent["kernel"] * 1e3:.1f} ms '
                  f'({run.periods / spent["kernel"]:.0f} periods/s alone), '
                  f'{spent["builds"]} step-map builds {spent["maps"] * 1e3:.1f} ms, '
                  f'the rest {(run.wall_seconds - compiled) * 1e3:.1f} ms; kernel and maps '
                  f'alone: {bounds[-1]:.0f} periods/s')
    bound = stage_bound()
    print(f'shadow kernel alone, {STEPS} steps per period, omega 2.52: {bound[True]:.0f} '
          f'periods/s with step maps, {bound[False]:.0f} without (the stage evaluation: no '
          'map builds, other rounding than the live monitor)')
    low = min(rates)
    print(f'replay_periods_per_s: {low:.0f} (slowest log) to {max(rates):.0f}; kernel and '
          f'step maps alone: {min(bounds):.0f} to {max(bounds):.0f}')
    print(f'goal replay_periods_per_s: {low:.0f} (target {GOAL}): '
          f'{"met" if low >= GOAL else "not met"}')


if __name__ == '__main__':
    main(sys.argv[1:])

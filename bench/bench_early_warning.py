"""
The early warning on a live ramp: sim and monitor as processes, omega ramped through the flip.

Run: ./run python bench/bench_early_warning.py [--seconds 300]
The sim at its default time scale (0.004: about 19 forcing periods per wall s at omega 2.7)
ramps omega 3.0 -> 2.6 over ``--seconds`` of wall time (the sim's ``ramp_parameter``), the monitor
at its defaults (window 64 periods, hop 16; its envelope cache off: it does not enter the
stability status' level). A probe records the monitor's windows on gear/regime (regime, period,
omega of each) and its stability status on /diagnostics. Reported:

- the first 'approaching period doubling' WARN: its wall time and the omega of the sim's
  /gear/params then, and whether the windows were still period-1 (the goal: before the flip);
- the flip as the windows see it: the first window of period 2 after the warning (its omega);
- the lead time, wall s and omega; the flip of the period-1 branch by continuation (Floquet
  multiplier through -1, test_floquet.py: between omega 2.727 and 2.731) for reference;
- a second ramp 3.1 -> 2.8 over the same time, periodic throughout: the WARNs it raised (goal 0).

Goals: the WARN arrives while the orbit is still period-1 and before the flip;
no false warning on the periodic ramp. One run each; the lead time moves with the ramp rate.
"""

import argparse
import os
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from gear_twin.core import streams  # noqa: E402
from gear_twin.nodes.monitor import NODE_NAME as MONITOR  # noqa: E402
from gear_twin.testing.probe import stop, TwinProbe, wait_until  # noqa: E402

DOMAIN_ID = 1 + os.getpid() % 100
STABILITY = streams.status_name('/' + MONITOR, streams.STABILITY_TASK)


def start(module, args):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    return subprocess.Popen([sys.executable, '-m', module, '--ros-args', *args], cwd=ROOT,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def windows(probe, t0):
    """Return [(arrival, omega, window regime, period)] of the monitor's windows since t0."""
    out, seen = [], set()
    with probe.lock:
        regimes = [(t, m) for t, m in probe.regimes if t >= t0]
    for t, msg in regimes:
        s = streams.RegimeStatus.from_message(msg)
        if s.t_end is None or s.t_end in seen or s.omega is None:
            continue
        seen.add(s.t_end)
        out.append((t, s.omega, s.window_regime, s.period))
    return out


def omega_at(probe, t):
    """Return the omega of the last /gear/params that arrived at or before monotonic time t."""
    with probe.lock:
        texts = [m.data for u, m in probe.params if u <= t]
    return streams.parse_params(texts[-1])['model'].omega if texts else float('nan')


def ramp(probe, start_omega, end_omega, seconds):
    """Run one ramp in fresh processes; return (windows, warnings [(arrival, omega, msg)])."""
    sim = start('gear_twin.nodes.sim', ['-p', f'omega:={start_omega}'])
    mon = start('gear_twin.nodes.monitor', ['-p', 'envelope_cache:=false'])
    try:
        t_ready = time.monotonic()
        wait_until(lambda: [w for w in windows(probe, t_ready) if w[3] == 1], 240,
                   'a period-1 window before the ramp')
        results = probe.set_parameters('/gear_sim', {
            'ramp_start': float(start_omega), 'ramp_end': float(end_omega),
            'ramp_duration': float(seconds), 'ramp_parameter': 'omega'})
        assert all(r.successful for r in results), [r.reason for r in results]
        t0 = time.monotonic()
        time.sleep(seconds + 5.0)
        warnings = []
        for t, status in probe.statuses(STABILITY, t0):
            if status.level == DiagnosticStatus.WARN:
                warnings.append((t - t0, omega_at(probe, t), status.message))
        return [(t - t0, *rest) for t, *rest in windows(probe, t0)], warnings
    finally:
        stop(mon)
        stop(sim)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--seconds', type=float, default=300.0)
    args = ap.parse_args()
    probe = TwinProbe(DOMAIN_ID, 'gear_twin_bench')
    try:
        wins, warns = ramp(probe, 3.0, 2.6, args.seconds)
        first = warns[0] if warns else None
        if first is None:
            print('goal warning before the flip: no WARN on the ramp 3.0 -> 2.6 (target a WARN '
                  'while period-1): not met')
        else:
            before = [w for w in wins if w[0] <= first[0]]
            still_p1 = bool(before) and before[-1][3] == 1
            flip = next((w for w in wins if w[0] > first[0] and w[3] == 2), None)
            print(f'first WARN at {first[0]:.1f} s, omega {first[1]:.4f}: {first[2]}')
            print(f'last window before it: omega {before[-1][1]:.4f}, '
                  f'{before[-1][2]} period {before[-1][3]}' if before else 'no window before it')
            if flip is not None:
                print(f'first period-2 window after it: {flip[0]:.1f} s, omega {flip[1]:.4f}; '
                      f'lead {flip[0] - first[0]:.1f} s, {first[1] - flip[1]:.4f} in omega '
                      '(the branch flips between 2.727 and 2.731 by continuation)')
            else:
                print('no period-2 window after the WARN')
            met = still_p1 and flip is not None and flip[0] > first[0]
            print(f'goal warning before the flip: WARN at omega {first[1]:.4f}, the windows '
                  f'{"still" if still_p1 else "no longer"} period-1'
                  + (f', lead {flip[0] - first[0]:.1f} s' if flip else '')
                  + f' (target before the flip): {"met" if met else "not met"}')
        periods = [w[3] for w in wins]
        print(f'ramp 3.0 -> 2.6: {len(wins)} windows, periods seen {sorted(set(periods), key=str)}'
              f', {len(warns)} WARN statuses')
        wins2, warns2 = ramp(probe, 3.1, 2.8, args.seconds)
        print(f'ramp 3.1 -> 2.8: {len(wins2)} windows, periods seen '
              f'{sorted(set(w[3] for w in wins2), key=str)}')
        print(f'goal no false warning on a periodic ramp: {len(warns2)} WARN statuses '
              f'(target 0): {"met" if not warns2 else "not met"}')
    finally:
        probe.close()


if __name__ == '__main__':
    main()

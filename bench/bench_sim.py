"""
Benchmarks of the ROS 2 twin loop with real processes (figures for the README).

1. gear_sim at time_scale 1.0 (physical time, mesh ~4.4 kHz) with a subscriber on /gear/state:
   the node's busy wall time per simulated second (its own /diagnostics ``busy_s_per_sim_s``),
   its process CPU per wall second (/proc), and whether it kept pace (real_time_factor).
2. End-to-end latency: sim + monitor at time_scale 0.05 with the monitor's default window (64
   periods, hop 16, hysteresis 2); omega is switched live 3.0 -> 2.2 (periodic -> chaos) through
   /gear_sim/set_parameters; the wall time from the service reply to the ERROR on /diagnostics
   and the number of windows of the new epoch it took.
3. Monitor CPU at the default rates (time_scale 0.004, window 64, hop 16).

Usage: ``python bench/bench_sim.py [--seconds 8] [--repeats 3]``. Prints the figures and a final
``ratio`` line.
"""

import argparse
import os
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from gear_twin.nodes.monitor import STATUS_NAME  # noqa: E402
from gear_twin.nodes.sim import STATUS_NAME as SIM_STATUS  # noqa: E402
from gear_twin.testing.probe import stop, TwinProbe, wait_until as wait_for  # noqa: E402

DOMAIN_ID = 1 + os.getpid() % 100
TICKS = os.sysconf('SC_CLK_TCK')


def start(module, args):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    return subprocess.Popen([sys.executable, '-m', module, '--ros-args', *args], cwd=ROOT,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def cpu_s(proc):
    """Return utime + stime of the process (all its threads), s."""
    with open(f'/proc/{proc.pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def set_omega(client, value):
    """Set omega live; return the monotonic time of the service's reply."""
    assert client.set_parameter('omega', value).successful
    return time.monotonic()


def kv(status):
    return {k.key: k.value for k in status.values}


def bench_realtime(client, seconds, spp, steps, rate):
    sim = start('gear_twin.nodes.sim', ['-p', 'time_scale:=1.0', '-p', 'omega:=2.3',
                                        '-p', f'samples_per_period:={spp}',
                                        '-p', f'steps_per_period:={steps}',
                                        '-p', f'publish_rate:={float(rate)}'])
    try:
        wait_for(lambda: client.batches['state'], 120, 'sim started')
        time.sleep(2.0)                     # let the discovery and the first chunks settle
        t0, c0 = time.monotonic(), cpu_s(sim)
        time.sleep(seconds)
        t1, c1 = time.monotonic(), cpu_s(sim)
        diags = [kv(s) for _, s in client.statuses(SIM_STATUS, t0 + 1.0)]
    finally:
        stop(sim)
    busy = [float(d['busy_s_per_sim_s']) for d in diags]
    rtf = [float(d['real_time_factor']) for d in diags]
    overruns = int(diags[-1]['overruns']) - int(diags[0]['overruns']) if diags else -1
    return {'spp': spp, 'steps': steps, 'rate': rate, 'busy_per_sim_s': sum(busy) / len(busy),
            'busy_max': max(busy), 'cpu_per_wall_s': (c1 - c0) / (t1 - t0),
            'rtf_min': min(rtf), 'overruns': overruns,
            'samples_per_s': float(diags[-1]['samples_per_s'])}


def bench_latency(client, repeats):
    sim = start('gear_twin.nodes.sim', ['-p', 'time_scale:=0.05', '-p', 'omega:=3.0'])
    mon = start('gear_twin.nodes.monitor', [])
    out = []
    try:
        for _ in range(repeats):
            t = set_omega(client, 3.0) if out else time.monotonic()
            wait_for(lambda: [s for _, s in client.statuses(STATUS_NAME, t)
                              if s.level == DiagnosticStatus.OK], 120, 'OK')
            epoch = client.latest_params()['epoch']
            t_change = set_omega(client, 2.2)
            wait_for(lambda: client.latest_params()['epoch'] != epoch, 10, 'new epoch')
            t_alert, status = wait_for(lambda: [x for x in client.statuses(STATUS_NAME, t_change)
                                                if x[1].level == DiagnosticStatus.ERROR], 60,
                                       'ERROR')[0]
            windows = int(kv(status)['windows_since_reset'])
            out.append((t_alert - t_change, windows))
    finally:
        stop(mon)
        stop(sim)
    return out


def bench_monitor_cpu(client, seconds):
    t_start = time.monotonic()
    sim = start('gear_twin.nodes.sim', [])
    mon = start('gear_twin.nodes.monitor', [])
    try:
        wait_for(lambda: [s for _, s in client.statuses(STATUS_NAME, t_start)
                          if s.level != DiagnosticStatus.STALE], 120, 'the first regime')
        time.sleep(1.0)
        t0, c0, s0 = time.monotonic(), cpu_s(mon), cpu_s(sim)
        time.sleep(seconds)
        t1, c1, s1 = time.monotonic(), cpu_s(mon), cpu_s(sim)
    finally:
        stop(mon)
        stop(sim)
    return (c1 - c0) / (t1 - t0), (s1 - s0) / (t1 - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=8.0)
    ap.add_argument('--repeats', type=int, default=3)
    args = ap.parse_args()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    client = TwinProbe(DOMAIN_ID, 'gear_twin_bench')
    try:
        print(f'# {os.cpu_count()} CPUs, python {sys.version.split()[0]}')
        rt = []
        for spp, steps, rate in ((4, 256, 50), (4, 256, 10), (32, 256, 50), (4, 128, 50)):
            r = bench_realtime(client, args.seconds, spp, steps, rate)
            rt.append(r)
            print(f'sim time_scale 1.0, steps_per_period {steps}, samples_per_period {spp}, '
                  f'publish_rate {rate} Hz: '
                  f'busy {1e3 * r["busy_per_sim_s"]:.1f} ms per simulated s '
                  f'(max {1e3 * r["busy_max"]:.1f}), process CPU {100 * r["cpu_per_wall_s"]:.1f} '
                  f'% of a core, real-time factor >= {r["rtf_min"]:.3f}, '
                  f'{r["overruns"]} overruns, {r["samples_per_s"]:.0f} samples/s', flush=True)
        lat = bench_latency(client, args.repeats)
        for dt, n in lat:
            print(f'latency omega 3.0 -> 2.2 to ERROR: {dt:.3f} s wall, {n} windows', flush=True)
        mon_cpu, sim_cpu = bench_monitor_cpu(client, args.seconds)
        print(f'default rates (time_scale 0.004): monitor CPU {100 * mon_cpu:.1f} %, '
              f'sim CPU {100 * sim_cpu:.1f} % of a core', flush=True)
        worst = max(dt for dt, _ in lat)
        worst_n = max(n for _, n in lat)
        best = min(rt, key=lambda r: r['busy_per_sim_s'])
        print(f'ratio: sim busy per simulated s at time_scale 1.0 = '
              f'{100 * rt[0]["busy_per_sim_s"]:.1f} % at the defaults (256 steps, 50 Hz; 4 '
              f'samples), best {100 * best["busy_per_sim_s"]:.1f} % ({best["steps"]} steps, '
              f'{best["rate"]} Hz) (goal <= 5 %); latency {worst:.2f} s '
              f'(goal <= 1 s), {worst_n} windows (goal <= 2)')
    finally:
        client.close()


if __name__ == '__main__':
    main()

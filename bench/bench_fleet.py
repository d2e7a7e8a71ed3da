"""
Fleet scale: how many twins keep up at the physical time scale on this machine (README figure).

For each fleet size N, ``nodes.fleet.compose(N)`` (the processes of ``gear-twin fleet``) runs at
``time_scale`` 1.0 with 4 samples per period and 10 chunks per second (README, "Time"), one
recorder for all. After a settling time, for ``--seconds``: the CPU of every process (/proc,
utime + stime, all threads) per wall second, each sim's real-time factor (its /diagnostics
``real_time_factor``), and each monitor's lag behind its sim (forcing periods between the sim's
``t`` and the monitor's last window end ``t_end``) at the start and the end of the interval. A
fleet keeps up when every sim's mean real-time factor is >= 0.99 and no lag grew by more than
half a second of stream (the 1 Hz statuses and 10 Hz batches make the lag itself jitter by
about one batch, ~440 periods). The recording (a rosbag2 directory) is then read back with the
independent rosbags library: every twin's /gear/state rows must follow each other without a
gap in the cycle (a lost batch shows as one). Beside it the recorder's own account: its
``gear_recorder: recording`` status (the gaps and lost batches it reported, and how long after
the first gap's log time its first status with a loss arrived) and the counts stored in the
recording. A recording's state is *whole* when rosbags finds no gap in any twin's state and the
recorder reports no state batch lost; it is *complete* when, besides, the recorder reports no
message lost on any topic (DDS reports the latched depth-1 /gear/regime messages a monitor
overwrites before they are delivered); streams the recorder shed under overload
(displacement, force: derived from the state) are listed apart. ``--profile`` runs the first
twin's monitor under cProfile and prints where its time goes.

Usage: ``python bench/bench_fleet.py [--sizes 1 2 4 8] [--seconds 60] [--profile]``. Prints a
table, the largest fleet that keeps up and the largest whose recording is complete, and a
final ``ratio`` line (CPU per twin at the largest size over that at N = 1).
"""

import argparse
import math
import os
import pstats
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from gear_twin.core import streams  # noqa: E402
from gear_twin.nodes.fleet import compose  # noqa: E402
from gear_twin.testing.probe import TwinProbe, wait_until  # noqa: E402

DOMAIN_ID = 181 + os.getpid() % 40
TICKS = os.sysconf('SC_CLK_TCK')
SIM = {'time_scale': 1.0, 'samples_per_period': 4, 'publish_rate': 10.0}
MESH_HZ = 4375.0
"""Forcing periods per wall second at the default omega 2.3 and time_scale 1.0 (README)."""


def cpu_s(proc):
    """Return utime + stime of the process (all its threads), s; 0 once it has gone."""
    try:
        with open(f'/proc/{proc.pid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
    except FileNotFoundError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / TICKS


def kv(status):
    return {k.key: k.value for k in status.values}


def latest(probe, name):
    statuses = probe.statuses(name)
    return kv(statuses[-1][1]) if statuses else None


def lags(probe, n):
    """
    Return {twin: monitor lag in forcing periods} (None where not known yet).

    The lag when the monitor's last status arrived: the sim's cycle then (from its last 1 Hz
    status, carried forward at the sim's pace, mesh_frequency_hz x time_scale periods per wall
    second) minus the cycle of the monitor's last window end.
    """
    out = {}
    for i in range(1, n + 1):
        sims = probe.statuses(f'gear_{i}/gear_sim: simulation')
        mons = [(t, streams.RegimeStatus.from_message(s))
                for t, s in probe.statuses(f'gear_{i}/gear_monitor: regime')]
        mons = [(t, m) for t, m in mons if m.t_end is not None]
        if not sims or not mons:
            out[i] = None
            continue
        (t_sim, sim), (t_mon, mon) = (sims[-1][0], kv(sims[-1][1])), mons[-1]
        omega = float(sim['omega'])
        pace = float(sim['mesh_frequency_hz']) * float(sim['time_scale'])
        sim_cycle = float(sim['t']) * omega / (2 * math.pi) + (t_mon - t_sim) * pace
        out[i] = sim_cycle - mon.t_end * omega / (2 * math.pi)
    return out


def recording_gaps(path, n):
    """
    Return ({twin: (state batches, samples, gaps)}, log time of the first gap in ns or None).

    Read with rosbags (not gear_twin's reader). A gap is a cycle step other than
    1 / samples_per_period between two consecutive recorded /gear_i/gear/state rows: a batch
    the recorder lost (or received out of order).
    """
    from pathlib import Path
    from rosbags.highlevel import AnyReader
    from gear_twin.core import streams
    topics = {f'/gear_{i}/{streams.STATE_TOPIC}': i for i in range(1, n + 1)}
    last, out, first_gap = {}, {i: [0, 0, 0] for i in topics.values()}, None
    step = 1.0 / SIM['samples_per_period']
    with AnyReader([Path(path)]) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        for c, t, raw in reader.messages(connections):
            msg = reader.deserialize(raw, c.msgtype)
            names = msg.layout.dim[1].label.split(',')
            cycles = np.asarray(msg.data).reshape(-1, len(names))[:, names.index('cycle')]
            i = topics[c.topic]
            joined = np.concatenate([last.get(i, cycles[:0]), cycles])
            gaps = int(np.sum(np.abs(np.diff(joined) - step) > 1e-6))
            out[i][0] += 1
            out[i][1] += cycles.size
            out[i][2] += gaps
            if gaps and (first_gap is None or t < first_gap):
                first_gap = t
            last[i] = cycles[-1:]
    return {i: tuple(v) for i, v in out.items()}, first_gap


RECORDER_STATUS = 'gear_recorder: recording'


def recorder_report(probe, n, t_end):
    """
    Return (arrival of the recorder's first status with a state gap or None, its last values).

    A state gap: a gap on some twin's /gear_i/gear/state (KeyValue ``<topic>: gaps``).
    """
    statuses = [(t, kv(s)) for t, s in probe.statuses(RECORDER_STATUS) if t <= t_end]
    keys = [f'/gear_{i}/gear/state: gaps' for i in range(1, n + 1)]
    first = next((t for t, v in statuses if any(int(v.get(k, 0)) for k in keys)), None)
    return first, statuses[-1][1] if statuses else {}


def run_fleet(n, seconds, settle_s, profile_dir=None):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    recording = os.path.join(tempfile.mkdtemp(prefix='bench_fleet_'), 'fleet')
    specs = compose(n, sim_parameters=SIM, record_arguments=('--output', recording))
    probe = TwinProbe(DOMAIN_ID, 'bench_fleet_probe')
    procs = []
    try:
        for spec in specs:
            command = spec.command()
            if profile_dir and spec.fully_qualified_name == '/gear_1/gear_monitor':
                command = [sys.executable, '-m', 'cProfile', '-o',
                           os.path.join(profile_dir, 'monitor.prof'), '-m', *command[2:]]
            procs.append((spec, subprocess.Popen(command, cwd=ROOT, env=env,
                                                 stdout=subprocess.DEVNULL,
                                                 stderr=subprocess.DEVNULL)))
        wait_until(lambda: all(v is not None for v in lags(probe, n).values()), 300,
                   'every monitor analysing')
        time.sleep(settle_s)
        lag0, cpu0, t0 = lags(probe, n), [cpu_s(p) for _, p in procs], time.monotonic()
        time.sleep(seconds)
        lag1, cpu1, t1 = lags(probe, n), [cpu_s(p) for _, p in procs], time.monotonic()
        # each sim's real-time factor over the interval: the mean of its 1 Hz statuses in it
        rtfs = []
        for i in range(1, n + 1):
            got = [float(kv(s)['real_time_factor'])
                   for t, s in probe.statuses(f'gear_{i}/gear_sim: simulation', t0) if t <= t1]
            rtfs.append(sum(got) / len(got) if got else 0.0)
    finally:
        for _, p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for _, p in procs:
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        t_stop = time.monotonic()
        wall_offset = time.time() - time.monotonic()     # monotonic + offset = wall clock
        first_loss, last_status = recorder_report(probe, n, t_stop + 5.0)
        probe.close()
    wall = t1 - t0
    by_kind = {}
    for (spec, _), a, b in zip(procs, cpu0, cpu1):
        by_kind.setdefault(spec.executable, []).append((b - a) / wall)
    growth = [lag1[i] - lag0[i] for i in lag0]
    gaps, first_gap = recording_gaps(recording, n)
    from gear_twin.io.bag.losses import recorder_counts
    stored = recorder_counts(recording) or {}
    state = {t: c for t, c in stored.get('topics', {}).items() if t.endswith('/gear/state')}
    delay = first_loss + wall_offset - first_gap * 1e-9 \
        if first_loss is not None and first_gap is not None else None
    return {'n': n, 'cpu': by_kind, 'rtf_min': min(rtfs),
            'rtf_mean': sum(rtfs) / len(rtfs), 'lag_growth_max': max(growth),
            'lag_end_max': max(lag1.values()),
            'recorded_batches': sum(g[0] for g in gaps.values()),
            'recorded_gaps': sum(g[2] for g in gaps.values()),
            'reported_state_gaps': sum(c['gaps'] for c in state.values()),
            'reported_state_lost': sum(c['lost'] for c in state.values()),
            'reported_lost': stored.get('total', {}).get('lost'),
            'status_lost': last_status.get('lost'), 'shed': len(stored.get('shed', [])),
            'detection_delay_s': delay}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--sizes', type=int, nargs='+', default=[1, 2, 4, 8])
    ap.add_argument('--seconds', type=float, default=60.0)
    ap.add_argument('--settle', type=float, default=10.0, help='s before measuring')
    ap.add_argument('--profile', action='store_true')
    args = ap.parse_args()
    print(f'machine: {os.cpu_count()} CPUs; sim {SIM}; monitor defaults (window 64, hop 16)')
    print('  N  sim %/twin  monitor %/twin  recorder %  total %  rtf min  rtf mean  '
          'lag growth (periods)  keeps up  state batches (rosbags gaps)  recorder: state gaps '
          '/ lost, all lost, shed streams, first state-gap status after the first state gap '
          '(s)  state whole  complete  (rtf: per-sim means over the interval)')
    rows, keeps, complete, unshed, whole_state = [], [], [], [], []
    for n in args.sizes:
        r = run_fleet(n, args.seconds, args.settle)
        sim = 100 * sum(r['cpu']['sim']) / n
        mon = 100 * sum(r['cpu']['monitor']) / n
        rec = 100 * sum(r['cpu'].get('record', [0.0]))
        total = 100 * sum(sum(v) for v in r['cpu'].values())
        ok = r['rtf_min'] >= 0.99 and r['lag_growth_max'] <= 0.5 * MESH_HZ
        state = r['recorded_gaps'] == 0 and not r['reported_state_lost']
        whole = state and not r['reported_lost']
        whole_state += [n] if state else []
        keeps += [n] if ok else []
        complete += [n] if whole else []
        unshed += [n] if whole and not r['shed'] else []
        rows.append((n, (total - rec) / n))
        delay = f'{r["detection_delay_s"]:.2f}' if r['detection_delay_s'] is not None else '-'
        print(f'{n:3d}  {sim:10.1f}  {mon:14.1f}  {rec:10.1f}  {total:7.1f}  {r["rtf_min"]:7.3f}'
              f'  {r["rtf_mean"]:8.3f}  {r["lag_growth_max"]:20.1f}  {"yes" if ok else "no ":>8}'
              f'  {r["recorded_batches"]:>16d} ({r["recorded_gaps"]})'
              f'  {r["reported_state_gaps"]} / {r["reported_state_lost"]}, '
              f'{r["reported_lost"]}, {r["shed"]}, {delay}  {"yes" if state else "no":>11}'
              f'  {"yes" if whole else "no":>8}',
              flush=True)
    if args.profile:         # a separate run: the profiler slows the monitor down
        profile_dir = tempfile.mkdtemp(prefix='bench_fleet_prof_')
        run_fleet(1, args.seconds, args.settle, profile_dir)
        print('gear_1/gear_monitor under cProfile (own time, top 15), a separate run of N = 1:')
        pstats.Stats(os.path.join(profile_dir, 'monitor.prof')).sort_stats('tottime').print_stats(
            15)
    print(f'largest fleet that keeps up: {max(keeps) if keeps else "none"}; largest whose '
          f'recorded state is whole: {max(whole_state) if whole_state else "none"}; largest '
          f'with a complete recording: {max(complete) if complete else "none"} '
          f'({max(unshed) if unshed else "none"} with no stream shed either)')
    print(f'ratio: CPU per twin (sim + monitor) at N = {rows[-1][0]} / at N = {rows[0][0]}: '
          f'{rows[-1][1] / max(rows[0][1], 1e-9):.2f}')


if __name__ == '__main__':
    main()

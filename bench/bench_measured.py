"""
The regime from measured channels alone against the asset's full state: one line per goal.

Run: ./run python bench/bench_measured.py           (~9 min on 2 cores, the live run included)
     ./run python bench/bench_measured.py --live-only   (the live cost goal alone, ~3 min)
     BENCH_MEASURED_CACHE=DIR keeps the emulator's records with their truth (and the window
     reads, DIR/reads.json) in DIR; ``--reads DIR/reads.json`` scores stored reads again
     without reading anything.

Setting: the seed preset on the asset emulator (``gear_twin.asset``) at 30 omega values in
[2.2, 3.1], each from rest with WARMUP forcing periods before its record, sampled at
SAMPLE_RATE_HZ (a 102.4 kS/s DAQ: 17-24 samples per mesh cycle over the range). The mesh phase
comes from the tachometer pulses alone (``order_tracking.mesh_phase_from_tach``); each record
gives WINDOWS windows of WINDOW cycles, read by ``measured_regime.classify_window`` on the
transmission error and on gear 1's bearing acceleration at 40 dB and 20 dB SNR (the 20 dB
noise is the emulator's 40 dB noise times 10: the same seeded draw at the emulator's own
rule), and on noise alone (white, the 20 dB channel's noise level, the same tachometer).

Truth (``truth_labels``), computed with each record on the same machine: the record's own
trajectory, its true state at TRUTH_SPP forcing phases per cycle (``AssetEmulator.run``'s
``section_points``: the dense output of the record's own steps), so every TRUTH_SPP-th
state is the section; per window, the full state z1..z6 is period n when every component
repeats after n cycles within TRUTH_RTOL of its range over the window's trajectory, else
chaotic when the 0-1 test on z5's section gives K > 1/2, else quasi-periodic. A truth stored
from another machine does not describe these records: the warm-up runs through the seed's
chaotic transients (up to ~2000 periods), where the last bits of the floating point decide
when a transient ends.

Each agreement carries its binomial standard error sqrt(a (1 - a) / n) over its n windows (a
lower bound: the three windows of one record are not independent).

Live cost (``live_cost``): the monitor's measured mode (``core.measured_window``, two
channels: the transmission error and gear 1's bearing acceleration, each a ``MeasuredWindows``
sharing one worker thread, the default cost rule) fed in real time at time_scale 1.0 with 16
samples per mesh period: a second process sends the asset's vibration batches (serialized
std_msgs/Float64MultiArray, as on asset/vibration, LIVE_BATCH_HZ a second) and the pulses
through a pipe; this process receives, deserializes, windows and analyses them as the node
does. The CPU share is this process's CPU time (all threads) over the wall time between the
first and the last window start of the transmission error's reader (whole intervals of the
cost rule; the whole run's share, its first windows at once included, is printed too, with
what it is made of: each reader's analyses and intake, the message's deserialization shared
between the two as the node reports it to its reader, and this thread's receiving from the
pipe, the stand-in for the transport, which no reader's rule counts). The record
(LIVE_CYCLES mesh cycles of the seed's chaos at LIVE_OMEGA, the costliest windows: every test
and the surrogates run) is looped; a window across a seam reads what it reads and costs what
a non-periodic window costs.

Offline cost: the window reads' CPU (process time, all threads) per forcing period read, the
median of each kind of window, and the floor of a surrogate-tested window
(``print_surrogate_floor``: the least work a p-value below ALPHA against surrogates needs).

Beside it, nolds' ``lyap_r`` (Rosenstein, its fit over a fixed trajectory_len, no
significance) on the same section series with the same embedding: how many windows its
positive exponent would call chaotic.
"""

import argparse
import json
import math
import multiprocessing
import os
import time

import numpy as np

from gear_twin.asset.emulator import AssetEmulator
from gear_twin.core import geometry
from gear_twin.core import measured_regime as mr
from gear_twin.core import order_tracking as ot
from gear_twin.core.analysis import zero_one_test
from gear_twin.core.presets import preset

OMEGAS = np.round(np.linspace(2.2, 3.1, 30), 6)
WARMUP = 2000
WINDOW = 400
WINDOWS = 3
LEAD = 100
"""Cycles recorded beyond the windows (the tachometer's phase starts at the first pulse)."""
SAMPLE_RATE_HZ = 102400.0
TRUTH_SPP = 16
TRUTH_RTOL = 1e-3
SNR_DB = (40.0, 20.0)
CHANNELS = {'transmission_error': 2, 'bearing_accel_1': 0}
LIVE_OMEGA = 2.3
LIVE_CYCLES = 1200
LIVE_SPP = 16
LIVE_BATCH_HZ = 50.0
"""The asset node's default publish rate (batches per wall s)."""
LIVE_SECONDS = 150.0
"""Wall s of the live run: about three of the cost rule's intervals (a window of the seed's
chaos costs ~1.5 s of CPU, with the reader's intake at 4 % an interval of ~45-60 s)."""
LIVE_TARGET = 0.10
TARGETS = {40.0: 95.0, 20.0: 90.0}


def _emulator(omega, sample_rate_hz):
    p = preset().with_changes(omega=float(omega))
    return p, AssetEmulator(p, sample_rate_hz=sample_rate_hz, snr_db=SNR_DB[0],
                            warmup_periods=WARMUP, seed=int(round(omega * 1000)))


def _period_s(p):
    return 2 * math.pi / (p.omega * geometry.seed_scales(k33=p.k33).omega_n_rad_s)


def _truth_label(z, scale, rtol=TRUTH_RTOL, max_period=mr.MAX_PERIOD):
    """
    Return the label of a noise-free full-state section (K, 6) ('period-n', 'chaotic'...).

    ``scale`` (6,): each component's range over the trajectory (not the section's).
    """
    scale = np.where(scale > 0, scale, 1.0)
    for n in range(1, max_period + 1):
        if np.all(np.abs(z[n:] - z[:-n]) <= rtol * scale):
            return f'period-{n}'
    return 'chaotic' if zero_one_test(z[:, 4]) > 0.5 else 'quasi-periodic'


def truth_labels(state):
    """
    Return the truth of each window (module docstring) from the record's true states.

    ``state`` (n, 6): the record's ``section_state`` at TRUTH_SPP phases per cycle from time
    0 (``AssetEmulator.run``'s ``section_points``).
    """
    section = state[::TRUTH_SPP]
    labels = []
    for w in range(WINDOWS):
        a, b = w * WINDOW, (w + 1) * WINDOW + 1
        labels.append(_truth_label(section[a:b], np.ptp(state[a * TRUTH_SPP:b * TRUTH_SPP],
                                                        axis=0)))
    return labels


def _nolds_lle(s):
    try:
        import nolds
    except ImportError:
        return math.nan
    try:
        return float(nolds.lyap_r(s, emb_dim=mr.EMB_DIM, lag=1, min_tsep=mr.MIN_TSEP,
                                  trajectory_len=mr.DIVERGENCE_STEPS, fit='poly'))
    except Exception:                                          # noqa: B902 - any failure: NaN
        return math.nan


def record(omega):
    """
    Return (time_s, mesh phase, clean channels, 40 dB noise, noise std, truth) of one omega.

    The samples where the phase exists; truth: ``truth_labels`` of the record's windows. With
    BENCH_MEASURED_CACHE set to a folder, they are kept there and read back.
    """
    cache = os.environ.get('BENCH_MEASURED_CACHE')
    path = cache and os.path.join(cache, f'omega_{omega:.6f}_truth.npz')
    if path and os.path.exists(path):
        d = np.load(path)
        return (d['t'], d['ph'], d['clean'], d['noise40'], d['noise_std'],
                [str(label) for label in d['truth']])
    p, asset = _emulator(omega, SAMPLE_RATE_HZ)
    run = asset.run((WINDOWS * WINDOW + LEAD) * _period_s(p), section_points=TRUTH_SPP)
    if run.time_s[0] != 0.0 or run.section_t_s[0] != 0.0:
        raise RuntimeError('the record does not start at time 0')
    phase = ot.mesh_phase_from_tach(run.time_s, run.tach_s, geometry.seed_design().teeth_1)
    ok = np.isfinite(phase)
    out = (run.time_s[ok], phase[ok], run.clean[ok], (run.channels - run.clean)[ok],
           asset.noise_std, truth_labels(run.section_state))
    if path:
        os.makedirs(cache, exist_ok=True)
        np.savez(path, t=out[0], ph=out[1], clean=out[2], noise40=out[3], noise_std=out[4],
                 truth=np.array(out[5]))
    return out


def print_surrogate_floor():
    """
    Print the least CPU a surrogate-tested window costs, against the offline goal's budget.

    A rank p-value below ALPHA needs at least 1 / ALPHA surrogates; the floor is that many
    IAAFT surrogates at a single iteration and the determinism statistic on each, on the
    cycle snapshots of one window of gear 1's bearing acceleration at 40 dB (omega 2.2, chaos).
    """
    t, ph, clean, noise40, _, _ = record(OMEGAS[0])
    idx = mr.window_chunks(ph, WINDOW)[0]
    s, _ = ot.resample_angle(t[idx], clean[idx, 0] + noise40[idx, 0], ph[idx],
                             mr.SNAPSHOT_POINTS)
    s = s[:mr.fft_rows(s.shape[0])]
    count = int(math.ceil(1.0 / mr.ALPHA))
    mr.prediction_error(s)                                      # compiled before the clock
    c0 = time.process_time()
    surrogates = mr.iaaft(s, count, np.random.default_rng(0), iterations=1)
    c1 = time.process_time()
    for y in surrogates:
        mr.prediction_error(y)
    c2 = time.process_time()
    budget = WINDOW / 50000.0
    print(f'info offline_cost floor of a surrogate-tested window ({s.shape[0]} x {s.shape[1]} '
          f'snapshot points): {count} IAAFT surrogates at one iteration {1e3 * (c1 - c0):.1f} ms '
          f'+ their determinism statistic {1e3 * (c2 - c1):.1f} ms = {1e3 * (c2 - c0):.0f} ms, '
          f'{(c2 - c0) / budget:.1f} x the goal\'s {1e3 * budget:.1f} ms per window of {WINDOW} '
          'cycles')


def measure_point(omega):
    """Return the window reads of one omega: a list of dicts (channel, snr, window, ...)."""
    t, ph, clean, noise40, noise_std, truth = record(omega)
    chunks = mr.window_chunks(ph, WINDOW)[:WINDOWS]
    rng = np.random.default_rng(int(round(omega * 1000)) + 1)
    out = []
    inputs = []
    for name, c in CHANNELS.items():
        for snr in SNR_DB:
            x = clean[:, c] + noise40[:, c] * 10 ** ((SNR_DB[0] - snr) / 20)
            inputs.append((name, snr, x))
    noise = rng.standard_normal(t.size) * noise_std[2] * 10 ** ((SNR_DB[0] - 20) / 20)
    inputs.append(('noise_only', 20.0, noise))
    for name, snr, x in inputs:
        for w, idx in enumerate(chunks):
            c0 = time.process_time()
            r = mr.classify_window(t[idx], x[idx], ph[idx], seed=w)
            cost = time.process_time() - c0
            ts, _ = ot.section_times(t[idx], ph[idx])
            ts = ts[(ts > t[idx][1]) & (ts < t[idx][-3])]
            s, _ = ot.sample_at(t[idx], x[idx], ts)
            out.append({'omega': float(omega), 'channel': name, 'snr': snr, 'window': w,
                        'truth': truth[w], 'label': r.name, 'confidence': r.confidence,
                        'p_signal': r.p_signal, 'p_det': r.p_det, 'p_div': r.p_div,
                        'p_regular': r.p_regular, 'k01': r.k01,
                        'lle': mr.section_lle(s)[0], 'nolds_lle': _nolds_lle(s),
                        'cycles': r.cycles, 'seconds': cost})
    return out


def _live_record():
    """Return (time_s, channels (n, 3), tach_s) of LIVE_CYCLES cycles at LIVE_SPP per cycle."""
    cache = os.environ.get('BENCH_MEASURED_CACHE')
    path = cache and os.path.join(cache, f'live_{LIVE_OMEGA:.4f}_{LIVE_SPP}.npz')
    if path and os.path.exists(path):
        d = np.load(path)
        return d['t'], d['x'], d['tach']
    p = preset().with_changes(omega=LIVE_OMEGA)
    rate = LIVE_SPP * geometry.seed_scales(k33=p.k33).mesh_frequency_hz(LIVE_OMEGA)
    asset = AssetEmulator(p, sample_rate_hz=rate, snr_db=SNR_DB[0], warmup_periods=WARMUP,
                          seed=7)
    run = asset.run(LIVE_CYCLES * _period_s(p))
    # whole revolutions, so the looped pulses keep their spacing (the last pulse is the next
    # loop's first)
    a, b = run.tach_s[0], run.tach_s[-1]
    keep = (run.time_s >= a) & (run.time_s < b)
    out = (run.time_s[keep] - a, run.channels[keep], run.tach_s[:-1] - a)
    if path:
        os.makedirs(cache, exist_ok=True)
        np.savez(path, t=out[0], x=out[1], tach=out[2])
    return out


def _live_feeder(conn, t, x, tach, seconds):
    """Send the looped record in real time: (send wall time, batch bytes, pulses) per batch."""
    from rclpy.serialization import serialize_message

    from gear_twin.core import streams
    from gear_twin.io.batch import batch_message
    span = float(t[-1] - t[0] + (t[1] - t[0]))
    per = int(round((t.size / span) / LIVE_BATCH_HZ))
    start = time.monotonic()
    k = 0
    sent_until = -math.inf
    while True:
        due = start + k / LIVE_BATCH_HZ
        if due - start > seconds:
            break
        now = time.monotonic()
        if due > now:
            time.sleep(due - now)
        idx = np.arange(k * per, (k + 1) * per)
        loop, i = np.divmod(idx, t.size)
        times = t[i] + loop * span
        rows = np.column_stack([times, x[i]])
        pulses = np.concatenate([tach[(tach + m * span > sent_until) &
                                      (tach + m * span <= times[-1])] + m * span
                                 for m in np.unique(loop)])
        sent_until = times[-1]
        conn.send((time.monotonic(), serialize_message(
            batch_message(streams.ASSET_VIBRATION, rows)), pulses))
        k += 1
    conn.send(None)


def live_cost(seconds=LIVE_SECONDS):
    """Return the live measured mode's CPU share, coverages, windows and lag (module doc)."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    from gear_twin.core import measured_window as mw
    from gear_twin.core.geometry import MEASURED_CHANNELS
    from gear_twin.io.batch import read_batch
    t, x, tach = _live_record()
    teeth = geometry.seed_design().teeth_1
    from concurrent.futures import ThreadPoolExecutor
    worker = ThreadPoolExecutor(1, 'measured_regime')      # the channels' analyses take turns
    readers = [mw.MeasuredWindows(MEASURED_CHANNELS[c], teeth, executor=worker)
               for c in CHANNELS.values()]
    ctx = multiprocessing.get_context('spawn')
    ours, theirs = ctx.Pipe(duplex=False)
    feeder = ctx.Process(target=_live_feeder, args=(theirs, t, x, tach, seconds))
    feeder.start()
    windows = {r.channel: [] for r in readers}
    lag = receive_s = 0.0
    first = None
    marks = []                      # (wall, CPU, windows started by the first reader)
    try:
        while True:
            r0 = time.thread_time()
            item = ours.recv()
            if item is None:
                break
            sent, raw, pulses = item
            if first is None:
                first, c0 = time.monotonic(), time.process_time()
            r1 = time.thread_time()
            names, rows = read_batch(deserialize_message(raw, Float64MultiArray))
            decode_s = time.thread_time() - r1
            receive_s += r1 - r0
            for r in readers:
                for p in pulses:
                    r.add_tach(float(p))
                r.add_batch(names, rows, decode_s=decode_s / len(readers))
                windows[r.channel] += r.poll()
            lag = max(lag, time.monotonic() - sent)
            marks.append((time.monotonic(), time.process_time(), readers[0].windows))
        wall, cpu = time.monotonic() - first, time.process_time() - c0
    finally:
        feeder.join()
        for r in readers:
            r.close()
        worker.shutdown()
    # whole cost-rule intervals of the first reader: from its first window's start to its
    # last one's (the run's start and end cut intervals short and read high or low)
    starts = [i for i in range(1, len(marks)) if marks[i][2] > marks[i - 1][2]]
    if len(starts) >= 2:
        (w0, c0, _), (w1, c1, _) = marks[starts[0]], marks[starts[-1]]
        steady = ((c1 - c0) / (w1 - w0), w1 - w0, len(starts) - 1)
    else:
        steady = (math.nan, 0.0, 0)
    return {'share': cpu / wall, 'wall_s': wall, 'lag_s': lag, 'steady': steady,
            'coverage': {r.channel: r.coverage for r in readers},
            'windows': {ch: [w.regime.name for w in ws] for ch, ws in windows.items()},
            'analysis_cpu_s': {r.channel: r.cpu_s for r in readers},
            'intake_cpu_s': {r.channel: r.intake_cpu_s for r in readers},
            'receive_cpu_s': receive_s}


def print_live(seconds=LIVE_SECONDS):
    """Measure the live cost and print its goal line and what it rests on."""
    out = live_cost(seconds)
    cov = ', '.join(f'{ch} {100 * c:.2f} %' for ch, c in out['coverage'].items())
    share, span, intervals = out['steady']
    _line('live_cost[2 channels, 16 samples per period, time_scale 1.0]',
          f'{100 * share:.1f} % of a core over {intervals} whole cost-rule intervals '
          f'({span:.0f} s; coverage {cov}; largest receive lag {out["lag_s"]:.3f} s)',
          f'<= {100 * LIVE_TARGET:.0f} %', share <= LIVE_TARGET)
    print(f'info live_cost over the whole run, its first windows included: '
          f'{100 * out["share"]:.1f} % of a core over {out["wall_s"]:.0f} s; receiving the '
          f'batches from the pipe (this thread\'s clock, not in the readers\' rule) '
          f'{out["receive_cpu_s"]:.1f} s')
    for ch, names in out['windows'].items():
        labels = {n: names.count(n) for n in sorted(set(names))}
        print(f'info live windows {ch}: {len(names)} analysed, {labels}, analysis CPU '
              f'{out["analysis_cpu_s"][ch]:.1f} s, intake CPU (its half of the decoding '
              f'included) {out["intake_cpu_s"][ch]:.1f} s')


def _line(name, measured, target, met):
    print(f'goal {name}: {measured} (target {target}): {"met" if met else "not met"}')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--processes', type=int, default=2)
    ap.add_argument('--reads', help='score the window reads stored in this JSON instead')
    ap.add_argument('--live-only', action='store_true', help='measure the live cost alone')
    ap.add_argument('--live-seconds', type=float, default=LIVE_SECONDS,
                    help='wall seconds of the live cost run')
    args = ap.parse_args()
    if args.live_only:
        print_live(args.live_seconds)
        return
    if args.reads:
        with open(args.reads) as f:
            reads = json.load(f)
    else:
        with multiprocessing.Pool(args.processes) as pool:
            reads = [r for rs in pool.map(measure_point, OMEGAS) for r in rs]
    cache = os.environ.get('BENCH_MEASURED_CACHE')
    if cache:
        with open(os.path.join(cache, 'reads.json'), 'w') as f:
            json.dump(reads, f)
    for name in CHANNELS:
        for snr in SNR_DB:
            sel = [r for r in reads if r['channel'] == name and r['snr'] == snr]
            hit = np.mean([r['label'] == r['truth'] for r in sel])
            agree, err = 100.0 * hit, 100.0 * math.sqrt(hit * (1.0 - hit) / len(sel))
            _line(f'agreement_{snr:.0f}db[{name}]',
                  f'{agree:.1f} +- {err:.1f} % of {len(sel)} windows', f'>= {TARGETS[snr]:.0f} %',
                  agree >= TARGETS[snr])
    periodic20 = [r for r in reads if r['snr'] == 20.0 and r['truth'].startswith('period')
                  and r['channel'] in CHANNELS]
    noise = [r for r in reads if r['channel'] == 'noise_only']
    for label, sel in (('periodic', periodic20), ('noise_only', noise)):
        n_chaos = sum(r['label'] == 'chaotic' for r in sel)
        _line(f'no_chaos_on_{label}_20db', f'{n_chaos} chaotic of {len(sel)} windows', '0',
              n_chaos == 0)
    noise_ok = 100.0 * np.mean([r['label'] == 'noise' for r in noise])
    print(f'info noise_only_reads_noise: {noise_ok:.1f} % of {len(noise)} windows')
    cycles = sum(r['cycles'] for r in reads)
    seconds = sum(r['seconds'] for r in reads)
    _line('offline_cost', f'{cycles / seconds:.0f} forcing periods per s per core '
          '(one channel)', '>= 50000', cycles / seconds >= 50000)
    kinds = {'periodic': lambda label: label.startswith('period'),
             'noise': lambda label: label == 'noise',
             'surrogate-tested': lambda label: label in ('chaotic', 'quasi-periodic',
                                                         'undecided')}
    for kind, member in kinds.items():
        sel = [r['seconds'] for r in reads if member(r['label'])]
        print(f'info offline_cost of a {kind} window: median {np.median(sel):.3f} s of CPU '
              f'({len(sel)} windows)')
    print_surrogate_floor()
    print_live(args.live_seconds)
    try:
        import nolds  # noqa: F401
    except ImportError:
        print('side-by-side nolds lyap_r: not measured (nolds not installed: '
              './run pip install nolds==0.6.2)')
    for pop, sel in (('truth periodic, 20 dB', periodic20), ('noise only', noise)):
        mine = sum(np.isfinite(r['lle']) and r['lle'] > 0 for r in sel)
        theirs = sum(np.isfinite(r['nolds_lle']) and r['nolds_lle'] > 0 for r in sel)
        print(f'side-by-side lambda > 0 on {pop} ({len(sel)} windows): nolds lyap_r '
              f'{theirs}, found scaling region {mine}, chaotic label '
              f'{sum(r["label"] == "chaotic" for r in sel)}')
    chaos = [r for r in reads if r['truth'] == 'chaotic' and r['channel'] in CHANNELS]
    if chaos:
        a = np.array([r['lle'] for r in chaos])
        b = np.array([r['nolds_lle'] for r in chaos])
        good = np.isfinite(a) & np.isfinite(b)
        print(f'side-by-side on truth-chaotic windows ({len(chaos)}): lambda per cycle, found '
              f'region median {np.nanmedian(a):.3f}, nolds median {np.nanmedian(b):.3f}, '
              f'both finite {good.sum()}, chaotic label '
              f'{sum(r["label"] == "chaotic" for r in chaos)}')
    wrong = [r for r in reads if r['channel'] in CHANNELS and r['label'] != r['truth']]
    for r in wrong[:40]:
        print(f'  disagree omega {r["omega"]:.4f} {r["channel"]} {r["snr"]:.0f} dB window '
              f'{r["window"]}: read {r["label"]} ({r["confidence"]:.3f}), truth {r["truth"]}')


if __name__ == '__main__':
    main()

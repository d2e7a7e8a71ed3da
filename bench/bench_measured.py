"""
The regime from measured channels alone against the asset's full state: one line per goal.

Run: ./run python bench/bench_measured.py           (reads the stored truth; a few minutes)
     ./run python bench/bench_measured.py --truth   (computes the truth first; ~6 min more)
     BENCH_MEASURED_CACHE=DIR keeps the emulator's records (and the window reads, DIR/reads.json)
     in DIR; ``--reads DIR/reads.json`` scores stored reads again without reading anything.

Setting: the seed preset on the asset emulator (``gear_twin.asset``) at 30 omega values in
[2.2, 3.1], each from rest with WARMUP forcing periods before its record, sampled at
SAMPLE_RATE_HZ (a 102.4 kS/s DAQ: 17-24 samples per mesh cycle over the range). The mesh phase
comes from the tachometer pulses alone (``order_tracking.mesh_phase_from_tach``); each record
gives WINDOWS windows of WINDOW cycles, read by ``measured_regime.classify_window`` on the
transmission error and on gear 1's bearing acceleration at 40 dB and 20 dB SNR (the 20 dB
noise is the emulator's 40 dB noise times 10: the same seeded draw at the emulator's own
rule), and on noise alone (white, the 20 dB channel's noise level, the same tachometer).

Truth (``--truth``, stored in docs/results/measured_truth.json): the same trajectories (the
same warm-up from the same rest state; the sample rate does not change the solver's steps,
checked at three omegas: the states at time 0 agree) sampled at TRUTH_SPP samples per cycle,
so every TRUTH_SPP-th sample is the section; per window, the full state z1..z6 is period n
when every component repeats after n cycles within TRUTH_RTOL of its range over the window's
trajectory, else chaotic
when the 0-1 test on z5's section gives K > 1/2, else quasi-periodic; TAIL more periods give
each omega's long-run label too.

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

TRUTH = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'docs', 'results',
                     'measured_truth.json')
OMEGAS = np.round(np.linspace(2.2, 3.1, 30), 6)
WARMUP = 2000
WINDOW = 400
WINDOWS = 3
LEAD = 100
"""Cycles recorded beyond the windows (the tachometer's phase starts at the first pulse)."""
TAIL = 1000
SAMPLE_RATE_HZ = 102400.0
TRUTH_SPP = 16
TRUTH_RTOL = 1e-3
SNR_DB = (40.0, 20.0)
CHECKED = (OMEGAS[0], OMEGAS[15], OMEGAS[-1])
"""Where the truth checks that the measured record's trajectory is its own (states at 0)."""
CHANNELS = {'transmission_error': 2, 'bearing_accel_1': 0}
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


def truth_point(omega):
    """Return the truth of one omega: window labels, long-run label, state check."""
    p, asset = _emulator(omega, TRUTH_SPP * geometry.seed_scales(
        k33=preset().k33).mesh_frequency_hz(omega))
    span = WINDOWS * WINDOW + LEAD
    run = asset.run((span + TAIL) * _period_s(p))
    section = run.state[::TRUTH_SPP]
    labels = []
    for w in range(WINDOWS):
        a, b = w * WINDOW, (w + 1) * WINDOW + 1
        scale = np.ptp(run.state[a * TRUTH_SPP:b * TRUTH_SPP], axis=0)
        labels.append(_truth_label(section[a:b], scale))
    out = {'omega': float(omega), 'windows': labels,
           'long_run': _truth_label(section[-TAIL:],
                                    np.ptp(run.state[-TAIL * TRUTH_SPP:], axis=0))}
    if omega in CHECKED:
        _, check = _emulator(omega, SAMPLE_RATE_HZ)
        first = check.run(0.5 / SAMPLE_RATE_HZ).state[0]
        out['state_at_0_diff'] = float(np.max(np.abs(first - run.state[0])))
    return out


def compute_truth(path=TRUTH, processes=2):
    """Compute the truth of every omega and write it to ``path`` (JSON)."""
    t0 = time.perf_counter()
    with multiprocessing.Pool(processes) as pool:
        points = pool.map(truth_point, OMEGAS)
    out = {'omegas': [float(w) for w in OMEGAS], 'warmup': WARMUP, 'window': WINDOW,
           'windows': WINDOWS, 'tail': TAIL, 'truth_spp': TRUTH_SPP, 'rtol': TRUTH_RTOL,
           'command': './run python bench/bench_measured.py --truth', 'points': points,
           'seconds': round(time.perf_counter() - t0, 1)}
    with open(path, 'w') as f:
        json.dump(out, f, indent=1)
    return out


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


def _record(omega):
    """
    Return (time_s, mesh phase, clean channels, 40 dB noise, noise std) where the phase exists.

    With BENCH_MEASURED_CACHE set to a folder, the arrays are kept there and read back.
    """
    cache = os.environ.get('BENCH_MEASURED_CACHE')
    path = cache and os.path.join(cache, f'omega_{omega:.6f}.npz')
    if path and os.path.exists(path):
        d = np.load(path)
        return d['t'], d['ph'], d['clean'], d['noise40'], d['noise_std']
    p, asset = _emulator(omega, SAMPLE_RATE_HZ)
    run = asset.run((WINDOWS * WINDOW + LEAD) * _period_s(p))
    phase = ot.mesh_phase_from_tach(run.time_s, run.tach_s, geometry.seed_design().teeth_1)
    ok = np.isfinite(phase)
    out = (run.time_s[ok], phase[ok], run.clean[ok], (run.channels - run.clean)[ok],
           asset.noise_std)
    if path:
        os.makedirs(cache, exist_ok=True)
        np.savez(path, t=out[0], ph=out[1], clean=out[2], noise40=out[3], noise_std=out[4])
    return out


def measure_point(omega):
    """Return the window reads of one omega: a list of dicts (channel, snr, window, ...)."""
    t, ph, clean, noise40, noise_std = _record(omega)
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
                        'label': r.name, 'confidence': r.confidence, 'p_signal': r.p_signal,
                        'p_det': r.p_det, 'p_div': r.p_div, 'p_regular': r.p_regular,
                        'k01': r.k01,
                        'lle': mr.section_lle(s)[0], 'nolds_lle': _nolds_lle(s),
                        'cycles': r.cycles, 'seconds': cost})
    return out


def _line(name, measured, target, met):
    print(f'goal {name}: {measured} (target {target}): {"met" if met else "not met"}')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--truth', action='store_true', help='compute the stored truth first')
    ap.add_argument('--processes', type=int, default=2)
    ap.add_argument('--reads', help='score the window reads stored in this JSON instead')
    args = ap.parse_args()
    if args.truth:
        compute_truth(processes=args.processes)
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
    with open(TRUTH) as f:
        truth = json.load(f)
    by_omega = {round(pt['omega'], 6): pt for pt in truth['points']}
    for r in reads:
        r['truth'] = by_omega[round(r['omega'], 6)]['windows'][r['window']]
    for name in CHANNELS:
        for snr in SNR_DB:
            sel = [r for r in reads if r['channel'] == name and r['snr'] == snr]
            agree = 100.0 * np.mean([r['label'] == r['truth'] for r in sel])
            _line(f'agreement_{snr:.0f}db[{name}]', f'{agree:.1f} % of {len(sel)} windows',
                  f'>= {TARGETS[snr]:.0f} %', agree >= TARGETS[snr])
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

"""
The measured regime's cycle-snapshot points side by side: agreement with the asset's truth.

Run: ./run python bench/bench_snapshot_points.py   (~12 min on 2 cores; BENCH_MEASURED_CACHE=DIR
     reads the emulator's records from DIR when ``bench_measured.py`` left them there, ~6 min)
The records, windows and truth of ``bench_measured.py`` (30 omega values, 3 windows of 400
cycles each), gear 1's bearing acceleration at 40 and 20 dB SNR, read by
``measured_regime.classify_window`` with 4, 8 and 16 snapshot points per cycle
(``SNAPSHOT_POINTS`` is the default) on three noise draws: the emulator's own (as
``bench_measured.py``) and two independent white draws of the same standard deviation. Per
variant and draw: the agreement (binomial standard error over the 90 windows), the chaotic
labels on truth-periodic windows, and the median CPU of a non-periodic window; the ratio line
compares each variant's mean agreement with the 4-point one's.
"""

import multiprocessing
import time

import numpy as np

import bench_measured as bm
from gear_twin.core import measured_regime as mr

POINTS = (4, 8, 16)
DRAWS = (None, 0, 1)
"""None: the emulator's own noise draw; an int: an independent white draw seeded with it."""
CHANNEL = 'bearing_accel_1'


def read_point(omega):
    """Return the window reads of one omega for every variant and draw (a list of dicts)."""
    t, ph, clean, noise40, noise_std, truth = bm.record(omega)
    chunks = mr.window_chunks(ph, bm.WINDOW)[:bm.WINDOWS]
    c = bm.CHANNELS[CHANNEL]
    out = []
    for draw in DRAWS:
        n40 = noise40[:, c] if draw is None else noise_std[c] * np.random.default_rng(
            [draw, int(round(omega * 1e6))]).standard_normal(t.size)
        for snr in bm.SNR_DB:
            x = clean[:, c] + n40 * 10 ** ((bm.SNR_DB[0] - snr) / 20)
            for points in POINTS:
                for w, idx in enumerate(chunks):
                    c0 = time.process_time()
                    r = mr.classify_window(t[idx], x[idx], ph[idx], seed=w,
                                           snapshot_points=points)
                    out.append({'draw': draw, 'snr': snr, 'points': points, 'truth': truth[w],
                                'label': r.name, 'periodic': r.label == 'periodic',
                                'seconds': time.process_time() - c0})
    return out


def main():
    with multiprocessing.Pool(2) as pool:
        reads = [r for rs in pool.map(read_point, bm.OMEGAS) for r in rs]
    mean = {}
    for snr in bm.SNR_DB:
        for points in POINTS:
            hits = []
            for draw in DRAWS:
                sel = [r for r in reads if r['snr'] == snr and r['points'] == points
                       and r['draw'] == draw]
                hit = np.mean([r['label'] == r['truth'] for r in sel])
                hits.append(hit)
                false = sum(r['label'] == 'chaotic' and r['truth'].startswith('period')
                            for r in sel)
                cpu = np.median([r['seconds'] for r in sel if not r['periodic']])
                print(f'{snr:.0f} dB, {points:2d} points, draw {draw}: agreement '
                      f'{100 * hit:.1f} +- {100 * np.sqrt(hit * (1 - hit) / len(sel)):.1f} % '
                      f'of {len(sel)}, chaotic on periodic {false}, non-periodic window '
                      f'{cpu:.2f} s CPU (median)')
            mean[snr, points] = np.mean(hits)
    for snr in bm.SNR_DB:
        print(f'ratio: {snr:.0f} dB mean agreement / 4 points\' = ' + ', '.join(
            f'{mean[snr, p] / mean[snr, 4]:.3f} ({p} points)' for p in POINTS))


if __name__ == '__main__':
    main()

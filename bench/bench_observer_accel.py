"""
The observer from both bearing accelerations alone: what its z5 error is made of.

The runs are ``bench_asset.py``'s ``compare`` runs of the extended Kalman filter
(``offline.tracking.track`` with ``method='ekf'``, the seed at omega 3.0, 2.3, 2.52, the twin's
prior backlash 5 % above the asset's, 30 dB, 250 periods, noise seed 0), read over periods
200-250:

- ``shift``: the z5 error against the backlash error. From accelerations alone (z5, b) ->
  (z5 + c, b + c) is unobservable while the impacts are one-sided; the line gives the mean z5
  error, the mean b_est - b_true (both / the asset's z5 range) and the RMS of their difference.
- ``nis``: the mean NIS per channel on the samples where the asset's teeth are in contact
  (|z5| > b, its true state) and on the others.
- ``model``: the observer's measurement model (``observer.measure``) on the asset's true state
  against the emulator's noise-free channels (20 periods), in noise standard deviations.
- ``known_b``: the same runs with b known exactly (``estimate_backlash=False``, the twin's b
  the asset's) at omega 2.3 and 3.0: z5 RMS error and NIS per channel per 25 periods.

Run: ``./run python bench/bench_observer_accel.py`` (about 5 min on 2 cores).
"""

import math
import time

import numpy as np

from gear_twin.asset.emulator import AssetEmulator
from gear_twin.core import geometry
from gear_twin.core.asset_observer import to_model_units
from gear_twin.core.observer import B_INDEX, measure
from gear_twin.core.params import Z5
from gear_twin.core.presets import preset
from gear_twin.offline.tracking import track

ACCEL = ('bearing_accel_1_m_s2', 'bearing_accel_2_m_s2')
PRIOR = 1.05
"""The twin's prior backlash over the asset's (bench_asset's)."""
METHOD = 'ekf'
"""The filter read here: the extended one, whose acceleration runs docs/observer.md takes apart."""


def shift_and_nis(omega):
    """Print the z5 error against b_est - b_true and the NIS on contact samples at ``omega``."""
    asset = preset('seed').with_changes(omega=omega)
    run = track(asset, asset.with_changes(backlash=PRIOR * asset.backlash), ACCEL, 250,
                method=METHOD)
    rows = run._rows(200, 250)
    rng, b = run.z5_range, run.backlash
    err = run.run.estimate[rows, Z5] - run.truth[rows, Z5]
    db = run.run.estimate[rows, B_INDEX] - b[rows]
    print(f'shift omega {omega}: z5 rms {100 * run.z5_rms(200, 250):.2f} %, mean z5 error '
          f'{100 * err.mean() / rng:.2f} %, mean b_est - b_true {100 * db.mean() / rng:.2f} % '
          f'of the z5 range ({100 * db.mean() / b[rows].mean():.2f} % of b), z5 error less '
          f'b_est - b_true {100 * np.sqrt(np.mean((err - db) ** 2)) / rng:.2f} % RMS',
          flush=True)
    nis = run.run.nis / len(ACCEL)
    contact = np.abs(run.truth[:, Z5]) > b
    c, o = rows & contact, rows & ~contact
    print(f'nis omega {omega}: mean NIS per channel {np.nanmean(nis[rows]):.2f}; contact '
          f'samples ({c.sum()} of {rows.sum()}) {np.nanmean(nis[c]):.2f}, the others '
          f'{np.nanmean(nis[o]):.2f}; share of the NIS sum on contact samples '
          f'{np.nansum(nis[c]) / np.nansum(nis[rows]):.2f}', flush=True)


def model_check(omega, periods=20):
    """Print the measurement model on the asset's true state against its noise-free channels."""
    asset = preset('seed').with_changes(omega=omega)
    design = geometry.seed_design()
    scales = geometry.seed_scales(design, asset.k33)
    emu = AssetEmulator(asset, design, scales, snr_db=30.0, seed=0, warmup_periods=300)
    data = emu.run(periods * 2 * math.pi / (omega * scales.omega_n_rad_s))
    to_model = to_model_units(scales)[:2]
    clean = data.clean[:, :2] * to_model
    noise = emu.noise_std[:2] * to_model
    pred = np.array([measure(asset.with_changes(omega=float(data.omega[i])), ACCEL,
                             data.state[i][:, None], np.array([data.backlash[i]]),
                             float(data.phase[i]))[:, 0] for i in range(data.time_s.size)])
    print(f'model omega {omega}: largest |predicted - noise-free| over {data.time_s.size} '
          f'samples {np.max(np.abs(pred - clean) / noise):.1e} noise std', flush=True)


def known_b(omega):
    """Print z5 RMS error / NIS per channel per 25 periods with b known exactly."""
    asset = preset('seed').with_changes(omega=omega)
    run = track(asset, asset, ACCEL, 250, method=METHOD, estimate_backlash=False)
    blocks = []
    for a in range(0, 250, 25):
        rows = run._rows(a, a + 25)
        e = run.run.estimate[rows, Z5] - run.truth[rows, Z5]
        blocks.append(f'{100 * np.sqrt(np.mean(e ** 2)) / run.z5_range:.2f}/'
                      f'{np.nanmean(run.run.nis[rows]) / len(ACCEL):.1f}')
    print(f'known_b omega {omega}: z5 rms % / NIS per channel, periods 0-25 ... 225-250: '
          + ' '.join(blocks), flush=True)


def main():
    t0 = time.perf_counter()
    for omega in (3.0, 2.3, 2.52):
        shift_and_nis(omega)
        model_check(omega)
    for omega in (2.3, 3.0):
        known_b(omega)
    print(f'bench_observer_accel: {time.perf_counter() - t0:.0f} s', flush=True)


if __name__ == '__main__':
    main()

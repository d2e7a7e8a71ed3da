"""
The observer's goals against the asset emulator: one line per goal, met or not met.

Each goal runs ``offline.tracking.track``: the emulated asset (scipy DOP853 with located kinks,
white sensor noise at 30 dB SNR, its own sample rate of 51.2 kS/s) and the twin's observer on
what a rig would publish, the operating point from the shaft's angle and speed. The hidden
backlash is 5 % below the twin's prior at the start. Goals:

- ``z5_<channels>_omega_<w>``: RMS error of z5 over periods 200-250, relative to the asset's z5
  range (target <= 3 %), from both bearing accelerations or from the transmission error alone.
- ``backlash_<channels>_1000``: |b - b_true| / b_true after 1000 periods at omega 2.3 (<= 2 %).
- ``backlash_drift_5000``: the largest |b - b_true| / b_true over the last 1000 of 5000 periods
  while the hidden backlash drifts by 5 % (transmission error; <= 2 %).
- ``mismatch_warn_omega_<w>``: periods to the first mismatch WARN with the asset's mesh
  stiffness (k33, k13, k23) 10 % above the twin's (<= 50), and none on the same run with the
  matched model (transmission error alone).
- ``matched_no_warn``: mismatch WARNs over every matched transmission-error run here (target:
  none in 10 minutes at time scale 1, 2.6e6 periods; this bench covers far fewer, so it prints
  not met unless that many were run).

Then ``compare`` lines: the extended and the unscented Kalman filter on the same runs (z5 RMS
error, backlash error, mean NIS per channel, ms per update). Run: ``./run python
bench/bench_asset.py`` (about 3 minutes on 2 cores).
"""

import math
import time

import numpy as np

from gear_twin.asset.emulator import Profile
from gear_twin.core import geometry
from gear_twin.core.observer import B_INDEX
from gear_twin.core.presets import preset
from gear_twin.offline.tracking import track

ACCEL = ('bearing_accel_1_m_s2', 'bearing_accel_2_m_s2')
TE = ('transmission_error_m',)
PRIOR = 1.05
"""The twin's prior backlash over the asset's (5 % off)."""
PERIODS_10_MIN = 600.0 * geometry.seed_scales().mesh_frequency_hz(2.3)


def goal(name, measured, target, met):
    print(f'goal {name}: {measured} (target {target}): {"met" if met else "not met"}',
          flush=True)


def pair(omega):
    asset = preset('seed').with_changes(omega=omega)
    return asset, asset.with_changes(backlash=PRIOR * asset.backlash)


def main():
    matched_periods, matched_warns = 0.0, 0
    compare = {}
    for channels, label in ((ACCEL, 'accel'), (TE, 'te')):
        for omega in (3.0, 2.3, 2.52):
            asset, twin = pair(omega)
            t0 = time.perf_counter()
            run = track(asset, twin, channels, 250)
            wall = time.perf_counter() - t0
            rms = run.z5_rms(200, 250)
            goal(f'z5_{label}_omega_{omega}', f'{100 * rms:.2f} % (own std '
                 f'{100 * run.z5_std(200, 250):.2f} %)', '<= 3 %', rms <= 0.03)
            if label == 'te':
                matched_periods += 250
                matched_warns += run.first_warn() is not None
            if omega in (2.3, 2.52):
                compare[('ekf', label, omega)] = (run, wall)
    for channels, label in ((TE, 'te'), (ACCEL, 'accel')):
        asset, twin = pair(2.3)
        run = track(asset, twin, channels, 1000)
        err = abs(run.run.estimate[-1, B_INDEX] / run.backlash[-1] - 1)
        sd = math.sqrt(run.run.cov_diag[-1, B_INDEX]) / run.backlash[-1]
        goal(f'backlash_{label}_1000', f'{100 * err:.2f} % (own std {100 * sd:.2f} %)',
             '<= 2 %', err <= 0.02)
        if label == 'te':
            matched_periods += 1000
            matched_warns += run.first_warn() is not None
    asset, twin = pair(2.3)
    period_s = 2 * math.pi / (2.3 * geometry.seed_scales().omega_n_rad_s)
    drift = Profile.ramp(asset.backlash, 1.05 * asset.backlash, 5000 * period_s)
    run = track(asset, twin, TE, 5000, backlash_drift=drift)
    tail = (run.cycle - run.cycle[0]) >= 4000
    err = np.max(np.abs(run.run.estimate[tail, B_INDEX] / run.backlash[tail] - 1))
    goal('backlash_drift_5000', f'{100 * err:.2f} % (max over periods 4000-5000)', '<= 2 %',
         err <= 0.02)
    matched_periods += 5000
    matched_warns += run.first_warn() is not None
    for omega in (2.3, 3.0):
        asset, twin = pair(omega)
        stiff = asset.with_changes(k33=1.1 * asset.k33, k13=1.1 * asset.k13,
                                   k23=1.1 * asset.k23)
        first = track(stiff, twin, TE, 100).first_warn()
        matched = track(asset, twin, TE, 100).first_warn()
        matched_periods += 100
        matched_warns += matched is not None
        goal(f'mismatch_warn_omega_{omega}',
             ('none in 100 periods' if first is None else f'first WARN at {first:.1f} periods')
             + (' (matched model: none)' if matched is None
                else f' (matched model: a WARN at {matched:.1f} periods too)'),
             '<= 50 periods, none matched',
             first is not None and first <= 50 and matched is None)
    goal('matched_no_warn', f'{matched_warns} WARN in {matched_periods:.0f} periods',
         f'0 in 10 min at time scale 1 ({PERIODS_10_MIN:.3g} periods)',
         matched_warns == 0 and matched_periods >= PERIODS_10_MIN)
    for (_, label, omega), (run, wall) in sorted(compare.items()):
        asset, twin = pair(omega)
        t0 = time.perf_counter()
        ukf = track(asset, twin, ACCEL if label == 'accel' else TE, 250, method='ukf')
        ukf_wall = time.perf_counter() - t0
        for name, r, w in (('ekf', run, wall), ('ukf', ukf, ukf_wall)):
            m = r.run.innovation.shape[1]
            b_err = abs(r.run.estimate[-1, B_INDEX] / r.backlash[-1] - 1)
            print(f'compare {name} {label} omega {omega}: z5 rms {100 * r.z5_rms(200, 250):.2f} '
                  f'%, backlash error {100 * b_err:.2f} %, mean NIS per channel '
                  f'{np.nanmean(r.run.nis) / m:.2f}, {1e3 * w / r.cycle.size:.2f} ms per '
                  'sample (emulator included)', flush=True)


if __name__ == '__main__':
    main()

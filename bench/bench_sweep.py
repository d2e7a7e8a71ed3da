"""
The 901-point omega sweep with lambda_1 and its standard error, at the default settings.

Run: ./run python bench/bench_sweep.py [--points 901] [--repeat 3]
Default settings (``StudySettings``): 64 steps per period with located kinks, each point
settling on its own (settle test every 100 periods, at most 3000), a 100-period tangent
transient, the measured span followed to 5000 periods where it is not periodic, and the suspect
points (non-periodic next to periodic) to 20 000 (``study.continue_suspects``). Times the whole
analysis (stepping, tangent system, settling, Poincare, classification) with all of numba's
threads and with one, side by side, after a warm-up call (compilation excluded), the best of
``--repeat`` interleaved runs of each; the fixed schedule of 1000 + 200 periods at 256 steps is
timed too for the ratio. Goal: <= 4 s wall on the 2-core machine (``bench_labels.py`` prints
its goal line beside the labels' correctness).
"""

import argparse
import time

import numba
import numpy as np

from gear_twin.core.presets import preset
from gear_twin.core.study import StudySettings, sweep


def timed(values, settings):
    t0 = time.perf_counter()
    res = sweep(preset(), 'omega', values, settings)
    return time.perf_counter() - t0, res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--points', type=int, default=901)
    ap.add_argument('--repeat', type=int, default=3, help='runs of each configuration (best)')
    args = ap.parse_args()
    values = np.linspace(2.2, 3.1, args.points)
    settings = StudySettings()
    fixed = StudySettings(transient_periods=1000, min_transient_periods=1000,
                          stationary_periods=1, tangent_transient_periods=0, record_periods=200,
                          steps_per_period=256)
    # Warm-up: the default settings on every 90th point reach every compiled function the
    # timed sweep calls (a 20-period record left the 0-1 test's out, timing their first calls).
    sweep(preset(), 'omega', values[::90])
    threads = numba.get_num_threads()
    wall_n = wall_fixed = wall_1 = np.inf
    for _ in range(args.repeat):        # interleaved, best of each: the VM's neighbours vary
        t, res = timed(values, settings)
        wall_n = min(wall_n, t)
        wall_fixed = min(wall_fixed, timed(values, fixed)[0])
        numba.set_num_threads(1)
        wall_1 = min(wall_1, timed(values, settings)[0])
        numba.set_num_threads(threads)
    lane_periods = sum(r.settle_periods + settings.tangent_transient_periods
                       + r.exponent_periods for r in res)
    print(f'{args.points} points, {lane_periods / args.points:.0f} periods per point on average '
          f'(settled {sum(bool(r.settled) for r in res)}, unsettled '
          f'{sum(r.settled is False for r in res)}), {settings.steps_per_period} steps/period')
    print(f'{threads} threads: {wall_n:.2f} s;  1 thread: {wall_1:.2f} s;  '
          f'fixed schedule (1000 + 200 periods, 256 steps, {threads} threads): {wall_fixed:.2f} s')
    counts = {r: sum(x.regime == r for x in res) for r in sorted({x.regime for x in res})}
    err = np.array([r.lle_stderr for r in res])
    print(f'regimes: {counts}; lambda_1 standard error median {np.nanmedian(err):.2g}')
    print(f'ratio: 1-thread / {threads}-thread = {wall_1 / wall_n:.2f}x; fixed / default = '
          f'{wall_fixed / wall_n:.2f}x; wall / goal (4 s) = {wall_n / 4.0:.2f}')


if __name__ == '__main__':
    main()

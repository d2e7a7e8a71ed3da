"""
The 901-point omega sweep with lambda_1: 1000 transient + 200 recorded periods, 256 steps/period.

Run: ./run python bench/bench_sweep.py [--points 901]
Times the whole analysis (stepping, tangent system, Poincare, classification) once with all of
numba's threads and once with one thread, side by side. Compilation is excluded (a warm-up call
first). Goal: <= 2 s wall on the 2-core machine.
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
    args = ap.parse_args()
    values = np.linspace(2.2, 3.1, args.points)
    settings = StudySettings(transient_periods=1000, record_periods=200, steps_per_period=256)
    sweep(preset(), 'omega', values[:4], StudySettings(transient_periods=1, record_periods=20))
    threads = numba.get_num_threads()
    wall_n, res = timed(values, settings)
    numba.set_num_threads(1)
    wall_1, _ = timed(values, settings)
    steps = args.points * 1200 * 256
    print(f'{args.points} points x 1200 periods x 256 steps = {steps / 1e6:.0f} M lane-steps')
    print(f'{threads} threads: {wall_n:.2f} s ({steps / wall_n / 1e6:.0f} M lane-steps/s)')
    print(f'1 thread:  {wall_1:.2f} s ({steps / wall_1 / 1e6:.0f} M lane-steps/s)')
    counts = {r: sum(x.regime == r for x in res) for r in sorted({x.regime for x in res})}
    print(f'regimes: {counts}')
    print(f'ratio: 1-thread / {threads}-thread = {wall_1 / wall_n:.2f}x; '
          f'wall / goal (2 s) = {wall_n / 2.0:.2f}')


if __name__ == '__main__':
    main()

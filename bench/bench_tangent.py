"""
RK4 steps per second with and without the tangent equations (2 full vectors + the mesh block).

Run: ./run python bench/bench_tangent.py
One lane and a 901-lane batch, 200 forcing periods at the default 64 steps each (kinks located),
best of 3.
Goal: the tangent system costs <= 1.5x.
"""

import time

import numpy as np

from gear_twin.core.presets import preset
from gear_twin.core.stepper import DEFAULT_STEPS_PER_PERIOD as STEPS, GearStepper


def rate(n_lanes, tangent, periods=200):
    params = [preset().with_changes(omega=w) for w in np.linspace(2.2, 3.1, n_lanes)]
    best = np.inf
    for _ in range(3):
        s = GearStepper(params, STEPS)
        if tangent:
            s.enable_tangent()
        t0 = time.perf_counter()
        s.advance_periods(periods)
        best = min(best, time.perf_counter() - t0)
    return n_lanes * periods * STEPS / best


def main():
    rate(1, True, 1)
    rate(1, False, 1)
    for lanes in (1, 901):
        plain, tangent = rate(lanes, False), rate(lanes, True)
        print(f'{lanes:4d} lanes: plain {plain / 1e6:6.1f} M steps/s, with tangent '
              f'{tangent / 1e6:6.1f} M steps/s')
        print(f'ratio: tangent cost {plain / tangent:.2f}x ({lanes} lanes; goal <= 1.5x)')


if __name__ == '__main__':
    main()

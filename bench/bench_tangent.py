"""
RK4 steps per second with and without the tangent equations (2 full vectors + the mesh block).

Run: ./run python bench/bench_tangent.py
One lane and a 901-lane batch (omega 2.2 .. 3.1), 200 forcing periods from rest at the default
64 steps each (kinks located). Each timing is the advance: for the tangent run that includes
filling in the tangent block maps (the first tangent advance does), not the step maps, which
both runs build in the stepper's construction. Plain and tangent runs alternate, best of 5
each, so a neighbour's load on the machine hits both alike.
Goal: the tangent system costs <= 1.5x.
"""

import time

import numpy as np

from gear_twin.core.presets import preset
from gear_twin.core.stepper import DEFAULT_STEPS_PER_PERIOD as STEPS, GearStepper


def seconds(params, tangent, periods):
    s = GearStepper(params, STEPS)
    if tangent:
        s.enable_tangent()
    t0 = time.perf_counter()
    s.advance_periods(periods)
    return time.perf_counter() - t0


def rates(n_lanes, periods=200, repeat=5):
    """Return (plain, tangent) steps per second, the best of ``repeat`` alternating runs."""
    params = [preset().with_changes(omega=w) for w in np.linspace(2.2, 3.1, n_lanes)]
    best = {False: np.inf, True: np.inf}
    for _ in range(repeat):
        for tangent in (False, True):
            best[tangent] = min(best[tangent], seconds(params, tangent, periods))
    steps = n_lanes * periods * STEPS
    return steps / best[False], steps / best[True]


def main():
    rates(1, 1, 1)                              # compile
    for lanes in (1, 901):
        plain, tangent = rates(lanes)
        print(f'{lanes:4d} lanes: plain {plain / 1e6:6.1f} M steps/s, with tangent '
              f'{tangent / 1e6:6.1f} M steps/s')
        print(f'ratio: tangent cost {plain / tangent:.2f}x ({lanes} lanes; goal <= 1.5x)')


if __name__ == '__main__':
    main()

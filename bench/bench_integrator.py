"""
RK4 stepper against scipy solve_ivp (RK45, DOP853) at equal accuracy on the same trajectory.

Run: ./run python bench/bench_integrator.py
A point on the seed's period-1 attractor (omega = 3.0) is integrated for 20 forcing periods.
The stepper's error at the default 64 steps per period (kinks located) against a DOP853 reference
(rtol 1e-13, every kink located by scipy's event finder: test/reference_model.solve) sets the
accuracy; each solve_ivp method (plain, as a user would call it) then gets the loosest rtol
(decades) that reaches it. Timings are the best of 3. solve_ivp calls an independent
plain-Python right-hand side (test/reference_model).
"""

import os
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'test'))
from reference_model import rhs, solve  # noqa: E402

from gear_twin.core.presets import preset  # noqa: E402
from gear_twin.core.stepper import DEFAULT_STEPS_PER_PERIOD as STEPS, GearStepper  # noqa: E402


def best_of(fn, n=3):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    p = preset().with_changes(omega=3.0)
    warm = GearStepper(p, 256)
    warm.advance_periods(600)
    z0 = warm.state
    periods = 20
    t_end = periods * 2 * np.pi / p.omega
    ref = solve(p, z0, [t_end], rtol=1e-13, atol=1e-14)[0]

    def rk4():
        s = GearStepper(p, STEPS, state=z0)
        s.advance_periods(periods)
        return s.state

    t_rk4, z = best_of(rk4)
    err = np.max(np.abs(z - ref))
    print(f'RK4 {STEPS} steps/period: {t_rk4 * 1e3:.2f} ms, max error {err:.2e}')
    ratios = {}
    for method in ('RK45', 'DOP853'):
        for rtol in 10.0 ** -np.arange(3, 14):
            def run(rtol=rtol):
                return solve_ivp(rhs, (0, t_end), z0, method=method, rtol=rtol,
                                 atol=rtol * 1e-2, args=(p,))
            sol = run()
            e = np.max(np.abs(sol.y[:, -1] - ref))
            if e <= err:
                t, sol = best_of(run)
                ratios[method] = t / t_rk4
                print(f'{method} rtol {rtol:.0e}: {t * 1e3:.1f} ms, error {e:.2e}, '
                      f'{sol.nfev} evaluations -> {ratios[method]:.0f}x the RK4 time')
                break
        else:
            print(f'{method}: no rtol down to 1e-13 reached {err:.2e}')
    print('ratio: ' + ', '.join(f'{m} / RK4 = {r:.0f}x' for m, r in ratios.items())
          + ' (goal >= 300x)')


if __name__ == '__main__':
    main()

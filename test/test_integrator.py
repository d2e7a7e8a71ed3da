"""RK4 stepper against scipy's DOP853 on an independent right-hand side, and step halving."""

import numpy as np
import pytest
from reference_model import rhs
from scipy.integrate import solve_ivp

from gear_twin.core.analysis import DEFAULT_PERIOD_RTOL
from gear_twin.core.params import preset
from gear_twin.core.stepper import GearStepper, static_equilibrium


def _reference(p, z0, t_end, t_eval):
    sol = solve_ivp(rhs, (0.0, t_end), z0, method='DOP853', rtol=1e-12, atol=1e-13,
                    t_eval=t_eval, args=(p,))
    assert sol.success
    return sol.y.T


@pytest.mark.parametrize('omega, clearances', [(2.8, False), (3.0, False), (3.0, True)])
def test_rk4_matches_dop853_on_the_attractor(omega, clearances):
    """
    Follow DOP853 for 10 periods on a periodic attractor.

    The dead zones' kinks limit fixed-step RK4 (about third order there), so the bar is what the
    analysis needs: a tenth of the Poincare period test's tolerance (DEFAULT_PERIOD_RTOL times
    the attractor's z5 range).
    """
    p = preset().with_changes(omega=omega, bearing_clearances=clearances)
    warm = GearStepper(p, 256)
    warm.advance_periods(600)
    z0 = warm.state
    s = GearStepper(p, 256, state=z0)
    res = s.advance_periods(10, record_every=256)
    times = res.record_steps * s.h[0]
    ref = _reference(p, z0, times[-1], times)
    fine = _reference(p, z0, times[-1], np.linspace(0, times[-1], 2000))
    bar = 0.1 * DEFAULT_PERIOD_RTOL * np.ptp(fine[:, 4])
    assert np.max(np.abs(res.records[:, :, 0] - ref)) < bar


def test_rk4_matches_dop853_off_the_attractor():
    """From a strongly perturbed start (impacts on both flanks), one forcing period."""
    p = preset().with_changes(omega=2.3)
    z0 = static_equilibrium(p) + np.array([0.05, 0.0, -0.05, 0.0, -1.5, 0.5])
    s = GearStepper(p, 256, state=z0)
    res = s.advance_periods(1, record_every=16)
    times = res.record_steps * s.h[0]
    ref = _reference(p, z0, times[-1], times)
    assert np.max(np.abs(res.records[:, :, 0] - ref)) < 1e-5


def test_step_halving_converges_at_fourth_order_where_the_model_is_smooth():
    """
    Halving the step divides the error by about 2^4 where no dead-zone kink is crossed.

    With b = 0 and linear bearings the model is a smooth linear time-periodic system. Across the
    kinks the convergence is irregular (measured: successive ratios between 0.2 and 460 on the
    seed's orbits), which is why the accuracy tests above compare with DOP853 instead.
    """
    p = preset().with_changes(omega=3.0, backlash=0.0)
    z0 = static_equilibrium(p) + np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.0])
    finals = []
    for n in (32, 64, 128, 256):
        s = GearStepper(p, n, state=z0)
        s.advance_periods(5)
        finals.append(s.state)
    diffs = [np.max(np.abs(a - b)) for a, b in zip(finals, finals[1:])]
    ratios = [d0 / d1 for d0, d1 in zip(diffs, diffs[1:])]
    assert all(12.0 < r < 20.0 for r in ratios), ratios

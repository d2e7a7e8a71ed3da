"""RK4 stepper against scipy's DOP853 on an independent right-hand side, and step halving."""

import numpy as np
import pytest
from reference_model import rhs
from scipy.integrate import solve_ivp

from gear_twin.core.params import preset
from gear_twin.core.stepper import GearStepper, static_equilibrium


def _reference(p, z0, t_end, t_eval):
    sol = solve_ivp(rhs, (0.0, t_end), z0, method='DOP853', rtol=1e-12, atol=1e-13,
                    t_eval=t_eval, args=(p,))
    assert sol.success
    return sol.y.T


@pytest.mark.parametrize('omega, clearances', [(2.6, False), (3.0, False), (2.6, True)])
def test_rk4_matches_dop853_on_the_attractor(omega, clearances):
    """
    Follow DOP853 for 10 periods on a periodic attractor.

    The dead zone's kinks limit fixed-step RK4, so the bar is 1e-5 (100x below the Poincare
    period test's tolerance of 1e-3 of the attractor size).
    """
    p = preset().with_changes(omega=omega, bearing_clearances=clearances)
    warm = GearStepper(p, 256)
    warm.advance_periods(300)
    z0 = warm.state
    s = GearStepper(p, 256, state=z0)
    res = s.advance_periods(10, record_every=256)
    times = res.record_steps * s.h[0]
    ref = _reference(p, z0, times[-1], times)
    assert np.max(np.abs(res.records[:, :, 0] - ref)) < 1e-5


def test_rk4_matches_dop853_off_the_attractor():
    """From a strongly perturbed start (impacts on both flanks), one forcing period."""
    p = preset().with_changes(omega=2.3)
    z0 = static_equilibrium(p) + np.array([0.05, 0.0, -0.05, 0.0, -1.5, 0.5])
    s = GearStepper(p, 256, state=z0)
    res = s.advance_periods(1, record_every=16)
    times = res.record_steps * s.h[0]
    ref = _reference(p, z0, times[-1], times)
    assert np.max(np.abs(res.records[:, :, 0] - ref)) < 1e-5


def test_step_halving_converges_at_fourth_order():
    p = preset().with_changes(omega=2.6)
    z0 = static_equilibrium(p) + np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.0])
    finals = []
    for n in (64, 128, 256):
        s = GearStepper(p, n, state=z0)
        s.advance_periods(5)
        finals.append(s.state)
    e1 = np.max(np.abs(finals[0] - finals[1]))
    e2 = np.max(np.abs(finals[1] - finals[2]))
    # Richardson: successive differences shrink by 2^4 for a 4th-order method; the dead zone's
    # kinks cost a little order, so accept anything clearly above 2nd order.
    assert e2 < e1
    assert e1 / e2 > 6.0

"""Lyapunov exponents against published values of classic systems, and the gear's two estimates."""

import numba as nb
import numpy as np
import pytest

from gear_twin.core.lyapunov import flow_spectrum, map_spectrum
from gear_twin.core.params import preset
from gear_twin.core.study import StudySettings, analyse_points, wolf_lle


@nb.njit
def lorenz(t, x, p):
    s, r, b = p[0], p[1], p[2]
    return np.array([s * (x[1] - x[0]), x[0] * (r - x[2]) - x[1], x[0] * x[1] - b * x[2]])


@nb.njit
def lorenz_jac(t, x, p):
    s, r, b = p[0], p[1], p[2]
    return np.array([[-s, s, 0.0], [r - x[2], -1.0, -x[0]], [x[1], x[0], -b]])


@nb.njit
def henon(x, p):
    return np.array([1.0 - p[0] * x[0] ** 2 + x[1], p[1] * x[0]])


@nb.njit
def henon_jac(x, p):
    return np.array([[-2.0 * p[0] * x[0], 1.0], [p[1], 0.0]])


def test_lorenz_largest_exponent():
    """Lorenz (10, 28, 8/3): lambda_1 = 0.9056 (Sprott, Chaos and Time-Series Analysis, 2003)."""
    exps, _ = flow_spectrum(lorenz, lorenz_jac, [1.0, 1.0, 20.0], [10.0, 28.0, 8.0 / 3.0],
                            dt=0.005, n_steps=400_000, n_exponents=3, n_transient=4000,
                            renorm_every=10)
    assert exps[0] == pytest.approx(0.9056, rel=0.02)
    assert abs(exps[1]) < 0.02                 # the flow direction
    assert exps.sum() == pytest.approx(-(10 + 1 + 8 / 3), rel=0.01)  # trace of the Jacobian


def test_henon_largest_exponent():
    """Henon (1.4, 0.3): lambda_1 = 0.419 per iteration (Sprott 2003), sum = ln 0.3."""
    exps, _ = map_spectrum(henon, henon_jac, [0.1, 0.1], [1.4, 0.3], n_iter=200_000,
                           n_exponents=2)
    assert exps[0] == pytest.approx(0.419, rel=0.02)
    assert exps.sum() == pytest.approx(np.log(0.3), rel=1e-6)


@pytest.mark.parametrize('omega', [2.22, 3.0])
def test_gear_tangent_and_two_trajectory_estimates_agree(omega):
    """
    Agree to 1e-3 from the same start over 1000 periods.

    The two differ by O(1/T) (their vectors start in different directions; about 0.5 / periods
    was measured at the chaotic point).
    """
    p = preset().with_changes(omega=omega)
    warm = analyse_points([p], StudySettings(transient_periods=600, record_periods=20))[0]
    (res,) = analyse_points([p], StudySettings(transient_periods=0, record_periods=1000),
                            state=warm.final_state)
    wolf = wolf_lle(p, warm.final_state, 1000)
    assert abs(res.lle - wolf) < 1e-3

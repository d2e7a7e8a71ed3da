"""
The largest stable RK4 step of the gear model, and the lowest omega a step count allows.

The stepper takes ``steps_per_period`` fixed RK4 steps per forcing period, h = 2 pi / (omega
steps_per_period) in nondimensional time: a low omega makes h long, and past RK4's stability
boundary on the model's stiffest mode the integration diverges whatever the motion. The sim
refuses such a setting up front (``check_step``) instead of looping on divergence resets.
"""

from __future__ import annotations

import math

import numpy as np

from .params import GearParams, Z1, Z2, Z3, Z4, Z5, Z6

RK4_STABILITY_TOLERANCE = 1e-12
"""|R(h lam)| counts as <= 1 up to this round-off."""


def _rk4_amplification(z):
    """RK4's factor per step for y' = lam y at z = h lam: 1 + z + z^2/2 + z^3/6 + z^4/24."""
    return 1 + z * (1 + z / 2 * (1 + z / 3 * (1 + z / 4)))


def _rk4_step_limit(lam: complex) -> float:
    """
    Return the largest h > 0 with |R(h lam)| <= 1 (``_rk4_amplification``) for Re lam <= 0.

    Along the ray of ``lam`` the stability region ends at s = h |lam| between 2.785 (negative
    real axis) and 2 sqrt(2) (imaginary axis): a scan of s in [0, 4] finds the first step out
    of it, bisection the boundary.
    """
    u = lam / abs(lam)
    s = np.linspace(0.0, 4.0, 4001)
    out = np.nonzero(np.abs(_rk4_amplification(s * u)) > 1 + RK4_STABILITY_TOLERANCE)[0]
    if not len(out):
        return math.inf
    low, high = s[out[0] - 1], s[out[0]]
    for _ in range(60):
        mid = 0.5 * (low + high)
        if abs(_rk4_amplification(mid * u)) > 1 + RK4_STABILITY_TOLERANCE:
            high = mid
        else:
            low = mid
    return low / abs(lam)


def rk4_stable_step(model: GearParams) -> float:
    """
    Return the largest RK4 step h (nondimensional time) that keeps ``model`` stable.

    The stiffest configuration is the linearisation in contact (mesh and both bearings
    engaged; a dead zone only removes stiffness) at the mesh stiffness's maximum g = 1 +
    sum |a_r|: z' = A z with the 6 x 6 matrix of the model equations (``core.params``). A
    fixed-step RK4 stays bounded on it when h lam lies in RK4's stability region for every
    eigenvalue lam of A (frozen coefficients: g varies slowly against the fastest mode). A mode
    that grows physically (Re lam > 0) is taken at its mirror image -Re lam + i Im lam: the
    step must resolve it either way. Checked against the stepper: the seed model runs at 1.02
    times the bound and diverges at 0.98 (test_sim_limits).
    """
    g = 1.0 + sum(abs(a) for a, _ in model.stiffness_harmonics)
    m = model
    a = np.zeros((6, 6))
    a[Z1, Z2] = a[Z3, Z4] = a[Z5, Z6] = 1.0
    a[Z2, [Z1, Z2, Z5, Z6]] = -m.k11, -2 * m.zeta11, -m.k13 * g, -2 * m.zeta13
    a[Z4, [Z3, Z4, Z5, Z6]] = -m.k22, -2 * m.zeta22, m.k23 * g, 2 * m.zeta23
    a[Z6, [Z2, Z4, Z5, Z6]] = -2 * m.zeta13, 2 * m.zeta23, -m.k33 * g, -2 * m.zeta33
    limits = [_rk4_step_limit(complex(-abs(lam.real), lam.imag))
              for lam in np.linalg.eigvals(a) if abs(lam) > 0]
    return min(limits, default=math.inf)


def min_omega(model: GearParams, steps_per_period: int) -> float:
    """Return the lowest omega whose RK4 step 2 pi / (omega steps_per_period) is stable."""
    return 2 * math.pi / (steps_per_period * rk4_stable_step(model))


def check_step(model: GearParams, steps_per_period: int) -> None:
    """Raise ValueError (one line) when ``model``'s omega is too low for the RK4 step."""
    low = min_omega(model, steps_per_period)
    if model.omega < low:
        h = 2 * math.pi / (model.omega * steps_per_period)
        raise ValueError(
            f'omega {model.omega:g} is too low for steps_per_period {steps_per_period}: the '
            f'RK4 step 2 pi / (omega steps_per_period) = {h:.3g} exceeds the stable step '
            f'{rk4_stable_step(model):.3g} of the stiffest mode; omega must be at least '
            f'{math.ceil(low * 1e4) / 1e4:g} here (or start with more steps_per_period)')

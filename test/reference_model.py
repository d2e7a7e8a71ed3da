"""
An independent plain-Python right-hand side of the seed equations, for scipy's solve_ivp.

Written from seed-model.md directly (no code shared with gear_twin.core.kernels), with the
forcing evaluated from t by trig rather than from the kernel's phase table.
"""

import math


def dead(x, b):
    if x > b:
        return x - b
    if x < -b:
        return x + b
    return 0.0


def rhs(t, z, p):
    """p: a GearParams."""
    z1, z2, z3, z4, z5, z6 = z
    w = p.omega
    g = 1.0 + sum(a * math.cos(r * w * t + phi)
                  for r, (a, phi) in enumerate(p.stiffness_harmonics, start=1))
    fb1 = dead(z1, p.clearance_1) if p.bearing_clearances else z1
    fb2 = dead(z3, p.clearance_2) if p.bearing_clearances else z3
    fh = dead(z5, p.backlash)
    f_at = p.f_at * w ** 2 * math.sin(w * t)
    f_te = p.epsilon * w ** 2 * math.cos(w * t)
    return [
        z2,
        -2 * p.zeta11 * z2 - 2 * p.zeta13 * z6 - p.k11 * fb1 - p.k13 * g * fh + p.f_b1,
        z4,
        -2 * p.zeta22 * z4 + 2 * p.zeta23 * z6 - p.k22 * fb2 + p.k23 * g * fh + p.f_b2,
        z6,
        -2 * p.zeta33 * z6 - 2 * (p.zeta13 * z2 - p.zeta23 * z4) - p.k33 * g * fh + p.f_m
        + f_at + f_te,
    ]

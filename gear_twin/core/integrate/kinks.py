"""
Dead-zone kinks: locate a step's branch changes and split the step there (event location).

The model is piecewise linear: the right-hand side is continuous across the dead-zone
boundaries but its derivative is not, which makes a fixed RK4 step that straddles a boundary
first order there. Each step therefore integrates the branch it starts in, extended smoothly
(``rhs``). When the step's end lies in another branch, the crossing time is the root of the cubic
Hermite interpolant of the switching variable (x and its velocity at both ends, O(h^4)
accurate), the step is split there, the mode switched, and the rest of the step integrated in
the new mode (repeated for further crossings, at most MAX_CROSSINGS per step). The continuous
right-hand side needs no saltation; the tangent equations follow the same split with each
piece's constant slopes. The phase-locked grid is kept: the pieces fill one step exactly, and
the forcing at a piece's stage times comes from the table by angle addition (``forcing``).
"""

import numba as nb
import numpy as np

from .forcing import _forcing
from .jit import cached_njit
from .layout import MAX_CROSSINGS
from .rhs import _slopes, branch
from .rk4 import _rk4, _rk4_tangent
from ..params import P_B, P_B1, P_B2


@nb.njit(inline='always')
def _hermite_root(s0, d0, s1, d1, length):
    """
    Return the root in [0, length] of the cubic Hermite interpolant of the switching variable.

    Through (0, s0, d0) and (length, s1, d1), s = x - boundary, d its time derivative (the
    velocity component, O(h^4) accurate in the root from the step's end). Returns 0 when s0 and s1
    do not bracket a root (the start already on the boundary to rounding). Safeguarded Newton on
    the normalised cubic, bisection when a step leaves the bracket.
    """
    if s0 == 0.0 or (s0 > 0.0) == (s1 > 0.0):
        return 0.0
    a0, a1 = d0 * length, d1 * length
    # p(t) = c0 + c1 t + c2 t^2 + c3 t^3 on t in [0, 1]
    c0, c1 = s0, a0
    c2 = 3.0 * (s1 - s0) - 2.0 * a0 - a1
    c3 = 2.0 * (s0 - s1) + a0 + a1
    lo, hi = 0.0, 1.0
    neg_lo = s0 < 0.0
    t = s0 / (s0 - s1)
    for _ in range(60):
        p = c0 + t * (c1 + t * (c2 + t * c3))
        if p == 0.0:
            break
        if (p < 0.0) == neg_lo:
            lo = t
        else:
            hi = t
        dp = c1 + t * (2.0 * c2 + t * 3.0 * c3)
        t_new = t - p / dp if dp != 0.0 else 0.5 * (lo + hi)
        if not (lo < t_new < hi):
            t_new = 0.5 * (lo + hi)
        if abs(t_new - t) <= 1e-15 or hi - lo <= 1e-15:
            t = t_new
            break
        t = t_new
    return t * length


@nb.njit(inline='always')
def _cross_one(x0, v0, x1, v1, b, mj, rem):
    """Return (theta, new_branch, crossed) for one dead zone between a step's two ends."""
    end = branch(x1, b)
    if end == mj:
        return rem, mj, False
    bnd = b if (mj == 1 or (mj == 0 and end == 1)) else -b
    return _hermite_root(x0 - bnd, v0, x1 - bnd, v1, rem), (0 if mj != 0 else end), True


@nb.njit(inline='always')
def _crossing(P, y, trial, m, rem):
    """
    Return (theta, which, new_branch) of the earliest branch change between y and trial.

    which = -1 when trial is in the branches m: no crossing. theta in [0, rem].
    """
    best, which, new = rem, -1, 0
    t, n, hit = _cross_one(y[0], y[1], trial[0], trial[1], P[P_B1], m[0], rem)
    if hit:
        best, which, new = t, 0, n
    t, n, hit = _cross_one(y[2], y[3], trial[2], trial[3], P[P_B2], m[1], rem)
    if hit and (which < 0 or t < best):
        best, which, new = t, 1, n
    t, n, hit = _cross_one(y[4], y[5], trial[4], trial[5], P[P_B], m[2], rem)
    if hit and (which < 0 or t < best):
        best, which, new = t, 2, n
    return best, which, new


@nb.njit(inline='always')
def _set_branch(m, j, value):
    """Return the branches m (m1, m3, m5) with entry j set to value."""
    if j == 0:
        return (value, m[1], m[2])
    if j == 1:
        return (m[0], value, m[2])
    return (m[0], m[1], value)


@cached_njit()
def _kink_step(P, harm, y, u, v, mv, tangent, h, kp, n_per, f0, f1, f2, m, md, trial):
    """
    Split a step whose end ``trial`` lies in another dead-zone branch at the crossings.

    The step kp of size h from state y in branches m (slopes md), the forcing f0, f1, f2 at its
    stages and harm (N, H, 3) the lane's harmonics table; returns (state, u, v, mv) at its end.
    """
    theta, which, new = _crossing(P, y, trial, m, h)
    tau, rem = 0.0, h
    a, b, c = f0, f1, f2
    w = 2.0 * np.pi / (n_per * h)                   # = omega
    hk = harm[kp]
    for _ in range(MAX_CROSSINGS):
        if theta > 0.0:
            a = _forcing(hk, f0[1], f0[2], w * tau)
            b = _forcing(hk, f0[1], f0[2], w * (tau + 0.5 * theta))
            c = _forcing(hk, f0[1], f0[2], w * (tau + theta))
            y = _rk4(P, md, y, theta, a, b, c)
            if tangent:
                u, v, mv = _rk4_tangent(P, md, u, v, mv, theta, a[0], b[0], c[0])
            tau += theta
            rem = h - tau
        m = _set_branch(m, which, new)
        md = _slopes(P, m)
        if rem <= 0.0:
            return y, u, v, mv
        a = _forcing(hk, f0[1], f0[2], w * tau)
        b = _forcing(hk, f0[1], f0[2], w * (tau + 0.5 * rem))
        c = f2
        trial = _rk4(P, md, y, rem, a, b, c)
        theta, which, new = _crossing(P, y, trial, m, rem)
        if which < 0:
            break
    if tangent:
        u, v, mv = _rk4_tangent(P, md, u, v, mv, rem, a[0], b[0], c[0])
    return trial, u, v, mv

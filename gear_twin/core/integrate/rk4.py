"""
One classical RK4 step of the state and of the tangent equations, on one branch.

The classical fourth-order Runge-Kutta tableau: stages at 0, h/2, h/2, h with
k2 = f(y + h/2 k1), k3 = f(y + h/2 k2), k4 = f(y + h k3), and y + h/6 (k1 + 2 k2 + 2 k3 + k4).
The forcing at the three stage times comes in as (g, cos, sin) triples (``forcing``).
"""

import numba as nb

from .rhs import _jv, _jv_mesh, _rhs


@nb.njit(inline='always')
def _axpy(y, a, k):
    """Return y + a k for 6-tuples."""
    return (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3],
            y[4] + a * k[4], y[5] + a * k[5])


@nb.njit(inline='always')
def _rk4_sum(y, w, k1, k2, k3, k4):
    """Return y + w (k1 + 2 k2 + 2 k3 + k4) for 6-tuples."""
    return (y[0] + w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
            y[1] + w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
            y[2] + w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
            y[3] + w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
            y[4] + w * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
            y[5] + w * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]))


@nb.njit(inline='always')
def _rk4(P, md, y, h, f0, f1, f2):
    """Return the state after one RK4 step of size h; f0, f1, f2 = (g, cos, sin) at the stages."""
    k1 = _rhs(P, y, f0[0], f0[1], f0[2], md)
    k2 = _rhs(P, _axpy(y, 0.5 * h, k1), f1[0], f1[1], f1[2], md)
    k3 = _rhs(P, _axpy(y, 0.5 * h, k2), f1[0], f1[1], f1[2], md)
    k4 = _rhs(P, _axpy(y, h, k3), f2[0], f2[1], f2[2], md)
    return _rk4_sum(y, h / 6.0, k1, k2, k3, k4)


@nb.njit(inline='always')
def _rk4_tangent(P, md, u, v, mv, h, g0, g1, g2):
    """
    Return (u, v, mv) after one RK4 step of the tangent equations (linear: J depends on t only).

    u, v: full 6-D tangent vectors; mv: the mesh-block vector (v5, v6); g0, g1, g2: the
    stiffness at the stages.
    """
    u1 = _jv(P, md, g0, u)
    v1 = _jv(P, md, g0, v)
    m1 = _jv_mesh(P, md, g0, mv)
    u2 = _jv(P, md, g1, _axpy(u, 0.5 * h, u1))
    v2 = _jv(P, md, g1, _axpy(v, 0.5 * h, v1))
    m2 = _jv_mesh(P, md, g1, (mv[0] + 0.5 * h * m1[0], mv[1] + 0.5 * h * m1[1]))
    u3 = _jv(P, md, g1, _axpy(u, 0.5 * h, u2))
    v3 = _jv(P, md, g1, _axpy(v, 0.5 * h, v2))
    m3 = _jv_mesh(P, md, g1, (mv[0] + 0.5 * h * m2[0], mv[1] + 0.5 * h * m2[1]))
    u4 = _jv(P, md, g2, _axpy(u, h, u3))
    v4 = _jv(P, md, g2, _axpy(v, h, v3))
    m4 = _jv_mesh(P, md, g2, (mv[0] + h * m3[0], mv[1] + h * m3[1]))
    w = h / 6.0
    return (_rk4_sum(u, w, u1, u2, u3, u4), _rk4_sum(v, w, v1, v2, v3, v4),
            (mv[0] + w * (m1[0] + 2.0 * (m2[0] + m3[0]) + m4[0]),
             mv[1] + w * (m1[1] + 2.0 * (m2[1] + m3[1]) + m4[1])))

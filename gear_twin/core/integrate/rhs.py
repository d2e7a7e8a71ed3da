"""
The model's right-hand side and tangent equations for one lane, on the branch being integrated.

Nondimensional model of seed-model.md: state z = (z1 .. z6), z1 and z3 the two gears'
displacements on their bearings, z5 the mesh displacement (all over b_c), z2, z4, z6 their
time derivatives (t = omega_n tau). Each dead zone
(backlash b on z5, bearing clearances b1, b2 on z1, z3) has three branches (x > b, |x| <= b,
x < -b); a step integrates the branch ("mode") it starts in, extended smoothly: f(x) = d x - o
with slope d = |m| and offset o = m b for the branch m in (-1, 0, +1) (``kinks``).

States and vectors are 6-tuples of floats, one lane's parameters a tuple (``_lane_params``) of
the packed vector's entries (``params.packed``, indices P_*): they stay in registers.
"""

import numba as nb

from ..params import (P_B, P_B1, P_B2, P_EPS, P_FAT, P_FB1, P_FB2, P_FM, P_K11, P_K13, P_K22,
                      P_K23, P_K33, P_OMEGA, P_ZETA11, P_ZETA13, P_ZETA22, P_ZETA23, P_ZETA33)


@nb.njit(inline='always')
def dead_zone(x, b):
    """Return the dead zone f(x) = x - b for x > b, 0 for |x| <= b, x + b for x < -b."""
    return x - min(max(x, -b), b)


@nb.njit(inline='always')
def branch(x, b):
    """Return the dead-zone branch of x: +1 (x > b, and always for b = 0), 0 (|x| <= b), -1."""
    if b <= 0.0 or x > b:
        return 1
    return -1 if x < -b else 0


@nb.njit(inline='always')
def _modes(P, y):
    """Return the branches (m1, m3, m5) of z1, z3, z5 at state y."""
    return branch(y[0], P[P_B1]), branch(y[2], P[P_B2]), branch(y[4], P[P_B])


@nb.njit(inline='always')
def _slopes(P, m):
    """Return (d1, o1, d3, o3, d5, o5): slope |m| and offset m b of each branch."""
    return (float(abs(m[0])), m[0] * P[P_B1], float(abs(m[1])), m[1] * P[P_B2],
            float(abs(m[2])), m[2] * P[P_B])


@nb.njit(inline='always')
def _lane_params(P, lane):
    """Return lane ``lane``'s parameters, column ``lane`` of P (N_PARAMS, L), as a tuple."""
    return (P[0, lane], P[1, lane], P[2, lane], P[3, lane], P[4, lane], P[5, lane], P[6, lane],
            P[7, lane], P[8, lane], P[9, lane], P[10, lane], P[11, lane], P[12, lane],
            P[13, lane], P[14, lane], P[15, lane], P[16, lane], P[17, lane], P[18, lane])


@nb.njit(inline='always')
def _rhs(P, y, g, c, s, md):
    """
    Return dz/dt (a 6-tuple) at state y (6-tuple), stiffness g, cos/sin of the phase.

    P is one lane's packed parameters as a tuple (``_lane_params``); md = (d1, o1, d3, o3, d5, o5)
    the slopes and offsets of the branches being integrated (``_slopes``).
    """
    z1, z2, z3, z4, z5, z6 = y
    fb1 = md[0] * z1 - md[1]
    fb2 = md[2] * z3 - md[3]
    fh = g * (md[4] * z5 - md[5])
    w = P[P_OMEGA]
    forcing = P[P_FM] + w * w * (P[P_FAT] * s + P[P_EPS] * c)
    a13, a23 = 2.0 * P[P_ZETA13], 2.0 * P[P_ZETA23]
    return (z2,
            -2.0 * P[P_ZETA11] * z2 - a13 * z6 - P[P_K11] * fb1 - P[P_K13] * fh
            + P[P_FB1],
            z4,
            -2.0 * P[P_ZETA22] * z4 + a23 * z6 - P[P_K22] * fb2 + P[P_K23] * fh
            + P[P_FB2],
            z6,
            -2.0 * P[P_ZETA33] * z6 - (a13 * z2 - a23 * z4) - P[P_K33] * fh + forcing)


@nb.njit(inline='always')
def _jv(P, md, g, v):
    """Return J v (v a 6-tuple): the tangent equations of the branches ``md`` (see ``_rhs``)."""
    mesh_force = g * md[4] * v[4]
    a13, a23 = 2.0 * P[P_ZETA13], 2.0 * P[P_ZETA23]
    return (v[1],
            -2.0 * P[P_ZETA11] * v[1] - a13 * v[5] - P[P_K11] * md[0] * v[0]
            - P[P_K13] * mesh_force,
            v[3],
            -2.0 * P[P_ZETA22] * v[3] + a23 * v[5] - P[P_K22] * md[2] * v[2]
            + P[P_K23] * mesh_force,
            v[5],
            -2.0 * P[P_ZETA33] * v[5] - (a13 * v[1] - a23 * v[3]) - P[P_K33] * mesh_force)


@nb.njit(inline='always')
def _jv_mesh(P, md, g, v):
    """Return the mesh block's J[4:6, 4:6] (v4, v5): the (z5, z6) subsystem, bearings as inputs."""
    return (v[1], -2.0 * P[P_ZETA33] * v[1] - P[P_K33] * g * md[4] * v[0])

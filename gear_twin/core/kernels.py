"""
Compiled (numba) right-hand side, tangent equations and the phase-locked RK4 kernel.

Everything is nondimensional. A batch holds L independent trajectories ("lanes") in
structure-of-arrays layout: the state ``Z`` is (6, L), the packed parameters ``P`` (N_PARAMS, L)
(see ``params.packed``), the tangent vectors ``Q`` (0 or N_TANGENT, 6, L): two vectors of the
full 6-D system and one of the mesh block (z5, z6) alone. The forcing is phase-locked: with N
steps per forcing period the step is h = 2 pi / (omega N) and the forcing at the RK4 stage times
is read from a table of 2N half-step phases, so the phase after k steps is exactly 2 pi k / N.
Lanes run in parallel (numba prange); within a lane the state, tangent vectors and parameters
stay in registers (tuples of scalars) for the whole call.
"""

import numba as nb
import numpy as np

from .params import (P_B, P_B1, P_B2, P_EPS, P_FAT, P_FB1, P_FB2, P_FM, P_K11,
                     P_K13, P_K22, P_K23, P_K33, P_OMEGA, P_ZETA11, P_ZETA13, P_ZETA22,
                     P_ZETA23, P_ZETA33)

N_TANGENT = 3
FASTMATH = {'contract'}
"""
FMA contraction only: no reassociation (the plain and tangent kernels then produce
bit-identical trajectories) and no 'nnan'/'ninf' (a diverging lane stays visible)."""
TAB_G, TAB_COS, TAB_SIN = 0, 1, 2


def forcing_table(params, steps_per_period):
    """(2N, 3) table of g, cos, sin at the half-step phases 2 pi j / (2N), j = 0 .. 2N-1."""
    phase = np.pi * np.arange(2 * steps_per_period) / steps_per_period
    return np.ascontiguousarray(np.stack(
        [params.stiffness_variation(phase), np.cos(phase), np.sin(phase)], axis=1))


@nb.njit(inline='always', fastmath=FASTMATH)
def dead_zone(x, b):
    """f(x) = x - b for x > b, 0 for |x| <= b, x + b for x < -b."""
    return x - min(max(x, -b), b)


@nb.njit(inline='always', fastmath=FASTMATH)
def dead_zone_slope(x, b):
    """df/dx: 1 outside the dead zone (and everywhere for b = 0), 0 inside."""
    return 1.0 if abs(x) >= b else 0.0


@nb.njit(inline='always', fastmath=FASTMATH)
def _rhs(P, y, g, c, s):
    """
    Return dz/dt (a 6-tuple) at state y (6-tuple), stiffness g, cos/sin of the phase.

    P is one lane's packed parameters as a tuple (see ``_lane_params``).
    """
    z1, z2, z3, z4, z5, z6 = y
    fb1 = dead_zone(z1, P[P_B1])          # width 0 (clearances off): linear bearings
    fb2 = dead_zone(z3, P[P_B2])
    fh = g * dead_zone(z5, P[P_B])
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


@nb.njit(inline='always', fastmath=FASTMATH)
def _jv(P, y, g, v):
    """Return J(y) v (v a 6-tuple): the tangent (variational) equations."""
    d1 = dead_zone_slope(y[0], P[P_B1])
    d3 = dead_zone_slope(y[2], P[P_B2])
    mesh_force = g * dead_zone_slope(y[4], P[P_B]) * v[4]
    a13, a23 = 2.0 * P[P_ZETA13], 2.0 * P[P_ZETA23]
    return (v[1],
            -2.0 * P[P_ZETA11] * v[1] - a13 * v[5] - P[P_K11] * d1 * v[0]
            - P[P_K13] * mesh_force,
            v[3],
            -2.0 * P[P_ZETA22] * v[3] + a23 * v[5] - P[P_K22] * d3 * v[2]
            + P[P_K23] * mesh_force,
            v[5],
            -2.0 * P[P_ZETA33] * v[5] - (a13 * v[1] - a23 * v[3]) - P[P_K33] * mesh_force)


@nb.njit(inline='always', fastmath=FASTMATH)
def _jv_mesh(P, y, g, v):
    """Return the mesh block's J[4:6, 4:6] (v4, v5): the (z5, z6) subsystem, bearings as inputs."""
    return (v[1], -2.0 * P[P_ZETA33] * v[1]
            - P[P_K33] * g * dead_zone_slope(y[4], P[P_B]) * v[0])


@nb.njit(inline='always', fastmath=FASTMATH)
def _axpy(y, a, k):
    """Return y + a k for 6-tuples."""
    return (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3],
            y[4] + a * k[4], y[5] + a * k[5])


@nb.njit(inline='always', fastmath=FASTMATH)
def _rk4_sum(y, w, k1, k2, k3, k4):
    """Return y + w (k1 + 2 k2 + 2 k3 + k4) for 6-tuples."""
    return (y[0] + w * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
            y[1] + w * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
            y[2] + w * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
            y[3] + w * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
            y[4] + w * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
            y[5] + w * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]))


@nb.njit(inline='always')
def _lane_params(P, lane):
    """Return lane ``lane``'s parameters as a tuple (kept in registers by the step loop)."""
    return (P[0, lane], P[1, lane], P[2, lane], P[3, lane], P[4, lane], P[5, lane], P[6, lane],
            P[7, lane], P[8, lane], P[9, lane], P[10, lane], P[11, lane], P[12, lane],
            P[13, lane], P[14, lane], P[15, lane], P[16, lane], P[17, lane], P[18, lane])


@nb.njit(inline='always', fastmath=FASTMATH)
def _rk4(P, y, h, g0, c0, s0, g1, c1, s1, g2, c2, s2):
    """Return the state after one RK4 step of size h."""
    k1 = _rhs(P, y, g0, c0, s0)
    k2 = _rhs(P, _axpy(y, 0.5 * h, k1), g1, c1, s1)
    k3 = _rhs(P, _axpy(y, 0.5 * h, k2), g1, c1, s1)
    k4 = _rhs(P, _axpy(y, h, k3), g2, c2, s2)
    return _rk4_sum(y, h / 6.0, k1, k2, k3, k4)


@nb.njit(inline='always', fastmath=FASTMATH)
def _rk4_tangent(P, y, u, v, mv, h, g0, c0, s0, g1, c1, s1, g2, c2, s2):
    """
    Return (y, u, v, mv) after one RK4 step of the joint state + tangent system.

    u, v: full 6-D tangent vectors; mv: the mesh-block vector (v5, v6).
    """
    k1 = _rhs(P, y, g0, c0, s0)
    u1 = _jv(P, y, g0, u)
    v1 = _jv(P, y, g0, v)
    m1 = _jv_mesh(P, y, g0, mv)
    y2 = _axpy(y, 0.5 * h, k1)
    k2 = _rhs(P, y2, g1, c1, s1)
    u2 = _jv(P, y2, g1, _axpy(u, 0.5 * h, u1))
    v2 = _jv(P, y2, g1, _axpy(v, 0.5 * h, v1))
    m2 = _jv_mesh(P, y2, g1, (mv[0] + 0.5 * h * m1[0], mv[1] + 0.5 * h * m1[1]))
    y3 = _axpy(y, 0.5 * h, k2)
    k3 = _rhs(P, y3, g1, c1, s1)
    u3 = _jv(P, y3, g1, _axpy(u, 0.5 * h, u2))
    v3 = _jv(P, y3, g1, _axpy(v, 0.5 * h, v2))
    m3 = _jv_mesh(P, y3, g1, (mv[0] + 0.5 * h * m2[0], mv[1] + 0.5 * h * m2[1]))
    y4 = _axpy(y, h, k3)
    k4 = _rhs(P, y4, g2, c2, s2)
    u4 = _jv(P, y4, g2, _axpy(u, h, u3))
    v4 = _jv(P, y4, g2, _axpy(v, h, v3))
    m4 = _jv_mesh(P, y4, g2, (mv[0] + h * m3[0], mv[1] + h * m3[1]))
    w = h / 6.0
    return (_rk4_sum(y, w, k1, k2, k3, k4), _rk4_sum(u, w, u1, u2, u3, u4),
            _rk4_sum(v, w, v1, v2, v3, v4),
            (mv[0] + w * (m1[0] + 2.0 * (m2[0] + m3[0]) + m4[0]),
             mv[1] + w * (m1[1] + 2.0 * (m2[1] + m3[1]) + m4[1])))


@nb.njit(inline='always', fastmath=FASTMATH)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


@nb.njit(inline='always', fastmath=FASTMATH)
def _orthonormalise(u, v, mv):
    """Gram-Schmidt on (u, v), normalise mv; return them with the logs of the three norms."""
    n0 = np.sqrt(_dot(u, u))
    u = _axpy((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 1.0 / n0, u)
    v = _axpy(v, -_dot(u, v), u)
    n1 = np.sqrt(_dot(v, v))
    v = _axpy((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 1.0 / n1, v)
    n2 = np.sqrt(mv[0] * mv[0] + mv[1] * mv[1])
    return u, v, (mv[0] / n2, mv[1] / n2), np.log(n0), np.log(n1), np.log(n2)


@nb.njit(cache=True, fastmath=FASTMATH)
def _advance_lane(Z, Q, P, h, tabs, k0, n_steps, renorm_every, log_growth,
                  rec_every, rec, peaks, peak_count, peak_memory, z5_range, reseed, lane):
    """Advance one lane (see ``advance``); state and tangents stay in registers."""
    m = Q.shape[0]
    tab = tabs[lane]
    two_n = tab.shape[0]
    n_per = two_n // 2
    want_peaks = peaks.shape[0] > 0
    want_range = z5_range.shape[0] > 0
    want_rec = rec.shape[0] > 0
    pr = _lane_params(P, lane)
    hl = h[lane]
    y = (Z[0, lane], Z[1, lane], Z[2, lane], Z[3, lane], Z[4, lane], Z[5, lane])
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    u, v, mv = zero, zero, (0.0, 0.0)
    if m > 0:
        u = (Q[0, 0, lane], Q[0, 1, lane], Q[0, 2, lane], Q[0, 3, lane], Q[0, 4, lane],
             Q[0, 5, lane])
        v = (Q[1, 0, lane], Q[1, 1, lane], Q[1, 2, lane], Q[1, 3, lane], Q[1, 4, lane],
             Q[1, 5, lane])
        mv = (Q[2, 4, lane], Q[2, 5, lane])
    prev2, prev1 = peak_memory[0, lane], peak_memory[1, lane]
    count = peak_count[lane]
    lo, hi = np.inf, -np.inf
    if want_range:
        lo, hi = z5_range[0, lane], z5_range[1, lane]
    n_renorm = 0
    n_rec = 0
    for step in range(n_steps):
        k = k0 + step
        if step % n_per == 0 and step // n_per < reseed.shape[0]:
            j = step // n_per
            y = (reseed[j, 0, lane], reseed[j, 1, lane], reseed[j, 2, lane],
                 reseed[j, 3, lane], reseed[j, 4, lane], reseed[j, 5, lane])
        i0 = 2 * (k % n_per)
        i2 = (i0 + 2) % two_n
        g0, c0, s0 = tab[i0, TAB_G], tab[i0, TAB_COS], tab[i0, TAB_SIN]
        g1, c1, s1 = tab[i0 + 1, TAB_G], tab[i0 + 1, TAB_COS], tab[i0 + 1, TAB_SIN]
        g2, c2, s2 = tab[i2, TAB_G], tab[i2, TAB_COS], tab[i2, TAB_SIN]
        if m == 0:
            y = _rk4(pr, y, hl, g0, c0, s0, g1, c1, s1, g2, c2, s2)
        else:
            y, u, v, mv = _rk4_tangent(pr, y, u, v, mv, hl, g0, c0, s0, g1, c1, s1,
                                       g2, c2, s2)
            if (k + 1) % renorm_every == 0:
                u, v, mv, l0, l1, l2 = _orthonormalise(u, v, mv)
                log_growth[n_renorm, 0, lane] = l0
                log_growth[n_renorm, 1, lane] = l1
                log_growth[n_renorm, 2, lane] = l2
                n_renorm += 1
        if want_peaks:
            z5 = y[4]
            if prev1 > prev2 and prev1 >= z5:
                denom = prev2 - 2.0 * prev1 + z5
                value = prev1 - 0.125 * (z5 - prev2) ** 2 / denom if denom < 0.0 else prev1
                if count < peaks.shape[0]:
                    peaks[count, lane] = value
                count += 1
            prev2, prev1 = prev1, z5
        if want_range:
            lo = min(lo, y[4])
            hi = max(hi, y[4])
        if want_rec and (k + 1) % rec_every == 0:
            for d in range(6):
                rec[n_rec, d, lane] = y[d]
            n_rec += 1
    for d in range(6):
        Z[d, lane] = y[d]
    if m > 0:
        for d in range(6):
            Q[0, d, lane] = u[d]
            Q[1, d, lane] = v[d]
        Q[2, 4, lane] = mv[0]
        Q[2, 5, lane] = mv[1]
    if want_peaks:
        peak_memory[0, lane], peak_memory[1, lane] = prev2, prev1
        peak_count[lane] = count
    if want_range:
        z5_range[0, lane], z5_range[1, lane] = lo, hi


@nb.njit(parallel=True, cache=True, fastmath=FASTMATH)
def advance(Z, Q, P, h, tabs, k0, n_steps, renorm_every, log_growth,
            rec_every, rec, peaks, peak_count, peak_memory, z5_range, reseed):
    """
    Advance every lane by ``n_steps`` RK4 steps starting at global step index ``k0``.

    Z (6, L) state, in/out.  Q (m, 6, L) tangent vectors, m = 0 (none) or N_TANGENT, in/out.
    P (N_PARAMS, L) parameters; h (L,) step sizes 2 pi / (omega N);
    tabs (L, 2N, 3) each lane's forcing table (``forcing_table``).
    Tangent vectors are orthonormalised after every global step k with (k + 1) % renorm_every == 0,
    the log norms stored in log_growth (n_renorm, m, L) in order.
    The state after step k is stored in rec (n_rec, 6, L) when (k + 1) % rec_every == 0.
    Local maxima of z5 (parabolic interpolation) go to peaks (max_peaks, L), counted in
    peak_count (L,) (capacity-capped; the count keeps growing); peak_memory (2, L) carries the last
    two z5 values across calls (NaN = none yet); z5_range (2, L) running min/max of z5. Arrays with
    a zero-length first axis switch the corresponding output off.
    """
    for lane in nb.prange(Z.shape[1]):
        _advance_lane(Z, Q, P, h, tabs, k0, n_steps, renorm_every, log_growth, rec_every, rec,
                      peaks, peak_count, peak_memory, z5_range, reseed, lane)


@nb.njit(cache=True, fastmath=FASTMATH)
def advance_serial(Z, Q, P, h, tabs, k0, n_steps, renorm_every, log_growth,
                   rec_every, rec, peaks, peak_count, peak_memory, z5_range, reseed):
    """
    Run ``advance`` on the calling thread, lane after lane.

    For one or a few lanes: a parallel region costs more than it gains there, and its idle
    OpenMP threads keep spinning for a while after it, slowing the caller's next numpy calls.
    """
    for lane in range(Z.shape[1]):
        _advance_lane(Z, Q, P, h, tabs, k0, n_steps, renorm_every, log_growth, rec_every, rec,
                      peaks, peak_count, peak_memory, z5_range, reseed, lane)

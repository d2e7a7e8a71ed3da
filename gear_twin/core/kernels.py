"""
Compiled (numba) right-hand side, tangent equations and the phase-locked RK4 kernel.

Everything is nondimensional. A batch holds L independent trajectories ("lanes") in
structure-of-arrays layout: the state ``Z`` is (6, L), the packed parameters ``P`` (N_PARAMS, L)
(see ``params.packed``), tangent vectors ``Q`` (m, 6, L). The forcing is phase-locked: with N
steps per forcing period the step is h = 2 pi / (omega N) and the forcing at the RK4 stage times
is read from a table of 2N half-step phases, so the phase after k steps is exactly 2 pi k / N.
Lanes are processed in blocks of ``BLOCK`` so that the lane loops vectorise; blocks run in
parallel (numba prange).
"""

import numba as nb
import numpy as np

from .params import (P_B, P_B1, P_B2, P_CLEAR, P_EPS, P_FAT, P_FB1, P_FB2, P_FM, P_K11,
                     P_K13, P_K22, P_K23, P_K33, P_OMEGA, P_ZETA11, P_ZETA13, P_ZETA22,
                     P_ZETA23, P_ZETA33)

BLOCK = 16
FASTMATH = {'nsz', 'arcp', 'contract', 'reassoc'}
"""Reassociation and contraction only: no 'nnan'/'ninf', so a diverging lane stays visible."""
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
    """df/dx: 1 outside the dead zone, 0 inside."""
    return 1.0 if abs(x) > b else 0.0


@nb.njit(inline='always', fastmath=FASTMATH)
def _deriv(z, P, g, c, s, out):
    """Compute dz/dt into ``out`` for one block (z, out: (6, W); P: (N_PARAMS, W))."""
    for j in range(z.shape[1]):
        z1, z2, z3, z4, z5, z6 = z[0, j], z[1, j], z[2, j], z[3, j], z[4, j], z[5, j]
        clear = P[P_CLEAR, j]
        fb1 = clear * dead_zone(z1, P[P_B1, j]) + (1.0 - clear) * z1
        fb2 = clear * dead_zone(z3, P[P_B2, j]) + (1.0 - clear) * z3
        fh = g * dead_zone(z5, P[P_B, j])
        w = P[P_OMEGA, j]
        forcing = P[P_FM, j] + w * w * (P[P_FAT, j] * s + P[P_EPS, j] * c)
        out[0, j] = z2
        out[1, j] = (-2.0 * P[P_ZETA11, j] * z2 - 2.0 * P[P_ZETA13, j] * z6
                     - P[P_K11, j] * fb1 - P[P_K13, j] * fh + P[P_FB1, j])
        out[2, j] = z4
        out[3, j] = (-2.0 * P[P_ZETA22, j] * z4 + 2.0 * P[P_ZETA23, j] * z6
                     - P[P_K22, j] * fb2 + P[P_K23, j] * fh + P[P_FB2, j])
        out[4, j] = z6
        out[5, j] = (-2.0 * P[P_ZETA33, j] * z6
                     - 2.0 * (P[P_ZETA13, j] * z2 - P[P_ZETA23, j] * z4)
                     - P[P_K33, j] * fh + forcing)


@nb.njit(inline='always', fastmath=FASTMATH)
def _tangent(z, q, P, g, mesh_last, slopes, out):
    """
    Compute out[i] = J(z) q[i] for every tangent vector.

    With ``mesh_last`` the last vector only sees the mesh block J[4:6, 4:6] (the (z5, z6)
    subsystem with the bearings held as inputs). ``slopes`` (3, W) is scratch for the dead-zone
    slopes of f_b1, f_b2 and g f_h.
    """
    W = z.shape[1]
    for j in range(W):
        clear = P[P_CLEAR, j]
        slopes[0, j] = clear * dead_zone_slope(z[0, j], P[P_B1, j]) + (1.0 - clear)
        slopes[1, j] = clear * dead_zone_slope(z[2, j], P[P_B2, j]) + (1.0 - clear)
        slopes[2, j] = g * dead_zone_slope(z[4, j], P[P_B, j])
    m = q.shape[0]
    m_full = m - 1 if mesh_last else m
    for i in range(m_full):
        for j in range(W):
            v1, v3, v5 = q[i, 1, j], q[i, 3, j], q[i, 5, j]
            a13, a23 = 2.0 * P[P_ZETA13, j], 2.0 * P[P_ZETA23, j]
            mesh_force = slopes[2, j] * q[i, 4, j]
            out[i, 0, j] = v1
            out[i, 1, j] = (-2.0 * P[P_ZETA11, j] * v1 - a13 * v5
                            - P[P_K11, j] * slopes[0, j] * q[i, 0, j] - P[P_K13, j] * mesh_force)
            out[i, 2, j] = v3
            out[i, 3, j] = (-2.0 * P[P_ZETA22, j] * v3 + a23 * v5
                            - P[P_K22, j] * slopes[1, j] * q[i, 2, j] + P[P_K23, j] * mesh_force)
            out[i, 4, j] = v5
            out[i, 5, j] = (-2.0 * P[P_ZETA33, j] * v5 - (a13 * v1 - a23 * v3)
                            - P[P_K33, j] * mesh_force)
    if mesh_last:
        i = m - 1
        for j in range(W):
            out[i, 0, j] = 0.0
            out[i, 1, j] = 0.0
            out[i, 2, j] = 0.0
            out[i, 3, j] = 0.0
            out[i, 4, j] = q[i, 5, j]
            out[i, 5, j] = (-2.0 * P[P_ZETA33, j] * q[i, 5, j]
                            - P[P_K33, j] * slopes[2, j] * q[i, 4, j])


@nb.njit(inline='always', fastmath=FASTMATH)
def _orthonormalise(q, j, mesh_last, log_growth, row):
    """Gram-Schmidt on lane j's tangent vectors; log of each norm into log_growth[row, i, j]."""
    m = q.shape[0]
    m_full = m - 1 if mesh_last else m
    for i in range(m_full):
        for k in range(i):
            dot = 0.0
            for d in range(6):
                dot += q[i, d, j] * q[k, d, j]
            for d in range(6):
                q[i, d, j] -= dot * q[k, d, j]
        norm = 0.0
        for d in range(6):
            norm += q[i, d, j] * q[i, d, j]
        norm = np.sqrt(norm)
        log_growth[row, i, j] = np.log(norm)
        for d in range(6):
            q[i, d, j] /= norm
    if mesh_last:
        i = m - 1
        norm = np.sqrt(q[i, 4, j] * q[i, 4, j] + q[i, 5, j] * q[i, 5, j])
        log_growth[row, i, j] = np.log(norm)
        q[i, 4, j] /= norm
        q[i, 5, j] /= norm


@nb.njit(inline='always', fastmath=FASTMATH)
def _stage(z, dz, hl, frac, zt, q, dq, qt):
    """Set zt = z + frac h dz (and the same for the tangent vectors); lane loop innermost."""
    for d in range(6):
        for j in range(z.shape[1]):
            zt[d, j] = z[d, j] + frac * hl[j] * dz[d, j]
    for i in range(q.shape[0]):
        for d in range(6):
            for j in range(z.shape[1]):
                qt[i, d, j] = q[i, d, j] + frac * hl[j] * dq[i, d, j]


@nb.njit(inline='always', fastmath=FASTMATH)
def _combine(z, k1, k2, k3, k4, hl):
    """Update z += h/6 (k1 + 2 k2 + 2 k3 + k4), lane loop innermost."""
    for d in range(6):
        for j in range(z.shape[1]):
            z[d, j] += hl[j] / 6.0 * (k1[d, j] + 2.0 * (k2[d, j] + k3[d, j]) + k4[d, j])


@nb.njit(parallel=True, cache=True, fastmath=FASTMATH)
def advance(Z, Q, P, h, tab, k0, n_steps, renorm_every, mesh_last, log_growth,
            rec_every, rec, peaks, peak_count, peak_memory, z5_range):
    """
    Advance every lane by ``n_steps`` RK4 steps starting at global step index ``k0``.

    Z (6, L) state, in/out.  Q (m, 6, L) tangent vectors (m = 0: no tangent), in/out.
    P (N_PARAMS, L) parameters; h (L,) step sizes 2 pi / (omega N); tab (2N, 3) forcing table.
    Tangent vectors are orthonormalised after every global step k with (k + 1) % renorm_every == 0,
    the log norms stored in log_growth (n_renorm, m, L) in order.
    The state after step k is stored in rec (n_rec, 6, L) when (k + 1) % rec_every == 0.
    Local maxima of z5 (parabolic interpolation) go to peaks (max_peaks, L), counted in
    peak_count (L,) (capacity-capped; the count keeps growing); peak_memory (2, L) carries the last
    two z5 values across calls (NaN = none yet); z5_range (2, L) running min/max of z5. Arrays with
    a zero-length first axis switch the corresponding output off.
    """
    L = Z.shape[1]
    m = Q.shape[0]
    two_n = tab.shape[0]
    n_per = two_n // 2
    n_blocks = (L + BLOCK - 1) // BLOCK
    want_peaks = peaks.shape[0] > 0
    want_range = z5_range.shape[0] > 0
    width = min(BLOCK, L)
    for blk in nb.prange(n_blocks):
        l0 = blk * BLOCK
        nl = min(BLOCK, L - l0)
        # Fixed-size block copies (padded with the block's last lane) so the lane loops have a
        # constant trip count and vectorise.
        z = np.empty((6, width))
        zt = np.empty((6, width))
        k1 = np.empty((6, width))
        k2 = np.empty((6, width))
        k3 = np.empty((6, width))
        k4 = np.empty((6, width))
        q = np.empty((m, 6, width))
        qt = np.empty((m, 6, width))
        t1 = np.empty((m, 6, width))
        t2 = np.empty((m, 6, width))
        t3 = np.empty((m, 6, width))
        t4 = np.empty((m, 6, width))
        hl = np.empty(width)
        slopes = np.empty((3, width))
        Pb = np.empty((P.shape[0], width))
        for j in range(width):
            src = l0 + min(j, nl - 1)
            hl[j] = h[src]
            for n in range(P.shape[0]):
                Pb[n, j] = P[n, src]
            for d in range(6):
                z[d, j] = Z[d, src]
                for i in range(m):
                    q[i, d, j] = Q[i, d, src]
        n_renorm = 0
        n_rec = 0
        for step in range(n_steps):
            k = k0 + step
            i0 = 2 * (k % n_per)
            i2 = (i0 + 2) % two_n
            g0, c0, s0 = tab[i0, TAB_G], tab[i0, TAB_COS], tab[i0, TAB_SIN]
            g1, c1, s1 = tab[i0 + 1, TAB_G], tab[i0 + 1, TAB_COS], tab[i0 + 1, TAB_SIN]
            g2, c2, s2 = tab[i2, TAB_G], tab[i2, TAB_COS], tab[i2, TAB_SIN]
            _deriv(z, Pb, g0, c0, s0, k1)
            if m > 0:
                _tangent(z, q, Pb, g0, mesh_last, slopes, t1)
            _stage(z, k1, hl, 0.5, zt, q, t1, qt)
            _deriv(zt, Pb, g1, c1, s1, k2)
            if m > 0:
                _tangent(zt, qt, Pb, g1, mesh_last, slopes, t2)
            _stage(z, k2, hl, 0.5, zt, q, t2, qt)
            _deriv(zt, Pb, g1, c1, s1, k3)
            if m > 0:
                _tangent(zt, qt, Pb, g1, mesh_last, slopes, t3)
            _stage(z, k3, hl, 1.0, zt, q, t3, qt)
            _deriv(zt, Pb, g2, c2, s2, k4)
            if m > 0:
                _tangent(zt, qt, Pb, g2, mesh_last, slopes, t4)
            _combine(z, k1, k2, k3, k4, hl)
            for i in range(m):
                _combine(q[i], t1[i], t2[i], t3[i], t4[i], hl)
            if m > 0 and (k + 1) % renorm_every == 0:
                for j in range(nl):
                    _orthonormalise(q, j, mesh_last, log_growth[:, :, l0:l0 + nl], n_renorm)
                n_renorm += 1
            if want_peaks:
                for j in range(nl):
                    lane = l0 + j
                    a, b, c = peak_memory[0, lane], peak_memory[1, lane], z[4, j]
                    if b > a and b >= c:
                        denom = a - 2.0 * b + c
                        value = b - 0.125 * (c - a) ** 2 / denom if denom < 0.0 else b
                        if peak_count[lane] < peaks.shape[0]:
                            peaks[peak_count[lane], lane] = value
                        peak_count[lane] += 1
                    peak_memory[0, lane] = b
                    peak_memory[1, lane] = c
            if want_range:
                for j in range(nl):
                    lane = l0 + j
                    z5_range[0, lane] = min(z5_range[0, lane], z[4, j])
                    z5_range[1, lane] = max(z5_range[1, lane], z[4, j])
            if rec.shape[0] > 0 and (k + 1) % rec_every == 0:
                for j in range(nl):
                    for d in range(6):
                        rec[n_rec, d, l0 + j] = z[d, j]
                n_rec += 1
        for j in range(nl):
            for d in range(6):
                Z[d, l0 + j] = z[d, j]
                for i in range(m):
                    Q[i, d, l0 + j] = q[i, d, j]

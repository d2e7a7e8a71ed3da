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

Dead-zone kinks (event location). The model is piecewise linear: each dead zone (backlash b on
z5, bearing clearances b1, b2 on z1, z3) has three branches (x > b, |x| <= b, x < -b), and the
right-hand side is continuous across their boundaries but its derivative is not, which makes a
fixed RK4 step that straddles a boundary first order there. Each step therefore integrates the
branch ("mode") the step starts in, extended smoothly: f(x) = d x - o with slope d = |m| and
offset o = m b for the branch m in (-1, 0, +1). When the step's end lies in another branch, the
crossing time is the root of the cubic Hermite interpolant of the switching variable (x and its
velocity at both ends, O(h^4) accurate), the step is split there, the mode switched, and the rest
of the step integrated in the new mode (repeated for further crossings, at most MAX_CROSSINGS per
step). The continuous right-hand side needs no saltation; the tangent equations follow the same
split with each piece's constant slopes. The phase-locked grid is kept: the pieces fill one step
exactly, and the forcing at a piece's stage times comes from the table by angle addition.

Step maps. Within one branch the model is affine in the state: dz/dt = A(t) z + f(t), with A
depending on t only through the stiffness g. One RK4 step of an affine system is itself an
affine map, z -> M_k z + c_k, and so is the tangent step (v -> M_k v, the same M_k: the tangent
equations are the linear part). ``step_maps`` computes M_k, c_k (and the mesh block's 2 x 2
tangent map) for every step phase k of each backlash branch, once per parameter set, by applying
the RK4 step itself to the basis vectors and to zero; a step whose bearings are in their
linear branch (always, with linear bearings) is then 36 + 6 multiply-adds for the state and 36
per tangent vector instead of four right-hand sides: 2.9x faster without tangent vectors and
3.1x with them (prototype, one lane). Mathematically it is the same RK4 step; it rounds
differently (2e-14 of the state after 200 periods on the period-1 orbit at omega 3, b = 0). A
step that leaves its branch, and steps with a bearing off its linear branch, go through the
stage evaluation below as before.

Tangent blocks. The tangent vectors need no step-by-step update while a lane stays in one
branch: over B = TANGENT_BLOCK steps k0 .. k0 + B - 1 (k0 a multiple of B, B dividing N) that
are all step-map steps of one branch, the tangent step is one product v -> M_(k0+B-1) ... M_k0 v,
precomputed per block and branch (``block_maps``, B - 1 matrix products per block, filled in
when a stepper first integrates tangent vectors). A lane holds the vectors back from a block's
first step; the block's product is applied after its last one, and a block that is broken (a
kink, a branch change, the stage path, a renormalisation) applies the steps held back one map
at a time, in order, before going on as before. One multiplication per block instead of B; the
state path is untouched. The product rounds differently from the step-by-step maps (exponents
agree to 1e-15 relative at omega 2.52, 2.727 and 3.0). Which steps form a block depends only on
the lane's own trajectory and the steps per period. A block still open at the end of a call is
saved (``advance``'s ``block``) and continued by the next call, while Q gets the held-back
steps applied one by one so that it is always current: a lane's tangent vectors are
bit-identical at any batch width and however a run is split into calls.

Determinism: no fast-math flags at all (not even FMA contraction), so every floating-point
operation is the IEEE one written here whatever the compilation context, and a lane's result is
bit-identical in the serial and the parallel kernel, at any batch width and thread count (no
reduction crosses lanes). Measured on the busy 2-core machine: one lane 31 against 36 M steps/s
with 'contract' (the old kernel), 901 lanes within the noise.
"""

from typing import Sequence

import numba as nb
import numpy as np
from numpy.typing import NDArray

from .params import (GearParams, P_B, P_B1, P_B2, P_EPS, P_FAT, P_FB1, P_FB2, P_FM, P_K11,
                     P_K13, P_K22, P_K23, P_K33, P_OMEGA, P_ZETA11, P_ZETA13, P_ZETA22,
                     P_ZETA23, P_ZETA33)

N_TANGENT = 3
N_MAP = 46
"""Numbers per step map (``step_maps``): M (6 x 6, row-major), c (6), the mesh block's 2 x 2."""
MAX_MAP_STEPS = 512
"""Step maps are built up to this many steps per period (3 x 512 maps, 0.56 MB per lane); above
it every step goes through the stage evaluation. The choice depends on the steps per period
only, never on the batch, so a lane's numbers stay the same at any batch width."""
MAP_C, MAP_MESH = 36, 42
TANGENT_BLOCK = 8
"""Steps per tangent block map (``step_maps``): a power of two dividing the steps per period."""
N_BLOCK_STATE = 16
"""Per-lane numbers of the tangent block in progress between calls (``advance``'s ``block``):
its step count, its map row, then u, v (6 each) and mv (2) as they were at the block's start."""
MAX_CROSSINGS = 6
"""Most located dead-zone crossings in one step; further ones in the same step are stepped over."""
TAB_G, TAB_COS, TAB_SIN = 0, 1, 2


def forcing_table(params: GearParams, steps_per_period: int) -> NDArray[np.float64]:
    """(2N, 3) table of g, cos, sin at the half-step phases 2 pi j / (2N), j = 0 .. 2N-1."""
    phase = np.pi * np.arange(2 * steps_per_period) / steps_per_period
    return np.ascontiguousarray(np.stack(
        [params.stiffness_variation(phase), np.cos(phase), np.sin(phase)], axis=1))


def harmonics_table(lane_params: Sequence[GearParams],
                    steps_per_period: int) -> NDArray[np.float64]:
    """
    Return (L, N, H, 3): a_r, cos(r phi_k + phi_r), sin(r phi_k + phi_r) at the step phases.

    phi_k = 2 pi k / N; H harmonics (zero-padded). With them ``_forcing`` evaluates the forcing
    between table phases by angle addition, without trigonometric calls.
    """
    width = max(1, max(len(p.stiffness_harmonics) for p in lane_params))
    phase = 2.0 * np.pi * np.arange(steps_per_period) / steps_per_period
    tables = {}                                 # one table per distinct set of harmonics
    for p in lane_params:
        if p.stiffness_harmonics not in tables:
            table = np.zeros((steps_per_period, width, 3))
            for r, (a, phi) in enumerate(p.stiffness_harmonics):
                table[:, r, 0] = a
                table[:, r, 1] = np.cos((r + 1) * phase + phi)
                table[:, r, 2] = np.sin((r + 1) * phase + phi)
            tables[p.stiffness_harmonics] = table
    return np.stack([tables[p.stiffness_harmonics] for p in lane_params])


@nb.njit(inline='always')
def dead_zone(x, b):
    """f(x) = x - b for x > b, 0 for |x| <= b, x + b for x < -b."""
    return x - min(max(x, -b), b)


@nb.njit(inline='always')
def dead_zone_slope(x, b):
    """df/dx: 1 outside the dead zone (and everywhere for b = 0), 0 inside."""
    return 1.0 if abs(x) >= b else 0.0


@nb.njit(inline='always')
def branch(x, b):
    """Return the dead-zone branch of x: +1 (x > b, and always for b = 0), 0 (|x| <= b), -1."""
    if b <= 0.0 or x > b:
        return 1
    return -1 if x < -b else 0


@nb.njit(inline='always')
def _rhs(P, y, g, c, s, md):
    """
    Return dz/dt (a 6-tuple) at state y (6-tuple), stiffness g, cos/sin of the phase.

    P is one lane's packed parameters as a tuple (see ``_lane_params``); md = (d1, o1, d3, o3,
    d5, o5) the slopes and offsets of the branches being integrated (module docstring).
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
def _lane_params(P, lane):
    """Return lane ``lane``'s parameters as a tuple (kept in registers by the step loop)."""
    return (P[0, lane], P[1, lane], P[2, lane], P[3, lane], P[4, lane], P[5, lane], P[6, lane],
            P[7, lane], P[8, lane], P[9, lane], P[10, lane], P[11, lane], P[12, lane],
            P[13, lane], P[14, lane], P[15, lane], P[16, lane], P[17, lane], P[18, lane])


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

    u, v: full 6-D tangent vectors; mv: the mesh-block vector (v5, v6).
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
def _cos_sin_small(x):
    """Return (cos x, sin x) for |x| <= pi / 2 by their Taylor series (error < 2e-17)."""
    x2 = x * x
    c, s = 1.0, 1.0
    for n in range(11, 0, -1):                  # Horner: terms up to x^22 and x^23
        c = 1.0 - x2 / ((2 * n - 1) * (2 * n)) * c
        s = 1.0 - x2 / ((2 * n) * (2 * n + 1)) * s
    return c, x * s


@nb.njit(inline='always')
def _forcing(harm_k, c_k, s_k, delta):
    """
    Return (g, cos, sin) at the phase phi_k + delta, 0 <= delta <= 2 pi / N (N >= 4).

    harm_k: ``harmonics_table`` at step k; c_k, s_k: cos and sin of phi_k (the forcing table).
    Angle addition with cos / sin of delta from ``_cos_sin_small``: no trigonometric calls.
    """
    cd, sd = _cos_sin_small(delta)
    g = 1.0
    cr, sr = cd, sd                             # cos(r delta), sin(r delta), r = 1, 2, ...
    for r in range(harm_k.shape[0]):
        g += harm_k[r, 0] * (harm_k[r, 1] * cr - harm_k[r, 2] * sr)
        cr, sr = cr * cd - sr * sd, sr * cd + cr * sd
    return g, c_k * cd - s_k * sd, s_k * cd + c_k * sd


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
    if j == 0:
        return (value, m[1], m[2])
    if j == 1:
        return (m[0], value, m[2])
    return (m[0], m[1], value)


@nb.njit(inline='always')
def _stage_forcing(tab, kp):
    """Return (g, cos, sin) at the start, middle and end of step kp (the forcing table)."""
    i0 = 2 * kp
    i2 = i0 + 2 if i0 + 2 < tab.shape[0] else 0
    return ((tab[i0, TAB_G], tab[i0, TAB_COS], tab[i0, TAB_SIN]),
            (tab[i0 + 1, TAB_G], tab[i0 + 1, TAB_COS], tab[i0 + 1, TAB_SIN]),
            (tab[i2, TAB_G], tab[i2, TAB_COS], tab[i2, TAB_SIN]))


@nb.njit(inline='always')
def _linear(r, v):
    """Return M v for one step map ``r`` (the tangent step)."""
    return (r[0] * v[0] + r[1] * v[1] + r[2] * v[2] + r[3] * v[3] + r[4] * v[4] + r[5] * v[5],
            r[6] * v[0] + r[7] * v[1] + r[8] * v[2] + r[9] * v[3] + r[10] * v[4] + r[11] * v[5],
            r[12] * v[0] + r[13] * v[1] + r[14] * v[2] + r[15] * v[3] + r[16] * v[4]
            + r[17] * v[5],
            r[18] * v[0] + r[19] * v[1] + r[20] * v[2] + r[21] * v[3] + r[22] * v[4]
            + r[23] * v[5],
            r[24] * v[0] + r[25] * v[1] + r[26] * v[2] + r[27] * v[3] + r[28] * v[4]
            + r[29] * v[5],
            r[30] * v[0] + r[31] * v[1] + r[32] * v[2] + r[33] * v[3] + r[34] * v[4]
            + r[35] * v[5])


@nb.njit(inline='always')
def _affine(r, y):
    """Return M y + c for one step map ``r`` (N_MAP numbers, ``step_maps``)."""
    m = _linear(r, y)
    return (m[0] + r[MAP_C], m[1] + r[MAP_C + 1], m[2] + r[MAP_C + 2], m[3] + r[MAP_C + 3],
            m[4] + r[MAP_C + 4], m[5] + r[MAP_C + 5])


@nb.njit(inline='always')
def _tangent_map(r, u, v, mv):
    """Return (M u, M v, M_mesh mv) for one step or block map ``r``."""
    return (_linear(r, u), _linear(r, v),
            (r[MAP_MESH] * mv[0] + r[MAP_MESH + 1] * mv[1],
             r[MAP_MESH + 2] * mv[0] + r[MAP_MESH + 3] * mv[1]))


@nb.njit(inline='always')
def _flush(maps, pend, kp, u, v, mv):
    """
    Return the tangent vectors after the pending steps of an unfinished block, one map each.

    pend = (count, map row): the steps at phases kp - count .. kp - 1, all in that branch row.
    """
    for i in range(kp - pend[0], kp):
        u, v, mv = _tangent_map(maps[pend[1], i], u, v, mv)
    return u, v, mv


@nb.njit(inline='always')
def _step(P, harm, maps, tab, y, u, v, mv, tangent, h, kp, n_per, pend):
    """
    Advance the state (and with ``tangent`` the tangent vectors) by one step of size h.

    kp: the step's index within the forcing period; tab: the lane's forcing table; maps: its
    step maps (``step_maps``). Event location at the dead-zone boundaries (module docstring).
    pend = (count, map row) of the tangent block in progress (module docstring, tangent
    blocks); returns (state, u, v, mv, pend).
    """
    m = _modes(P, y)
    if m[0] == 1 and m[1] == 1 and maps.shape[1]:  # bearings linear, maps built: the step map
        row = m[2] + 1
        r = maps[row, kp]
        trial = _affine(r, y)
        if branch(trial[4], P[P_B]) == m[2] and branch(trial[0], P[P_B1]) == 1 \
                and branch(trial[2], P[P_B2]) == 1:
            if tangent:
                if maps.shape[1] > n_per and (
                        (pend[0] > 0 and row == pend[1])
                        or (pend[0] == 0 and kp & (TANGENT_BLOCK - 1) == 0)):
                    if pend[0] + 1 < TANGENT_BLOCK:     # the block goes on
                        return trial, u, v, mv, (pend[0] + 1, row)
                    u, v, mv = _tangent_map(maps[row, n_per + kp // TANGENT_BLOCK], u, v, mv)
                    return trial, u, v, mv, (0, 0)
                if pend[0]:
                    u, v, mv = _flush(maps, pend, kp, u, v, mv)
                u, v, mv = _tangent_map(r, u, v, mv)
            return trial, u, v, mv, (0, 0)
        if pend[0]:
            u, v, mv = _flush(maps, pend, kp, u, v, mv)
        md = _slopes(P, m)
        f0, f1, f2 = _stage_forcing(tab, kp)
        y, u, v, mv = _kink_step(P, harm, y, u, v, mv, tangent, h, kp, n_per, f0, f1, f2, m,
                                 md, trial)
        return y, u, v, mv, (0, 0)
    if pend[0]:
        u, v, mv = _flush(maps, pend, kp, u, v, mv)
    md = _slopes(P, m)
    f0, f1, f2 = _stage_forcing(tab, kp)
    trial = _rk4(P, md, y, h, f0, f1, f2)
    if (branch(trial[0], P[P_B1]) == m[0] and branch(trial[2], P[P_B2]) == m[1]
            and branch(trial[4], P[P_B]) == m[2]):  # no branch change
        if tangent:
            u, v, mv = _rk4_tangent(P, md, u, v, mv, h, f0[0], f1[0], f2[0])
        return trial, u, v, mv, (0, 0)
    y, u, v, mv = _kink_step(P, harm, y, u, v, mv, tangent, h, kp, n_per, f0, f1, f2, m, md,
                             trial)
    return y, u, v, mv, (0, 0)


@nb.njit(cache=True)
def _lane_maps(P, h, tabs, lane, out):
    """Fill out (3, N, N_MAP) with lane ``lane``'s step maps (``step_maps``)."""
    pr = _lane_params(P, lane)
    tab = tabs[lane]
    two_n = tab.shape[0]
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for b5 in range(3):
        md = _slopes(pr, (1, 1, b5 - 1))
        for kp in range(two_n // 2):
            f0, f1, f2 = _stage_forcing(tab, kp)
            r = out[b5, kp]
            c = _rk4(pr, md, zero, h[lane], f0, f1, f2)
            for d in range(6):
                r[MAP_C + d] = c[d]
            for j in range(0, 6, 2):            # columns j and j + 1 in one tangent step
                e = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
                e[j] = 1.0
                a = (e[0], e[1], e[2], e[3], e[4], e[5])
                e[j], e[j + 1] = 0.0, 1.0
                b = (e[0], e[1], e[2], e[3], e[4], e[5])
                mesh = (1.0, 0.0) if j == 0 else (0.0, 1.0)
                ca, cb, cm = _rk4_tangent(pr, md, a, b, mesh, h[lane], f0[0], f1[0], f2[0])
                for d in range(6):
                    r[6 * d + j] = ca[d]
                    r[6 * d + j + 1] = cb[d]
                if j < 4:                       # the mesh block's column j / 2
                    r[MAP_MESH + j // 2] = cm[0]
                    r[MAP_MESH + 2 + j // 2] = cm[1]


@nb.njit(inline='always')
def _block_map(maps, k0, out):
    """
    Fill out with the tangent part of the product of the step maps k0 .. k0 + TANGENT_BLOCK - 1.

    M = M_(k0+B-1) ... M_k0 and the mesh block's product likewise, multiplied in that order (the
    step maps of one branch, ``maps`` (N, N_MAP)); c is left zero (blocks carry tangents only).
    """
    out[:] = maps[k0]
    out[MAP_C:MAP_MESH] = 0.0
    acc = np.empty(N_MAP)
    for k in range(k0 + 1, k0 + TANGENT_BLOCK):
        r = maps[k]
        for i in range(6):
            for j in range(6):
                t = 0.0
                for q in range(6):
                    t += r[6 * i + q] * out[6 * q + j]
                acc[6 * i + j] = t
        for i in range(2):
            for j in range(2):
                acc[MAP_MESH + 2 * i + j] = (r[MAP_MESH + 2 * i] * out[MAP_MESH + j]
                                             + r[MAP_MESH + 2 * i + 1] * out[MAP_MESH + 2 + j])
        out[:MAP_C] = acc[:MAP_C]
        out[MAP_MESH:] = acc[MAP_MESH:]


@nb.njit(inline='always')
def _row_block_maps(maps, n_per):
    """Fill in one parameter set's block maps: ``maps`` (3, N + N / B, N_MAP)."""
    for b5 in range(3):
        for blk in range(maps.shape[1] - n_per):
            _block_map(maps[b5], blk * TANGENT_BLOCK, maps[b5, n_per + blk])


@nb.njit(parallel=True, cache=True)
def block_maps(maps, n_per):
    """
    Fill in the tangent block maps of ``step_maps``'s (R, 3, N + N / B, N_MAP) array.

    Row N + j of each branch: the product of step maps j B .. j B + B - 1 (``_block_map``).
    Only tangent integration reads them, so the stepper fills them in when it first needs them.
    """
    for row in nb.prange(maps.shape[0]):
        _row_block_maps(maps[row], n_per)


@nb.njit(cache=True)
def block_maps_serial(maps, n_per):
    """Run ``block_maps`` on the calling thread (a few lanes; the same numbers)."""
    for row in range(maps.shape[0]):
        _row_block_maps(maps[row], n_per)


@nb.njit(inline='always')
def _n_blocks(n_per):
    """Tangent block maps per branch: N / TANGENT_BLOCK when that divides N, else none."""
    return n_per // TANGENT_BLOCK if n_per % TANGENT_BLOCK == 0 else 0


@nb.njit(parallel=True, cache=True)
def step_maps(P, h, tabs):
    """
    Return (L, 3, N + N / B, N_MAP): each lane's RK4 step maps, per backlash branch and phase.

    Branch index m5 + 1 (m5 the branch of z5: -1, 0, +1), the bearings in their linear branch;
    phase k = 0 .. N-1 (the step from phase k to k + 1, step size h[lane]). Numbers: M row-major
    (36), c (6), the mesh block's 2 x 2 tangent map row-major (4). Rows N .. N + N / B - 1 are
    left for the tangent block maps (``block_maps``; none when B = TANGENT_BLOCK does not
    divide N). Module docstring.
    """
    L, n_per = P.shape[1], tabs.shape[1] // 2
    out = np.empty((L, 3, n_per + _n_blocks(n_per), N_MAP))
    for lane in nb.prange(L):
        _lane_maps(P, h, tabs, lane, out[lane])
    return out


@nb.njit(cache=True)
def step_maps_serial(P, h, tabs):
    """Run ``step_maps`` on the calling thread (a few lanes; the same numbers)."""
    L, n_per = P.shape[1], tabs.shape[1] // 2
    out = np.empty((L, 3, n_per + _n_blocks(n_per), N_MAP))
    for lane in range(L):
        _lane_maps(P, h, tabs, lane, out[lane])
    return out


@nb.njit(cache=True)
def _kink_step(P, harm, y, u, v, mv, tangent, h, kp, n_per, f0, f1, f2, m, md, trial):
    """Split a step whose end lies in another dead-zone branch at the crossings (``_step``)."""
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


@nb.njit(inline='always')
def _norm_weights(P):
    """Return the tangent norm's weights of z1, z3, z5: k11, k22, k33 (1 for a zero stiffness)."""
    return (P[P_K11] if P[P_K11] > 0.0 else 1.0, P[P_K22] if P[P_K22] > 0.0 else 1.0,
            P[P_K33] if P[P_K33] > 0.0 else 1.0)


@nb.njit(inline='always')
def _dot(wt, a, b):
    """Return the energy-like inner product k11 a1 b1 + a2 b2 + k22 a3 b3 + ... + a6 b6."""
    return (wt[0] * a[0] * b[0] + a[1] * b[1] + wt[1] * a[2] * b[2] + a[3] * b[3]
            + wt[2] * a[4] * b[4] + a[5] * b[5])


@nb.njit(inline='always')
def _orthonormalise(wt, u, v, mv):
    """
    Gram-Schmidt on (u, v), normalise mv; return them with the logs of the three norms.

    The norm is the energy-like one of ``_dot``: exponents do not depend on the norm, but in
    this one a lightly damped oscillation's tangent vector keeps a nearly constant length over
    its cycle, so finite-time exponents of periodic orbits carry a much smaller end effect
    than in the Euclidean norm (omega 3.0, 200 periods after a 50-period tangent transient:
    lambda_1 -0.01002 against the Floquet exponent -0.0100; Euclidean norm -0.0093).
    """
    n0 = np.sqrt(_dot(wt, u, u))
    u = _axpy((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 1.0 / n0, u)
    v = _axpy(v, -_dot(wt, u, v), u)
    n1 = np.sqrt(_dot(wt, v, v))
    v = _axpy((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 1.0 / n1, v)
    n2 = np.sqrt(wt[2] * mv[0] * mv[0] + mv[1] * mv[1])
    return u, v, (mv[0] / n2, mv[1] / n2), np.log(n0), np.log(n1), np.log(n2)


@nb.njit(cache=True)
def _advance_lane(Z, Q, block, P, h, tabs, harms, maps, map_index, k0, n_steps, renorm_every,
                  log_growth, rec_every, rec, peaks, peak_count, peak_memory, z5_range, reseed,
                  lane):
    """Advance one lane (see ``advance``); state and tangents stay in registers."""
    m = Q.shape[0]
    tangent = m > 0
    tab = tabs[lane]
    harm = harms[lane]
    lane_maps = maps[map_index[lane]]
    two_n = tab.shape[0]
    n_per = two_n // 2
    want_peaks = peaks.shape[0] > 0
    want_range = z5_range.shape[0] > 0
    want_rec = rec.shape[0] > 0
    pr = _lane_params(P, lane)
    wt = _norm_weights(pr)
    hl = h[lane]
    y = (Z[0, lane], Z[1, lane], Z[2, lane], Z[3, lane], Z[4, lane], Z[5, lane])
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    u, v, mv = zero, zero, (0.0, 0.0)
    if tangent:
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
    # step counters instead of integer divisions in the loop (each costs tens of cycles):
    # kp = k % n_per, renorm_phase = (k + 1) % renorm_every, rec_phase = (k + 1) % rec_every
    kp = k0 % n_per
    renorm_phase = (k0 + 1) % renorm_every
    rec_phase = (k0 + 1) % rec_every
    n_reseed = reseed.shape[0]
    pend = (0, 0)
    if tangent and block[0, lane] > 0.0:        # a block left open by the previous call
        pend = (int(block[0, lane]), int(block[1, lane]))
        u = (block[2, lane], block[3, lane], block[4, lane], block[5, lane], block[6, lane],
             block[7, lane])
        v = (block[8, lane], block[9, lane], block[10, lane], block[11, lane], block[12, lane],
             block[13, lane])
        mv = (block[14, lane], block[15, lane])
    for step in range(n_steps):
        if kp == 0 and n_reseed and step < n_reseed * n_per:
            j = step // n_per
            y = (reseed[j, 0, lane], reseed[j, 1, lane], reseed[j, 2, lane],
                 reseed[j, 3, lane], reseed[j, 4, lane], reseed[j, 5, lane])
        y, u, v, mv, pend = _step(pr, harm, lane_maps, tab, y, u, v, mv, tangent, hl, kp, n_per,
                                  pend)
        kp = kp + 1 if kp + 1 < n_per else 0
        renorm_now = renorm_phase == 0
        renorm_phase = renorm_phase + 1 if renorm_phase + 1 < renorm_every else 0
        rec_now = rec_phase == 0
        rec_phase = rec_phase + 1 if rec_phase + 1 < rec_every else 0
        if tangent and renorm_now:
            if pend[0]:
                u, v, mv = _flush(lane_maps, pend, kp, u, v, mv)
                pend = (0, 0)
            u, v, mv, l0, l1, l2 = _orthonormalise(wt, u, v, mv)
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
        if want_rec and rec_now:
            for d in range(6):
                rec[n_rec, d, lane] = y[d]
            n_rec += 1
    if tangent:                                 # keep an open block for the next call
        block[0, lane], block[1, lane] = pend[0], pend[1]
        if pend[0]:
            for d in range(6):
                block[2 + d, lane] = u[d]
                block[8 + d, lane] = v[d]
            block[14, lane], block[15, lane] = mv[0], mv[1]
            u, v, mv = _flush(lane_maps, pend, kp, u, v, mv)
    for d in range(6):
        Z[d, lane] = y[d]
    if tangent:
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


@nb.njit(parallel=True, cache=True)
def advance(Z, Q, block, P, h, tabs, harms, maps, map_index, k0, n_steps, renorm_every,
            log_growth, rec_every, rec, peaks, peak_count, peak_memory, z5_range, reseed):
    """
    Advance every lane by ``n_steps`` RK4 steps starting at global step index ``k0``.

    Z (6, L) state, in/out.  Q (m, 6, L) tangent vectors, m = 0 (none) or N_TANGENT, in/out.
    block (N_BLOCK_STATE, L): the tangent block each lane left open at the end of the previous
    call, in/out (count 0: none; module docstring, tangent blocks). Q is always up to date; a
    lane with an open block continues it from the stored vectors, so a run split into calls
    anywhere rounds like one call. Zero the count whenever Q, the maps or the step index change.
    P (N_PARAMS, L) parameters; h (L,) step sizes 2 pi / (omega N);
    tabs (L, 2N, 3) each lane's forcing table (``forcing_table``); harms (L, N, H, 3) each lane's
    stiffness harmonics at the step phases (``harmonics_table``) for the forcing between them;
    maps (R, 3, N, N_MAP) step maps (``step_maps``), lane l's at row map_index[l].
    Tangent vectors are orthonormalised after every global step k with (k + 1) % renorm_every == 0,
    the log norms stored in log_growth (n_renorm, m, L) in order.
    The state after step k is stored in rec (n_rec, 6, L) when (k + 1) % rec_every == 0.
    Local maxima of z5 (parabolic interpolation) go to peaks (max_peaks, L), counted in
    peak_count (L,) (capacity-capped; the count keeps growing); peak_memory (2, L) carries the last
    two z5 values across calls (NaN = none yet); z5_range (2, L) running min/max of z5. Arrays with
    a zero-length first axis switch the corresponding output off. reseed (n, 6, L): states that
    replace the state at the start of each of the first n forcing periods of the call.
    """
    for lane in nb.prange(Z.shape[1]):
        _advance_lane(Z, Q, block, P, h, tabs, harms, maps, map_index, k0, n_steps, renorm_every,
                      log_growth, rec_every, rec, peaks, peak_count, peak_memory, z5_range,
                      reseed, lane)


@nb.njit(cache=True)
def advance_serial(Z, Q, block, P, h, tabs, harms, maps, map_index, k0, n_steps, renorm_every,
                   log_growth, rec_every, rec, peaks, peak_count, peak_memory, z5_range, reseed):
    """
    Run ``advance`` on the calling thread, lane after lane (bit-identical results).

    For one or a few lanes: a parallel region costs more than it gains there, and its idle
    OpenMP threads keep spinning for a while after it, slowing the caller's next numpy calls.
    """
    for lane in range(Z.shape[1]):
        _advance_lane(Z, Q, block, P, h, tabs, harms, maps, map_index, k0, n_steps, renorm_every,
                      log_growth, rec_every, rec, peaks, peak_count, peak_memory, z5_range,
                      reseed, lane)

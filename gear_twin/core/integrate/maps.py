"""
Step maps: one RK4 step of a branch as an affine map, and tangent block maps (their products).

Within one branch the model is affine in the state: dz/dt = A(t) z + f(t), with A depending on t
only through the stiffness g. One RK4 step of an affine system is itself an affine map,
z -> M_k z + c_k, and so is the tangent step (v -> M_k v, the same M_k: the tangent equations are
the linear part). ``step_maps`` computes M_k, c_k (and the mesh block's 2 x 2 tangent map) for
every step phase k of each backlash branch, once per parameter set, by applying the RK4 step
itself to the basis vectors and to zero; a step whose bearings are in their linear branch
(always, with linear bearings) is then 36 + 6 multiply-adds for the state and 36 per tangent
vector instead of four right-hand sides. Mathematically it is the same RK4 step; it rounds
differently from the stage evaluation (2e-14 of the state after 200 periods on the period-1 orbit
at omega 3, b = 0). A step that leaves its branch, and steps with a bearing off its linear
branch, go through the stage evaluation (``rk4``, ``kinks``).

Tangent blocks. The tangent vectors need no step-by-step update while a lane stays in one
branch: over B = TANGENT_BLOCK steps k0 .. k0 + B - 1 (k0 a multiple of B, B dividing N) that
are all step-map steps of one branch, the tangent step is one product v -> M_(k0+B-1) ... M_k0 v,
precomputed per block and branch (``block_maps``, B - 1 matrix products per block, filled in
when a stepper first integrates tangent vectors). A lane holds the vectors back from a block's
first step; the block's product is applied after its last one, and a block that is broken (a
kink, a branch change, the stage path, a renormalisation) applies the steps held back one map
at a time, in order (``_flush``), and the lane goes on step by step. One multiplication per
block instead of B; the state path is untouched. The product rounds differently from the
step-by-step maps (exponents agree to 1e-15 relative at omega 2.52, 2.727 and 3.0). Which steps
form a block depends only on the lane's own trajectory and the steps per period.

The maps array: (R, 3, N + N / B, N_MAP) for R parameter sets, the branch index m5 + 1 (m5 the
branch of z5: -1, 0, +1), rows 0 .. N - 1 the step maps of the phases, rows N .. N + N / B - 1
the block maps (none when B does not divide N). Each map: M row-major at 0 (36 numbers), c at
MAP_C (6), the mesh block's 2 x 2 tangent map row-major at MAP_MESH (4).
"""

import numba as nb
import numpy as np

from .forcing import _stage_forcing
from .jit import cached_njit
from .layout import MAP_C, MAP_MESH, N_MAP, TANGENT_BLOCK
from .rhs import _lane_params, _slopes
from .rk4 import _rk4, _rk4_tangent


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
    """Return M y + c for one step map ``r`` (N_MAP numbers)."""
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

    maps: one lane's (3, N + N / B, N_MAP); pend = (count, map row): the steps at phases
    kp - count .. kp - 1, all in that branch row.
    """
    for i in range(kp - pend[0], kp):
        u, v, mv = _tangent_map(maps[pend[1], i], u, v, mv)
    return u, v, mv


@cached_njit()
def _lane_maps(P, h, tabs, lane, out):
    """Fill rows 0 .. N - 1 of out (3, N + N / B, N_MAP) with lane ``lane``'s step maps."""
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


@cached_njit(parallel=True)
def block_maps(maps, n_per):
    """
    Fill in the tangent block maps of ``step_maps``'s (R, 3, N + N / B, N_MAP) array, in place.

    Row N + j of each branch: the product of step maps j B .. j B + B - 1 (``_block_map``).
    Only tangent integration reads them, so the stepper fills them in when it first needs them.
    n_per: N, the steps per period.
    """
    for row in nb.prange(maps.shape[0]):
        _row_block_maps(maps[row], n_per)


@cached_njit()
def block_maps_serial(maps, n_per):
    """Run ``block_maps`` on the calling thread (a few lanes; the same numbers)."""
    for row in range(maps.shape[0]):
        _row_block_maps(maps[row], n_per)


@nb.njit(inline='always')
def _n_blocks(n_per):
    """Tangent block maps per branch: N / TANGENT_BLOCK when that divides N, else none."""
    return n_per // TANGENT_BLOCK if n_per % TANGENT_BLOCK == 0 else 0


@cached_njit(parallel=True)
def step_maps(P, h, tabs):
    """
    Return each lane's RK4 step maps, per backlash branch and phase (module docstring).

    P (N_PARAMS, L) packed parameters, h (L,) step sizes, tabs (L, 2N, 3) forcing tables
    (``forcing.forcing_table``); the bearings in their linear branch. Returns
    (L, 3, N + N / B, N_MAP): branch index m5 + 1, phase k = 0 .. N - 1 (the step from phase k to
    k + 1, step size h[lane]); rows N .. N + N / B - 1 are left for the tangent block maps
    (``block_maps``).
    """
    L, n_per = P.shape[1], tabs.shape[1] // 2
    out = np.empty((L, 3, n_per + _n_blocks(n_per), N_MAP))
    for lane in nb.prange(L):
        _lane_maps(P, h, tabs, lane, out[lane])
    return out


@cached_njit()
def step_maps_serial(P, h, tabs):
    """Run ``step_maps`` on the calling thread (a few lanes; the same numbers)."""
    L, n_per = P.shape[1], tabs.shape[1] // 2
    out = np.empty((L, 3, n_per + _n_blocks(n_per), N_MAP))
    for lane in range(L):
        _lane_maps(P, h, tabs, lane, out[lane])
    return out

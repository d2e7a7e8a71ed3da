"""
Advance a batch of lanes: the step loop, tangent renormalisation, records, peaks and z5 range.

``advance`` (lanes in parallel) and ``advance_serial`` (on the calling thread) take the batch as
four tuples of arrays, grouped by role: what the lanes carry from call to call, their
parameters and tables, which steps the call makes, and what it records (``advance``). Plain
tuples, not named ones: numba's dispatcher types plain tuples on its fast path, as it does
separate arguments. All arrays have the lane as their last axis, L lanes.

One step (``_step``) goes through the lane's step map when its bearings are in their linear
branch and the maps are built (``maps``), through the stage evaluation otherwise (``rk4``), and
is split at the dead-zone crossings when its end lies in another branch (``kinks``). A tangent
block still open at the end of a call is saved (the state's ``block``) and continued by the next
call, while Q gets the held-back steps applied one by one so that it is always current: a lane's
tangent vectors are bit-identical at any batch width and however a run is split into calls.
"""

import numba as nb
import numpy as np

from .forcing import _stage_forcing
from .jit import cached_njit
from .kinks import _kink_step
from .layout import BLOCK_MV, BLOCK_ROW, BLOCK_STEPS, BLOCK_U, BLOCK_V, TANGENT_BLOCK
from .maps import _affine, _flush, _tangent_map
from .rhs import _lane_params, _modes, _slopes, branch
from .rk4 import _axpy, _rk4, _rk4_tangent
from ..params import P_B, P_B1, P_B2, P_K11, P_K22, P_K33


@nb.njit(inline='always')
def _step(P, harm, maps, tab, y, u, v, mv, tangent, h, kp, n_per, pend):
    """
    Advance the state (and with ``tangent`` the tangent vectors) by one step of size h.

    kp: the step's index within the forcing period; tab: the lane's forcing table; maps: its
    step maps (``maps.step_maps``). Event location at the dead-zone boundaries (``kinks``).
    pend = (count, map row) of the tangent block in progress (``maps``, tangent blocks);
    returns (state, u, v, mv, pend).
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


@cached_njit()
def _advance_lane(state, model, schedule, outputs, lane):
    """Advance one lane (see ``advance``); state and tangents stay in registers."""
    Z, Q, block, peak_memory = state
    P, h, tabs, harms, maps, map_index = model
    k0, n_steps, renorm_every, rec_every, reseed = schedule
    log_growth, rec, peaks, peak_count, z5_range = outputs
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
    if tangent and block[BLOCK_STEPS, lane] > 0.0:     # a block left open by the last call
        pend = (int(block[BLOCK_STEPS, lane]), int(block[BLOCK_ROW, lane]))
        u = (block[BLOCK_U, lane], block[BLOCK_U + 1, lane], block[BLOCK_U + 2, lane],
             block[BLOCK_U + 3, lane], block[BLOCK_U + 4, lane], block[BLOCK_U + 5, lane])
        v = (block[BLOCK_V, lane], block[BLOCK_V + 1, lane], block[BLOCK_V + 2, lane],
             block[BLOCK_V + 3, lane], block[BLOCK_V + 4, lane], block[BLOCK_V + 5, lane])
        mv = (block[BLOCK_MV, lane], block[BLOCK_MV + 1, lane])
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
        block[BLOCK_STEPS, lane], block[BLOCK_ROW, lane] = pend[0], pend[1]
        if pend[0]:
            for d in range(6):
                block[BLOCK_U + d, lane] = u[d]
                block[BLOCK_V + d, lane] = v[d]
            block[BLOCK_MV, lane], block[BLOCK_MV + 1, lane] = mv[0], mv[1]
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


@nb.njit(inline='always')
def _advance_plain(Z, P, h, tabs, harms, maps, map_index, k0, n_steps, rec_every, rec, lane):
    """
    Advance lane ``lane`` of Z (6, L) by n_steps steps from global step k0, states only.

    ``_advance_lane`` without tangent vectors, peaks, z5 range or reseeds: the same steps
    (``_step``) in the same order, so bit-identical; the state after every step k with
    (k + 1) % rec_every == 0 goes to rec (n_rec, 6) where rec has rows. For lanes advanced a
    few steps thousands of times a second (the observer's filter lanes, ``filter_run``),
    where the full call's setup and its arrays' reference counts cost more than the steps.
    """
    tab = tabs[lane]
    harm = harms[lane]
    lane_maps = maps[map_index[lane]]
    n_per = tab.shape[0] // 2
    pr = _lane_params(P, lane)
    hl = h[lane]
    zero = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    y = (Z[0, lane], Z[1, lane], Z[2, lane], Z[3, lane], Z[4, lane], Z[5, lane])
    kp = k0 % n_per
    rec_phase = (k0 + 1) % rec_every
    n_rec = 0
    for _ in range(n_steps):
        y, _u, _v, _mv, _pend = _step(pr, harm, lane_maps, tab, y, zero, zero, (0.0, 0.0),
                                      False, hl, kp, n_per, (0, 0))
        kp = kp + 1 if kp + 1 < n_per else 0
        if rec_phase == 0 and rec.shape[0]:
            for d in range(6):
                rec[n_rec, d] = y[d]
            n_rec += 1
        rec_phase = rec_phase + 1 if rec_phase + 1 < rec_every else 0
    for d in range(6):
        Z[d, lane] = y[d]


@cached_njit(parallel=True)
def advance(state, model, schedule, outputs):
    """
    Advance every lane by n_steps RK4 steps from global step index k0.

    Lanes run in parallel; within a lane the state, tangent vectors and parameters stay in
    registers for the whole call. Global step index k counts from the start of the run.

    Parameters
    ----------
    state : tuple (Z, Q, block, peak_memory)
        What each lane carries from call to call, in/out. Z (6, L) the state. Q (m, 6, L) the
        tangent vectors, m = 0 (none) or N_TANGENT: u, v (6-D) and the mesh block's (entries 4
        and 5 of row 2); always current at the end of a call. block (N_BLOCK_STATE, L) the
        tangent block each lane left open (count 0: none); a lane with an open block continues it
        from the stored vectors, so a run split into calls anywhere rounds like one call; zero
        the count whenever Q, the maps or the step index change other than by ``advance``.
        peak_memory (2, L) the last two z5 values for the peak finder (NaN = none yet).
    model : tuple (P, h, tabs, harms, maps, map_index)
        Each lane's parameters and tables, read only. P (N_PARAMS, L) packed parameters
        (``params.packed``); h (L,) step sizes 2 pi / (omega N); tabs (L, 2N, 3) forcing tables
        (``forcing.forcing_table``); harms (L, N, H, 3) stiffness harmonics at the step phases
        (``forcing.harmonics_table``); maps (R, 3, N + N / B, N_MAP) step and block maps
        (``maps``), or (R, 0, 0, N_MAP) for none; map_index (L,) int64, lane l's maps row.
    schedule : tuple (k0, n_steps, renorm_every, rec_every, reseed)
        k0 the global index of the call's first step, n_steps the steps it makes. The tangent
        vectors are orthonormalised after every step k with (k + 1) % renorm_every == 0, and the
        state after step k is recorded when (k + 1) % rec_every == 0 (rec_every >= 1). reseed
        (n, 6, L): states that replace the state at the start of each of the call's first n
        forcing periods (n = 0: none).
    outputs : tuple (log_growth, rec, peaks, peak_count, z5_range)
        What the call records; an array with a zero-length first axis switches its output off.
        log_growth (n_renorm, m, L) the log norms at each renormalisation, in order; rec
        (n_rec, 6, L) the recorded states; peaks (max_peaks, L) the local maxima of z5
        (parabolic interpolation), capacity-capped, counted in peak_count (L,) int64, in/out
        (the count keeps growing past the capacity); z5_range (2, L) running min and max of z5,
        in/out.

    """
    for lane in nb.prange(state[0].shape[1]):
        _advance_lane(state, model, schedule, outputs, lane)


@cached_njit()
def advance_serial(state, model, schedule, outputs):
    """
    Run ``advance`` on the calling thread, lane after lane (bit-identical results).

    For one or a few lanes: a parallel region costs more than it gains there, and its idle
    OpenMP threads keep spinning for a while after it, slowing the caller's next numpy calls.
    """
    for lane in range(state[0].shape[1]):
        _advance_lane(state, model, schedule, outputs, lane)

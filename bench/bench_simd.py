"""
SIMD across lanes, measured before deciding: would a lane-vectorised kernel pay.

Run: ./run python bench/bench_simd.py [--lanes 901] [--periods 200]
The production kernel (``core.integrate``) keeps one lane's state in registers and steps lanes one
after another; numba's vectoriser cannot pack lanes there. A structure-of-arrays loop with the
lanes innermost (``_soa_advance`` below) lets LLVM use the vector units for 4-8 lanes at once,
with the same IEEE operations per lane (no reduction crosses lanes, no fast-math, so no lane's
numbers change). This prototype covers the smooth model only (backlash and clearances 0: no
dead-zone kink, so no event location, no tangent vectors): the case where vectorising pays most.
It checks bit-identity with the production kernel and prints both rates side by side (best of 3,
1 and all threads). The step with kinks needs a per-lane fix-up pass after every vector step
(rare on periodic orbits, a few per period on the chaotic ones), which this does not measure.
"""

import argparse
import time

import numba as nb
import numpy as np

from gear_twin.core.params import (P_EPS, P_FAT, P_FB1, P_FB2, P_FM, P_K11, P_K13, P_K22,
                                   P_K23, P_K33, P_OMEGA, P_ZETA11, P_ZETA13, P_ZETA22,
                                   P_ZETA23, P_ZETA33)
from gear_twin.core.presets import preset
from gear_twin.core.stepper import DEFAULT_STEPS_PER_PERIOD as STEPS, GearStepper

BLOCK = 64
"""Lanes per parallel work item of the prototype."""


@nb.njit(inline='always')
def _rhs_soa(P, y, out, g, c, s, lo, hi):
    """``integrate.rhs._rhs``, slopes 1, offsets 0 (smooth model), over lanes lo..hi in place."""
    for i in range(lo, hi):
        z1, z2, z3, z4, z5, z6 = y[0, i], y[1, i], y[2, i], y[3, i], y[4, i], y[5, i]
        fb1 = 1.0 * z1 - 0.0
        fb2 = 1.0 * z3 - 0.0
        fh = g * (1.0 * z5 - 0.0)
        w = P[P_OMEGA, i]
        forcing = P[P_FM, i] + w * w * (P[P_FAT, i] * s + P[P_EPS, i] * c)
        a13, a23 = 2.0 * P[P_ZETA13, i], 2.0 * P[P_ZETA23, i]
        out[0, i] = z2
        out[1, i] = (-2.0 * P[P_ZETA11, i] * z2 - a13 * z6 - P[P_K11, i] * fb1
                     - P[P_K13, i] * fh + P[P_FB1, i])
        out[2, i] = z4
        out[3, i] = (-2.0 * P[P_ZETA22, i] * z4 + a23 * z6 - P[P_K22, i] * fb2
                     + P[P_K23, i] * fh + P[P_FB2, i])
        out[4, i] = z6
        out[5, i] = (-2.0 * P[P_ZETA33, i] * z6 - (a13 * z2 - a23 * z4) - P[P_K33, i] * fh
                     + forcing)


@nb.njit(parallel=True, cache=True)
def _soa_advance(Z, P, h, tab, k0, n_steps):
    """Advance every lane by n_steps phase-locked RK4 steps, lanes innermost (BLOCK per task)."""
    L = Z.shape[1]
    two_n = tab.shape[0]
    n_per = two_n // 2
    for blk in nb.prange((L + BLOCK - 1) // BLOCK):
        lo, hi = blk * BLOCK, min(L, (blk + 1) * BLOCK)
        k1, k2 = np.empty((6, L)), np.empty((6, L))       # only columns lo..hi are used
        k3, k4, tmp = np.empty((6, L)), np.empty((6, L)), np.empty((6, L))
        for step in range(n_steps):
            i0 = 2 * ((k0 + step) % n_per)
            i2 = (i0 + 2) % two_n
            _rhs_soa(P, Z, k1, tab[i0, 0], tab[i0, 1], tab[i0, 2], lo, hi)
            for d in range(6):
                for i in range(lo, hi):
                    tmp[d, i] = Z[d, i] + 0.5 * h[i] * k1[d, i]
            _rhs_soa(P, tmp, k2, tab[i0 + 1, 0], tab[i0 + 1, 1], tab[i0 + 1, 2], lo, hi)
            for d in range(6):
                for i in range(lo, hi):
                    tmp[d, i] = Z[d, i] + 0.5 * h[i] * k2[d, i]
            _rhs_soa(P, tmp, k3, tab[i0 + 1, 0], tab[i0 + 1, 1], tab[i0 + 1, 2], lo, hi)
            for d in range(6):
                for i in range(lo, hi):
                    tmp[d, i] = Z[d, i] + h[i] * k3[d, i]
            _rhs_soa(P, tmp, k4, tab[i2, 0], tab[i2, 1], tab[i2, 2], lo, hi)
            for d in range(6):
                for i in range(lo, hi):
                    Z[d, i] = Z[d, i] + h[i] / 6.0 * (k1[d, i] + 2.0 * (k2[d, i] + k3[d, i])
                                                      + k4[d, i])


def smooth_lanes(n):
    """Return n lanes of the smooth model (b = 0, linear bearings) over omega 2.2-3.1."""
    return [preset().with_changes(omega=w, backlash=0.0) for w in np.linspace(2.2, 3.1, n)]


def timed(fn, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--lanes', type=int, default=901)
    ap.add_argument('--periods', type=int, default=200)
    args = ap.parse_args()
    lanes = smooth_lanes(args.lanes)
    start = GearStepper(lanes, STEPS)
    start.advance_periods(50)
    n = args.periods * STEPS
    prod, soa = start.subset(range(args.lanes)), start.subset(range(args.lanes))
    prod.advance(n)
    _soa_advance(soa.Z, soa.P, soa.h, soa.tabs[0], soa.step_index, n)
    identical = np.array_equal(prod.Z, soa.Z)
    threads = nb.get_num_threads()
    rows = []
    for t in (1, threads):
        nb.set_num_threads(t)
        a = start.subset(range(args.lanes))
        b = start.subset(range(args.lanes))
        t_prod = timed(lambda: a.advance(n))
        t_soa = timed(lambda: _soa_advance(b.Z, b.P, b.h, b.tabs[0], b.step_index, n))
        rows.append((t, t_prod, t_soa))
    nb.set_num_threads(threads)
    steps = args.lanes * n
    print(f'{args.lanes} lanes of the smooth model, {args.periods} periods at {STEPS} steps; '
          f'prototype bit-identical to the production kernel: {identical}')
    for t, t_prod, t_soa in rows:
        print(f'{t} thread(s): production {steps / t_prod / 1e6:6.1f} M steps/s, lanes '
              f'innermost {steps / t_soa / 1e6:6.1f} M steps/s')
    print(f'ratio: lanes-innermost / production speed = {rows[0][1] / rows[0][2]:.2f}x (1 '
          f'thread), {rows[-1][1] / rows[-1][2]:.2f}x ({rows[-1][0]} threads)')


if __name__ == '__main__':
    main()

"""
The asset observer's published trajectory, compiled: the twin's own, re-seeded where it strays.

``core.asset_observer`` publishes on /gear/state a trajectory of the twin's model (one lane
of ``batch._advance_plain``, without step maps) at the estimate's grid points, re-seeded from
the estimate where it strays more than ``sigmas`` of the estimate's standard deviations from
it (why: that module). Compiled because it runs at every grid point (16 per forcing period),
where a
``GearStepper`` call per point cost more than the steps.
"""

import math
from typing import NamedTuple

import numpy as np

from .batch import _advance_plain
from .jit import cached_njit
from ..params import N_PARAMS, P_B, P_OMEGA


class Trajectory(NamedTuple):
    """
    The published trajectory between calls of ``display_run`` (its arrays in place).

    Z (6, 1) its state, P (N_PARAMS, 1) its packed parameters, h (1,) its step size, step (1,)
    int64 its step index, started (1,) int64 (0: none yet, the next grid point starts it),
    clock (2,) the grid's t and cycle (NaN: not started).
    """

    Z: np.ndarray
    P: np.ndarray
    h: np.ndarray
    step: np.ndarray
    started: np.ndarray
    clock: np.ndarray

    @classmethod
    def new(cls) -> 'Trajectory':
        """Return a trajectory not started, its clock not set."""
        return cls(np.zeros((6, 1)), np.zeros((N_PARAMS, 1)), np.zeros(1),
                   np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64),
                   np.full(2, math.nan))


@cached_njit()
def display_run(display, model, grid, samples, out):
    """
    Publish the grid points of a run of samples; the trajectory's state in place.

    display: the published trajectory (``Trajectory``), in/out. model: (base (N_PARAMS,) the
    twin's packed parameters, tabs (1, 2N, 3), harms, n_per, sigmas, backlash_low,
    backlash_high, divergence_limit). grid:
    (steps (g,) int64 the grid points' steps, states (g, 6) the estimate there, counts (n,)
    int64 each sample's grid points, in order). samples: (variance (n, 7) and backlash (n,)
    the estimate's after each sample, omega (n,), cycle (n,) the estimate's cycle).
    out: (rows (g, 10) the /gear/state rows: t, z1..z6, cycle, omega, backlash; t_now (n,)
    each sample's t; reseeds (1,) int64, counted up).

    At each grid point the trajectory is advanced to the point's step and kept where every
    component lies within sigmas standard deviations of the estimate there and it has not
    diverged; else it restarts from the estimate at the sample's omega and estimated b (b
    kept where it is outside [backlash_low, backlash_high]). t advances by the cycles passed
    times 2 pi / omega of the sample.
    """
    Z, P, h, step, started, clock = display
    base, tabs, harms, n_per, sigmas, b_lo, b_hi, div_limit = model
    steps, states, counts = grid
    variance, backlash, omegas, cycles = samples
    rows, t_now, reseeds = out
    no_rec = np.empty((0, 6))
    maps, map_index = np.empty((1, 0, 0, 1)), np.zeros(1, np.int64)
    j = 0
    for i in range(counts.shape[0]):
        omega = omegas[i]
        for _ in range(counts[i]):
            c = steps[j] / n_per
            clock[0] += (c - clock[1]) * 2.0 * math.pi / omega
            clock[1] = c
            rows[j, 0] = clock[0]
            rows[j, 7] = c
            kept = False
            if started[0] and steps[j] >= step[0]:
                _advance_plain(Z, P, h, tabs, harms, maps, map_index, step[0],
                               steps[j] - step[0], 1, no_rec, 0)
                step[0] = steps[j]
                kept = True
                for d in range(6):
                    limit = sigmas * math.sqrt(max(variance[i, d], 0.0))
                    if not (abs(Z[d, 0] - states[j, d]) <= limit
                            and np.isfinite(Z[d, 0]) and abs(Z[d, 0]) < div_limit):
                        kept = False
            if not kept:
                P[:, 0] = base
                P[P_OMEGA, 0] = omega
                if b_lo <= backlash[i] <= b_hi:
                    P[P_B, 0] = backlash[i]
                h[0] = 2.0 * np.pi / (omega * n_per)
                Z[:, 0] = states[j]
                step[0] = steps[j]
                started[0] = 1
                reseeds[0] += 1
            for d in range(6):
                rows[j, 1 + d] = Z[d, 0]
            rows[j, 8] = P[P_OMEGA, 0]
            rows[j, 9] = P[P_B, 0]
            j += 1
        t_now[i] = clock[0] + (cycles[i] - clock[1]) * 2.0 * math.pi / omega

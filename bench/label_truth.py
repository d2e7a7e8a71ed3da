"""
Long-run truth for the regime labels: every trajectory continued 20 000 forcing periods.

Used by ``bench_labels.py`` (``--truth`` computes it, the benchmark reads it). Per point of
the grid and per start, the trajectory is advanced ``periods`` forcing periods (the project's
stepper, 64 steps per period with located kinks, no tangent system) in chunks of 100 periods;
each chunk's Poincare section gets the period test (``analysis.detect_periods`` with the
chunk's z5 extent). A trajectory still non-periodic at the end is followed ``tail`` more
periods with the tangent system for lambda_1 and its 0-1 test K. Start 0 is the static
equilibrium (the default sweep's own start, so its label is scored against its own trajectory
continued), starts 1.. are ``study.initial_conditions``.
"""

import json
import time

import numpy as np

from gear_twin.core.analysis import detect_periods, zero_one_test
from gear_twin.core.presets import preset
from gear_twin.core.stepper import GearStepper
from gear_twin.core.study import initial_conditions

CHUNK = 100


def continue_runs(params, states, periods, tail=2000, steps=64):
    """
    Advance each (params, state) lane ``periods`` periods; return per-lane arrays.

    Returns a dict: chunk_period (n_chunks, L) int16 (0: no period <= 32 in that chunk),
    final_state (6, L), lle (L,) and zero_one (L,) (NaN for lanes periodic at the end).
    """
    L = len(params)
    stepper = GearStepper(list(params), steps, states)
    n_chunks = periods // CHUNK
    chunk_period = np.zeros((n_chunks, L), np.int16)
    for k in range(n_chunks):
        rng = np.stack([np.full(L, np.inf), np.full(L, -np.inf)])
        res = stepper.advance_periods(CHUNK, record_every=steps, z5_range=rng)
        section = np.moveaxis(res.records[:, 4:6, :], 2, 0)
        chunk_period[k] = detect_periods(section, rng[1] - rng[0])
    final = stepper.Z.copy()
    lle = np.full(L, np.nan)
    k01 = np.full(L, np.nan)
    open_ = np.flatnonzero(chunk_period[-1] == 0)
    if open_.size:
        sub = stepper.subset(open_)
        sub.enable_tangent()
        res = sub.advance_periods(tail, record_every=steps)
        t_period = 2 * np.pi / np.array([params[i].omega for i in open_])
        lle[open_] = res.log_growth[:, 0, :].mean(axis=0) / t_period
        for j, i in enumerate(open_):
            k01[i] = zero_one_test(res.records[:, 4, j])
    return {'chunk_period': chunk_period, 'final_state': final, 'lle': lle, 'zero_one': k01}


def transient_end(chunk_period):
    """
    Return per lane the periods before the trailing run of chunks with one period (L,).

    -1 where the last chunk has no period (non-periodic at the end).
    """
    n, L = chunk_period.shape
    out = np.full(L, -1, np.int64)
    for i in range(L):
        p = chunk_period[-1, i]
        if p == 0:
            continue
        k = n - 1
        while k > 0 and chunk_period[k - 1, i] == p:
            k -= 1
        out[i] = k * CHUNK
    return out


def compute(path, points=901, starts=3, periods=20_000, ics_omega=2.74, ics=12):
    """Compute the truth and write it to ``path`` (NPZ) and ``path`` .json (summary)."""
    t0 = time.perf_counter()
    base = preset()
    omegas = np.linspace(2.2, 3.1, points)
    params, states = [], []
    for w in omegas:
        p = base.with_changes(omega=float(w))
        params += [p] * starts
        states.append(initial_conditions(p, starts))
    p_ics = base.with_changes(omega=ics_omega)
    params += [p_ics] * ics
    states.append(initial_conditions(p_ics, ics))
    out = continue_runs(params, np.concatenate(states, axis=1), periods)
    n = points * starts
    cp = out['chunk_period']
    np.savez_compressed(
        path, omega=omegas, starts=starts, periods=periods, chunk=CHUNK,
        chunk_period=cp[:, :n].reshape(-1, points, starts),
        final_state=out['final_state'][:, :n].reshape(6, points, starts),
        lle=out['lle'][:n].reshape(points, starts),
        zero_one=out['zero_one'][:n].reshape(points, starts),
        transient_end=transient_end(cp[:, :n]).reshape(points, starts),
        ics_omega=ics_omega, ics_period=cp[-1, n:], ics_lle=out['lle'][n:],
        ics_final_state=out['final_state'][:, n:])
    last = cp[-1, :n].reshape(points, starts)
    summary = {'points': points, 'starts': starts, 'periods': periods,
               'start0_periodic': int(np.sum(last[:, 0] > 0)),
               'start0_non_periodic': int(np.sum(last[:, 0] == 0)),
               'ics_omega': ics_omega,
               'ics_periods': {str(int(k)): int(v) for k, v in
                               zip(*np.unique(cp[-1, n:], return_counts=True))},
               'seconds': round(time.perf_counter() - t0, 1)}
    with open(str(path).replace('.npz', '.json'), 'w') as f:
        json.dump(summary, f, indent=1)
    return summary

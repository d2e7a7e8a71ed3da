"""
Lyapunov exponents from log growths and from time series.

The gear's tangent vectors are advanced by the stepper (``core.stepper``, consumed by
``study.analyse_points`` and the monitor's windows); ``block_exponents`` turns their
per-interval log growths into exponents with a standard error; ``rosenstein_lle`` estimates the
largest exponent from a scalar series (the monitor's data mode), as ChaosTools'
``lyapunov_from_data`` does beside its flow exponents.
"""

from dataclasses import dataclass
import math

import numba as nb
import numpy as np


@dataclass(frozen=True)
class BlockEstimate:
    """Exponents from log growths with their block-statistics standard errors (per unit time)."""

    exponents: np.ndarray     # (m,) total growth / total time
    stderr: np.ndarray        # (m,) NaN with fewer than MIN_BLOCKS blocks
    n_blocks: int


MIN_BLOCKS = 4
"""Fewest blocks for a standard error (three degrees of freedom)."""


def block_exponents(log_growth, interval, block_len):
    """
    Return exponents of per-interval log growths with a standard error from block statistics.

    Parameters: ``log_growth`` (n, m): the log norm growth of m tangent vectors over each of n
    consecutive renormalisation intervals (after the tangent transient), e.g. Benettin's QR
    renormalisations; ``interval`` the interval's duration (in the system's time unit: the
    exponents are per that unit); ``block_len`` intervals per block (longer than the growths'
    correlation time: successive blocks are then nearly independent).

    Returns a BlockEstimate: the exponents sum(growth) / (n interval), and the standard error
    std(block exponents) / sqrt(n_blocks) over the complete blocks (a trailing partial block
    counts in the exponent only; NaN with fewer than MIN_BLOCKS blocks).

    Reference: H. Flyvbjerg, H. G. Petersen, J. Chem. Phys. 91 (1989) 461 (blocking);
    the finite-time exponent variance of chaotic flows decays as 1/T, so the error shrinks as
    1/sqrt(n) there and faster on periodic orbits.
    """
    g = np.ascontiguousarray(log_growth, dtype=float)
    if g.ndim == 1:
        g = g[:, None]
    exps, stderr = block_statistics(g, float(interval), int(block_len), MIN_BLOCKS)
    return BlockEstimate(exps, stderr, g.shape[0] // int(block_len))


@nb.njit(cache=True)
def block_statistics(g, interval, block_len, min_blocks):
    """
    Return (exponents, standard errors) of ``block_exponents`` from (n, m) growths, compiled.

    ``interval``, ``block_len`` as there, ``min_blocks`` the fewest blocks for an error (else
    NaN). The monitor calls it for every window (hundreds per second per twin); every sum runs
    in sample order, so a window's numbers do not depend on what else is computed with it.
    """
    n, m = g.shape
    exps = np.full(m, np.nan)
    stderr = np.full(m, np.nan)
    if n:
        for c in range(m):
            total = 0.0
            for i in range(n):
                total += g[i, c]
            exps[c] = total / (n * interval)
    n_blocks = n // block_len
    if n_blocks < min_blocks:
        return exps, stderr
    blocks = np.zeros((n_blocks, m))
    for b in range(n_blocks):
        for c in range(m):
            total = 0.0
            for i in range(b * block_len, (b + 1) * block_len):
                total += g[i, c]
            blocks[b, c] = total / (block_len * interval)
    for c in range(m):
        mean = 0.0
        for b in range(n_blocks):
            mean += blocks[b, c]
        mean /= n_blocks
        var = 0.0
        for b in range(n_blocks):
            var += (blocks[b, c] - mean) ** 2
        stderr[c] = math.sqrt(var / (n_blocks - 1)) / math.sqrt(n_blocks)
    return exps, stderr


def rosenstein_lle(x, dt, emb_dim=6, lag=1, min_tsep=1, fit_len=16):
    """
    Return the largest Lyapunov exponent of a scalar series (Rosenstein's method).

    Parameters: ``x`` the series, ``dt`` the time between samples; delay embedding of ``emb_dim``
    coordinates ``lag`` samples apart; each point's nearest neighbour at least ``min_tsep``
    samples away in time; the mean log divergence of the pairs followed over ``fit_len`` steps.

    Returns lambda_1 per unit of the time ``dt`` is in: the least-squares slope of the mean log
    divergence (NaN when fewer than two steps have pairs). A time-series estimate: on periodic
    orbits it reads small positive values, so its sign must be decided by other evidence (the
    period test). scipy computes the distances. Raises ValueError for a series too short.

    Reference: M. T. Rosenstein, J. J. Collins, C. J. De Luca, Physica D 65 (1993) 117-134;
    ChaosTools.jl ``lyapunov_from_data``.
    """
    from scipy.spatial.distance import cdist
    x = np.asarray(x, dtype=float)
    n = x.size - (emb_dim - 1) * lag
    if n <= min_tsep + fit_len:
        raise ValueError(f'series too short for emb_dim {emb_dim}, lag {lag}, min_tsep '
                         f'{min_tsep}, fit_len {fit_len}')
    Y = np.stack([x[i * lag:i * lag + n] for i in range(emb_dim)], axis=1)
    D = cdist(Y, Y)
    idx = np.arange(n)
    D[np.abs(idx[:, None] - idx[None, :]) < min_tsep] = np.inf
    nn = np.argmin(D, axis=1)
    mean_log = np.empty(fit_len)
    for k in range(fit_len):
        ok = (idx + k < n) & (nn + k < n)
        d = np.linalg.norm(Y[idx[ok] + k] - Y[nn[ok] + k], axis=1)
        d = d[d > 0]
        mean_log[k] = np.mean(np.log(d)) if d.size else np.nan
    good = np.isfinite(mean_log)
    if good.sum() < 2:
        return float('nan')
    return float(np.polyfit(np.arange(fit_len)[good] * dt, mean_log[good], 1)[0])

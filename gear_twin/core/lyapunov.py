"""
Lyapunov exponents from log growths and from time series.

The gear's tangent vectors are advanced by the stepper (``core.stepper``, consumed by
``study.analyse_points`` and the monitor's windows); ``block_exponents`` turns their
per-interval log growths into exponents with a standard error; ``rosenstein_lle`` estimates the
largest exponent from a scalar series (the monitor's data mode), as ChaosTools'
``lyapunov_from_data`` does beside its flow exponents.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class BlockEstimate:
    """Exponents from log growths with their block-statistics standard errors (per unit time)."""

    exponents: NDArray[np.float64]     # (m,) total growth / total time
    stderr: NDArray[np.float64]        # (m,) NaN with fewer than MIN_BLOCKS blocks
    n_blocks: int


MIN_BLOCKS = 4
"""Fewest blocks for a standard error (three degrees of freedom)."""


def block_exponents(log_growth: ArrayLike, interval: float, block_len: int) -> BlockEstimate:
    """
    Return exponents of per-interval log growths with a standard error from block statistics.

    Parameters
    ----------
    log_growth : array_like, shape (n, m) or (n,)
        The log norm growth of m tangent vectors over each of n consecutive renormalisation
        intervals (after the tangent transient), e.g. Benettin's QR renormalisations.
    interval : float
        The interval's duration, in the system's time unit (the exponents are per that unit).
    block_len : int
        Intervals per block (longer than the growths' correlation time: successive blocks are
        then nearly independent).

    Returns
    -------
    BlockEstimate
        The exponents sum(growth) / (n interval), shape (m,), and the standard error
        std(block exponents) / sqrt(n_blocks) over the complete blocks (a trailing partial
        block counts in the exponent only; NaN with fewer than MIN_BLOCKS blocks).

    References
    ----------
    H. Flyvbjerg, H. G. Petersen, J. Chem. Phys. 91 (1989) 461 (blocking); the finite-time
    exponent variance of chaotic flows decays as 1/T, so the error shrinks as 1/sqrt(n) there
    and faster on periodic orbits.

    """
    g = np.ascontiguousarray(log_growth, dtype=float)
    if g.ndim == 1:
        g = g[:, None]
    exps, stderr = block_statistics(g, float(interval), int(block_len), MIN_BLOCKS)
    return BlockEstimate(exps, stderr, g.shape[0] // int(block_len))


@nb.njit(cache=True)
def block_statistics(g: NDArray[np.float64], interval: float, block_len: int,
                     min_blocks: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Return (exponents, standard errors) of ``block_exponents`` from the growths, compiled.

    The monitor calls it for every window (hundreds per second per twin); every sum runs in
    sample order, so a window's numbers do not depend on what else is computed with it.

    Parameters
    ----------
    g : ndarray of float64, shape (n, m), C-contiguous
        Log growths, as ``block_exponents``' ``log_growth``.
    interval : float
        The interval's duration, in the system's time unit.
    block_len : int
        Intervals per block.
    min_blocks : int
        The fewest blocks for a standard error (else NaN).

    Returns
    -------
    exponents, stderr : ndarray, shape (m,)
        Per unit of the time ``interval`` is in; NaN exponents for n = 0.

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


def nearest_neighbours(Y: ArrayLike, min_tsep: int) -> NDArray[np.int64]:
    """
    Return each row's nearest neighbour (Euclidean) among the rows ``min_tsep`` or more away.

    ``Y`` (n, m) embedded points in time order; returns (n,) row indices: the first of equally
    near rows (by squared distance), row 0 when no row is far enough. The brute-force search,
    compiled, without the n x n distance matrix (Rosenstein's method and the model-free tests'
    surrogates run it on every window).
    """
    return _nearest(np.ascontiguousarray(Y, dtype=float), int(min_tsep))


@nb.njit(cache=True)
def _nearest(Y, min_tsep):
    n, m = Y.shape
    nn = np.zeros(n, np.int64)
    for i in range(n):
        best = np.inf
        for j in range(n):
            if abs(i - j) < min_tsep:
                continue
            d = 0.0
            for k in range(m):
                t = Y[i, k] - Y[j, k]
                d += t * t
            if d < best:
                best, nn[i] = d, j
    return nn


def rosenstein_lle(x: ArrayLike, dt: float, emb_dim: int = 6, lag: int = 1, min_tsep: int = 1,
                   fit_len: int = 16) -> float:
    """
    Return the largest Lyapunov exponent of a scalar series (Rosenstein's method).

    Parameters
    ----------
    x : array_like, shape (n,)
        The series (any unit).
    dt : float
        The time between samples (e.g. nondimensional time t = omega_n tau).
    emb_dim : int, optional
        Coordinates of the delay embedding.
    lag : int, optional
        Samples between the embedding's coordinates.
    min_tsep : int, optional
        Each point's nearest neighbour lies at least this many samples away in time.
    fit_len : int, optional
        Steps over which the mean log divergence of the pairs is followed.

    Returns
    -------
    float
        lambda_1 per unit of the time ``dt`` is in: the least-squares slope of the mean log
        divergence (NaN when fewer than two steps have pairs). A time-series estimate: on
        periodic orbits it reads small positive values, so its sign must be decided by other
        evidence (the period test).

    Raises
    ------
    ValueError
        For a series too short for the embedding and the fit.

    References
    ----------
    M. T. Rosenstein, J. J. Collins, C. J. De Luca, Physica D 65 (1993) 117-134;
    ChaosTools.jl ``lyapunov_from_data``.

    """
    x = np.asarray(x, dtype=float)
    n = x.size - (emb_dim - 1) * lag
    if n <= min_tsep + fit_len:
        raise ValueError(f'series too short for emb_dim {emb_dim}, lag {lag}, min_tsep '
                         f'{min_tsep}, fit_len {fit_len}')
    Y = np.stack([x[i * lag:i * lag + n] for i in range(emb_dim)], axis=1)
    idx = np.arange(n)
    nn = nearest_neighbours(Y, min_tsep)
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


MIN_WINDOW_SAMPLES = 64
"""Fewest intervals for ``windowed_exponents``' standard error (else NaN)."""
WINDOW_C = 8.0
"""Sokal's window factor c: the autocorrelations are summed up to the first lag M >= c tau(M).
Chosen against the spread of independent runs on the seed's chaotic attractor (omega 2.3, 2.52,
2.57; docs/numerics.md): on 36-56 runs c = 8 read 0.89-1.17 of the spread, c = 5 0.66-0.99 (the
correlation of the gear's growths decays slowly, not exponentially), 20-period batch means
0.77-1.07; on 200 runs c = 8 reads 0.88-1.07 (``bench/bench_labels.py``)."""


def windowed_exponents(log_growth: ArrayLike, interval: float) -> BlockEstimate:
    """
    Return exponents of per-interval log growths with a standard error from their correlation.

    The standard error is sqrt(gamma_0 tau / n), tau = 1 + 2 sum_{t=1}^{M} rho_t the integrated
    autocorrelation time of the per-interval exponent, its window M chosen from the data by
    Sokal's rule: the smallest M with M >= WINDOW_C tau(M). Equivalently the batch-means
    error at the block length (~2 tau) where it plateaus, without choosing that length by hand.

    Parameters
    ----------
    log_growth : array_like, shape (n, m) or (n,)
        The log norm growth of m tangent vectors over each of n consecutive renormalisation
        intervals (after the tangent transient).
    interval : float
        The interval's duration, in the system's time unit (the exponents are per that unit).

    Returns
    -------
    BlockEstimate
        exponents sum(growth) / (n interval), shape (m,); stderr, shape (m,), NaN with fewer
        than MIN_WINDOW_SAMPLES intervals or non-finite growths (0 for constant growths);
        n_blocks the number of independent-equivalent samples n / tau of lambda_1 (0 when
        unknown). Where no window satisfies the rule (correlated over the whole record, e.g.
        a slow convergence) tau is summed over all lags (the error is then an upper bound).

    References
    ----------
    A. D. Sokal, Monte Carlo methods in statistical mechanics (Cargese lectures, 1996), sec. 3
    (automatic windowing); H. Flyvbjerg, H. G. Petersen, J. Chem. Phys. 91 (1989) 461
    (batch means, blocking). Hand-written (ten lines of numpy): no package of the environment
    provides it.

    """
    g = np.asarray(log_growth, dtype=float)
    if g.ndim == 1:
        g = g[:, None]
    n, m = g.shape
    exps = g.sum(axis=0) / (n * interval) if n else np.full(m, np.nan)
    stderr = np.full(m, np.nan)
    effective = 0
    if n < MIN_WINDOW_SAMPLES or not np.all(np.isfinite(g)):
        return BlockEstimate(exps, stderr, effective)
    x = g / interval
    x = x - x.mean(axis=0)
    size = 1 << int(2 * n - 1).bit_length()
    f = np.fft.rfft(x, size, axis=0)
    acov = np.fft.irfft(f * np.conj(f), size, axis=0)[:n] / n          # (n, m), biased
    lags = np.arange(n)
    for c in range(m):
        g0 = acov[0, c]
        if not g0 > 0:
            stderr[c] = 0.0
            continue
        tau = 2.0 * np.cumsum(acov[:, c] / g0) - 1.0
        ok = np.flatnonzero(lags >= WINDOW_C * tau)
        t = max(tau[ok[0]] if ok.size else tau.max(), 1.0 / n)
        stderr[c] = math.sqrt(g0 * t / n)
        if c == 0:
            effective = int(n / t)
    return BlockEstimate(exps, stderr, effective)

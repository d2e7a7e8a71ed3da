"""
Lyapunov exponents: flows (tangent equations + QR), maps, two trajectories, time series.

Generic: a flow is given by numba-compiled ``rhs(t, x, p) -> dx`` and ``jac(t, x, p) -> J``, a map
by ``f(x, p) -> x_next`` and ``jac(x, p)``. Exponents are per unit of the system's own time (per
iteration for maps). The gear model has its own fast kernel (``kernels.advance`` with tangent
vectors, consumed by ``study.analyse_points``) and uses ``two_trajectory_lle`` through the
stepper for the Wolf estimate; ``block_exponents`` turns per-interval log growths into exponents
with a standard error; ``rosenstein_lle`` estimates the largest exponent from a scalar series
(the monitor's data mode), as ChaosTools' ``lyapunov_from_data`` does beside its flow exponents.
"""

from dataclasses import dataclass
import math

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _flow_spectrum(rhs, jac, x0, p, dt, n_transient, n_steps, renorm_every, n_exp, q0):
    x = x0.copy()
    q = q0.copy()
    t = 0.0
    sums = np.zeros(n_exp)
    for step in range(n_transient + n_steps):
        # RK4 on the augmented system (x, Q): Q' = J(x) Q.
        k1 = rhs(t, x, p)
        m1 = jac(t, x, p) @ q
        x2 = x + 0.5 * dt * k1
        q2 = q + 0.5 * dt * m1
        k2 = rhs(t + 0.5 * dt, x2, p)
        m2 = jac(t + 0.5 * dt, x2, p) @ q2
        x3 = x + 0.5 * dt * k2
        q3 = q + 0.5 * dt * m2
        k3 = rhs(t + 0.5 * dt, x3, p)
        m3 = jac(t + 0.5 * dt, x3, p) @ q3
        x4 = x + dt * k3
        q4 = q + dt * m3
        k4 = rhs(t + dt, x4, p)
        m4 = jac(t + dt, x4, p) @ q4
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        q = q + dt / 6.0 * (m1 + 2.0 * m2 + 2.0 * m3 + m4)
        t += dt
        if (step + 1) % renorm_every == 0:
            qq, r = np.linalg.qr(q)
            for i in range(n_exp):
                if step >= n_transient:
                    sums[i] += np.log(abs(r[i, i]))
                if r[i, i] < 0:
                    qq[:, i] = -qq[:, i]
            q = np.ascontiguousarray(qq)
    return sums / (n_steps * dt), x


def flow_spectrum(rhs, jac, x0, params, dt, n_steps, n_exponents=1, n_transient=0,
                  renorm_every=10, seed=0):
    """
    Return the top Lyapunov exponents of the flow x' = rhs(t, x, p) and the final state.

    Benettin's method (the tangent equations integrated with RK4 beside the state, QR
    re-orthonormalisation).

    Parameters: ``rhs``, ``jac`` numba-compiled functions of (t, x, p); ``x0`` the initial
    state; ``params`` the parameter vector p; ``dt`` the RK4 step; ``n_steps`` steps averaged
    over after ``n_transient`` steps whose growth is discarded (the tangent transient: the
    vectors first align with the leading directions); ``n_exponents`` how many; QR every
    ``renorm_every`` steps; ``seed`` for the random initial tangent vectors.

    Returns ``(exponents, x)``: (n_exponents,) per unit time, largest first, and the final state.

    Reference: G. Benettin, L. Galgani, A. Giorgilli, J.-M. Strelcyn, Meccanica 15 (1980) 9-30;
    ChaosTools.jl ``lyapunovspectrum``.
    """
    x0 = np.asarray(x0, dtype=float)
    q0, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((x0.size, n_exponents)))
    return _flow_spectrum(rhs, jac, x0, np.asarray(params, dtype=float), float(dt),
                          int(n_transient), int(n_steps), int(renorm_every), int(n_exponents),
                          np.ascontiguousarray(q0))


@nb.njit(cache=True)
def _map_spectrum(f, jac, x0, p, n_transient, n_iter, n_exp, q0):
    x = x0.copy()
    q = q0.copy()
    sums = np.zeros(n_exp)
    for it in range(n_transient + n_iter):
        q = jac(x, p) @ q
        x = f(x, p)
        qq, r = np.linalg.qr(q)
        for i in range(n_exp):
            if it >= n_transient:
                sums[i] += np.log(abs(r[i, i]))
        q = np.ascontiguousarray(qq)
    return sums / n_iter, x


def map_spectrum(f, jac, x0, params, n_iter, n_exponents=1, n_transient=100, seed=0):
    """
    Return the top Lyapunov exponents (per iteration) of the map x -> f(x, p) and the last x.

    Parameters: ``f``, ``jac`` numba-compiled functions of (x, p); ``x0`` the initial point;
    ``params`` p; ``n_iter`` iterations averaged over after ``n_transient`` discarded ones
    (state and tangent transient); ``n_exponents`` how many; ``seed`` for the initial vectors.

    Returns ``(exponents, x)``: (n_exponents,) largest first, and the final point.

    Reference: Benettin et al. (1980); ChaosTools.jl ``lyapunovspectrum`` for discrete systems.
    """
    x0 = np.asarray(x0, dtype=float)
    q0, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((x0.size, n_exponents)))
    return _map_spectrum(f, jac, x0, np.asarray(params, dtype=float), int(n_transient),
                         int(n_iter), int(n_exponents), np.ascontiguousarray(q0))


def two_trajectory_lle(advance, x0, interval, n_renorm, d0=1e-8, seed=0):
    """
    Return Wolf's two-trajectory estimate of the largest exponent and the log growths.

    Parameters: ``advance(X)`` advances the pair X (dim, 2) by ``interval`` units of time in place
    (column 0 the reference, column 1 the neighbour); ``x0`` the reference's start (on the
    attractor); ``n_renorm`` intervals; ``d0`` the separation the neighbour is pulled back to
    along the current separation after each interval; ``seed`` for the first direction.

    Returns ``(lle, growth)``: lambda_1 per unit time and the (n_renorm,) log growths.

    Reference: A. Wolf, J. B. Swift, H. L. Swinney, J. A. Vastano, Physica D 16 (1985) 285-317;
    ChaosTools.jl ``lyapunov``.
    """
    x0 = np.asarray(x0, dtype=float)
    direction = np.random.default_rng(seed).standard_normal(x0.size)
    X = np.stack([x0, x0 + d0 * direction / np.linalg.norm(direction)], axis=1)
    growth = np.empty(n_renorm)
    for i in range(n_renorm):
        advance(X)
        sep = X[:, 1] - X[:, 0]
        d = np.linalg.norm(sep)
        growth[i] = np.log(d / d0)
        X[:, 1] = X[:, 0] + sep * (d0 / d)
    return growth.mean() / interval, growth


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

"""
Signal-level indicators: Poincare period, spectrum, 0-1 test, laminar (near-periodic) phases.

Inputs are nondimensional samples; frequencies are returned as multiples of the forcing frequency
omega (0.5 and 0.25 mark period doubling). None of this knows about the gear model.
"""

import numpy as np
from scipy import signal

DEFAULT_PERIOD_RTOL = 1e-3
"""Poincare points n periods apart must agree to this fraction of the attractor's z5 extent."""
MAX_PERIOD = 32


def detect_period(section, scale, rtol=DEFAULT_PERIOD_RTOL, max_period=MAX_PERIOD):
    """
    Smallest n <= max_period with |x_{j+n} - x_j| <= rtol * scale for every sample, else None.

    ``section``: (n_samples, d) Poincare samples (one per forcing period); ``scale``: attractor
    size (e.g. the z5 peak-to-peak range). Needs at least 2 n samples to call period n.
    """
    x = np.asarray(section, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if not np.all(np.isfinite(x)) or not np.isfinite(scale):
        return None
    tol = rtol * max(scale, 1e-12)
    for n in range(1, max_period + 1):
        if x.shape[0] < 2 * n:
            break
        if np.max(np.abs(x[n:] - x[:-n])) <= tol:
            return n
    return None


def laminar_mask(section, scale, rtol=2e-2, max_period=8):
    """
    Per sample: True where the orbit nearly repeats itself with some period <= max_period.

    The first ``max_period`` samples are compared only with the periods their history allows.
    Used to find the near-periodic (laminar) stretches of intermittent chaos.
    """
    x = np.asarray(section, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    tol = rtol * max(scale, 1e-12)
    mask = np.zeros(x.shape[0], dtype=bool)
    for n in range(1, max_period + 1):
        if x.shape[0] <= n:
            break
        close = np.max(np.abs(x[n:] - x[:-n]), axis=1) <= tol
        mask[n:] |= close
    return mask


def run_lengths(mask):
    """Lengths of the runs of True in a boolean sequence."""
    padded = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return edges[1::2] - edges[::2]


def spectrum(x, samples_per_period):
    """
    One-sided amplitude spectrum of x (Hann window, mean removed).

    Returns (frequency in multiples of omega, amplitude). x must cover whole forcing periods
    sampled ``samples_per_period`` times each for the bins to fall on multiples of omega / P.
    """
    x = np.asarray(x, dtype=float)
    window = signal.windows.hann(x.size, sym=False)
    amp = np.abs(np.fft.rfft((x - x.mean()) * window)) * 2.0 / window.sum()
    freq = np.fft.rfftfreq(x.size, d=1.0 / samples_per_period)
    return freq, amp


def spectral_peaks(freq, amp, rel_height=1e-2, max_peaks=8):
    """Return the strongest lines: (frequency / omega, amplitude), at most ``max_peaks``."""
    idx, _ = signal.find_peaks(amp, height=rel_height * amp.max() if amp.size else 0.0)
    idx = idx[np.argsort(amp[idx])[::-1][:max_peaks]]
    return [(float(freq[i]), float(amp[i])) for i in sorted(idx)]


def zero_one_test(phi, n_c=100, seed=0):
    """
    Gottwald-Melbourne 0-1 test (correlation method, 2009): ~0 regular, ~1 chaotic.

    ``phi``: a scalar observable sampled once per forcing period (e.g. Poincare z5). The median
    over ``n_c`` random c in (pi/5, 4 pi/5) of corr(n, D_c(n)), n up to N/10.
    """
    phi = np.asarray(phi, dtype=float)
    N = phi.size
    if N < 20 or not np.all(np.isfinite(phi)):
        return float('nan')
    if np.ptp(phi) == 0.0:
        return 0.0
    c = np.random.default_rng(seed).uniform(np.pi / 5, 4 * np.pi / 5, n_c)
    j = np.arange(1, N + 1)
    arg = np.outer(c, j)
    p = np.cumsum(phi * np.cos(arg), axis=1)
    q = np.cumsum(phi * np.sin(arg), axis=1)
    n_cut = max(N // 10, 3)
    ns = np.arange(1, n_cut + 1)
    M = np.empty((n_c, n_cut))
    for i, n in enumerate(ns):
        M[:, i] = np.mean((p[:, n:] - p[:, :-n]) ** 2 + (q[:, n:] - q[:, :-n]) ** 2, axis=1)
    oscill = phi.mean() ** 2 * (1 - np.cos(np.outer(c, ns))) / (1 - np.cos(c))[:, None]
    D = M - oscill
    nc = ns - ns.mean()
    Dc = D - D.mean(axis=1, keepdims=True)
    denom = np.sqrt((nc ** 2).sum() * (Dc ** 2).sum(axis=1))
    K = np.where(denom > 0, (Dc * nc).sum(axis=1) / np.where(denom > 0, denom, 1.0), 0.0)
    return float(np.median(K))


def rosenstein_lle(x, dt, emb_dim=6, lag=1, min_tsep=1, fit_len=16):
    """
    Largest Lyapunov exponent of a scalar series by Rosenstein, Collins & De Luca (1993).

    Delay embedding (``emb_dim``, ``lag`` samples), each point's nearest neighbour at least
    ``min_tsep`` samples away in time, mean log divergence of the pairs over ``fit_len`` steps,
    slope fitted by least squares; per unit of the time ``dt`` between samples. A time-series
    estimate: on periodic orbits it reads small positive values, so its sign must be decided by
    other evidence (the period test). scipy computes the distances.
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

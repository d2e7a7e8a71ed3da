"""
Signal-level indicators: Poincare period, spectrum, 0-1 test, laminar (near-periodic) phases.

Inputs are nondimensional samples; frequencies are returned as multiples of the forcing frequency
omega (0.5 and 0.25 mark period doubling). None of this knows about the gear model.
"""

import math

import numba as nb
import numpy as np
from scipy import signal

DEFAULT_PERIOD_RTOL = 1e-3
"""Poincare points n periods apart must agree to this fraction of the attractor's z5 extent."""
MAX_PERIOD = 32


def detect_period(section, scale, rtol=DEFAULT_PERIOD_RTOL, max_period=MAX_PERIOD):
    """
    Return the Poincare period: the smallest n <= max_period with x_{j+n} = x_j to tolerance.

    Parameters: ``section`` (n_samples, d) Poincare samples (one per forcing period);
    ``scale`` the attractor's size (e.g. the z5 peak-to-peak range); ``rtol`` the tolerance as
    a fraction of it; ``max_period`` the longest period tested.

    Returns n with |x_{j+n} - x_j| <= rtol * scale for every sample (inf-norm), or None (also for
    non-finite samples). Period n needs at least 2 n samples.

    Reference: the stroboscopic (Poincare) map of a periodically forced system, e.g.
    T. S. Parker, L. O. Chua, Practical Numerical Algorithms for Chaotic Systems (1989), ch. 3;
    ChaosTools.jl ``orbitdiagram``.
    """
    x = _as_2d(section)
    if not np.all(np.isfinite(x)) or not np.isfinite(scale):
        return None
    return _first_period(x, rtol * max(scale, 1e-12), int(max_period)) or None


def _as_2d(section):
    x = np.ascontiguousarray(section, dtype=float)
    return x[:, None] if x.ndim == 1 else x


@nb.njit(cache=True)
def _shift_gap(x, n, start, length):
    """Return max over j in [start, start + length) of |x_{j+n} - x_j| (inf-norm; inf for NaN)."""
    gap = 0.0
    for j in range(start, start + length):
        for d in range(x.shape[1]):
            v = abs(x[j + n, d] - x[j, d])
            if not v <= gap:
                gap = v if v == v else np.inf
    return gap


@nb.njit(cache=True)
def _first_period(x, tol, max_period):
    """
    Return the smallest n <= max_period with |x_{j+n} - x_j| <= tol for all j (0: none).

    Compiled because the monitor runs it hundreds of times per second and sweeps once per lane
    and settle check (numpy's per-call overhead dominated there); max and abs are exact, so the
    result is the one of the array expression it replaces.
    """
    for n in range(1, max_period + 1):
        if x.shape[0] < 2 * n:
            break
        ok = True
        for j in range(x.shape[0] - n):
            for d in range(x.shape[1]):
                if not abs(x[j + n, d] - x[j, d]) <= tol:
                    ok = False
                    break
            if not ok:
                break
        if ok:
            return n
    return 0


def detect_periods(sections, scales, rtol=DEFAULT_PERIOD_RTOL, max_period=MAX_PERIOD):
    """
    Return ``detect_period`` of many sections at once.

    Parameters: ``sections`` (L, n, d) Poincare samples of L trajectories, ``scales`` (L,) their
    extents; ``rtol``, ``max_period`` as in ``detect_period``.

    Returns (L,) int periods, 0 where ``detect_period`` gives None.

    Reference: as ``detect_period`` (Parker & Chua 1989, ch. 3: period of the stroboscopic map).
    """
    x = np.ascontiguousarray(sections, dtype=float)
    scales = np.asarray(scales, dtype=float)
    out = np.zeros(x.shape[0], dtype=np.int64)
    live = np.all(np.isfinite(x), axis=(1, 2)) & np.isfinite(scales)
    tol = rtol * np.maximum(np.where(np.isfinite(scales), scales, 1.0), 1e-12)
    for i in np.flatnonzero(live):
        out[i] = _first_period(x[i], tol[i], int(max_period))
    return out


LAMINAR_RTOL = 2e-2
LAMINAR_MAX_PERIOD = 8
"""``laminar_mask``'s defaults: the loose tolerance (fraction of the scale) and longest period."""


def laminar_mask(section, scale, rtol=LAMINAR_RTOL, max_period=LAMINAR_MAX_PERIOD):
    """
    Return per sample whether the orbit nearly repeats itself with some period <= max_period.

    Parameters: ``section`` (n, d) Poincare samples; ``scale`` the attractor's size; ``rtol``
    the (loose) tolerance as a fraction of it; ``max_period`` the longest period tried.

    Returns a boolean (n,) mask: True where |x_j - x_{j-n}| <= rtol * scale for some n (the first
    ``max_period`` samples are compared with the periods their history allows). Used to find
    the near-periodic (laminar) stretches of intermittent chaos.

    Reference: Y. Pomeau, P. Manneville, Commun. Math. Phys. 74 (1980) 189 (laminar phases of
    intermittency).
    """
    return _laminar(_as_2d(section), rtol * max(scale, 1e-12), int(max_period))


@nb.njit(cache=True)
def _laminar(x, tol, max_period):
    """``laminar_mask`` compiled (exact: comparisons of absolute differences only)."""
    mask = np.zeros(x.shape[0], dtype=np.bool_)
    for j in range(1, x.shape[0]):
        for n in range(1, min(max_period, j) + 1):
            if _shift_gap(x, n, j - n, 1) <= tol:
                mask[j] = True
                break
    return mask


@nb.njit(cache=True)
def section_summary(x, period_tol, max_period, laminar_tol, laminar_max_period):
    """
    Return (period or 0, laminar fraction, mean laminar run) of a section (n, d), compiled.

    ``detect_period`` (0 for none; also for non-finite samples), then the fraction of
    ``laminar_mask`` and the mean of its ``run_lengths`` (0 without runs), in one call: the
    monitor classifies hundreds of windows per second. Same tests, same numbers.
    """
    period = 0
    finite = True
    for j in range(x.shape[0]):
        for d in range(x.shape[1]):
            if not math.isfinite(x[j, d]):
                finite = False
    if finite:
        period = _first_period(x, period_tol, max_period)
    mask = _laminar(x, laminar_tol, laminar_max_period)
    n = mask.shape[0]
    laminar, runs, total = 0, 0, 0
    inside = False
    for j in range(n):
        if mask[j]:
            laminar += 1
            total += 1
            if not inside:
                runs += 1
                inside = True
        else:
            inside = False
    fraction = laminar / n if n else 0.0
    return period, fraction, (total / runs if runs else 0.0)


def run_lengths(mask):
    """
    Return the lengths of the runs of True in a boolean sequence (an int array).

    Parameters: ``mask`` a boolean (n,) sequence, e.g. ``laminar_mask``'s (one entry per
    forcing period).

    Returns the (n_runs,) int lengths, in samples, of the maximal runs of True, in order.

    Reference: the laminar-phase length statistics of intermittency, Y. Pomeau, P. Manneville,
    Commun. Math. Phys. 74 (1980) 189.
    """
    padded = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return edges[1::2] - edges[::2]


def spectrum(x, samples_per_period):
    """
    Return the one-sided amplitude spectrum of x (Hann window, mean removed).

    Parameters: ``x`` the series (any unit; the amplitude has the same), covering whole forcing
    periods sampled ``samples_per_period`` times each (the bins then fall on multiples of
    omega / P, P the number of periods).

    Returns (frequency in multiples of omega, amplitude): a line cos(k omega t) of amplitude A
    reads A at frequency k (0.5 and 0.25 mark period doubling).

    Reference: scipy.signal.windows.hann; F. J. Harris, Proc. IEEE 66 (1978) 51 (windows and
    amplitude correction).
    """
    x = np.asarray(x, dtype=float)
    window = signal.windows.hann(x.size, sym=False)
    amp = np.abs(np.fft.rfft((x - x.mean()) * window)) * 2.0 / window.sum()
    freq = np.fft.rfftfreq(x.size, d=1.0 / samples_per_period)
    return freq, amp


def zero_one_test(phi, n_c=100, seed=0):
    """
    Return the 0-1 test for chaos K: about 0 for regular motion, about 1 for chaos.

    Parameters: ``phi`` a scalar observable sampled once per forcing period (e.g. Poincare z5),
    at least 20 finite samples; ``n_c`` random frequencies c in (pi/5, 4 pi/5), seeded by
    ``seed``.

    Returns K: the median over c of corr(n, D_c(n)), n up to N/10 (NaN for too few or non-finite
    samples, 0 for a constant series). Reliable from a few hundred samples on
    (``regime.ZERO_ONE_MIN_SAMPLES``).

    Reference: G. A. Gottwald, I. Melbourne, Proc. R. Soc. Lond. A 460 (2004) 603-611 (the
    test); G. A. Gottwald, I. Melbourne, SIAM J. Appl. Dyn. Syst. 8 (2009) 129-145
    (correlation method); ChaosTools.jl ``testchaos01``.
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


SETTLE_DRIFT = 0.1
"""The two halves of a non-periodic span agree when the section's mean and spread differ by at
most this fraction of each coordinate's range over the span."""
SETTLE_CONVERGING = 0.5
"""A span still converges onto a periodic orbit when its second half repeats itself (best
period <= max_period) at least twice as closely as its first half."""


def _recurrence(x, scale, max_period):
    """
    Return min over n of median |x_{j+n} - x_j| (inf-norm) / scale: 0 on a period-n orbit.

    The medians run over the same first len(x) - max_period samples for every n.
    """
    m = min(max_period, x.shape[0] // 2)
    if m < 1:
        return np.inf
    return _min_median_gap(np.ascontiguousarray(x), m) / max(scale, 1e-12)


@nb.njit(parallel=True, cache=True)
def _min_median_gap(x, m):
    """
    Return min over n = 1 .. m of median_j |x_{j+n} - x_j| over j < len(x) - m (compiled).

    The shifts n run in parallel (each its own buffer; the minimum is exact in any order): a
    sweep runs this test for every non-periodic lane, on the calling thread between kernel calls.
    """
    length = x.shape[0] - m
    medians = np.empty(m)
    for i in nb.prange(m):
        n = i + 1
        gaps = np.empty(length)
        for j in range(length):                 # _shift_gap(x, n, j, 1), written out: the
            gap = 0.0                           # call per sample cost 3x the whole test
            for d in range(x.shape[1]):
                v = abs(x[j + n, d] - x[j, d])
                if not v <= gap:
                    gap = v if v == v else np.inf
            gaps[j] = gap
        medians[i] = np.median(gaps)
    return medians.min()


@nb.njit(cache=True)
def _mean_std(x, d, lo, hi):
    """Return the mean and standard deviation (two passes, ddof 0) of x[lo:hi, d]."""
    n = hi - lo
    total = 0.0
    for j in range(lo, hi):
        total += x[j, d]
    mean = total / n
    dev = 0.0
    for j in range(lo, hi):
        dev += (x[j, d] - mean) ** 2
    return mean, math.sqrt(dev / n)


@nb.njit(cache=True)
def _halves_drift(x):
    """
    Return max over columns of max(|mean_1 - mean_2|, |std_1 - std_2|) / range (compiled).

    The two halves of x (the second one row longer for an odd length), each column's range
    over the whole of x (at least 1e-12): the stationarity check of ``settle_test``.
    """
    half = x.shape[0] // 2
    drift = 0.0
    for d in range(x.shape[1]):
        lo, hi = np.inf, -np.inf
        for j in range(x.shape[0]):
            lo, hi = min(lo, x[j, d]), max(hi, x[j, d])
        m1, s1 = _mean_std(x, d, 0, half)
        m2, s2 = _mean_std(x, d, half, x.shape[0])
        drift = max(drift, max(abs(m1 - m2), abs(s1 - s2)) / max(hi - lo, 1e-12))
    return drift


def settle_test(section, scale, chunk, stationary_span, rtol=DEFAULT_PERIOD_RTOL,
                max_period=MAX_PERIOD):
    """
    Decide whether a trajectory has settled on its attractor from its recent Poincare section.

    Parameters: ``section`` (n, d) the most recent Poincare samples (e.g. (z5, z6), one per
    forcing period, oldest first); ``scale`` the z5 extent over the last ``chunk`` periods;
    ``stationary_span`` how many periods a non-periodic section must have been watched;
    ``rtol``, ``max_period`` those of ``detect_period``.

    Returns (settled, why). The test, in order:

    1. the last ``chunk`` samples repeat with a period n <= max_period (``detect_period``):
       settled, periodic.
    2. fewer than ``stationary_span`` samples: not settled yet (a non-periodic attractor is
       accepted only after that long: the seed's chaotic transients last up to ~2400 periods
       and look like chaos meanwhile).
    3. over the last ``stationary_span`` samples the second half recurs (best n <= max_period,
       median gap) at most SETTLE_CONVERGING times as far as the first half: still converging
       onto a periodic orbit (e.g. at the bearing modes' slow decay), not settled.
    4. the two halves agree in distribution (mean and standard deviation of each coordinate
       within SETTLE_DRIFT of its range): settled, a non-periodic attractor; else drifting.

    A chaotic transient longer than the span that resembles an attractor cannot be told from it:
    the test is a necessary condition, reported with the number of periods it took.

    Reference: the project's own test (no standard one decides the end of a chaotic transient);
    the recurrence measure is that of ``detect_period``, the stationarity check a two-sample
    comparison of the halves.
    """
    x = np.asarray(section, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if not np.all(np.isfinite(x)):
        return False, 'non-finite state'
    period = detect_period(x[-chunk:], scale, rtol, max_period)
    if period is not None:
        return True, f'period {period}'
    if x.shape[0] < stationary_span:
        return False, f'non-periodic for {x.shape[0]} periods (< {stationary_span})'
    x = x[-stationary_span:]
    half = x.shape[0] // 2
    first, second = x[:half], x[half:]
    r1, r2 = _recurrence(first, scale, max_period), _recurrence(second, scale, max_period)
    if r2 <= SETTLE_CONVERGING * r1:
        return False, f'converging (recurrence {r1:.2g} -> {r2:.2g})'
    drift = _halves_drift(np.ascontiguousarray(x))
    if drift <= SETTLE_DRIFT:
        return True, f'non-periodic and stationary over {x.shape[0]} periods'
    return False, f'drifting ({drift:.2g} of the range)'

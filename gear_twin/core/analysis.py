"""
Signal-level indicators: Poincare period, spectrum, 0-1 test, laminar (near-periodic) phases.

Inputs are nondimensional samples; frequencies are returned as multiples of the forcing frequency
omega (0.5 and 0.25 mark period doubling). None of this knows about the gear model.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple, Optional

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import fft as sp_fft, signal

DEFAULT_PERIOD_RTOL = 1e-3
"""Poincare points n periods apart must agree to this fraction of the attractor's z5 extent."""
MAX_PERIOD = 32


def detect_period(section: ArrayLike, scale: float, rtol: float = DEFAULT_PERIOD_RTOL,
                  max_period: int = MAX_PERIOD) -> Optional[int]:
    """
    Return the Poincare period: the smallest n <= max_period with x_{j+n} = x_j to tolerance.

    Parameters
    ----------
    section : array_like, shape (n_samples, d) or (n_samples,)
        Poincare samples, one per forcing period, oldest first (a 1-D section is one
        coordinate).
    scale : float
        The attractor's size in the samples' unit (e.g. the z5 peak-to-peak range, in b_c).
    rtol : float, optional
        The tolerance as a fraction of ``scale``.
    max_period : int, optional
        The longest period tested, in forcing periods.

    Returns
    -------
    int or None
        n with |x_{j+n} - x_j| <= rtol * scale for every sample (inf-norm), or None (also for
        non-finite samples). Period n needs at least 2 n samples.

    References
    ----------
    The stroboscopic (Poincare) map of a periodically forced system, e.g. T. S. Parker,
    L. O. Chua, Practical Numerical Algorithms for Chaotic Systems (1989), ch. 3;
    ChaosTools.jl ``orbitdiagram``.

    """
    if not math.isfinite(scale):
        return None
    # A period n is accepted only where every pair (x_j, x_{j+n}) agrees, and with at least 2 n
    # samples every sample is in a pair: a non-finite one fails them all (no separate check).
    return _first_period(_as_2d(section), rtol * max(scale, 1e-12), int(max_period)) or None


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
    and settle check (numpy's per-call overhead would dominate there); max and abs are exact, so
    the result is that of the array expression ``abs(x[n:] - x[:-n]).max() <= tol``.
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


def detect_periods(sections: ArrayLike, scales: ArrayLike, rtol: float = DEFAULT_PERIOD_RTOL,
                   max_period: int = MAX_PERIOD) -> NDArray[np.int64]:
    """
    Return ``detect_period`` of many sections at once.

    Parameters
    ----------
    sections : array_like, shape (L, n, d)
        Poincare samples of L trajectories, one per forcing period.
    scales : array_like, shape (L,)
        Their extents, in the samples' unit.
    rtol, max_period
        As in ``detect_period``.

    Returns
    -------
    ndarray of int64, shape (L,)
        The periods in forcing periods, 0 where ``detect_period`` gives None.

    References
    ----------
    As ``detect_period`` (Parker & Chua 1989, ch. 3: period of the stroboscopic map).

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


def laminar_mask(section: ArrayLike, scale: float, rtol: float = LAMINAR_RTOL,
                 max_period: int = LAMINAR_MAX_PERIOD) -> NDArray[np.bool_]:
    """
    Return per sample whether the orbit nearly repeats itself with some period <= max_period.

    Parameters
    ----------
    section : array_like, shape (n, d) or (n,)
        Poincare samples, one per forcing period, oldest first.
    scale : float
        The attractor's size, in the samples' unit.
    rtol : float, optional
        The (loose) tolerance as a fraction of ``scale``.
    max_period : int, optional
        The longest period tried, in forcing periods.

    Returns
    -------
    ndarray of bool, shape (n,)
        True where |x_j - x_{j-n}| <= rtol * scale for some n (the first ``max_period``
        samples are compared with the periods their history allows). Used to find the
        near-periodic (laminar) stretches of intermittent chaos.

    References
    ----------
    Y. Pomeau, P. Manneville, Commun. Math. Phys. 74 (1980) 189 (laminar phases of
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
def section_summary(x: NDArray[np.float64], period_tol: float, max_period: int,
                    laminar_tol: float, laminar_max_period: int) -> tuple[int, float, float]:
    """
    Return (period or 0, laminar fraction, mean laminar run) of a section, compiled.

    ``detect_period`` (0 for none; also for non-finite samples), then the fraction of
    ``laminar_mask`` and the mean of its ``run_lengths`` (0 without runs), in one call: the
    monitor classifies hundreds of windows per second. Same tests, same numbers.

    Parameters
    ----------
    x : ndarray of float64, shape (n, d), C-contiguous
        Poincare samples, one per forcing period, oldest first.
    period_tol : float
        The period test's absolute tolerance (``rtol * scale`` of ``detect_period``).
    max_period : int
        The longest period tested, in forcing periods.
    laminar_tol : float
        The laminar test's absolute tolerance (``rtol * scale`` of ``laminar_mask``).
    laminar_max_period : int
        The laminar test's longest period, in forcing periods.

    Returns
    -------
    period : int
        The Poincare period in forcing periods, 0 for none.
    laminar_fraction : float
        The fraction of samples in ``laminar_mask`` (0 for no samples).
    mean_laminar_run : float
        The mean laminar run, in forcing periods (0 without runs).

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


def run_lengths(mask: ArrayLike) -> NDArray[np.intp]:
    """
    Return the lengths of the runs of True in a boolean sequence (an int array).

    Parameters
    ----------
    mask : array_like of bool, shape (n,)
        E.g. ``laminar_mask``'s (one entry per forcing period).

    Returns
    -------
    ndarray of int, shape (n_runs,)
        The lengths, in samples, of the maximal runs of True, in order.

    References
    ----------
    The laminar-phase length statistics of intermittency, Y. Pomeau, P. Manneville,
    Commun. Math. Phys. 74 (1980) 189.

    Examples
    --------
    >>> run_lengths([True, True, False, True]).tolist()
    [2, 1]

    """
    padded = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return edges[1::2] - edges[::2]


def spectrum(x: ArrayLike,
             samples_per_period: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Return the one-sided amplitude spectrum of x (Hann window, mean removed).

    Parameters
    ----------
    x : array_like, shape (n,)
        The series (any unit; the amplitude has the same), covering whole forcing periods
        sampled ``samples_per_period`` times each (the bins then fall on multiples of omega / P,
        P the number of periods).
    samples_per_period : float
        Samples per forcing period.

    Returns
    -------
    freq : ndarray, shape (n // 2 + 1,)
        Frequency in multiples of the forcing frequency omega.
    amp : ndarray, shape (n // 2 + 1,)
        Amplitude, in the unit of ``x``: a line cos(k omega t) of amplitude A reads A at
        frequency k (0.5 and 0.25 mark period doubling).

    References
    ----------
    scipy.signal.windows.hann; F. J. Harris, Proc. IEEE 66 (1978) 51 (windows and amplitude
    correction).

    """
    x = np.asarray(x, dtype=float)
    window = _hann(x.size)
    amp = np.abs(np.fft.rfft((x - x.mean()) * window)) * 2.0 / window.sum()
    freq = np.fft.rfftfreq(x.size, d=1.0 / samples_per_period)
    return freq, amp


@functools.lru_cache(maxsize=8)
def _hann(n):
    """Return the periodic Hann window of n samples (read-only: shared by every call)."""
    window = signal.windows.hann(n, sym=False)
    window.flags.writeable = False
    return window


def zero_one_test(phi: ArrayLike, n_c: int = 100, seed: int = 0) -> float:
    """
    Return the 0-1 test for chaos K: about 0 for regular motion, about 1 for chaos.

    Parameters
    ----------
    phi : array_like, shape (N,)
        A scalar observable sampled once per forcing period (e.g. Poincare z5, in b_c), at
        least 20 finite samples.
    n_c : int, optional
        How many random frequencies c in (pi/5, 4 pi/5) are used.
    seed : int, optional
        Seed of the frequencies' generator (``numpy.random.default_rng``).

    Returns
    -------
    float
        K: the median over c of corr(n, D_c(n)), n up to N/10 (NaN for too few or non-finite
        samples, 0 for a constant series). Reliable from a few hundred samples on
        (``regime.ZERO_ONE_MIN_SAMPLES``).

    References
    ----------
    G. A. Gottwald, I. Melbourne, Proc. R. Soc. Lond. A 460 (2004) 603-611 (the test);
    G. A. Gottwald, I. Melbourne, SIAM J. Appl. Dyn. Syst. 8 (2009) 129-145 (correlation
    method); ChaosTools.jl ``testchaos01``.

    """
    phi = np.asarray(phi, dtype=float)
    N = phi.size
    if N < 20 or not np.all(np.isfinite(phi)):
        return float('nan')
    if np.ptp(phi) == 0.0:
        return 0.0
    f = _zero_one_factors(n_c, seed, N)
    n_cut = f.lags.size
    padded = sp_fft.next_fast_len(N + n_cut, real=True)
    M = _shift_square_sums(*_translations(phi, f.cos_cj, f.sin_cj, padded), n_cut) / (N - f.lags)
    D = M - phi.mean() ** 2 * f.oscillation / f.oscillation_scale
    Dc = D - D.mean(axis=1, keepdims=True)
    denom = np.sqrt(f.lag_spread * (Dc ** 2).sum(axis=1))
    K = np.where(denom > 0, (Dc * f.centred_lags).sum(axis=1) / np.where(denom > 0, denom, 1.0),
                 0.0)
    return float(np.median(K))


class _ZeroOneFactors(NamedTuple):
    """What the 0-1 test's K takes from (n_c, seed, N) alone (``_zero_one_factors``)."""

    cos_cj: NDArray[np.float64]             # (n_c, N): cos(c j), j = 1 .. N
    sin_cj: NDArray[np.float64]             # (n_c, N): sin(c j)
    lags: NDArray[np.int64]                 # (n_cut,): n = 1 .. n_cut, n_cut = max(N // 10, 3)
    oscillation: NDArray[np.float64]        # (n_c, n_cut): 1 - cos(c n)
    oscillation_scale: NDArray[np.float64]  # (n_c, 1): 1 - cos(c)
    centred_lags: NDArray[np.float64]       # (n_cut,): n - mean(n)
    lag_spread: float                       # sum of centred_lags ** 2


@functools.lru_cache(maxsize=4)
def _zero_one_factors(n_c, seed, N):
    """
    Return the 0-1 test's factors that do not depend on the series (``zero_one_test``).

    A sweep tests hundreds of series of one length with the same frequencies; the numbers are
    those computed afresh (the same operations). Read-only arrays (shared by every call).
    """
    c = np.random.default_rng(seed).uniform(np.pi / 5, 4 * np.pi / 5, n_c)
    # exp(i c j) for j = 1 .. N as running products of exp(i c) (rounding ~N eps, 1e-13 here).
    rotation = np.cumprod(np.repeat(np.exp(1j * c)[:, None], N, axis=1), axis=1)
    ns = np.arange(1, max(N // 10, 3) + 1)
    oscillation = 1 - np.cos(np.outer(c, ns))
    scale = (1 - np.cos(c))[:, None]
    nc = ns - ns.mean()
    cos_cj, sin_cj = np.ascontiguousarray(rotation.real), np.ascontiguousarray(rotation.imag)
    for a in (cos_cj, sin_cj, ns, oscillation, scale, nc):
        a.flags.writeable = False
    return _ZeroOneFactors(cos_cj, sin_cj, ns, oscillation, scale, nc, float((nc ** 2).sum()))


@nb.njit(cache=True)
def _translations(phi, cos_cj, sin_cj, padded):
    """
    Return the 0-1 test's translation variables and their running squared norms (compiled).

    p (m, padded), q (m, padded): p_j = sum_{k <= j} phi_k cos(c k), q_j likewise with sin,
    for each of the m frequencies c (the rows of cos_cj, sin_cj, (m, N)), zero from j = N on
    (the FFT's padding, written here instead of copied there); sq (m, N + 1): sq_j =
    sum_{k < j} p_k^2 + q_k^2. One pass over the rows (numpy's cumsums and squares make six).
    """
    m, N = cos_cj.shape
    p, q = np.zeros((m, padded)), np.zeros((m, padded))
    sq = np.empty((m, N + 1))
    for i in range(m):
        a = b = s = 0.0
        sq[i, 0] = 0.0
        for j in range(N):
            a += phi[j] * cos_cj[i, j]
            b += phi[j] * sin_cj[i, j]
            p[i, j], q[i, j] = a, b
            s += a * a + b * b
            sq[i, j + 1] = s
    return p, q, sq


def _shift_square_sums(p, q, sq, n_cut):
    """
    Return sum_j |z[:, j + n] - z[:, j]|^2 over j < N - n, for n = 1 .. n_cut, shape (m, n_cut).

    z = p + i q, the 0-1 test's translation variables zero-padded to at least N + n_cut
    samples, real arrays (m, padded); sq (m, N + 1) the running sums of |z|^2 from 0
    (``_translations``). The lagged products Re z_{j+n} conj(z_j) = p_{j+n} p_j + q_{j+n} q_j
    are the autocorrelations of p and q, from one real FFT of each (the direct sums cost n_cut
    passes over the rows). The padding is enough for the lags up to n_cut: a wrapped term
    pairs z_j with j >= N, zero.
    """
    N = sq.shape[1] - 1
    fp, fq = sp_fft.rfft(p, axis=1), sp_fft.rfft(q, axis=1)
    power = fp.real ** 2 + fp.imag ** 2 + fq.real ** 2 + fq.imag ** 2
    lagged = sp_fft.irfft(power, p.shape[1], axis=1)[:, 1:n_cut + 1]
    ns = np.arange(1, n_cut + 1)
    head = sq[:, N - ns]                      # sum_{j < N - n} |z_j|^2
    tail = sq[:, N:N + 1] - sq[:, ns]         # sum_{j >= n} |z_j|^2
    return head + tail - 2.0 * lagged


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
        for j in range(length):                 # _shift_gap(x, n, j, 1), written out: a
            gap = 0.0                           # call per sample dominates the test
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


def settle_test(section: ArrayLike, scale: float, chunk: int, stationary_span: int,
                rtol: float = DEFAULT_PERIOD_RTOL,
                max_period: int = MAX_PERIOD) -> tuple[bool, str]:
    """
    Decide whether a trajectory has settled on its attractor from its recent Poincare section.

    Parameters
    ----------
    section : array_like, shape (n, d) or (n,)
        The most recent Poincare samples (e.g. (z5, z6) in b_c), one per forcing period,
        oldest first.
    scale : float
        The z5 extent over the last ``chunk`` periods, in b_c.
    chunk : int
        How many of the last samples the period test reads, in forcing periods.
    stationary_span : int
        How many forcing periods a non-periodic section must have been watched.
    rtol, max_period
        Those of ``detect_period``.

    Returns
    -------
    settled : bool
        Whether the trajectory is taken to have settled.
    why : str
        One line saying which step of the test decided.

    Notes
    -----
    The test, in order:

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

    References
    ----------
    The project's own test (no standard one decides the end of a chaotic transient); the
    recurrence measure is that of ``detect_period``, the stationarity check a two-sample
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


def line_fraction(x: ArrayLike, lines: int = 16) -> tuple[float, float]:
    """
    Return how much of a series' spectrum lies in its strongest lines, and the strongest one.

    Parameters
    ----------
    x : array_like, shape (n,)
        A series sampled once per forcing period (e.g. Poincare z5, in b_c), n >= 64.
    lines : int, optional
        How many of the strongest spectral lines are counted (each with its two neighbouring
        bins: the Hann window spreads a line over three).

    Returns
    -------
    fraction : float
        Power in the ``lines`` strongest peaks (and their neighbours) / all power, mean
        removed: near 1 for a discrete spectrum (a periodic or quasi-periodic series, the
        section of a torus: lines at k rho mod 1), well below for a broadband (chaotic) one.
        NaN for fewer than 64 or non-finite samples; 1 for a constant series.
    frequency : float
        The strongest line's frequency in cycles per forcing period, in [0, 0.5] (a torus'
        rotation number rho, or 1 - rho).

    References
    ----------
    The spectral signature of quasi-periodic motion (discrete lines at combinations of two
    incommensurate frequencies): T. S. Parker, L. O. Chua, Practical Numerical Algorithms for
    Chaotic Systems (1989), ch. 6; ``spectrum`` for the window.

    """
    x = np.asarray(x, dtype=float)
    if x.size < 64 or not np.all(np.isfinite(x)):
        return float('nan'), float('nan')
    freq, amp = spectrum(x, 1.0)
    power = amp ** 2
    total = power[1:].sum()
    if not total > 0:
        return 1.0, 0.0
    peaks = np.flatnonzero((power[1:-1] >= power[:-2]) & (power[1:-1] >= power[2:])) + 1
    top = peaks[np.argsort(power[peaks])[::-1][:lines]]
    keep = np.zeros(power.size, bool)
    for k in top:
        keep[max(k - 1, 1):k + 2] = True
    best = top[0] if top.size else 1
    return float(power[keep].sum() / total), float(freq[best])

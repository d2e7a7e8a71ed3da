"""
The regime of a measured channel alone (no model): periodic n, quasi-periodic, chaotic, noise.

Input: one fixed-rate channel (a bearing acceleration or the transmission error,
``geometry.MEASURED_CHANNELS``) and its mesh phase (``order_tracking``). Every decision is a
hypothesis test at level ``alpha`` whose null distribution comes from the data (their noise or
their surrogates), never a tolerance fixed as a fraction of the range:

1. **Signal.** A waveform locked to the mesh phase: the least-squares Fourier series in the
   phase theta = phase mod 2 pi (``harmonics`` terms) against a constant, an F-test under
   white noise (``p_signal``). Without one and with white samples (``whiteness_p``), the
   window is ``noise``.
2. **Period n** (n = 1 .. ``max_period``): the channel as n waveforms, one per cycle number
   mod n, each a Fourier series in theta fitted to its cycles' raw samples (the cycles
   sample theta at drifting positions, so harmonics above the sampling's Nyquist rate are
   resolved), with as many terms as the data resolve (``period_residual``: ``harmonics``
   first, HARMONIC_BLOCK more while they are significant). On a period-n orbit the residual
   is the sensor noise, white in time; on any other motion it holds the orbit's deviation,
   smooth in time: the residual's lag-1 autocorrelation rho_1 against its white-noise
   distribution N(0, 1/N) (one-sided, ``p_period[n]``) is the period test, its tolerance the
   noise itself. The first n with p >= alpha is the period. Assumes noise white at the
   sample rate (an anti-alias filter close to the sample rate's Nyquist frequency colours it:
   whiten first).
3. **Non-periodic.** On once-per-cycle points (default: cycle snapshots, the channel at
   SNAPSHOT_POINTS phases 2 pi (k + j / SNAPSHOT_POINTS) of cycle k by
   ``order_tracking.resample_angle``, a function of the state at the cycle's start; or a
   delay-embedded scalar series, ``cycle_projection`` or the point section at phase 2 pi k;
   the first ``fft_rows`` of them, a length the FFT is fast on), three statistics with rank
   p-values (1 + #resamples at least as extreme) / (resamples + 1):

   - determinism: the nearest-neighbour one-step prediction error against ``surrogates``
     iterated amplitude-adjusted Fourier transform surrogates (IAAFT: the same values and
     nearly the same spectrum, a linear Gaussian process seen through a static map;
     Schreiber & Schmitz, Phys. Rev. Lett. 77 (1996) 635) (``p_det``, smaller in the data);
   - divergence: Rosenstein's mean log divergence of nearest neighbours against the steps,
     its scaling region found on the curve (``scaling_region``: from the first step up to
     where the curve has risen by ``SCALING_RISE`` of its way to its plateau), the slope
     there the exponent per forcing period; its significance (slope > 0) by a moving-block
     bootstrap over the reference points (``p_div``). Not against the surrogates: a linear
     process with the data's spectrum diverges too (its neighbours are no closer than noise
     makes them) and faster than the seed's chaos, so the exponent does not separate them;
     the determinism test does;
   - the 0-1 test K (``analysis.zero_one_test``) against the IAAFT surrogates: regular motion
     near 0, chaos and noise near 1 (``p_regular``: K smaller in the data).

   ``chaotic``: deterministic and divergent, p_det < alpha and p_div < alpha with a positive
   exponent (whatever K: on a bearing acceleration's section K of the seed's chaos is often
   below 1/2). Else ``quasi-periodic``: deterministic and regular (p_det, p_regular < alpha,
   K < 1/2). Otherwise ``undecided`` (a coloured process without determinism included).

Confidence: 1 - the largest p-value of the rejections the label rests on (periodic n: the
signal and every period below n; chaotic: determinism and divergence; quasi-periodic:
determinism and regularity); ``noise`` and ``undecided`` rest on no rejection: 1 - alpha and 0.

Written here, not taken from a library: nolds' ``lyap_r`` (compared side by side in
bench/bench_measured.py) fits over a fixed trajectory length and has no significance; the
IAAFT (20 lines of numpy, vectorised over the surrogates) is also in neurokit2 and pyunicorn,
not added as dependencies for it and not compared here; the period test on raw samples in the
angle domain has no library equivalent.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import fft as sp_fft
from scipy.linalg import cho_factor, cho_solve, cholesky, solve_triangular

from .analysis import zero_one_test
from .lyapunov import nearest_neighbours
from .order_tracking import check_phase, resample_angle, sample_at, section_times, TWO_PI

LABELS = ('periodic', 'quasi-periodic', 'chaotic', 'noise', 'undecided')
ALPHA = 0.01
"""Level of every test: "chaotic" is deterministic and divergent with p < 0.01."""
SURROGATES = 199
"""IAAFT surrogates per window: the smallest rank p-value is 1 / 200 = 0.005 < ALPHA."""
HARMONICS = 24
"""Fourier terms of each phase-locked waveform, and the first count of the period test's (the
transmission error's harmonics fall as k^-3, a bearing acceleration's as k^-2: at 24 below
40 dB of the fundamental)."""
HARMONIC_BLOCK = 8
"""Terms the period test adds at a time while they are significant (``period_residual``)."""
RESOLVED = 1e-6
"""Smallest pivot of the normal equations' Cholesky factor, relative to the largest, of terms
the sampled phases resolve (a speed commensurate with the sample rate samples few phases)."""
MAX_HARMONICS = 96
"""Most terms of a period-n waveform (on bench_measured's records the bearing acceleration's
periodic windows at 40 dB take 24-96, 96 at omega 2.634's period-2; the transmission error's
24-72)."""
MAX_PERIOD = 8
"""Longest period tested (in forcing periods)."""
SNAPSHOT_POINTS = 16
"""Points per cycle of a cycle snapshot (the channel at phases 2 pi (k + j / 16)): with the
channel's own dynamics over a cycle they determine the state at the cycle's start better than
delays of a single section point. About the raw samples per cycle of a 102.4 kS/s DAQ on the
seed (17-24). Compared on gear 1's bearing acceleration, the benchmark's noise and two other
draws (``bench/bench_snapshot_points.py``, 90 windows each): at 20 dB 4 points read
87.8-88.9 % (the determinism of 7-10 of the 51 chaotic windows not significant), 8 points
95.6-96.7 %, 16 points 95.6-96.7 %; at 40 dB 94.4-96.7 %, 94.4-95.6 % and 95.6-96.7 %; no
chaotic label on a periodic window in any. A non-periodic window costs about 3 times the 4
points' CPU (1.2 s against 0.4 s)."""
EMB_DIM = 3
"""Delay coordinates of the section series (a section of the seed's attractors is 1-2
dimensional)."""
MIN_TSEP = 2
"""Nearest neighbours at least this many cycles apart in the divergence and prediction."""
DIVERGENCE_STEPS = 16
"""Cycles over which the divergence curve is followed."""
SCALING_RISE = 0.7
"""The scaling region ends where the divergence curve has risen by this fraction of its way
from the first step to the saturation level (beyond, the pairs fill the attractor)."""
BOOTSTRAP = 199
"""Bootstrap resamples of the divergence slope (smallest p-value 0.005)."""
BOOTSTRAP_BLOCK = 20
"""Cycles per bootstrap block (longer than the divergence curve's steps)."""
MIN_CYCLES = 100
"""Fewest whole mesh cycles in a window."""
IAAFT_ITERATIONS = 30
"""IAAFT iterations (the spectrum's mismatch stops falling after 10-20 on these series)."""
ZERO_ONE_FREQUENCIES = 25
"""Frequencies c of the 0-1 test, in the data and in each surrogate alike."""


@dataclass
class MeasuredRegime:
    """
    The regime of one window of a measured channel (module docstring for each field's test).

    ``label`` one of ``LABELS``; ``period`` n for ``periodic`` (else 0); ``confidence`` in
    [0, 1]; ``reason`` a sentence when the window could not be read (bad input) or is
    undecided; p-values in [0, 1] (NaN: not computed); ``period_harmonics`` the Fourier terms
    of each period test's waveforms (``period_residual``); ``lle_per_cycle`` the time-series
    exponent per forcing period (NaN: no scaling region); ``scaling`` the region's first and
    last step; ``k01`` the 0-1 test's K; ``cycles`` the whole mesh cycles read.
    """

    label: str
    period: int = 0
    confidence: float = 0.0
    reason: str = ''
    p_signal: float = math.nan
    p_period: dict = field(default_factory=dict)
    period_harmonics: dict = field(default_factory=dict)
    p_det: float = math.nan
    p_div: float = math.nan
    p_regular: float = math.nan
    lle_per_cycle: float = math.nan
    scaling: tuple = (0, 0)
    k01: float = math.nan
    cycles: int = 0

    @property
    def name(self) -> str:
        """Return the label with the period ('period-2', 'chaotic', ...)."""
        return f'period-{self.period}' if self.label == 'periodic' else self.label


# -- phase-locked waveforms --------------------------------------------------------------------

def _harmonics(theta, first, last):
    """Return cos k theta, sin k theta (k = first .. last) in turn (N, 2 (last + 1 - first))."""
    arg = theta[:, None] * np.arange(first, last + 1)[None, :]
    out = np.empty((theta.size, 2 * arg.shape[1]))
    out[:, 0::2] = np.cos(arg)
    out[:, 1::2] = np.sin(arg)
    return out


def _basis(theta, harmonics):
    """Return the Fourier terms (N, 2 harmonics + 1): 1, cos theta, sin theta, cos 2 theta, ..."""
    return np.concatenate([np.ones((theta.size, 1)), _harmonics(theta, 1, harmonics)], axis=1)


def _least_squares(B, y):
    """
    Return the least-squares coefficients (p,) of ``y`` (N,) on the columns of ``B`` (N, p).

    The normal equations by Cholesky: a Fourier basis at the cycles' drifting sample phases is
    near-orthogonal (condition number 1.4-1.5 on bench_measured's windows at 48 harmonics, so
    squaring it loses nothing), and numpy's lstsq (an SVD) costs 7-12 times as much on
    (8000, 49) and (8000, 97); lstsq where the equations are short of samples or singular.
    """
    if B.shape[0] >= 2 * B.shape[1]:
        try:
            factor = cho_factor(B.T @ B, check_finite=False)
            return cho_solve(factor, B.T @ y, check_finite=False)
        except np.linalg.LinAlgError:
            pass
    return np.linalg.lstsq(B, y, rcond=None)[0]


def fold_residual(theta: NDArray[np.float64], cycle: NDArray[np.intp], x: NDArray[np.float64],
                  n: int, harmonics: int = HARMONICS,
                  basis: Optional[NDArray[np.float64]] = None) -> NDArray[np.float64]:
    """
    Return x less its period-n waveforms (n,) -> residual (N,), in the samples' order.

    ``theta`` (N,) phase within the cycle (rad), ``cycle`` (N,) cycle numbers, ``x`` (N,).
    Each class cycle mod n gets its own least-squares Fourier series of ``harmonics`` terms;
    ``basis`` (N, 2 harmonics + 1): those terms at ``theta`` when the caller has them.
    """
    B = _basis(theta, harmonics) if basis is None else basis
    res = np.empty_like(x)
    for r in range(n):
        m = (cycle % n) == r
        res[m] = x[m] - B[m] @ _least_squares(B[m], x[m])
    return res


def period_residual(theta: NDArray[np.float64], cycle: NDArray[np.intp], x: NDArray[np.float64],
                    n: int, harmonics: int = HARMONICS, max_harmonics: int = MAX_HARMONICS,
                    alpha: float = ALPHA, basis: Optional[NDArray[np.float64]] = None
                    ) -> tuple[NDArray[np.float64], int]:
    """
    Return (x less its period-n waveforms (N,), their Fourier terms): as many as x resolves.

    Arguments as ``fold_residual``. Starting at ``harmonics`` terms, HARMONIC_BLOCK more are
    taken while they are significant: the F-test of the nested least-squares fits (the n
    classes' residual sums of squares with and without the block; 2 n HARMONIC_BLOCK and
    N - n (2 H + 1) degrees of freedom, H the terms with the block) at ``alpha``, up to
    ``max_harmonics``, while each class has at least twice the terms' samples and the sampled
    phases resolve the terms (RESOLVED). Why: a term left out of the fit stays in the
    residual, where in sample time the cycle's harmonic k aliases to the frequency
    k f_mesh / f_s mod 1: a slow drift (lag-1 autocorrelation positive, the period rejected)
    or a sign flip (negative, the period accepted) by where that falls. With a fixed count
    the period-2 p-value of a bearing acceleration's period-2 windows at 40 dB swung between
    0 and 1 as the count went from 16 to 64 (docs/measured_regime.md).

    One Cholesky factor per class serves both fits of a block (the factor of a leading block
    of the normal equations is the leading block of the factor): with L L^T = B^T B and
    L w = B^T x, the residual sum of squares of the first p terms is x.x - sum_(i < p) w_i^2.
    ``basis``: ``_basis(theta, h)`` for any h, when the caller has it (the terms it lacks are
    computed here).
    """
    from scipy.stats import f as f_dist
    classes = [np.flatnonzero((cycle % n) == r) for r in range(n)]
    smallest = min(c.size for c in classes)
    top = max(harmonics, min(max_harmonics, (smallest // 2 - 1) // 2))
    B = basis if basis is not None and basis.shape[1] >= 2 * harmonics + 1 \
        else _basis(theta, harmonics)
    if top == harmonics:
        return fold_residual(theta, cycle, x, n, harmonics, B[:, :2 * harmonics + 1]), harmonics

    sums = [float(np.dot(x[c], x[c])) for c in classes]
    first = [B[c, :2 * harmonics + 1] for c in classes]
    gram = [Bc.T @ Bc for Bc in first]
    proj = [Bc.T @ x[c] for Bc, c in zip(first, classes)]

    def widen(h):
        """Take the terms up to h into B and the normal equations; return their factors."""
        nonlocal B
        have = (B.shape[1] - 1) // 2
        if have < h:
            B = np.concatenate([B, _harmonics(theta, have + 1, h)], axis=1)
        for i, c in enumerate(classes):
            if gram[i].shape[0] < 2 * h + 1:
                Bc, added = B[c, :2 * h + 1], B[c, gram[i].shape[0]:2 * h + 1]
                cross = Bc.T @ added
                gram[i] = np.block([[gram[i], cross[:-added.shape[1]]], [cross.T]])
                proj[i] = np.concatenate([proj[i], added.T @ x[c]])
        out = []
        for G, v in zip(gram, proj):
            L = cholesky(G[:2 * h + 1, :2 * h + 1], lower=True, check_finite=False)
            d = np.abs(L.diagonal())
            if not d.min() > RESOLVED * d.max():
                raise np.linalg.LinAlgError('the terms are not resolved')
            out.append((L, solve_triangular(L, v[:2 * h + 1], lower=True, check_finite=False)))
        return out

    def rss(fac, h):
        return sum(float(xx - np.dot(w[:2 * h + 1], w[:2 * h + 1]))
                   for xx, (_, w) in zip(sums, fac))

    h, fac = harmonics, None
    while h < top:
        more = min(top, h + HARMONIC_BLOCK)
        try:
            wider = widen(more)
        except np.linalg.LinAlgError:       # the phases sampled resolve no more terms
            break
        r0, r1 = rss(wider, h), rss(wider, more)
        dof1, dof2 = 2 * n * (more - h), x.size - n * (2 * more + 1)
        if not (r1 > 0 and f_dist.sf(((r0 - r1) / dof1) / (r1 / dof2), dof1, dof2) < alpha):
            fac = wider
            break
        h, fac = more, wider
    if fac is None:
        return fold_residual(theta, cycle, x, n, harmonics, B[:, :2 * harmonics + 1]), harmonics
    res = np.empty_like(x)
    cols = 2 * h + 1
    for c, (L, w) in zip(classes, fac):
        coef = solve_triangular(L[:cols, :cols].T, w[:cols], lower=False, check_finite=False)
        res[c] = x[c] - B[c, :cols] @ coef
    return res, h


def whiteness_p(residual: NDArray[np.float64]) -> float:
    """
    Return the one-sided p-value of the lag-1 autocorrelation of ``residual`` (N,) under white.

    rho_1 = sum r_i r_(i+1) / sum r_i^2, about N(0, 1/N) for white noise; a smooth
    deterministic part makes it positive.
    """
    from scipy.stats import norm
    r = residual - residual.mean()
    ss = float(np.dot(r, r))
    if ss == 0.0:
        return 1.0
    rho = float(np.dot(r[:-1], r[1:])) / ss
    return float(norm.sf(rho * math.sqrt(r.size)))


def signal_p(theta: NDArray[np.float64], x: NDArray[np.float64],
             harmonics: int = HARMONICS, basis: Optional[NDArray[np.float64]] = None) -> float:
    """Return the F-test p-value of a phase-locked waveform in ``x`` against a constant."""
    from scipy.stats import f as f_dist
    res1 = fold_residual(theta, np.zeros(theta.size, np.intp), x, 1, harmonics, basis)
    rss1 = float(np.dot(res1, res1))
    rss0 = float(np.sum((x - x.mean()) ** 2))
    dof1, dof2 = 2 * harmonics, x.size - 2 * harmonics - 1
    if rss1 <= 0.0:
        return 0.0 if rss0 > 0 else 1.0
    stat = ((rss0 - rss1) / dof1) / (rss1 / dof2)
    return float(f_dist.sf(stat, dof1, dof2))


def cycle_projection(theta: NDArray[np.float64], cycle: NDArray[np.intp], x: NDArray[np.float64],
                     harmonics: int = HARMONICS) -> NDArray[np.float64]:
    """
    Return each whole cycle's projection on the window's mean waveform (K,): a section series.

    s_k = sum_i (x_i - xbar) g(theta_i) / sum_i g(theta_i)^2 over the samples of cycle k, g
    the window's period-1 waveform (``fold_residual``'s fit) less its mean: a linear
    functional of the cycle's trajectory, so a function of the state at the cycle's start
    like a point section, with the noise of one sample averaged over the cycle's (about
    1 / sqrt(samples per cycle) of a point section's). The first and last (partial) cycles
    are left out.
    """
    xc = x - x.mean()
    g = xc - fold_residual(theta, np.zeros(theta.size, np.intp), xc, 1, harmonics)
    g = g - g.mean()
    c = cycle - cycle.min()
    num = np.bincount(c, weights=xc * g)
    den = np.bincount(c, weights=g * g)
    out = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    return out[1:-1]


# -- surrogates and section statistics --------------------------------------------------------

def iaaft(x: ArrayLike, count: int, rng: np.random.Generator,
          iterations: int = IAAFT_ITERATIONS) -> NDArray[np.float64]:
    """
    Return ``count`` IAAFT surrogates of ``x`` (N,) as (count, N).

    Each has exactly the values of ``x`` (a permutation) and nearly its amplitude spectrum
    (Schreiber & Schmitz 1996), started from random shuffles. Cycle snapshots (K, m) are
    taken in their time order (K m,) and returned as (count, K, m).
    """
    x = np.asarray(x, dtype=float)
    if x.ndim == 2:                                    # cycle snapshots: their time order
        flat = iaaft(x.ravel(), count, rng, iterations)
        return flat.reshape(count, *x.shape)
    amp = np.abs(np.fft.rfft(x))
    sorted_x = np.sort(x)
    s = np.stack([rng.permutation(x) for _ in range(count)])
    for _ in range(iterations):
        spec = np.fft.rfft(s, axis=1)
        # amp exp(i angle(spec)) as amp spec / |spec| (amp where spec is 0, angle 0 there)
        spec = amp * np.divide(spec, np.abs(spec), out=np.ones_like(spec),
                               where=spec != 0)
        s = np.fft.irfft(spec, n=x.size, axis=1)
        order = np.argsort(s, axis=1)
        np.put_along_axis(s, order, np.broadcast_to(sorted_x, s.shape), axis=1)
    return s


def _embed(s, emb_dim):
    """Return the embedded points: delay vectors of a series (K,), or the rows of (K, m)."""
    if s.ndim == 2:
        return s
    n = s.size - emb_dim + 1
    return np.stack([s[i:i + n] for i in range(emb_dim)], axis=1)


def prediction_error(s: NDArray[np.float64], emb_dim: int = EMB_DIM,
                     min_tsep: int = MIN_TSEP) -> float:
    """
    Return the RMS one-step error of nearest-neighbour prediction over the points' spread.

    ``s``: a series (K,) (delay-embedded in ``emb_dim``) or cycle snapshots (K, m); each
    point's successor is predicted by its nearest neighbour's successor.
    """
    Y = _embed(s, emb_dim)
    nn = nearest_neighbours(Y[:-1], min_tsep)
    err = Y[1:] - Y[1:][nn]
    spread = float(np.sum(Y.var(axis=0)))
    return float(np.sqrt(np.mean(np.sum(err * err, axis=1)) / spread)) if spread > 0 \
        else math.nan


def _pair_logs(s, emb_dim, min_tsep, steps):
    """Return the log distances (steps, n) of each nearest-neighbour pair k cycles on (NaN)."""
    Y = _embed(s, emb_dim)
    nn = nearest_neighbours(Y, min_tsep)
    n = Y.shape[0]
    idx = np.arange(n)
    logs = np.full((steps, n), np.nan)
    for k in range(steps):
        ok = (idx + k < n) & (nn + k < n)
        d = np.linalg.norm(Y[idx[ok] + k] - Y[nn[ok] + k], axis=1)
        with np.errstate(divide='ignore'):
            logs[k, ok] = np.where(d > 0, np.log(np.where(d > 0, d, 1.0)), np.nan)
    return logs


def _curve(logs):
    with np.errstate(invalid='ignore'):
        counts = np.sum(np.isfinite(logs), axis=-1)
        total = np.nansum(logs, axis=-1)
        return np.where(counts > 0, total / np.maximum(counts, 1), np.nan)


def divergence_curve(s: NDArray[np.float64], emb_dim: int = EMB_DIM, min_tsep: int = MIN_TSEP,
                     steps: int = DIVERGENCE_STEPS) -> tuple[NDArray[np.float64], float]:
    """
    Return Rosenstein's mean log divergence (steps,) and its saturation level.

    curve[k]: the mean log distance of each embedded point's nearest neighbour pair k cycles
    on; saturation: the curve's plateau, its mean over the second half of the steps (where the
    pairs fill the attractor). Rosenstein, Collins, De Luca, Physica D 65 (1993) 117.
    """
    curve = _curve(_pair_logs(s, emb_dim, min_tsep, steps))
    return curve, _plateau(curve)


def _plateau(curve):
    late = curve[..., curve.shape[-1] // 2:]
    with np.errstate(invalid='ignore'):
        return np.nanmean(late, axis=-1) if np.any(np.isfinite(late)) else math.nan


def scaling_region(curve: NDArray[np.float64], saturation: float,
                   rise: float = SCALING_RISE) -> tuple[int, int, float]:
    """
    Return (first step, last step, slope per step) of the divergence curve's scaling region.

    The region runs from step 0 while the curve stays below curve[0] + rise (saturation -
    curve[0]); the slope is its least-squares line. At least three steps, else slope NaN (no
    scaling region: pairs saturate at once, as for noise).
    """
    if not (np.isfinite(curve[0]) and np.isfinite(saturation)) or saturation <= curve[0]:
        return 0, 0, math.nan
    level = curve[0] + rise * (saturation - curve[0])
    above = np.flatnonzero(~(curve < level))
    last = int(above[0]) - 1 if above.size else curve.size - 1
    if last < 2:
        return 0, max(last, 0), math.nan
    k = np.arange(last + 1)
    return 0, last, float(np.polyfit(k, curve[:last + 1], 1)[0])


def section_lle(s: NDArray[np.float64], emb_dim: int = EMB_DIM, min_tsep: int = MIN_TSEP,
                resamples: int = 0, seed: int = 0) -> tuple[float, tuple, float]:
    """
    Return (exponent per cycle, scaling region, p-value of slope <= 0) of a section ``s`` (K,).

    The p-value is a moving-block bootstrap over the reference points (blocks of
    ``BOOTSTRAP_BLOCK`` cycles, neighbouring pairs being dependent): (1 + #resampled slopes
    <= 0) / (resamples + 1) over the same region; NaN without ``resamples`` or a region.
    """
    logs = _pair_logs(s, emb_dim, min_tsep, DIVERGENCE_STEPS)
    curve = _curve(logs)
    a, b, slope = scaling_region(curve, _plateau(curve))
    if not (resamples and math.isfinite(slope)):
        return slope, (a, b), math.nan
    rng = np.random.default_rng(seed)
    n = logs.shape[1]
    block = min(BOOTSTRAP_BLOCK, n)
    starts = rng.integers(0, n - block + 1, size=(resamples, -(-n // block)))
    idx = (starts[:, :, None] + np.arange(block)[None, None, :]).reshape(resamples, -1)[:, :n]
    curves = _curve(np.moveaxis(logs[:, idx], 0, 1)[:, :b + 1])      # (resamples, b + 1)
    k = np.arange(b + 1) - b / 2.0
    slopes = (curves - curves.mean(axis=1, keepdims=True)) @ k / (k @ k)
    worse = ~(slopes > 0)
    return slope, (a, b), float((1 + np.count_nonzero(worse)) / (resamples + 1))


def _rank_p(data, surr, larger):
    """Return (1 + #surrogates at least as extreme as the data) / (surrogates + 1)."""
    surr = np.asarray(surr, dtype=float)
    if not math.isfinite(data):
        return 1.0
    worse = np.where(np.isfinite(surr), surr >= data if larger else surr <= data, False)
    return float((1 + np.count_nonzero(worse)) / (surr.size + 1))


def fft_rows(rows: int) -> int:
    """
    Return the most rows, at most ``rows``, whose count has no prime factor above 11.

    The IAAFT's FFTs (numpy's pocketfft) are 4-5 times slower on a length with a large prime
    factor: 199 surrogates of 398 four-point cycle snapshots, 1592 = 2^3 x 199 points, 12.4 ms
    an rfft and irfft against 2.7 at 396 x 4 = 1584 (``scipy.fft.prev_fast_len``, the complex
    transform's rule: at most a few cycles of a few hundred are left out).
    """
    return int(sp_fft.prev_fast_len(rows)) if rows > 1 else rows


def section_tests(s: NDArray[np.float64], surrogates: int = SURROGATES,
                  seed: int = 0) -> dict:
    """
    Return the non-periodic statistics of a section series ``s`` (K,) and their p-values.

    Keys: p_det, p_div, p_regular, lle_per_cycle, scaling, k01 (module docstring); the
    divergence's p-value is the bootstrap's of ``section_lle`` (1 without a scaling region).
    Every statistic reads the first ``fft_rows(K)`` points of ``s`` (or rows of (K, m)).
    """
    s = s[:fft_rows(s.shape[0])]
    rng = np.random.default_rng(seed)
    surr = iaaft(s, surrogates, rng)
    err = prediction_error(s)
    lle, region, p_div = section_lle(s, resamples=BOOTSTRAP, seed=seed)

    def section(y):
        return y[:, 0] if y.ndim == 2 else y

    k01 = zero_one_test(section(s), n_c=ZERO_ONE_FREQUENCIES)
    err_s = np.array([prediction_error(x) for x in surr])
    k01_s = np.array([zero_one_test(section(x), n_c=ZERO_ONE_FREQUENCIES) for x in surr])
    return {'p_det': _rank_p(err, err_s, larger=False),
            'p_div': 1.0 if math.isnan(p_div) else p_div,
            'p_regular': _rank_p(k01, k01_s, larger=False),
            'lle_per_cycle': lle, 'scaling': region, 'k01': k01}


# -- one window --------------------------------------------------------------------------------

def _bad_input(time_s, x, phase):
    if time_s.shape != x.shape or x.shape != phase.shape or x.ndim != 1:
        return 'time, channel and phase must be 1-D of one length'
    if x.size < 8 or not np.all(np.isfinite(x)) or not np.all(np.isfinite(time_s)):
        return 'channel has non-finite samples or too few'
    if np.any(np.diff(time_s) <= 0):
        return 'sample times not increasing'
    if np.ptp(x) == 0.0:
        return 'channel is constant (sensor dead or saturated)'
    return check_phase(phase)


def classify_window(time_s: ArrayLike, x: ArrayLike, phase: ArrayLike,
                    alpha: float = ALPHA, max_period: int = MAX_PERIOD,
                    harmonics: int = HARMONICS, surrogates: int = SURROGATES,
                    seed: int = 0, observable: str = 'snapshot',
                    max_harmonics: int = MAX_HARMONICS,
                    snapshot_points: int = SNAPSHOT_POINTS) -> MeasuredRegime:
    """
    Return the regime of one window of a measured channel (module docstring).

    Parameters
    ----------
    time_s : array_like, shape (N,)
        Sample times (s), fixed rate.
    x : array_like, shape (N,)
        The channel (any unit; e.g. m/s^2 or m).
    phase : array_like, shape (N,)
        The mesh phase at each sample (rad, increasing; ``order_tracking``).
    alpha, max_period, harmonics, surrogates, seed
        The tests' level, the longest period, the waveforms' Fourier terms (the period
        test's first count), the IAAFT surrogates and their generator's seed.
    observable : {'snapshot', 'projection', 'section'}
        The once-per-cycle points of the non-periodic tests: the channel at ``snapshot_points``
        phases 2 pi (k + j / snapshot_points) of each cycle (default), ``cycle_projection``
        (delay-embedded), or the channel at phase 2 pi k (a point Poincare section,
        delay-embedded).
    max_harmonics : int, optional
        The period test's most Fourier terms (``period_residual``; default MAX_HARMONICS).
    snapshot_points : int, optional
        Points per cycle snapshot (default SNAPSHOT_POINTS).

    Bad input (non-finite, constant, a phase that stops or reverses, too few cycles) returns
    ``undecided`` with the reason, never raises; ``snapshot_points`` below 1 is a ValueError
    (a caller's setting, not the data).

    """
    if int(snapshot_points) < 1:
        raise ValueError(f'snapshot_points must be >= 1, not {snapshot_points}')
    t = np.asarray(time_s, dtype=float).ravel()
    x = np.asarray(x, dtype=float).ravel()
    ph = np.asarray(phase, dtype=float).ravel()
    why = _bad_input(t, x, ph)
    if why:
        return MeasuredRegime('undecided', reason=why)
    cycle = np.floor(ph / TWO_PI).astype(np.intp)
    theta = ph - TWO_PI * cycle
    ts, _ = section_times(t, ph)
    ts = ts[(ts > t[1]) & (ts < t[-3])]
    if ts.size < MIN_CYCLES:
        return MeasuredRegime('undecided', reason=f'{ts.size} mesh cycles, need {MIN_CYCLES}',
                              cycles=int(ts.size))
    if x.size < 4 * (2 * harmonics + 1) * max_period:
        harmonics = max(1, x.size // (8 * max_period) - 1)
    out = MeasuredRegime('undecided', cycles=int(ts.size))
    basis = _basis(theta, harmonics)
    out.p_signal = signal_p(theta, x, harmonics, basis)
    locked = out.p_signal < alpha
    if not locked and whiteness_p(x) >= alpha:
        out.label, out.confidence = 'noise', 1.0 - alpha
        return out
    if locked:
        for n in range(1, max_period + 1):
            residual, out.period_harmonics[n] = period_residual(theta, cycle, x, n, harmonics,
                                                                max_harmonics, alpha, basis)
            out.p_period[n] = whiteness_p(residual)
            if out.p_period[n] >= alpha:
                out.label, out.period = 'periodic', n
                below = [out.p_period[m] for m in range(1, n)]
                out.confidence = 1.0 - max([out.p_signal] + below)
                return out
    if observable == 'snapshot':
        s, _ = resample_angle(t, x, ph, int(snapshot_points))
    elif observable == 'projection':
        s = cycle_projection(theta, cycle, x, harmonics)
    else:
        s, _ = sample_at(t, x, ts)
    stats = section_tests(s, surrogates, seed)
    for key, value in stats.items():
        setattr(out, key, value)
    if out.p_det < alpha and out.p_div < alpha and out.lle_per_cycle > 0:
        out.label, out.confidence = 'chaotic', 1.0 - max(out.p_det, out.p_div)
    elif out.p_det < alpha and out.p_regular < alpha and out.k01 < 0.5:
        out.label = 'quasi-periodic'
        out.confidence = 1.0 - max(out.p_det, out.p_regular)
    else:
        out.reason = (f'no period <= {max_period} and neither deterministic divergence nor '
                      f'regularity at p < {alpha}')
    return out


def classify_windows(time_s: ArrayLike, x: ArrayLike, phase: ArrayLike, cycles_per_window: int,
                     **kwargs) -> list[MeasuredRegime]:
    """
    Return the regime of each consecutive window of ``cycles_per_window`` mesh cycles.

    Arguments as ``classify_window`` (a whole recording); a trailing partial window is left
    out. ``kwargs`` go to ``classify_window``.
    """
    t = np.asarray(time_s, dtype=float).ravel()
    ph = np.asarray(phase, dtype=float).ravel()
    x = np.asarray(x, dtype=float).ravel()
    if t.size < 2 or not np.all(np.isfinite(ph)):
        return [classify_window(t, x, ph, **kwargs)]
    cyc = np.floor((ph - ph[0]) / TWO_PI).astype(np.intp)
    out = []
    for w in range(int(cyc[-1]) // cycles_per_window):
        m = (cyc >= w * cycles_per_window) & (cyc < (w + 1) * cycles_per_window)
        out.append(classify_window(t[m], x[m], ph[m], **kwargs))
    return out


def window_chunks(phase: ArrayLike, cycles_per_window: int) -> list[NDArray[np.intp]]:
    """Return the sample indices of each whole window of ``cycles_per_window`` mesh cycles."""
    ph = np.asarray(phase, dtype=float).ravel()
    cyc = np.floor((ph - ph[0]) / TWO_PI).astype(np.intp)
    return [np.flatnonzero((cyc >= w * cycles_per_window) & (cyc < (w + 1) * cycles_per_window))
            for w in range(int(cyc[-1]) // cycles_per_window)]


def regime_name(r: Optional[MeasuredRegime]) -> str:
    """Return ``r.name`` ('none' for None)."""
    return 'none' if r is None else r.name

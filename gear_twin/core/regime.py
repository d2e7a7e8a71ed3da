"""
Regime classification from the indicators: the project's one regime vocabulary.

``regime`` is one of REGIMES; ``period`` is the integer n of a period-n orbit, else None.

The rule (exponents per unit of nondimensional time):

1. A Poincare period n <= 32 was found  -> periodic, period n.
2. else lambda_1 > LLE_ZERO_BAND:
   - the laminar (near-periodic) fraction of the section lies in [0.25, 0.95] and its near-periodic
     runs last >= MIN_LAMINAR_RUN periods on average -> intermittent (chaotic bursts between
     near-periodic stretches);
   - else -> chaotic.
3. else |lambda_1| <= LLE_ZERO_BAND and lambda_2 < -LLE_ZERO_BAND (or not measured) ->
   quasi-periodic (a torus: one zero exponent, the rest negative).
4. else (lambda_1 < 0 but no period <= 32: a long transient or a longer period) -> periodic with
   period None and low confidence.

The zero band must sit inside the bearing modes' decay rate (about -zeta11 = -0.01): every
periodic orbit of the gear shows lambda_1 near -0.01, so the band is 0.003.
The 0-1 test K (~0 regular, ~1 chaotic; computed from >= ZERO_ONE_MIN_SAMPLES section samples,
else unknown) and the margins of lambda_1 from the band set the confidence; where K contradicts
the exponent, confidence drops.
"""

from dataclasses import dataclass
import math

from .analysis import detect_period, laminar_mask, run_lengths, zero_one_test

REGIMES = ('periodic', 'quasi-periodic', 'chaotic', 'intermittent')
ZERO_ONE_MIN_SAMPLES = 500
"""Fewer Poincare samples leave the 0-1 test undecided (NaN): on the seed's chaotic attractor
(lambda_1 ~ 0.13) K measured 0.32 from 200 samples, 0.85-0.89 from 500, 0.98 from 1000."""
LLE_ZERO_BAND = 3e-3
MIN_LAMINAR_RUN = 4.0


@dataclass(frozen=True)
class Indicators:
    """What the classifier reads: see ``classify``."""

    period: object          # int or None
    lle: float              # lambda_1 of the full 6-D tangent system
    lle2: float             # lambda_2
    zero_one: float         # 0-1 test K on Poincare z5 (NaN when too few samples)
    laminar_fraction: float
    mean_laminar_run: float


@dataclass(frozen=True)
class Regime:
    regime: str
    period: object
    confidence: float
    reason: str


def _agreement(k, chaotic):
    """1 where the 0-1 test agrees with the call, 0.5 when unknown, less when it disagrees."""
    if not math.isfinite(k):
        return 0.5
    k = min(max(k, 0.0), 1.0)
    return k if chaotic else 1.0 - k


def classify(ind, zero_band=LLE_ZERO_BAND):
    """
    Classify one set of indicators (rule in the module docstring).

    ``zero_band``: the exponents' zero band (the twin's 0.003; a time-series estimate needs a
    wider one). A NaN lambda_2 (not measured) does not rule out quasi-periodicity.
    """
    band = zero_band
    if not math.isfinite(ind.lle):
        return Regime('chaotic', None, 0.0, 'non-finite exponent (diverged)')
    if ind.period is not None:
        margin = min(1.0, max(0.0, -ind.lle / band)) if ind.lle < 0 else 0.0
        conf = 0.5 + 0.5 * margin
        return Regime('periodic', int(ind.period), round(conf, 3),
                      f'Poincare section repeats every {ind.period} periods, '
                      f'lambda1 = {ind.lle:.4g}')
    if ind.lle > band:
        strength = min(1.0, ind.lle / (3 * band))
        conf = round(0.5 * strength + 0.5 * _agreement(ind.zero_one, True), 3)
        if 0.25 <= ind.laminar_fraction <= 0.95 and ind.mean_laminar_run >= MIN_LAMINAR_RUN:
            return Regime('intermittent', None, conf,
                          f'lambda1 = {ind.lle:.4g} > 0 with {ind.laminar_fraction:.0%} '
                          f'near-periodic stretches (mean run {ind.mean_laminar_run:.1f} periods)')
        return Regime('chaotic', None, conf,
                      f'lambda1 = {ind.lle:.4g} > 0, K = {ind.zero_one:.2f}')
    if ind.lle >= -band and not ind.lle2 >= -band:
        conf = round(0.5 + 0.5 * _agreement(ind.zero_one, False), 3)
        return Regime('quasi-periodic', None, conf,
                      f'lambda1 = {ind.lle:.4g} ~ 0, lambda2 = {ind.lle2:.4g} < 0, '
                      'no period <= 32')
    return Regime('periodic', None, 0.3,
                  f'lambda1 = {ind.lle:.4g} < 0 but no period <= 32 '
                  '(long transient or period > 32)')


def indicators_from_section(section_z5z6, scale, lle, lle2, period_rtol, max_period):
    """Compute the indicators from a Poincare section (n, 2) of (z5, z6) and the exponents."""
    period = detect_period(section_z5z6, scale, period_rtol, max_period)
    mask = laminar_mask(section_z5z6, scale)
    runs = run_lengths(mask)
    if period is not None:
        k = 0.0
    elif section_z5z6.shape[0] >= ZERO_ONE_MIN_SAMPLES:
        k = zero_one_test(section_z5z6[:, 0])
    else:
        k = float('nan')
    return Indicators(period=period, lle=float(lle), lle2=float(lle2), zero_one=k,
                      laminar_fraction=float(mask.mean()) if mask.size else 0.0,
                      mean_laminar_run=float(runs.mean()) if runs.size else 0.0)


def regime_code(regime):
    """Integer code of a regime name (index in REGIMES) for arrays and CSV."""
    return REGIMES.index(regime)

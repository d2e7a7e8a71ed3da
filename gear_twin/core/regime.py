"""
Regime classification from the indicators: the project's one regime vocabulary.

``regime`` is one of REGIMES; ``period`` is the integer n of a period-n orbit, else None.

The rule (exponents per unit of nondimensional time):

1. A Poincare period n <= 32 was found  -> periodic, period n.
2. else lambda_1 > band_1 (positive beyond its zero band, below):
   - the laminar (near-periodic) fraction of the section lies in [0.25, 0.95] and its near-periodic
     runs last >= MIN_LAMINAR_RUN periods on average -> intermittent (chaotic bursts between
     near-periodic stretches);
   - else -> chaotic.
3. else lambda_1 >= -band_1 and lambda_2 < -band_2 (or not measured), and the torus is shown
   (``torus_evidence``): lambda_1 zero to a resolution that excludes the bearing decay
   (TORUS_RESOLUTION), the 0-1 test regular (K <= TORUS_MAX_K) and the section's spectrum
   discrete (``analysis.line_fraction`` >= TORUS_LINE_FRACTION) -> quasi-periodic (a torus: one
   zero exponent, the rest negative).
4. else (no period <= 32, no positive exponent, no torus shown: a long transient, a longer
   period or a record too short) -> periodic with period None and low confidence (undecided).

The zero rule. An exponent counts as zero when it lies within its zero band,
band_i = clip(ZERO_SIGMAS * stderr_i, zero_floor, bearing decay rate): three block-statistics
standard errors (a finite-time exponent is only known to its uncertainty), kept between two
marks of the model's Floquet structure. The bearing modes decay at about -zeta11 (every periodic
orbit of the seed shows lambda_1 = -0.0100 = -zeta11, the Floquet exponent of its monodromy
matrix), and on a torus lambda_1 = 0 with lambda_2 near -zeta11. The floor is
ZERO_FLOOR_FRACTION of the bearing decay rate min(zeta11, zeta22) (0.001 for the seed): a zero
exponent with a tiny standard error (a long record) is not called chaotic for 1e-4. The cap is
the decay rate itself (0.01): a record too short to resolve its exponent (a 200-period chaotic
record reads 0.07 +- 0.03) is not called a torus for that; the classifier reads the estimate
against the bearing decay then, and the confidence reports the weak significance. Without a
standard error (too short a record for MIN_BLOCKS blocks) the band is LLE_ZERO_BAND (0.003).
A time-series estimate passes its own fixed band.
The cap keeps a short chaotic record chaotic; it must not make a torus: every periodic orbit
of the seed has lambda_1 near -zeta11, so an exponent whose uncertainty reaches that far
(-0.0071 +- 0.0076) cannot tell a torus from a periodic orbit. Rule 3 therefore reads the
uncapped band max(ZERO_SIGMAS stderr_1, zero_floor) and asks it to be at most TORUS_RESOLUTION
of the decay rate, and asks for the section's own evidence besides.
The 0-1 test K (~0 regular, ~1 chaotic; computed from >= ZERO_ONE_MIN_SAMPLES section samples,
else unknown) and the margins of lambda_1 from the band set the confidence; where K contradicts
the exponent, confidence drops.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING, Optional

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .params import GearParams

from .analysis import (LAMINAR_MAX_PERIOD, LAMINAR_RTOL, line_fraction, section_summary,
                       zero_one_test)

REGIMES = ('periodic', 'quasi-periodic', 'chaotic', 'intermittent')
REGIME_COLORS = {'periodic': (60, 170, 80), 'quasi-periodic': (230, 170, 40),
                 'intermittent': (230, 110, 30), 'chaotic': (220, 40, 40),
                 'undecided': (150, 150, 150)}
"""One palette (RGB, 0-255) for every figure and Rerun view; 'undecided' for no regime yet."""
ZERO_ONE_MIN_SAMPLES = 500
"""Fewer Poincare samples leave the 0-1 test undecided (NaN): on the seed's chaotic attractor
(lambda_1 ~ 0.13) K measured 0.32 from 200 samples, 0.85-0.89 from 500, 0.98 from 1000."""
LLE_ZERO_BAND = 3e-3
"""The zero band when an exponent has no standard error (and the floor's upper end)."""
ZERO_SIGMAS = 3.0
ZERO_FLOOR_FRACTION = 0.1
"""The zero band's floor as a fraction of the bearing modes' decay rate min(zeta11, zeta22)."""
MIN_LAMINAR_RUN = 4.0
ZERO_ONE_MAX_SAMPLES = 1000
"""The 0-1 test reads at most the last this many section samples (its cost grows as n^2)."""
TORUS_RESOLUTION = 0.5
"""A torus needs lambda_1's uncapped zero band within this fraction of the bearing decay."""
TORUS_MAX_K = 0.5
"""A torus needs the 0-1 test's K at most this (regular motion; chaos reads ~1)."""
TORUS_LINE_FRACTION = 0.9
"""A torus needs this fraction of the section spectrum's power in its strongest lines."""


@dataclass(frozen=True)
class Indicators:
    """What the classifier reads: see ``classify``."""

    period: Optional[int]   # in forcing periods
    lle: float              # lambda_1 of the full 6-D tangent system
    lle2: float             # lambda_2
    zero_one: float         # 0-1 test K on Poincare z5 (NaN when too few samples)
    laminar_fraction: float
    mean_laminar_run: float
    lle_stderr: float = float('nan')    # block-statistics standard errors (NaN: unknown)
    lle2_stderr: float = float('nan')
    zero_floor: float = ZERO_FLOOR_FRACTION * 0.01
    line_fraction: float = float('nan')   # ``analysis.line_fraction`` of section z5 (NaN: none)
    rotation: float = float('nan')        # its strongest line, cycles per forcing period

    def torus_evidence(self) -> tuple[bool, str]:
        """Return (whether a torus is shown, one line on what is missing or what shows it)."""
        decay = self.zero_floor / ZERO_FLOOR_FRACTION
        band = max(ZERO_SIGMAS * self.lle_stderr, self.zero_floor) \
            if math.isfinite(self.lle_stderr) else float('nan')
        missing = []
        if not band <= TORUS_RESOLUTION * decay:
            missing.append(f'lambda1 not resolved from the bearing decay -{decay:.2g} '
                           f'(zero band {band:.2g})')
        elif abs(self.lle) > band:
            missing.append(f'lambda1 = {self.lle:.3g} outside its zero band {band:.2g}')
        if not self.zero_one <= TORUS_MAX_K:
            missing.append(f'0-1 test K = {self.zero_one:.2f}')
        if not self.line_fraction >= TORUS_LINE_FRACTION:
            missing.append(f'section spectrum {self.line_fraction:.0%} in lines')
        if missing:
            return False, 'torus not shown: ' + ', '.join(missing)
        return True, (f'section spectrum {self.line_fraction:.0%} in lines (rotation '
                      f'{self.rotation:.4g}), K = {self.zero_one:.2f}, zero band {band:.2g}')

    def zero_bands(self) -> tuple[float, float]:
        """Return (band_1, band_2): the zero bands of lambda_1 and lambda_2 (module docstring)."""
        cap = self.zero_floor / ZERO_FLOOR_FRACTION
        return tuple(min(max(ZERO_SIGMAS * e, self.zero_floor), cap) if math.isfinite(e)
                     else LLE_ZERO_BAND for e in (self.lle_stderr, self.lle2_stderr))


def zero_floor(params: GearParams) -> float:
    """
    Return the zero band's floor for a GearParams: ZERO_FLOOR_FRACTION min(zeta11, zeta22).

    Per unit of nondimensional time; ZERO_FLOOR_FRACTION 0.01 when neither bearing is damped.
    """
    rate = min(params.zeta11, params.zeta22)
    return ZERO_FLOOR_FRACTION * rate if rate > 0 else ZERO_FLOOR_FRACTION * 0.01


@dataclass(frozen=True)
class Regime:
    """A classification: one of REGIMES, the period n or None, a confidence in [0, 1], why."""

    regime: str
    period: Optional[int]
    confidence: float
    reason: str


def decided(regime: str, period: Optional[int]) -> str:
    """Return ``regime``, or 'undecided' for a periodic one without a period (rule 4)."""
    return 'undecided' if regime == 'periodic' and period is None else regime


def _agreement(k, chaotic):
    """1 where the 0-1 test agrees with the call, 0.5 when unknown, less when it disagrees."""
    if not math.isfinite(k):
        return 0.5
    k = min(max(k, 0.0), 1.0)
    return k if chaotic else 1.0 - k


def classify(ind: Indicators, zero_band: Optional[float] = None) -> Regime:
    """
    Classify one set of indicators (rule in the module docstring).

    Computes the regime from the Poincare period, the signs of lambda_1 and lambda_2 against
    their zero bands, the laminar statistics and the 0-1 test K.

    Parameters
    ----------
    ind : Indicators
        Exponents per unit of nondimensional time t = omega_n tau, periods in forcing periods.
        A NaN lambda_2 (not measured) does not rule out quasi-periodicity.
    zero_band : float, optional
        None for the zero rule from the exponents' standard errors
        (``Indicators.zero_bands``), or a fixed band for both exponents, per unit time (a
        time-series estimate without an uncertainty passes a wider one).

    Returns
    -------
    Regime
        ``regime`` one of REGIMES, ``period`` the integer n of a period-n orbit (else None),
        ``confidence`` in [0, 1] (the margin of lambda_1 from its band and the 0-1 test's
        agreement), ``reason`` one line with the numbers it rests on. A non-finite lambda_1
        (diverged) reads chaotic with confidence 0.

    References
    ----------
    The sign pattern of the Lyapunov spectrum ((-, ...) periodic, (0, -, ...) torus, (+, ...)
    chaotic): A. Wolf et al., Physica D 16 (1985) 285-317; T. S. Parker, L. O. Chua, Practical
    Numerical Algorithms for Chaotic Systems (1989), ch. 3; the 0-1 test: G. A. Gottwald,
    I. Melbourne, SIAM J. Appl. Dyn. Syst. 8 (2009) 129-145; intermittency: Y. Pomeau,
    P. Manneville, Commun. Math. Phys. 74 (1980) 189.

    """
    band, band2 = ind.zero_bands() if zero_band is None else (zero_band, zero_band)
    pm = f' +- {ind.lle_stderr:.2g}' if math.isfinite(ind.lle_stderr) else ''
    if not math.isfinite(ind.lle):
        return Regime('chaotic', None, 0.0, 'non-finite exponent (diverged)')
    if ind.period is not None:
        margin = min(1.0, max(0.0, -ind.lle / band)) if ind.lle < 0 else 0.0
        conf = 0.5 + 0.5 * margin
        return Regime('periodic', int(ind.period), round(conf, 3),
                      f'Poincare section repeats every {ind.period} periods, '
                      f'lambda1 = {ind.lle:.4g}{pm}')
    if ind.lle > band:
        sigma = ind.lle_stderr if math.isfinite(ind.lle_stderr) else 0.0
        strength = min(1.0, ind.lle / (3 * max(band, ZERO_SIGMAS * sigma)))
        conf = round(0.5 * strength + 0.5 * _agreement(ind.zero_one, True), 3)
        if 0.25 <= ind.laminar_fraction <= 0.95 and ind.mean_laminar_run >= MIN_LAMINAR_RUN:
            return Regime('intermittent', None, conf,
                          f'lambda1 = {ind.lle:.4g}{pm} > 0 with {ind.laminar_fraction:.0%} '
                          f'near-periodic stretches (mean run {ind.mean_laminar_run:.1f} periods)')
        return Regime('chaotic', None, conf,
                      f'lambda1 = {ind.lle:.4g}{pm} > {band:.2g}, K = {ind.zero_one:.2f}')
    shown, why = ind.torus_evidence()
    if ind.lle >= -band and not ind.lle2 >= -band2:
        if shown:
            conf = round(0.5 + 0.5 * _agreement(ind.zero_one, False), 3)
            return Regime('quasi-periodic', None, conf,
                          f'lambda1 = {ind.lle:.4g}{pm} ~ 0, lambda2 = {ind.lle2:.4g} < 0, '
                          f'no period <= 32, {why}')
        return Regime('periodic', None, 0.3,
                      f'undecided: lambda1 = {ind.lle:.4g}{pm}, no period <= 32, {why}')
    if ind.lle >= -band:
        return Regime('periodic', None, 0.3,
                      f'undecided: lambda1 = {ind.lle:.4g}{pm} ~ 0 but lambda2 = '
                      f'{ind.lle2:.4g} within its zero band {band2:.2g} (a torus needs one zero '
                      'exponent), no period <= 32')
    return Regime('periodic', None, 0.3,
                  f'undecided: lambda1 = {ind.lle:.4g}{pm} < 0 but no period <= 32 '
                  '(long transient or period > 32)')


def indicators_from_section(section_z5z6: NDArray[np.float64], scale: float, lle: float,
                            lle2: float, period_rtol: float, max_period: int,
                            lle_stderr: float = float('nan'), lle2_stderr: float = float('nan'),
                            floor: float = ZERO_FLOOR_FRACTION * 0.01) -> Indicators:
    """
    Compute the indicators from a Poincare section of (z5, z6) and the exponents.

    Parameters
    ----------
    section_z5z6 : ndarray, shape (n, 2)
        Section samples (z5, z6), one per forcing period, in b_c.
    scale : float
        The z5 extent, in b_c.
    lle, lle2 : float
        lambda_1, lambda_2 per unit of nondimensional time.
    period_rtol : float
        ``rtol`` of ``analysis.detect_period``.
    max_period : int
        ``max_period`` of ``analysis.detect_period``, in forcing periods.
    lle_stderr, lle2_stderr : float, optional
        The exponents' standard errors (NaN: unknown).
    floor : float, optional
        The zero band's floor (``zero_floor(params)``).

    Returns
    -------
    Indicators
        For ``classify``: the period (or None), K of the 0-1 test on z5 (0 on a periodic
        section, NaN below ZERO_ONE_MIN_SAMPLES samples; from the last ZERO_ONE_MAX_SAMPLES),
        the section spectrum's line fraction and strongest line (``analysis.line_fraction``,
        non-periodic sections of ZERO_ONE_MIN_SAMPLES or more), the laminar fraction and mean
        laminar run (``analysis.laminar_mask``).

    References
    ----------
    As ``classify`` and the ``analysis`` functions it calls.

    """
    x = np.ascontiguousarray(section_z5z6, dtype=float)
    unit = max(scale, 1e-12)                # as detect_period and laminar_mask read it
    period, fraction, mean_run = section_summary(
        x, period_rtol * unit if math.isfinite(scale) else float('nan'), int(max_period),
        LAMINAR_RTOL * unit, LAMINAR_MAX_PERIOD)
    period = int(period) or None
    lines = rotation = float('nan')
    if period is not None:
        k = 0.0
    elif section_z5z6.shape[0] >= ZERO_ONE_MIN_SAMPLES:
        k = zero_one_test(section_z5z6[-ZERO_ONE_MAX_SAMPLES:, 0])
        lines, rotation = line_fraction(section_z5z6[:, 0])
    else:
        k = float('nan')
    return Indicators(period=period, lle=float(lle), lle2=float(lle2), zero_one=k,
                      laminar_fraction=float(fraction), mean_laminar_run=float(mean_run),
                      lle_stderr=float(lle_stderr), lle2_stderr=float(lle2_stderr),
                      zero_floor=float(floor), line_fraction=lines, rotation=rotation)

"""
The live twin's numerics on a finite window of received samples, and observables of a batch.

Everything here is nondimensional unless a name carries a unit. A *window* is what a monitor
holds: states ``z`` (n, 6) sampled ``samples_per_period`` times per forcing period, with the
forcing ``cycle`` of each sample (global step index / steps_per_period; integer cycles are the
Poincare section at phase 0).

Finite-time exponents of a window (``window_exponents``): the tangent system is integrated along
the *received* trajectory, piecewise. At every section sample z_k the shadow stepper is re-seeded
with z_k at the same forcing phase, the tangent vectors carried over from the previous period are
kept, and one forcing period is integrated (RK4 + QR at the period's end, exactly as
``study.analyse_points`` does). The sum of the log growths over the window divided by its
duration is lambda_1 (lambda_2, lambda_mesh) of the received trajectory. The shadow's end state
is the model's one-period-ahead prediction of z_{k+1}; its gap to the received z_{k+1} is the
twin residual (zero to rounding when plant and model agree, because the sim runs the same kernel
at the same phase). Re-seeding every period keeps the tangent vectors on the received orbit even
in chaos, where one shadow run over the whole window would leave it after a few periods.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from .analysis import DEFAULT_PERIOD_RTOL, MAX_PERIOD
from .regime import classify, indicators_from_section
from .stepper import GearStepper

MIN_WINDOW_PERIODS = 20
"""Fewest section samples a window may hold: the 0-1 test and period tests need 20."""


def section_indices(cycles, tol=1e-9):
    """Return the indices of the samples on the Poincare section (integer forcing cycle)."""
    cycles = np.asarray(cycles, dtype=float)
    return np.flatnonzero(np.abs(cycles - np.round(cycles)) <= tol)


@dataclass
class WindowExponents:
    """Finite-time exponents along a received section and the one-period predictions."""

    lle: float
    lle2: float
    lle_mesh: float
    log_growth: np.ndarray = field(repr=False)   # (n_periods, 3) per-period log growths
    predicted: np.ndarray = field(repr=False)    # (n_periods, 6) predicted z_{k+1}
    residual: np.ndarray = field(repr=False)     # (n_periods,) |predicted - received| (inf-norm)


def window_exponents(params, steps_per_period, section, first_cycle, stepper=None):
    """
    Exponents of the trajectory through the received section samples (module docstring).

    ``section`` (n, 6): consecutive Poincare samples, the first at forcing cycle ``first_cycle``
    (an integer). Exponents are per unit of nondimensional time. ``stepper``: an optional
    single-lane GearStepper to reuse (its parameters are set to ``params``).
    """
    section = np.asarray(section, dtype=float)
    n = section.shape[0] - 1
    if n < 1:
        raise ValueError('window_exponents needs at least two section samples')
    N = int(steps_per_period)
    if stepper is None or stepper.steps_per_period != N:
        stepper = GearStepper(params, N, section[0])
    else:
        stepper.set_params(params)
    stepper.enable_tangent()
    Q = stepper.Q.copy()
    growth = np.empty((n, 3))
    predicted = np.empty((n, 6))
    for k in range(n):
        stepper.reset(section[k], step_index=(int(first_cycle) + k) * N)
        stepper.Q[...] = Q
        res = stepper.advance(N, renorm_every=N)
        growth[k] = res.log_growth[0, :, 0]
        Q = stepper.Q.copy()
        predicted[k] = stepper.Z[:, 0]
    stepper.disable_tangent()
    period_t = 2.0 * np.pi / params.omega
    lle, lle2, lle_mesh = growth.mean(axis=0) / period_t
    residual = np.max(np.abs(predicted - section[1:]), axis=1)
    return WindowExponents(float(lle), float(lle2), float(lle_mesh), growth, predicted, residual)


@dataclass
class WindowResult:
    """The regime of one window and what it was decided from."""

    regime: str
    period: object
    confidence: float
    reason: str
    lle: float
    lle2: float
    lle_mesh: float
    zero_one: float
    n_periods: int
    scale: float
    residual: np.ndarray = field(repr=False)     # (n_periods,) one-period prediction gaps

    def summary(self):
        return {'regime': self.regime, 'period': self.period, 'lle': self.lle,
                'lle2': self.lle2, 'lle_mesh': self.lle_mesh, 'zero_one': self.zero_one,
                'confidence': self.confidence, 'window_periods': self.n_periods}


def analyse_window(params, steps_per_period, states, cycles, period_rtol=DEFAULT_PERIOD_RTOL,
                   max_period=MAX_PERIOD, stepper=None):
    """
    Classify a window of received samples: exponents along it, Poincare period, 0-1 test.

    ``states`` (n, 6) and ``cycles`` (n,): consecutive samples (any number per period, integer
    cycles on the section). The attractor scale for the period test is the window's z5 range.
    Raises ValueError when the window holds fewer than MIN_WINDOW_PERIODS + 1 section samples.
    """
    states = np.asarray(states, dtype=float)
    idx = section_indices(cycles)
    if idx.size < MIN_WINDOW_PERIODS + 1:
        raise ValueError(f'a window needs {MIN_WINDOW_PERIODS + 1} section samples, '
                         f'got {idx.size}')
    section = states[idx]
    first_cycle = int(round(float(np.asarray(cycles)[idx[0]])))
    exps = window_exponents(params, steps_per_period, section, first_cycle, stepper)
    lo, hi = idx[0], idx[-1] + 1
    scale = float(np.ptp(states[lo:hi, 4]))
    lle, lle2 = exps.lle, exps.lle2
    if not (np.all(np.isfinite(section)) and math.isfinite(lle)):
        lle = lle2 = float('nan')
    ind = indicators_from_section(section[:, 4:6], scale, lle, lle2, period_rtol, max_period)
    reg = classify(ind)
    return WindowResult(reg.regime, reg.period, reg.confidence, reg.reason, float(lle),
                        float(lle2), exps.lle_mesh, float(ind.zero_one), int(idx.size - 1),
                        scale, exps.residual)

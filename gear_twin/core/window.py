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

Along a stream (``WindowTracker``) the tangent vectors are carried across windows: every period
of the stream is integrated once, when the sample ending it arrives (one compiled call per
received batch, ``GearStepper.shadow``), its log growth and prediction kept; a window's exponent
is the mean growth over its periods, an unbiased finite-time estimate with a block-statistics
standard error. Restarting the vectors from the same seed at every window (as a standalone
``window_exponents`` must) biases every window's lambda_1 up by the vectors' alignment
transient (+0.0039 on a stable period-1 orbit near the period-doubling point); the stream's
vectors go through STREAM_TANGENT_TRANSIENT periods once, after each restart of the stream.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING, Any, Optional, Sequence, Union

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .analysis import DEFAULT_PERIOD_RTOL, MAX_PERIOD
from .lyapunov import MIN_BLOCKS, block_statistics, rosenstein_lle
from .params import Z5, Z6
from . import streams
from .regime import classify, indicators_from_section, zero_floor
from .stepper import GearStepper

if TYPE_CHECKING:
    from .params import GearParams

MIN_WINDOW_PERIODS = 20
"""Fewest section samples a window may hold: the 0-1 test and period tests need 20."""
WINDOW_BLOCK_PERIODS = 4
"""Block length of a window exponent's standard error (16 blocks in a 64-period window)."""
STREAM_TANGENT_TRANSIENT = 16
"""Periods of a stream's growth not counted after its tangent vectors (re)start."""


def section_indices(cycles: ArrayLike, tol: float = 1e-9) -> NDArray[np.intp]:
    """
    Return the indices of the samples on the Poincare section (integer forcing cycle).

    ``cycles`` (n,) the samples' forcing cycles (in forcing periods), ``tol`` the distance to
    an integer that still counts as on the section.

    Examples
    --------
    >>> section_indices([0.0, 0.5, 1.0, 1.5, 2.0]).tolist()
    [0, 2, 4]

    """
    cycles = np.asarray(cycles, dtype=float)
    return np.flatnonzero(np.abs(cycles - np.round(cycles)) <= tol)


@dataclass
class WindowExponents:
    """Finite-time exponents along a received section and the one-period predictions."""

    lle: float
    lle2: float
    lle_mesh: float
    log_growth: NDArray[np.float64] = field(repr=False)  # (n_periods, 3) per-period growths
    predicted: NDArray[np.float64] = field(repr=False)   # (n_periods, 6) predicted z_{k+1}
    residual: NDArray[np.float64] = field(repr=False)    # (n_periods,) inf-norm of the gap
    lle_stderr: float = float('nan')             # block-statistics standard errors
    lle2_stderr: float = float('nan')


def exponents_from_growth(growth: ArrayLike, durations: ArrayLike, predicted: ArrayLike,
                          received: ArrayLike) -> WindowExponents:
    """
    Return WindowExponents from per-period log growths (NaN rows: not counted).

    Parameters
    ----------
    growth : array_like, shape (n, 3)
        Per-period log growths of the two full tangent vectors and the mesh block's.
    durations : array_like, shape (n,)
        Each period's length, in nondimensional time (2 pi / omega).
    predicted, received : array_like, shape (n, 6)
        The one-period predictions and the samples they predict (z1..z6).

    Returns
    -------
    WindowExponents
        Exponents per unit of nondimensional time, with block-statistics standard errors.

    """
    growth = np.ascontiguousarray(growth, dtype=float)
    lle, lle2, lle_mesh, err1, err2 = _growth_exponents(
        growth, np.ascontiguousarray(durations, dtype=float), WINDOW_BLOCK_PERIODS, MIN_BLOCKS)
    residual = np.max(np.abs(np.asarray(predicted) - np.asarray(received)), axis=1)
    return WindowExponents(float(lle), float(lle2), float(lle_mesh), growth,
                           np.asarray(predicted), residual, float(err1), float(err2))


@nb.njit(cache=True)
def _growth_exponents(growth, durations, block_len, min_blocks):
    """
    Return (lle, lle2, lle_mesh, lle_stderr, lle2_stderr) of ``exponents_from_growth``, compiled.

    Rows with a non-finite growth are left out; the rest are summed in order and go to
    ``lyapunov.block_exponents``' statistics with their mean duration as the interval.
    """
    n = growth.shape[0]
    kept = np.empty((n, 3))
    m, total = 0, 0.0
    for i in range(n):
        if np.isfinite(growth[i, 0]) and np.isfinite(growth[i, 1]) and np.isfinite(growth[i, 2]):
            kept[m] = growth[i]
            total += durations[i]
            m += 1
    nan = np.nan
    if m == 0 or not total > 0:
        return nan, nan, nan, nan, nan
    sums = np.zeros(3)
    for i in range(m):
        for c in range(3):
            sums[c] += kept[i, c]
    _, err = block_statistics(kept[:m], total / m, block_len, min_blocks)
    return sums[0] / total, sums[1] / total, sums[2] / total, err[0], err[1]


def window_exponents(params: Union[GearParams, Sequence[GearParams]], steps_per_period: int,
                     section: ArrayLike, first_cycle: int,
                     stepper: Optional[GearStepper] = None) -> WindowExponents:
    """
    Return the exponents of the trajectory through the received section samples (module doc).

    Parameters
    ----------
    params : GearParams or sequence of GearParams
        One parameter set, or n - 1 (one per period, e.g. the plant's parameters during a live
        ramp).
    steps_per_period : int
        RK4 steps per forcing period of the shadow model.
    section : array_like, shape (n, 6)
        Consecutive Poincare samples (z1..z6), n >= 2.
    first_cycle : int
        The forcing cycle of the first sample.
    stepper : GearStepper, optional
        A single-lane stepper to reuse.

    Returns
    -------
    WindowExponents
        Exponents per unit of nondimensional time; n - 1 periods.

    """
    section = np.asarray(section, dtype=float)
    n = section.shape[0] - 1
    if n < 1:
        raise ValueError('window_exponents needs at least two section samples')
    per_period = list(params) if isinstance(params, (list, tuple)) else [params] * n
    if len(per_period) != n:
        raise ValueError(f'{len(per_period)} parameter sets for {n} periods')
    N = int(steps_per_period)
    if stepper is None or stepper.steps_per_period != N:
        stepper = GearStepper(per_period[0], N, section[0])
    stepper.enable_tangent()
    growth = np.empty((n, 3))
    predicted = np.empty((n, 6))
    k = 0
    while k < n:                         # one kernel call per run of equal parameters
        end = k + 1
        while end < n and per_period[end] is per_period[k]:
            end += 1
        if per_period[k] is not stepper.params:
            stepper.set_params(per_period[k])
        stepper.reseed(section[k], (int(first_cycle) + k) * N)
        res = stepper.advance((end - k) * N, record_every=N, renorm_every=N,
                              reseed=section[k:end])
        growth[k:end] = res.log_growth[:, :, 0]
        predicted[k:end] = res.records[:, :, 0]
        k = end
    stepper.disable_tangent()
    durations = np.array([2.0 * np.pi / p.omega for p in per_period])
    return exponents_from_growth(growth, durations, predicted, section[1:])


@dataclass
class WindowResult:
    """The regime of one window and what it was decided from."""

    regime: str
    period: Optional[int]
    confidence: float
    reason: str
    lle: float
    lle2: float
    lle_mesh: float
    zero_one: float
    n_periods: int
    scale: float
    residual: NDArray[np.float64] = field(repr=False)  # (n_periods,) one-period prediction gaps
    lle_stderr: float = float('nan')
    lle2_stderr: float = float('nan')

    def summary(self) -> dict[str, Any]:
        """Return the window in the project's JSON vocabulary."""
        return {'regime': self.regime, 'period': self.period, 'lle': self.lle,
                'lle_stderr': self.lle_stderr, 'lle2': self.lle2,
                'lle2_stderr': self.lle2_stderr, 'lle_mesh': self.lle_mesh,
                'zero_one': self.zero_one, 'confidence': self.confidence,
                'window_periods': self.n_periods}


def analyse_window(params: Union[GearParams, Sequence[GearParams]], steps_per_period: int,
                   states: ArrayLike, cycles: ArrayLike, period_rtol: float = DEFAULT_PERIOD_RTOL,
                   max_period: int = MAX_PERIOD, stepper: Optional[GearStepper] = None,
                   exponents: Optional[WindowExponents] = None,
                   section: Optional[NDArray[np.intp]] = None) -> WindowResult:
    """
    Classify a window of received samples: exponents along it, Poincare period, 0-1 test.

    The attractor scale for the period test is the window's z5 range.

    Parameters
    ----------
    params, steps_per_period, stepper
        As in ``window_exponents``.
    states : array_like, shape (n, 6)
        Consecutive samples z1..z6 (any number per period).
    cycles : array_like, shape (n,)
        Their forcing cycles (integer cycles on the section).
    period_rtol, max_period
        Those of ``analysis.detect_period``.
    exponents : WindowExponents, optional
        The window's exponents when the caller has them (a stream's carried tangent vectors,
        ``WindowTracker``); else they are computed by ``window_exponents`` with vectors
        started afresh.
    section : ndarray of intp, optional
        ``section_indices(cycles)`` when the caller has them (the tracker does).

    Returns
    -------
    WindowResult
        Exponents per unit of nondimensional time, periods in forcing periods.

    Raises
    ------
    ValueError
        When the window holds fewer than MIN_WINDOW_PERIODS + 1 section samples.

    """
    states = np.asarray(states, dtype=float)
    idx = section_indices(cycles) if section is None else section
    if idx.size < MIN_WINDOW_PERIODS + 1:
        raise ValueError(f'a window needs {MIN_WINDOW_PERIODS + 1} section samples, '
                         f'got {idx.size}')
    section = states[idx]
    first_cycle = int(round(float(np.asarray(cycles)[idx[0]])))
    exps = exponents if exponents is not None else \
        window_exponents(params, steps_per_period, section, first_cycle, stepper)
    lo, hi = idx[0], idx[-1] + 1
    z5 = states[lo:hi, Z5]
    scale = float(z5.max() - z5.min())          # np.ptp's numbers, without its wrapper
    lle, lle2 = exps.lle, exps.lle2
    if not (np.isfinite(section).all() and math.isfinite(lle)):
        lle = lle2 = float('nan')
    first = params[0] if isinstance(params, (list, tuple)) else params
    ind = indicators_from_section(section[:, Z5:Z6 + 1], scale, lle, lle2, period_rtol, max_period,
                                  exps.lle_stderr, exps.lle2_stderr, zero_floor(first))
    reg = classify(ind)
    return WindowResult(reg.regime, reg.period, reg.confidence, reg.reason, float(lle),
                        float(lle2), exps.lle_mesh, float(ind.zero_one), int(idx.size - 1),
                        scale, exps.residual, exps.lle_stderr, exps.lle2_stderr)


DATA_LLE_ZERO_BAND = 0.03
"""Zero band of the time-series exponent (data mode): Rosenstein's estimate read 0.004-0.027 on
the seed's period-1 orbits (64-period windows, 32 samples per period) and 0.12-0.16 on its chaotic
ones (the tangent lambda_1 there: 0.12-0.13)."""


def analyse_series(z5: ArrayLike, cycles: ArrayLike, samples_per_period: int, omega: float,
                   period_rtol: float = DEFAULT_PERIOD_RTOL,
                   max_period: int = MAX_PERIOD) -> WindowResult:
    """
    Classify a window from z5 alone (data mode: what a displacement sensor gives).

    Poincare section in delay coordinates (z5 on the section, z5 a quarter period earlier), the
    period test on it, Rosenstein's exponent of the series (embedding 6, lag a quarter period,
    neighbours at least a period apart, fit over half a period) and the classifier with
    DATA_LLE_ZERO_BAND. A time-series exponent reads positive on periodic orbits too, so the
    period test decides first; lambda_2 and the residual are not available (NaN, empty).

    Parameters
    ----------
    z5 : array_like, shape (n,)
        Consecutive samples of z5 = p / b_c.
    cycles : array_like, shape (n,)
        Their forcing cycles (integer cycles on the section).
    samples_per_period : int
        Samples per forcing period, divisible by 4.
    omega : float
        The forcing frequency (nondimensional): the sample step is 2 pi / (omega spp).
    period_rtol, max_period
        Those of ``analysis.detect_period``.

    Returns
    -------
    WindowResult
        lambda_1 per unit of nondimensional time, periods in forcing periods.

    Raises
    ------
    ValueError
        For fewer than MIN_WINDOW_PERIODS + 1 section samples a quarter period into the
        window, or ``samples_per_period`` not divisible by 4.

    """
    z5 = np.asarray(z5, dtype=float)
    if samples_per_period % 4:
        raise ValueError('data mode needs samples_per_period divisible by 4')
    quarter = samples_per_period // 4
    idx = section_indices(cycles)
    idx = idx[idx >= quarter]
    if idx.size < MIN_WINDOW_PERIODS + 1:
        raise ValueError(f'a window needs {MIN_WINDOW_PERIODS + 1} section samples, '
                         f'got {idx.size}')
    section = np.stack([z5[idx], z5[idx - quarter]], axis=1)
    dt = 2.0 * np.pi / omega / samples_per_period
    lle = rosenstein_lle(z5[idx[0] - quarter:idx[-1] + 1], dt, emb_dim=6, lag=quarter,
                         min_tsep=samples_per_period, fit_len=samples_per_period // 2)
    scale = float(np.ptp(z5[idx[0]:idx[-1] + 1]))
    ind = indicators_from_section(section, scale, lle, float('nan'), period_rtol, max_period)
    reg = classify(ind, DATA_LLE_ZERO_BAND)
    return WindowResult(reg.regime, reg.period, reg.confidence, reg.reason, lle, float('nan'),
                        float('nan'), float(ind.zero_one), int(idx.size - 1), scale,
                        np.empty(0))


MODES = {'twin': streams.STATE, 'data': streams.SERIES}
"""Row layout of the tracker's input in each mode (``core.streams``)."""
TIME_COLUMN = streams.STATE['t']
assert all(layout['t'] == TIME_COLUMN for layout in MODES.values())
CYCLE_TOL = 1e-6
Z_COLUMNS = (streams.STATE['z1'], streams.STATE['z6'] + 1)
"""The slice of z1 .. z6 in a ``streams.STATE`` row."""


@dataclass
class WindowEvent:
    """
    One analysed window: its result, its rows (n, len(layout)), the alert after hysteresis.

    ``rows`` is a read-only view of the tracker's rows (which it never writes in place): it
    stays valid after later ``add`` calls and costs no copy per window.
    """

    result: WindowResult
    rows: NDArray[np.float64] = field(repr=False)
    section: NDArray[np.intp] = field(repr=False)   # indices of the section samples in rows
    alert: Optional[str]                    # regime name after hysteresis, None undecided
    alert_changed: bool

    @property
    def t_start(self) -> float:
        """Return the nondimensional time of the window's first row."""
        return float(self.rows[0, TIME_COLUMN])

    @property
    def t_end(self) -> float:
        """Return the nondimensional time of the window's last row."""
        return float(self.rows[-1, TIME_COLUMN])


class WindowTracker:
    """
    Sliding-window regime tracking over a received sample stream: the monitor's logic.

    Feed parameter announcements (``set_params``) and sample rows (``add``; layout
    ``streams.STATE`` in 'twin' mode, ``streams.SERIES`` in 'data' mode) in arrival order; ``add``
    returns the WindowEvents that became due, one per ``hop_periods`` forcing periods once
    ``window_periods`` are held. The decision depends on the data only (not on wall-clock
    timing), so a recording replayed through a tracker gives the windows and alerts the live
    monitor gave. The window restarts on a new parameter epoch and when the stream is not
    continuous (cycle step other than 1 / samples_per_period, or time not increasing);
    ``resets`` lists the reasons. An alert changes only after ``hysteresis_windows``
    consecutive windows agree. In 'twin' mode the shadow model's tangent vectors are carried
    along the stream across windows (module docstring); they restart with the window.
    """

    def __init__(self, window_periods: int = 64, hop_periods: int = 16,
                 hysteresis_windows: int = 2, period_rtol: float = DEFAULT_PERIOD_RTOL,
                 max_period: int = MAX_PERIOD, mode: str = 'twin'):
        if mode not in MODES:
            raise ValueError(f'unknown mode {mode!r} (known: {", ".join(MODES)})')
        self.mode = mode
        self.layout = MODES[mode]
        self._cycle = self.layout['cycle']
        if window_periods < MIN_WINDOW_PERIODS:
            raise ValueError(f'window_periods must be >= {MIN_WINDOW_PERIODS}')
        if hop_periods < 1 or hysteresis_windows < 1:
            raise ValueError('hop_periods and hysteresis_windows must be >= 1')
        self.window_periods, self.hop_periods = int(window_periods), int(hop_periods)
        self.hysteresis_windows = int(hysteresis_windows)
        self.period_rtol, self.max_period = period_rtol, max_period
        self.params = None
        self.steps_per_period = None
        self.samples_per_period = None
        self.since_cycle = 0.0
        self.epoch = None
        self.alert = None
        self.resets = []
        self.discontinuities = 0      # resets because the stream was not continuous
        self.alert_current = False    # the alert was confirmed by windows since the last reset
        self.windows = 0
        self.windows_since_reset = 0
        self._shadow = None
        self._candidate, self._count = None, 0
        self._clear()

    def _clear(self):
        self._rows = np.empty((0, len(self.layout)))
        self._last_end = None
        # the integrated periods, by section cycle k (consecutive): log growth (3,), the
        # prediction of z_{k+1} (6,) and the period's length
        self._period_cycle = np.empty(0, np.int64)
        self._period_growth = np.empty((0, 3))
        self._period_predicted = np.empty((0, 6))
        self._period_length = np.empty(0)
        self._done_cycle = None     # the last section cycle whose period was integrated
        self._stream_start = None   # where the stream's tangent vectors (re)started
        if self._shadow is not None:
            self._shadow.disable_tangent()

    def reset(self, why: str, clear_alert: bool = False) -> None:
        """Empty the window (and forget the alert with ``clear_alert``); record why."""
        self.resets.append(why)
        self.windows_since_reset = 0
        self.alert_current = False
        self._clear()
        self._candidate, self._count = None, 0
        if clear_alert:
            self.alert = None

    def set_params(self, params: GearParams, steps_per_period: int, samples_per_period: int,
                   epoch: Optional[int] = None, since_cycle: float = 0.0) -> None:
        """
        Announce the plant's parameters; a new ``epoch`` restarts the window.

        ``steps_per_period``: the plant's RK4 steps per forcing period, divisible by its
        ``samples_per_period`` (ValueError otherwise); ``since_cycle``: the forcing cycle from
        which rows belong to these parameters (earlier rows are dropped).
        """
        if steps_per_period % samples_per_period:
            raise ValueError('samples_per_period must divide steps_per_period')
        new_epoch = self.params is None or epoch != self.epoch
        self.params, self.epoch = params, epoch
        self._variants = {}
        self.steps_per_period, self.samples_per_period = steps_per_period, samples_per_period
        self.since_cycle = since_cycle
        if self._shadow is None or self._shadow.steps_per_period != steps_per_period:
            self._shadow = GearStepper(params, steps_per_period)
        if new_epoch:
            self.reset(f'new parameters (epoch {epoch}, omega {params.omega:g}, backlash '
                       f'{params.backlash:g}) from cycle {since_cycle:g}')

    @property
    def stream_start(self) -> Optional[int]:
        """Return the section cycle where the tangent vectors last (re)started, None before."""
        return self._stream_start

    def _params_at(self, row):
        """Return the parameters with the omega and backlash a sample row carries."""
        key = (float(row[streams.STATE['omega']]), float(row[streams.STATE['backlash']]))
        if key not in self._variants:
            self._variants[key] = self.params.with_changes(omega=key[0], backlash=key[1])
        return self._variants[key]

    def _param_runs(self, rows):
        """
        Return [(start, end, params)]: the runs of rows (n, len(STATE)) with equal parameters.

        A live ramp changes omega or backlash from row to row; otherwise there is one run.
        """
        keys = rows[:, [streams.STATE['omega'], streams.STATE['backlash']]]
        cuts = np.flatnonzero(np.any(keys[1:] != keys[:-1], axis=1)) + 1
        bounds = np.concatenate([[0], cuts, [rows.shape[0]]])
        return [(int(a), int(b), self._params_at(rows[a]))
                for a, b in zip(bounds[:-1], bounds[1:])]

    def breaks(self, rows: NDArray[np.float64]) -> NDArray[np.intp]:
        """
        Return the indices j where ``rows`` (n, len(layout)) do not continue from row j to j + 1.

        Continuous: a cycle step of 1 / samples_per_period and an increasing time (``add``).
        """
        return np.flatnonzero(self.broken(rows[:, self._cycle], rows[:, self.layout['t']]))

    def broken(self, cycles: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Return (n - 1,) bool: where rows with ``cycles`` and times ``t`` (n,) break."""
        dc, dt = np.diff(cycles), np.diff(t)
        return (np.abs(dc - 1.0 / self.samples_per_period) > CYCLE_TOL) | ~(dt > 0)

    def rows_valid(self, rows: NDArray[np.float64]) -> bool:
        """
        Return whether every row's omega and backlash give valid parameters (twin mode).

        ``add`` raises ValueError for rows whose parameters the model rejects; in data mode the
        rows carry none (always True).
        """
        if self.mode != 'twin':
            return True
        keys = rows[:, [streams.STATE['omega'], streams.STATE['backlash']]]
        cuts = np.flatnonzero(np.any(keys[1:] != keys[:-1], axis=1)) + 1
        try:
            for i in np.concatenate([[0], cuts]):
                self._params_at(rows[i])
        except (ValueError, ArithmeticError):
            return False
        return True

    def add(self, rows: ArrayLike) -> list[WindowEvent]:
        """Append rows (n, len(layout)) and return the WindowEvents now due (possibly none)."""
        rows = np.asarray(rows, dtype=float).reshape(-1, len(self.layout))
        if self.params is None:
            return []
        rows = rows[rows[:, self._cycle] >= self.since_cycle - CYCLE_TOL]
        if rows.shape[0] == 0:
            return []
        step = 1.0 / self.samples_per_period
        joined = np.concatenate([self._rows[-1:], rows])
        t = self.layout['t']
        bad = self.breaks(joined)
        if bad.size:
            j, c = bad[-1], self._cycle
            self.discontinuities += 1
            self.reset(f'sample stream not continuous: cycle {joined[j, c]:.6g} -> '
                       f'{joined[j + 1, c]:.6g}, t {joined[j, t]:.6g} -> {joined[j + 1, t]:.6g} '
                       f'(expected a cycle step of {step:g})')
            self._rows = joined[j + 1:]
        else:
            self._rows = np.concatenate([self._rows, rows])
        if self.mode == 'twin':
            self._follow_stream()
        events = []
        sec = section_indices(self._rows[:, self._cycle])
        cycles = np.round(self._rows[sec, self._cycle])
        due = self._due_windows(cycles)
        while self._rows[-1, self._cycle] >= self._next_due() - CYCLE_TOL:
            event = self._next_window(sec, cycles, due)
            if event is None:
                break
            events.append(event)
        keep = (self.window_periods + 2) * self.samples_per_period
        if self._rows.shape[0] > 2 * keep:
            self._rows = self._rows[-keep:]
        return events

    def _follow_stream(self):
        """
        Integrate every period of the stream whose end sample has arrived, once.

        One compiled call per run of periods with equal parameters (``GearStepper.shadow``):
        re-seeded at each section sample, tangent vectors carried on from the previous period.
        """
        sec = section_indices(self._rows[:, self._cycle])
        if sec.size < 2:
            return
        cycles = np.round(self._rows[sec, self._cycle]).astype(np.int64)
        start = 0 if self._done_cycle is None else int(np.searchsorted(cycles,
                                                                       self._done_cycle + 1))
        todo = np.arange(start, sec.size - 1)
        if todo.size == 0:
            return
        z = Z_COLUMNS
        for a, b, params in self._param_runs(self._rows[sec[todo + 1]]):
            if params is not self._shadow.params:
                self._shadow.set_params(params)
            if not self._shadow.Q.shape[0]:
                self._stream_start = int(cycles[todo[a]])
            ks = cycles[todo[a:b]]
            predicted, growth = self._shadow.shadow(self._rows[sec[todo[a:b]], z[0]:z[1]], ks[0])
            growth = growth.copy()
            growth[ks < self._stream_start + STREAM_TANGENT_TRANSIENT] = np.nan  # alignment
            self._period_cycle = np.concatenate([self._period_cycle, ks])
            self._period_growth = np.concatenate([self._period_growth, growth])
            self._period_predicted = np.concatenate([self._period_predicted, predicted])
            self._period_length = np.concatenate([self._period_length,
                                                  np.full(ks.size, 2.0 * np.pi / params.omega)])
        self._done_cycle = int(cycles[todo[-1]])

    def _window_periods(self, first, n):
        """Return (growth, predicted, length) of the n integrated periods from cycle ``first``."""
        i = int(np.searchsorted(self._period_cycle, first))
        if i + n > self._period_cycle.size or self._period_cycle[i] != first \
                or self._period_cycle[i + n - 1] != first + n - 1:
            raise RuntimeError(f'periods {first} .. {first + n - 1} were not integrated')
        return (self._period_growth[i:i + n], self._period_predicted[i:i + n],
                self._period_length[i:i + n])

    def _forget_periods(self, before):
        """Drop the integrated periods before section cycle ``before``."""
        i = int(np.searchsorted(self._period_cycle, before))
        if i:
            self._period_cycle = self._period_cycle[i:]
            self._period_growth = self._period_growth[i:]
            self._period_predicted = self._period_predicted[i:]
            self._period_length = self._period_length[i:]

    def _next_due(self):
        """Return the section cycle at which the next window ends."""
        first = np.ceil(self.since_cycle - CYCLE_TOL) + self.window_periods
        if self._last_end is None:
            return first
        return self._last_end + self.hop_periods

    def _due_windows(self, cycles):
        """
        Return (indices, their cycles): the section samples that may end a window, in order.

        ``cycles``: the forcing cycles of the held section samples (increasing). Windows end on
        a fixed grid of forcing cycles, since_cycle + W + j hop (j = 0, 1, ...), whatever the
        first sample received: two receivers of the same stream (the monitor and a recorder
        that subscribed later) analyse the same windows. A window needs W samples before its
        end.
        """
        W = self.window_periods
        first = np.ceil(self.since_cycle - CYCLE_TOL) + W
        on_grid = (cycles >= first) & (np.mod(cycles - first, self.hop_periods) == 0)
        due = np.flatnonzero(on_grid & (np.arange(cycles.size) >= W))
        return due, cycles[due]

    def _next_window(self, sec, cycles, due):
        """
        Analyse the earliest due window after the last one, if any.

        ``sec``: the indices of the held rows on the section, ``cycles`` their forcing cycles,
        ``due``: ``_due_windows(cycles)``.
        """
        W = self.window_periods
        if sec.size < W + 1:
            return None
        # the first due end after the last window's (the due cycles increase)
        j = 0 if self._last_end is None else int(np.searchsorted(due[1], self._last_end,
                                                                 side='right'))
        if j >= due[0].size:
            return None
        end = due[0][j]
        window = self._rows[sec[end - W]:sec[end] + 1]
        self._last_end = float(cycles[end])
        if self.mode == 'twin':
            z = window[:, Z_COLUMNS[0]:Z_COLUMNS[1]]
            growth, predicted, durations = self._window_periods(int(cycles[end - W]), W)
            received = z[sec[end - W + 1:end + 1] - sec[end - W]]
            exps = exponents_from_growth(growth, durations, predicted, received)
            self._forget_periods(int(cycles[end]) + self.hop_periods - W)  # later windows'
            result = analyse_window(self._params_at(self._rows[sec[end - W + 1]]),
                                    self.steps_per_period, z, window[:, self._cycle],
                                    self.period_rtol, self.max_period, exponents=exps,
                                    section=sec[end - W:end + 1] - sec[end - W])
        else:
            result = analyse_series(window[:, streams.SERIES['z5']], window[:, self._cycle],
                                    self.samples_per_period,
                                    self.params.omega, self.period_rtol, self.max_period)
        self.windows += 1
        self.windows_since_reset += 1
        if result.regime == self._candidate:
            self._count += 1
        else:
            self._candidate, self._count = result.regime, 1
        confirmed = self._count >= self.hysteresis_windows
        changed = confirmed and result.regime != self.alert
        if confirmed:
            self.alert, self.alert_current = result.regime, True
        window.flags.writeable = False          # a view of the rows: theirs stay writable
        return WindowEvent(result, window, sec[end - W:end + 1] - sec[end - W], self.alert,
                           changed)

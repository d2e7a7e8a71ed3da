"""
The source's study as functions: analyse points (many lanes at once) and sweep a parameter.

Each point: ``transient_periods`` forcing periods discarded, then ``record_periods`` periods with
the tangent system on (lambda_1, lambda_2 of the full 6-D system and lambda_mesh of the (z5, z6)
block), the Poincare section at phase 0, the local maxima of z5 and its range, then the
classifier. Exponents are per unit of nondimensional time t = omega_n tau.
"""

from dataclasses import dataclass, field

import numpy as np

from .analysis import DEFAULT_PERIOD_RTOL, MAX_PERIOD
from .lyapunov import two_trajectory_lle
from .regime import classify, indicators_from_section
from .stepper import GearStepper

SWEEPABLE = ('omega', 'backlash')
SWEEP_MODES = ('fresh', 'up', 'down')


@dataclass(frozen=True)
class StudySettings:
    """Run lengths and resolution (defaults: the issue's 1000 + 200 periods at 256 steps)."""

    transient_periods: int = 1000
    record_periods: int = 200
    steps_per_period: int = 256
    samples_per_period: int = 1     # time-history samples kept per period (1 = section only)
    period_rtol: float = DEFAULT_PERIOD_RTOL
    max_period: int = MAX_PERIOD
    max_peaks_per_period: int = 8

    def __post_init__(self):
        for name in ('transient_periods', 'record_periods', 'steps_per_period',
                     'samples_per_period', 'max_period', 'max_peaks_per_period'):
            value = getattr(self, name)
            if int(value) != value or value < (0 if name == 'transient_periods' else 1):
                raise ValueError(f'{name} must be a positive integer, got {value!r}')
        if self.steps_per_period % self.samples_per_period:
            raise ValueError('samples_per_period must divide steps_per_period')
        if self.record_periods < 20:
            raise ValueError('record_periods must be >= 20 for the period and 0-1 tests')


@dataclass
class PointResult:
    """Everything known about one point (nondimensional)."""

    omega: float
    backlash: float
    regime: str
    period: object
    lle: float
    lle2: float
    lle_mesh: float
    zero_one: float
    confidence: float
    reason: str
    section: np.ndarray = field(repr=False)      # (record_periods, 6) Poincare samples
    peaks: np.ndarray = field(repr=False)        # local maxima of z5
    history: np.ndarray = field(repr=False)      # (record_periods * samples_per_period, 6)
    final_state: np.ndarray = field(repr=False)
    local_lle: np.ndarray = field(repr=False)    # per-period finite-time lambda_1

    def summary(self):
        """Return the point in the project's JSON vocabulary."""
        return {'omega': self.omega, 'backlash': self.backlash, 'regime': self.regime,
                'period': self.period, 'lle': self.lle, 'lle2': self.lle2,
                'lle_mesh': self.lle_mesh, 'confidence': self.confidence}


def analyse_points(params_list, settings=StudySettings(), state=None, progress=None,
                   chunk_periods=50):
    """
    Analyse every parameter set of ``params_list`` as one batch (lanes run in parallel).

    ``state``: initial state (6,) or (6, L); default the static equilibrium of each lane.
    ``progress``: optional callable(n_periods_done) called after each chunk.
    """
    stepper = GearStepper(list(params_list), settings.steps_per_period, state)
    L, N = stepper.n_lanes, settings.steps_per_period
    done = 0
    while done < settings.transient_periods:
        n = min(chunk_periods, settings.transient_periods - done)
        stepper.advance_periods(n)
        done += n
        if progress:
            progress(n)
    stepper.enable_tangent()
    capacity = settings.record_periods * settings.max_peaks_per_period
    peaks = (np.full((capacity, L), np.nan), np.zeros(L, np.int64))
    z5_range = np.stack([np.full(L, np.inf), np.full(L, -np.inf)])
    records, growth = [], []
    done = 0
    while done < settings.record_periods:
        n = min(chunk_periods, settings.record_periods - done)
        res = stepper.advance_periods(n, record_every=N // settings.samples_per_period,
                                      peaks=peaks, z5_range=z5_range)
        records.append(res.records)
        growth.append(res.log_growth)
        done += n
        if progress:
            progress(n)
    history = np.concatenate(records)                       # (n_rec, 6, L)
    log_growth = np.concatenate(growth)                     # (record_periods, 3, L)
    section = history[settings.samples_per_period - 1::settings.samples_per_period]
    periods_t = 2.0 * np.pi / np.array([p.omega for p in stepper.lane_params])
    exps = log_growth.mean(axis=0) / periods_t              # (3, L)
    diverged = stepper.diverged()
    out = []
    for lane, p in enumerate(stepper.lane_params):
        scale = z5_range[1, lane] - z5_range[0, lane]
        lle, lle2, lle_mesh = exps[:, lane]
        if diverged[lane]:
            lle = lle2 = lle_mesh = float('nan')
        ind = indicators_from_section(section[:, 4:6, lane], scale, lle, lle2,
                                      settings.period_rtol, settings.max_period)
        reg = classify(ind)
        n_peaks = min(int(peaks[1][lane]), capacity)
        out.append(PointResult(
            omega=p.omega, backlash=p.backlash, regime=reg.regime, period=reg.period,
            lle=float(lle), lle2=float(lle2), lle_mesh=float(lle_mesh),
            zero_one=float(ind.zero_one), confidence=reg.confidence, reason=reg.reason,
            section=section[:, :, lane].copy(), peaks=peaks[0][:n_peaks, lane].copy(),
            history=history[:, :, lane].copy(), final_state=stepper.Z[:, lane].copy(),
            local_lle=log_growth[:, 0, lane] / periods_t[lane]))
    return out


def sweep_values(name, start, stop, points):
    """Return validated, evenly spaced values of a sweepable parameter."""
    if name not in SWEEPABLE:
        raise ValueError(f'cannot sweep {name!r} (sweepable: {", ".join(SWEEPABLE)})')
    if not (np.isfinite(start) and np.isfinite(stop)):
        raise ValueError('sweep bounds must be finite')
    if stop <= start:
        raise ValueError(f'sweep range is empty or inverted: {start} .. {stop}')
    if int(points) != points or points < 2:
        raise ValueError(f'--points must be an integer >= 2, got {points!r}')
    lower = 0.0 if name == 'backlash' else np.nextafter(0.0, 1.0)
    if start < lower:
        raise ValueError(f'{name} must be {"> 0" if name == "omega" else ">= 0"}, got {start}')
    return np.linspace(start, stop, int(points))


def sweep(base, name, values, settings=StudySettings(), mode='fresh', progress=None):
    """
    Sweep parameter ``name`` of ``base`` over ``values``.

    mode 'fresh': every point from the static equilibrium, all points as one parallel batch.
    mode 'up' / 'down': continuation, each point starts from the previous point's final state,
    in increasing / decreasing order (results are returned in the order of ``values``).
    """
    if mode not in SWEEP_MODES:
        raise ValueError(f'unknown sweep mode {mode!r} (known: {", ".join(SWEEP_MODES)})')
    params = [base.with_changes(**{name: float(v)}) for v in values]
    if mode == 'fresh':
        return analyse_points(params, settings, progress=progress)
    order = np.argsort(values)
    if mode == 'down':
        order = order[::-1]
    results = [None] * len(params)
    state = None
    for i in order:
        (res,) = analyse_points([params[i]], settings, state=state, progress=progress)
        results[i] = res
        state = res.final_state if np.all(np.isfinite(res.final_state)) else None
    return results


def wolf_lle(params, state, n_periods, steps_per_period=256, d0=1e-8, seed=0):
    """
    Largest exponent of the gear by two trajectories (Wolf), renormalised once per period.

    Uses the same stepper as everything else, with the reference and the neighbour as two lanes.
    ``state``: the starting state (on the attractor, after a transient). Returns lambda_1 per unit
    of nondimensional time.
    """
    stepper = GearStepper([params, params], steps_per_period)

    def advance(X):
        stepper.reseed(X, stepper.step_index)
        stepper.advance_periods(1)
        X[:] = stepper.Z

    lle, _ = two_trajectory_lle(advance, state, 2.0 * np.pi / params.omega, n_periods, d0, seed)
    return lle

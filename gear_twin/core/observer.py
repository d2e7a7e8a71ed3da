"""
State observer of the gear model: z1..z6 and the backlash b from measured channels alone.

Everything here is nondimensional (``params``): the measured channels come in already scaled
(``MEASUREMENTS``: accelerations over b_c omega_n^2, transmission error over b_c), the time base is
the forcing phase in cycles (mesh periods, measured: teeth x shaft angle / 2 pi, see
``operating_point``), omega the measured operating point. The estimated vector is
``x = (z1, .., z6, b)`` (``ESTIMATE_NAMES``); with ``estimate_backlash`` off b stays fixed.

Both estimators propagate their columns (the mean and its perturbations for the extended
Kalman filter, the sigma points for the unscented one) as the lanes of one ``GearStepper``,
the twin's own phase-locked RK4 with located kinks, each lane with its own backlash
(``GearStepper.set_operating_point`` at every sample), never a second integration loop. The
lanes run without step maps: a prediction makes a few steps (steps_per_period /
samples_per_period) at an omega and b that change with every sample, where a map build (3 N
RK4 steps per lane) would cost more than the steps it serves.

``ukf``
    Unscented Kalman filter (scaled sigma points, 2 n + 1 lanes), compiled
    (``integrate.ukf``), the default (``DEFAULT_METHOD``: why, there).
``ekf``
    Extended Kalman filter, compiled (``integrate.ekf``): the state-transition matrix of each
    prediction is the forward difference over lanes (one lane per state component and one for
    b). Inside one dead-zone branch it equals the product of the branch's step maps
    (``integrate.maps``); across a contact change it also holds the jump of the
    linearisation there (the saltation matrix), which a product of branch maps misses. The
    alternative compared (docs/observer.md).

Each ``GearObserver.update`` returns an ``ObserverUpdate``: the estimate, the covariance
diagonal, the innovations, the normalised innovation squared (NIS) and the windowed chi-square
test of the NIS sum, the model-mismatch signal. Bad input never raises: a sample is rejected
with a reason, or the filter restarts with one (``RESTART_REASONS``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

from .geometry import MEASURED_CHANNELS, measured_channels, Scales
from .integrate import ekf as compiled_ekf, ukf as compiled_ukf
from .observables import dead_zone
from .params import FIELD_INFO, GearParams, STATE_NAMES
from .stepper import DIVERGENCE_LIMIT, GearStepper, static_equilibrium

ESTIMATE_NAMES = STATE_NAMES + ('backlash',)
"""The estimated vector: z1..z6 (b_c, per unit t) and the half backlash b (b_c)."""
N_EST = len(ESTIMATE_NAMES)
B_INDEX = N_EST - 1
MEASUREMENTS = MEASURED_CHANNELS
"""Measured channels the observer reads (``geometry.MEASURED_CHANNELS``), here nondimensional:
the accelerations dz2/dt and dz4/dt of the two gears on their bearings (m/s^2 over
b_c omega_n^2) and the transmission error z5 + epsilon cos(phase), i.e. p + e (m over b_c)."""
_UNIT_SCALES = Scales(1.0, 1.0, 1.0)
"""omega_n = b_c = m_c = 1: ``geometry.measured_channels`` then gives nondimensional values."""
METHODS = ('ekf', 'ukf')
DEFAULT_METHOD = 'ukf'
"""The estimator a config names by default: from the transmission error at omega 3.0 (the
seed's period-1 orbit, contact only up to z5 = 1.107) the extended filter never learns a prior
backlash 5 % high: its own trajectory stays out of contact below b = 1.05, so every forward
difference in b is zero and b's variance never moves, where the unscented filter's sigma points
reach the contact and b comes within 1.1e-4 of the asset's on four noise seeds
(docs/observer.md). It costs about 1.25 times the extended filter per sample."""
EPS = 1e-6
"""The displacement of the extended Kalman filter's forward differences (b_c, per unit t)."""
_OMEGA_RANGE, _BACKLASH_RANGE = FIELD_INFO['omega'][1], FIELD_INFO['backlash'][1]
"""The model's ranges (``GearParams``), which the filter's lanes must stay in."""
_DISPLACED = (np.arange(6), np.arange(1, 7))
"""Lane j + 1 of a prediction starts with state component j displaced by EPS."""

OK, WARN, ERROR = 'ok', 'warn', 'error'
"""Levels of an ``ObserverUpdate``: tracking, model mismatch (or converging after a restart),
diverged / lost / a rejected sample."""


def model_rhs(params: GearParams, Z: NDArray[np.float64], b: ArrayLike,
              phase_rad: float) -> NDArray[np.float64]:
    """
    Return dz/dt (6, L) of the model (``params`` docstring) at states Z (6, L), backlash b (L,).

    Vectorised over columns (the accelerations are rows 1 and 3); ``phase_rad`` is the forcing
    phase omega t (rad). numpy: with ``measure``, the written-out measurement model that the
    filters' compiled one (``integrate.ekf.measurement``) is checked against (test_observer).
    """
    z1, z2, z3, z4, z5, z6 = Z
    g = float(params.stiffness_variation(phase_rad))
    if params.bearing_clearances:
        fb1, fb2 = dead_zone(z1, params.clearance_1), dead_zone(z3, params.clearance_2)
    else:
        fb1, fb2 = z1, z3
    fh = g * dead_zone(z5, b)
    w = params.omega
    forcing = params.f_m + w * w * (params.f_at * math.sin(phase_rad)
                                    + params.epsilon * math.cos(phase_rad))
    a13, a23 = 2.0 * params.zeta13, 2.0 * params.zeta23
    return np.stack([
        z2,
        -2.0 * params.zeta11 * z2 - a13 * z6 - params.k11 * fb1 - params.k13 * fh + params.f_b1,
        z4,
        -2.0 * params.zeta22 * z4 + a23 * z6 - params.k22 * fb2 + params.k23 * fh + params.f_b2,
        z6,
        -2.0 * params.zeta33 * z6 - (a13 * z2 - a23 * z4) - params.k33 * fh + forcing])


def measure(params: GearParams, channels: Sequence[str], Z: NDArray[np.float64], b: ArrayLike,
            phase_rad: float) -> NDArray[np.float64]:
    """
    Return the measured channels (m, L) of states Z (6, L), nondimensional (``MEASUREMENTS``).

    ``b`` (L,) the backlash of each column, ``phase_rad`` the forcing phase (rad). The channels
    are ``geometry.measured_channels`` (the one definition of what an asset measures) in units
    of b_c and omega_n, its derivatives from ``model_rhs``.
    """
    Z = np.asarray(Z, dtype=float)
    dz = model_rhs(params, Z, b, phase_rad)
    phase = np.full(Z.shape[1], phase_rad)
    out = measured_channels(Z.T, dz.T, phase, params.epsilon, _UNIT_SCALES)
    return out[:, [MEASUREMENTS.index(c) for c in channels]].T


@dataclass(frozen=True)
class ObserverConfig:
    """
    Settings of a ``GearObserver`` (all nondimensional).

    channels: the measured channels (``MEASUREMENTS``) in the order of a measurement vector.
    noise_std: each channel's measurement noise standard deviation (same order).
    method: 'ekf' or 'ukf'. steps_per_period: the stepper's RK4 steps per forcing period;
    samples_per_period: the estimate is also given on this regular phase grid
    (``ObserverUpdate.grid_states``, for the twin's gear/state stream), a divisor of
    steps_per_period.
    estimate_backlash: augment the state with b. process_noise: spectral density of white
    acceleration noise on z2, z4, z6 (per unit t), the model error the filter allows for.
    backlash_noise: spectral density of the random walk of b (per unit t), how fast b may drift.
    initial_std: prior standard deviation of z1..z6 around the static equilibrium and of b
    (relative to the prior b). nis_window_periods: forcing periods summed by the mismatch test;
    mismatch_alpha: its false-alarm probability per window (1e-7: at time scale 1 ten minutes are
    2.6e5 windows of 10 periods, so a filter whose NIS were chi-square would raise a false WARN in
    10 minutes with a probability of about 3 %; its tail at the contacts is heavier,
    docs/observer.md). max_gap_periods: a longer gap
    between samples restarts the filter. divergence_nis: a single-sample NIS above this for
    ``divergence_samples`` samples in a row counts as diverged. settle_periods: periods after a
    (re)start before the mismatch test runs (the filter converging, 'converging');
    settle_backlash_std: with the backlash estimated, the test also waits until the filter's
    own standard deviation of b is at most this fraction of b (its convergence by its own
    covariance; 0.5 %: below the transmission error's noise at 30 dB, 0.85-1.7 % of b on the
    seed's orbits, so the linearisation at the contacts holds); once both hold the test runs
    until the next restart.
    saturation: each channel's full scale (same order, nondimensional) or None: a value at or
    beyond it is a saturated sensor and left out of the update like a missing one.
    """

    channels: tuple = MEASURED_CHANNELS[:2]
    noise_std: tuple = (0.01, 0.01)
    method: str = DEFAULT_METHOD
    steps_per_period: int = 128
    samples_per_period: int = 16
    estimate_backlash: bool = True
    process_noise: float = 1e-6
    backlash_noise: float = 1e-9
    initial_std: tuple = (0.1, 0.3, 0.1, 0.3, 1.0, 1.0, 0.1)
    nis_window_periods: float = 10.0
    settle_periods: float = 20.0
    settle_backlash_std: float = 0.005
    mismatch_alpha: float = 1e-7
    max_gap_periods: float = 2.0
    divergence_nis: float = 1e4
    divergence_samples: int = 16
    saturation: Optional[tuple] = None

    def __post_init__(self):
        """Check the settings; ValueError names the one that is wrong."""
        channels = tuple(self.channels)
        if not channels or any(c not in MEASUREMENTS for c in channels) \
                or len(set(channels)) != len(channels):
            raise ValueError(f'channels must be distinct names of {MEASUREMENTS}, '
                             f'got {self.channels!r}')
        noise = tuple(float(s) for s in self.noise_std)
        if len(noise) != len(channels) or not all(math.isfinite(s) and s > 0 for s in noise):
            raise ValueError(f'noise_std must be {len(channels)} positive numbers, '
                             f'got {self.noise_std!r}')
        if self.method not in METHODS:
            raise ValueError(f'method must be one of {METHODS}, got {self.method!r}')
        for name in ('steps_per_period', 'samples_per_period'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f'{name} must be a positive integer, got {value!r}')
        if self.steps_per_period < 8 or self.steps_per_period % self.samples_per_period:
            raise ValueError(f'samples_per_period {self.samples_per_period} must divide '
                             f'steps_per_period {self.steps_per_period} (>= 8)')
        if len(tuple(self.initial_std)) != N_EST:
            raise ValueError(f'initial_std must be {N_EST} numbers')
        for name in ('process_noise', 'backlash_noise', 'nis_window_periods', 'settle_periods',
                     'settle_backlash_std', 'mismatch_alpha', 'max_gap_periods', 'divergence_nis'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
        if self.saturation is not None:
            full = tuple(float(s) for s in self.saturation)
            if len(full) != len(channels) or not all(s > 0 for s in full):
                raise ValueError(f'saturation must be {len(channels)} positive numbers or None, '
                                 f'got {self.saturation!r}')
            object.__setattr__(self, 'saturation', full)
        object.__setattr__(self, 'channels', channels)
        object.__setattr__(self, 'noise_std', noise)


@dataclass
class ObserverUpdate:
    """
    What one ``GearObserver.update`` produced (nondimensional).

    estimate (7,): z1..z6 and b after the update (the prediction where the sample was rejected);
    cov_diag (7,): the diagonal of their covariance; innovation (m,): measured minus predicted
    channels (NaN where not used); nis: the normalised innovation squared of this sample (NaN if
    none); nis_sum, nis_dof: the windowed sum and its degrees of freedom; p_value: the
    chi-square probability of a sum at least this large (1.0 until a window is full); level
    (OK, WARN, ERROR) and reason (text, '' when tracking); restarted: the filter restarted at
    this sample; cycle: the forcing cycle (step index / steps_per_period) of the estimate.
    grid_cycles (k,), grid_states (k, 6): the estimate propagated from the last update over the
    points of the regular grid (``samples_per_period`` per period) passed since, the last one
    at or before ``cycle`` (predictions: the update at this sample comes after them).
    """

    estimate: NDArray[np.float64]
    cov_diag: NDArray[np.float64]
    innovation: NDArray[np.float64]
    nis: float
    nis_sum: float
    nis_dof: int
    p_value: float
    level: str
    reason: str
    restarted: bool
    cycle: float
    grid_cycles: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))
    grid_states: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 6)))


class GearObserver:
    """
    Kalman filter of the gear model's state (and backlash) from measured channels.

    ``params``: the model (its backlash is the prior b, its omega the first operating point);
    ``config``: an ``ObserverConfig``. Feed samples with ``update(cycle, y, omega)``: ``cycle`` the
    measured forcing phase in cycles (unwrapped, increasing), ``y`` the channels of
    ``config.channels`` (nondimensional, NaN for a channel that is missing), ``omega`` the
    measured operating point. The estimate is propagated on the stepper's phase grid: to the
    step nearest the sample's phase, the remaining fraction of a step (at most half) by a
    first-order correction in the measurement model.
    """

    def __init__(self, params: GearParams, config: Optional[ObserverConfig] = None):
        self.config = config or ObserverConfig()
        self.params = params
        self.prior_backlash = params.backlash
        self.N = self.config.steps_per_period
        self._record_every = self.N // self.config.samples_per_period
        self.m = len(self.config.channels)
        n = N_EST
        self._channel_codes = np.array([MEASUREMENTS.index(c) for c in self.config.channels],
                                       dtype=np.int64)
        self._noise_var = np.square(self.config.noise_std)
        self._records, self._record_steps = np.empty((0, 6)), np.empty(0, dtype=np.int64)
        lanes = compiled_ekf.EKF_LANES if self.config.method == 'ekf' else 2 * n + 1
        self._lanes = GearStepper([params] * lanes, self.N, use_step_maps=False, serial=True)
        self._set_tables(params)
        if self.config.method == 'ukf':
            alpha, beta, kappa = 0.5, 2.0, 0.0
            lam = alpha ** 2 * (n + kappa) - n
            self._ukf_scale = math.sqrt(n + lam)
            self._wm = np.full(2 * n + 1, 0.5 / (n + lam))
            self._wc = self._wm.copy()
            self._wm[0] = lam / (n + lam)
            self._wc[0] = lam / (n + lam) + 1.0 - alpha ** 2 + beta
        self._omega = params.omega
        self.restarts = 0
        self.rejected = 0
        self.restart_reason = ''
        self.restart(None, 'start')

    # -- state ---------------------------------------------------------------------------
    def restart(self, cycle: Optional[float], reason: str) -> None:
        """Start again from the static equilibrium and the prior covariance, keeping b."""
        b = self.x[B_INDEX] if hasattr(self, 'x') and math.isfinite(self.x[B_INDEX]) \
            and 0 < self.x[B_INDEX] <= _BACKLASH_RANGE[1] - EPS else self.prior_backlash
        self.x = np.append(static_equilibrium(self.params.with_changes(backlash=b)), b)
        std = np.array(self.config.initial_std, dtype=float)
        std[B_INDEX] *= self.prior_backlash
        if not self.config.estimate_backlash:
            std[B_INDEX] = 0.0
        self.P = np.diag(std ** 2)
        self.step_index = None if cycle is None else int(round(cycle * self.N))
        self.last_cycle = cycle
        self._first_cycle = cycle
        self._nis = []
        self._nis_dof = []
        self._high_nis = 0
        self._settled = False
        self.samples_since_restart = 0
        if reason != 'start':
            self.restarts += 1
        self.restart_reason = reason

    @property
    def estimate(self) -> NDArray[np.float64]:
        """Return z1..z6 and b now, shape (7,) (a copy)."""
        return self.x.copy()

    @property
    def cycle(self) -> float:
        """Return the forcing cycle of the estimate (NaN before the first sample)."""
        return math.nan if self.step_index is None else self.step_index / self.N

    @property
    def omega(self) -> float:
        """Return the operating point omega of the last sample taken (the model's before)."""
        return self._omega

    def set_params(self, params: GearParams) -> None:
        """Change the model (omega and b are the observer's own; the others take effect now)."""
        self.params = params
        self._set_tables(params)

    def _set_tables(self, params: GearParams) -> None:
        """Give the model to the lanes and to the compiled correction (``integrate.ekf``)."""
        self._lanes.set_params([params] * self._lanes.n_lanes)
        self._packed = params.packed()
        self._tab, self._harm = self._lanes.tabs[0], self._lanes.harms[0]

    # -- filtering -----------------------------------------------------------------------
    def _process_noise(self, dt: float) -> NDArray[np.float64]:
        """Return Q (7, 7) over dt: white acceleration noise on the three DOFs, b a random walk."""
        q = self.config.process_noise
        Q = np.zeros((N_EST, N_EST))
        for i in (0, 2, 4):
            Q[i, i] = q * dt ** 3 / 3.0
            Q[i, i + 1] = Q[i + 1, i] = q * dt ** 2 / 2.0
            Q[i + 1, i + 1] = q * dt
        if self.config.estimate_backlash:
            Q[B_INDEX, B_INDEX] = self.config.backlash_noise * dt
        return Q

    def _predict(self, omega: float, n_steps: int) -> None:
        """Propagate x and P by n_steps steps of the stepper at ``omega``."""
        dt = n_steps * 2.0 * math.pi / (omega * self.N)
        lanes = self._lanes
        if self.config.method == 'ekf':
            b = np.full(lanes.n_lanes, self.x[B_INDEX])
            b[N_EST] += EPS
            Z = np.repeat(self.x[:6, None], lanes.n_lanes, axis=1)
            Z[_DISPLACED] += EPS
        else:
            X = self._sigma_points()
            b, Z = X[B_INDEX], X[:6]
        lanes.set_operating_point(omega, b)
        lanes.reseed(Z, self.step_index)
        res = lanes.advance(n_steps, record_every=self._record_every)
        self._records, self._record_steps = res.records[:, :, 0], res.record_steps
        if self.config.method == 'ekf':
            compiled_ekf.ekf_covariance(lanes.Z, self.x, self.P, EPS, self._process_noise(dt))
        else:
            compiled_ukf.ukf_moments(lanes.Z, b, self._wm, self._wc, self._process_noise(dt),
                                     self.x, self.P)
        self.step_index += n_steps

    def _sigma_points(self) -> NDArray[np.float64]:
        """Return the 2 n + 1 sigma points (7, 15) of x, P (b kept in (0, the model's maximum])."""
        try:
            root = np.linalg.cholesky(self.P)
        except np.linalg.LinAlgError:
            w, v = np.linalg.eigh(self.P)
            root = v * np.sqrt(np.clip(w, 0.0, None))
        S = self._ukf_scale * root
        X = np.concatenate([self.x[:, None], self.x[:, None] + S, self.x[:, None] - S], axis=1)
        X[B_INDEX] = np.clip(X[B_INDEX], 1e-9, _BACKLASH_RANGE[1])
        return X

    def _correct(self, y: NDArray[np.float64], use: NDArray[np.bool_],
                 offset_steps: float) -> tuple[NDArray[np.float64], float, int]:
        """Update x, P with the used channels; return (innovation (m,), NIS, dof)."""
        yu = y[use]
        innovation = np.full(self.m, np.nan)
        nu = np.empty(yu.size)
        if self.config.method == 'ekf':
            nis = compiled_ekf.ekf_correct(
                self.x, self.P, self._packed, self._tab, self._harm, self._omega,
                self.step_index % self.N, float(offset_steps), yu, self._channel_codes[use],
                self._noise_var[use], EPS, nu)
        else:
            try:
                nis = compiled_ukf.ukf_correct(
                    self._sigma_points(), self._wm, self._wc, self._packed, self._tab,
                    self._harm, self._omega, self.step_index % self.N, float(offset_steps), yu,
                    self._channel_codes[use], self._noise_var[use], self.x, self.P, nu)
            except np.linalg.LinAlgError:
                return innovation, math.nan, 0
        if not math.isfinite(nis):
            return innovation, math.nan, 0
        if not self.config.estimate_backlash:
            self.x[B_INDEX] = self.prior_backlash
        innovation[use] = nu
        return innovation, nis, int(use.sum())

    def _healthy(self) -> str:
        """Return '' or why the estimate is unusable (not finite, too large, b out of range)."""
        x, P = self.x, self.P
        if not (np.isfinite(x).all() and np.isfinite(P).all()):
            return 'diverged: estimate not finite'
        if np.abs(x).max() >= DIVERGENCE_LIMIT:
            return 'diverged: estimate beyond the divergence limit'
        if self.config.estimate_backlash and not x[B_INDEX] > 0:
            return 'diverged: backlash estimate not positive'
        if self.config.estimate_backlash and x[B_INDEX] + EPS > _BACKLASH_RANGE[1]:
            return f"diverged: backlash estimate beyond the model's {_BACKLASH_RANGE[1]:g}"
        if P.diagonal().min() < 0:
            return 'diverged: covariance not positive'
        return ''

    def _result(self, innovation, nis, level, reason, restarted):
        window = max(1, int(round(self.config.nis_window_periods * self._samples_per_period())))
        nis_sum = math.fsum(self._nis[-window:])
        dof = sum(self._nis_dof[-window:])
        p_value = 1.0
        self._settled = self._settled or (
            self.last_cycle is not None and self._first_cycle is not None
            and self.last_cycle - self._first_cycle >= self.config.settle_periods
            and self._backlash_settled())
        settled = self._settled
        if not settled:
            del self._nis[:-1], self._nis_dof[:-1]
            if level == OK:
                reason = 'converging'
        elif len(self._nis) >= window and dof:
            p_value = float(special.chdtrc(dof, nis_sum))     # the chi-square survival
            if p_value < self.config.mismatch_alpha and level == OK:
                level, reason = WARN, (f'model mismatch: NIS sum {nis_sum:.4g} over {dof} '
                                       f'degrees of freedom (p = {p_value:.2g})')
        return ObserverUpdate(self.x.copy(), np.diag(self.P).copy(), innovation, nis, nis_sum,
                              dof, p_value, level, reason, restarted, self.cycle,
                              self._record_steps / self.N, self._records.copy())

    def _backlash_settled(self) -> bool:
        """Return whether b's standard deviation is within ``settle_backlash_std`` of b."""
        if not self.config.estimate_backlash:
            return True
        b, var = self.x[B_INDEX], self.P[B_INDEX, B_INDEX]
        return b > 0 and math.sqrt(max(var, 0.0)) <= self.config.settle_backlash_std * b

    def _samples_per_period(self) -> float:
        """Return the mean samples per forcing period seen since the restart (16 before)."""
        if self.samples_since_restart < 2 or self._first_cycle is None:
            return 16.0
        span = self.last_cycle - self._first_cycle
        return (self.samples_since_restart - 1) / span if span > 0 else 16.0

    def update(self, cycle: float, y: ArrayLike, omega: float) -> ObserverUpdate:
        """
        Take one sample: ``y`` (m,) at forcing phase ``cycle`` (cycles) and operating point omega.

        Returns an ``ObserverUpdate``. A sample with a non-positive or non-finite omega or cycle,
        or with a cycle not after the last one, is rejected (ERROR, the estimate unchanged); a
        gap above ``max_gap_periods``, a cycle far behind the last one, or a divergence restart
        the filter (ERROR, ``restarted``). Channels that are NaN are left out of this update.
        """
        nan_inn = np.full(self.m, np.nan)
        self._records, self._record_steps = np.empty((0, 6)), np.empty(0, dtype=np.int64)
        try:
            y = np.asarray(y, dtype=float).reshape(-1)
            cycle, omega = float(cycle), float(omega)
        except (TypeError, ValueError):
            self.rejected += 1
            return self._result(nan_inn, math.nan, ERROR, 'rejected: not numbers', False)
        if y.shape != (self.m,):
            self.rejected += 1
            return self._result(nan_inn, math.nan, ERROR,
                                f'rejected: {y.size} channels, expected {self.m}', False)
        if not (math.isfinite(omega) and omega > 0):
            self.rejected += 1
            return self._result(nan_inn, math.nan, ERROR,
                                f'rejected: operating point omega = {omega:g} (speed zero, '
                                'negative or unknown)', False)
        if not _OMEGA_RANGE[0] <= omega <= _OMEGA_RANGE[1]:
            self.rejected += 1
            return self._result(nan_inn, math.nan, ERROR,
                                f'rejected: operating point omega = {omega:g} outside the '
                                f"model's range [{_OMEGA_RANGE[0]:g}, {_OMEGA_RANGE[1]:g}]",
                                False)
        if not math.isfinite(cycle):
            self.rejected += 1
            return self._result(nan_inn, math.nan, ERROR, 'rejected: phase not finite', False)
        restarted = False
        reason = ''
        if self.step_index is not None:
            if cycle <= self.last_cycle:
                if self.last_cycle - cycle > self.config.max_gap_periods:
                    self.restart(cycle, f'restarted: time went back by '
                                        f'{self.last_cycle - cycle:.3g} periods')
                    restarted, reason = True, self.restart_reason
                else:
                    self.rejected += 1
                    return self._result(nan_inn, math.nan, ERROR,
                                        'rejected: sample not after the last one', False)
            elif cycle - self.last_cycle > self.config.max_gap_periods:
                self.restart(cycle, f'restarted: gap of {cycle - self.last_cycle:.3g} periods')
                restarted, reason = True, self.restart_reason
        else:
            self.step_index = int(round(cycle * self.N))
            self._first_cycle = cycle
        self._omega = omega
        target = int(round(cycle * self.N))
        n_steps = max(0, target - self.step_index)
        try:
            self._predict(omega, n_steps)
            why = self._healthy()
        except ValueError as e:             # the lanes refuse a b outside the model's range
            why = f'diverged: {e}'
        self.last_cycle = cycle
        self.samples_since_restart += 1
        if why:
            self.restart(cycle, why)
            return self._result(nan_inn, math.nan, ERROR, why, True)
        use = np.isfinite(y)
        missing = [c for c, u in zip(self.config.channels, use) if not u]
        saturated = []
        if self.config.saturation is not None:
            over = use & (np.abs(np.where(use, y, 0.0)) >= np.array(self.config.saturation))
            saturated = [c for c, o in zip(self.config.channels, over) if o]
            use &= ~over
        lost = ', '.join(([f'{", ".join(missing)} missing'] if missing else [])
                         + ([f'{", ".join(saturated)} saturated'] if saturated else []))
        if not use.any():
            return self._result(nan_inn, math.nan, ERROR,
                                reason or f'no usable channel ({lost}): prediction only',
                                restarted)
        innovation, nis, dof = self._correct(y, use, cycle * self.N - self.step_index)
        why = self._healthy()
        if not why and math.isfinite(nis) and nis > self.config.divergence_nis:
            self._high_nis += 1
            if self._high_nis >= self.config.divergence_samples:
                why = f'diverged: NIS above {self.config.divergence_nis:g} for ' \
                      f'{self._high_nis} samples'
        else:
            self._high_nis = 0
        if why:
            self.restart(cycle, why)
            return self._result(innovation, nis, ERROR, why, True)
        if math.isfinite(nis):
            self._nis.append(nis)
            self._nis_dof.append(dof)
            keep = 4 * max(1, int(self.config.nis_window_periods * 64))
            if len(self._nis) > 2 * keep:
                del self._nis[:-keep], self._nis_dof[:-keep]
        level = ERROR if restarted else OK
        if not restarted and lost:
            level, reason = WARN, f'channel(s) {lost}: left out'
        return self._result(innovation, nis, level, reason, restarted)


def compile_kernels(params: GearParams, config: ObserverConfig) -> None:
    """
    Compile (or load from numba's cache) the filter's kernels now: two samples of a throwaway.

    On a fresh cache this takes about 13 s on top of the stepper's kernel (which the stepper
    shares); a node calls it at start-up so that its first data do not wait for it.
    """
    obs = GearObserver(params, config)
    for k in range(2):
        obs.update(k / config.samples_per_period, np.zeros(obs.m), params.omega)


@dataclass
class FilterRun:
    """Arrays of an offline run of ``run_filter`` (rows: samples)."""

    cycle: NDArray[np.float64]
    estimate: NDArray[np.float64]
    cov_diag: NDArray[np.float64]
    innovation: NDArray[np.float64]
    nis: NDArray[np.float64]
    p_value: NDArray[np.float64]
    level: list = field(default_factory=list)
    reason: list = field(default_factory=list)


def run_filter(observer: GearObserver, cycles: ArrayLike, Y: ArrayLike,
               omega: ArrayLike) -> FilterRun:
    """
    Feed samples to ``observer``: cycles (n,), Y (n, m), omega (n,) or a float.

    Returns the updates as arrays (``FilterRun``).
    """
    cycles = np.asarray(cycles, dtype=float)
    Y = np.asarray(Y, dtype=float)
    omega = np.broadcast_to(np.asarray(omega, dtype=float), cycles.shape)
    n = cycles.size
    out = FilterRun(np.empty(n), np.empty((n, N_EST)), np.empty((n, N_EST)),
                    np.empty((n, observer.m)), np.empty(n), np.empty(n))
    for i in range(n):
        u = observer.update(cycles[i], Y[i], omega[i])
        out.cycle[i] = u.cycle
        out.estimate[i] = u.estimate
        out.cov_diag[i] = u.cov_diag
        out.innovation[i] = u.innovation
        out.nis[i] = u.nis
        out.p_value[i] = u.p_value
        out.level.append(u.level)
        out.reason.append(u.reason)
    return out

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
(``GearStepper.set_operating_point`` at every sample), never a second integrator: runs of
samples (``update_many``, compiled in ``integrate.filter_run``) advance the stepper's lanes
with the same steps (``integrate.batch._advance_plain``). The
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
test of the NIS sum, the model-mismatch signal; ``update_many`` the same for n samples as
arrays (``FilterRun``), bit for bit. Bad input never raises: a sample is rejected
with a reason ('rejected: ...'), or the filter restarts with one ('restarted: ...', 'diverged:
...': ``UNHEALTHY``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

from .geometry import MEASURED_CHANNELS, measured_channels, Scales
from .integrate import ekf as compiled_ekf, filter_run as compiled_run, \
    filtering as compiled_filtering, ukf as compiled_ukf
from .observables import dead_zone
from .params import FIELD_INFO, GearParams, P_B, STATE_NAMES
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
(docs/observer.md). It costs 1.06-1.22 times the extended filter per sample (both compiled,
``bench/bench_asset.py``'s cost lines)."""
EPS = 1e-6
"""The displacement of the extended Kalman filter's forward differences (b_c, per unit t)."""
_OMEGA_RANGE, _BACKLASH_RANGE = FIELD_INFO['omega'][1], FIELD_INFO['backlash'][1]
"""The model's ranges (``GearParams``), which the filter's lanes must stay in."""
MAX_STEPS = 2.0 ** 53
"""A sample's phase must lie within this many steps of phase 0: beyond it a float phase no
longer resolves one step (and a step index no longer fits the kernels' 64-bit integers)."""
_DISPLACED = (np.arange(6), np.arange(1, 7))
"""Lane j + 1 of a prediction starts with state component j displaced by EPS."""

UNHEALTHY = {1: 'diverged: estimate not finite',
             2: 'diverged: estimate beyond the divergence limit',
             3: 'diverged: backlash estimate not positive',
             4: f"diverged: backlash estimate beyond the model's {_BACKLASH_RANGE[1]:g}",
             5: 'diverged: covariance not positive'}
"""Why an estimate is unusable, by the code of ``integrate.filtering.unhealthy``."""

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
        self._ukf_scale, self._wm, self._wc = 0.0, np.empty(0), np.empty(0)  # the unscented's
        if self.config.method == 'ukf':
            alpha, beta, kappa = 0.5, 2.0, 0.0
            lam = alpha ** 2 * (n + kappa) - n
            self._ukf_scale = math.sqrt(n + lam)
            self._wm = np.full(2 * n + 1, 0.5 / (n + lam))
            self._wc = self._wm.copy()
            self._wm[0] = lam / (n + lam)
            self._wc[0] = lam / (n + lam) + 1.0 - alpha ** 2 + beta
        self._omega = params.omega
        self._keep = 4 * max(1, int(self.config.nis_window_periods * 64))
        self._nis = np.empty(2 * self._keep + 1)
        self._nis_dof = np.empty(2 * self._keep + 1, dtype=np.int64)
        self._nis_count = np.zeros(1, dtype=np.int64)
        self._saturation = np.array(self.config.saturation or (math.inf,) * self.m)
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
        self._nis_count[0] = 0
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

    @property
    def model_arrays(self) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                    NDArray[np.float64]]:
        """
        Return the model as the compiled kernels take it.

        Its packed parameters (N_PARAMS,) and a lane's forcing and harmonics tables
        ((1, 2N, 3), (1, N, H, 3)).
        """
        return self._packed, self._lanes.tabs[:1], self._lanes.harms[:1]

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
        Q = np.empty((N_EST, N_EST))
        compiled_filtering.process_noise(dt, self.config.process_noise, self._backlash_noise, Q)
        return Q

    @property
    def _backlash_noise(self) -> float:
        return self.config.backlash_noise if self.config.estimate_backlash else 0.0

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
        """Return the 2 n + 1 sigma points (7, 15) of x, P (``integrate.ukf.sigma_points``)."""
        X = np.empty((N_EST, 2 * N_EST + 1))
        compiled_ukf.sigma_points(self.x, self.P, self._ukf_scale, _BACKLASH_RANGE[1], X)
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
        code = compiled_filtering.unhealthy(self.x, self.P, DIVERGENCE_LIMIT,
                                            self.config.estimate_backlash,
                                            _BACKLASH_RANGE[1], EPS)
        return UNHEALTHY[code] if code else ''

    def _results(self, nis: NDArray[np.float64], dof: NDArray[np.int64],
                 append: NDArray[np.bool_], counts: NDArray[np.int64],
                 last: NDArray[np.float64], b: NDArray[np.float64], var: NDArray[np.float64],
                 levels: list, reasons: list
                 ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
        """
        Finish k samples' bookkeeping: the mismatch test's windowed NIS sums and p-values.

        nis, dof (k,): each sample's NIS and degrees of freedom, appended to the history where
        ``append``; counts, last (k,): the samples since the restart and the last cycle after
        each; b, var (k,): the estimate's backlash and its variance after each. ``levels`` and
        ``reasons`` (lists of k) are updated in place ('converging', the mismatch WARN).
        Returns the window sums, their degrees of freedom and the p-values (k,).
        """
        cfg = self.config
        first = math.nan if self._first_cycle is None else self._first_cycle
        span = last - first
        with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
            spp = np.where((counts >= 2) & (span > 0), (counts - 1) / span, 16.0)
            b_settled = (b > 0) & (np.sqrt(np.maximum(var, 0.0)) <= cfg.settle_backlash_std * b) \
                if cfg.estimate_backlash else np.ones(b.shape, dtype=bool)
            ready = (span >= cfg.settle_periods) & b_settled
        # at most the history's capacity: a longer window is never full (p = 1) either way
        window = np.clip(np.rint(cfg.nis_window_periods * spp), 1, self._nis.size).astype(np.int64)
        settled = np.logical_or.accumulate(ready | self._settled)
        self._settled = bool(settled[-1])
        sums, dofs = np.empty(nis.size), np.empty(nis.size, dtype=np.int64)
        lengths = np.empty(nis.size, dtype=np.int64)
        compiled_filtering.nis_windows(self._nis, self._nis_dof, self._nis_count, nis, dof,
                                       append, settled, window, self._keep, sums, dofs, lengths)
        tested = settled & (lengths >= window) & (dofs > 0)
        p_value = np.ones(nis.size)
        p_value[tested] = special.chdtrc(dofs[tested], sums[tested])   # the chi-square survival
        for i in np.flatnonzero(~settled):
            if levels[i] == OK:
                reasons[i] = 'converging'
        for i in np.flatnonzero(tested & (p_value < cfg.mismatch_alpha)):
            if levels[i] == OK:
                levels[i], reasons[i] = WARN, (
                    f'model mismatch: NIS sum {sums[i]:.4g} over {dofs[i]} degrees of freedom '
                    f'(p = {p_value[i]:.2g})')
        return sums, dofs, p_value

    def _result(self, innovation, nis, level, reason, restarted, dof=0):
        """Return the ``ObserverUpdate`` of one sample (its NIS appended where dof > 0)."""
        levels, reasons = [level], [reason]
        sums, dofs, p_value = self._results(
            np.array([nis]), np.array([dof]), np.array([dof > 0]),
            np.array([self.samples_since_restart]),
            np.array([math.nan if self.last_cycle is None else self.last_cycle]),
            self.x[B_INDEX:], self.P[B_INDEX, B_INDEX:], levels, reasons)
        return ObserverUpdate(self.x.copy(), np.diag(self.P).copy(), innovation, nis,
                              float(sums[0]), int(dofs[0]), float(p_value[0]), levels[0],
                              reasons[0], restarted, self.cycle, self._record_steps / self.N,
                              self._records.copy())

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
        return self.update_many([cycle], y[None, :], [omega]).sample(0)

    def update_many(self, cycles: ArrayLike, Y: ArrayLike, omegas: ArrayLike) -> FilterRun:
        """
        Take samples in order: cycles (n,), Y (n, m), omegas (n,) or a float (``update``'s).

        Returns their updates as arrays (``FilterRun``), each exactly as ``update`` gives it
        sample by sample. Runs of samples go through the filter in one compiled call
        (``integrate.filter_run``), which hands to the per-sample path only the samples that
        need it (rejected, restarting, a channel missing or saturated, an estimate gone wrong).
        ValueError if Y is not (n, m).
        """
        cycles = np.ascontiguousarray(cycles, dtype=float).reshape(-1)
        n = cycles.size
        Y = np.ascontiguousarray(Y, dtype=float)
        if Y.shape != (n, self.m):
            raise ValueError(f'Y must have shape ({n}, {self.m}), got {Y.shape}')
        omegas = np.ascontiguousarray(np.broadcast_to(np.asarray(omegas, dtype=float),
                                                      (n,)))
        run = FilterRun.empty(n, self.m)
        grid_cycles, grid_states, grid_sample = [], [], []
        i = 0
        while i < n:
            if self.step_index is not None:
                taken, grid = self._take_run(cycles[i:], Y[i:], omegas[i:], run, i)
                if grid[0].size:
                    grid_cycles.append(grid[0])
                    grid_states.append(grid[1])
                    grid_sample.append(grid[2] + i)
                i += taken
                if i == n:
                    break
            u = self._update_sample(cycles[i], Y[i], omegas[i])
            run.put(i, u)
            grid_cycles.append(u.grid_cycles)
            grid_states.append(u.grid_states)
            grid_sample.append(np.full(u.grid_cycles.size, i, dtype=np.int64))
            i += 1
        if grid_cycles:
            run.grid_cycles = np.concatenate(grid_cycles)
            run.grid_states = np.concatenate(grid_states).reshape(-1, 6)
            run.grid_sample = np.concatenate(grid_sample)
        return run

    def _take_run(self, cycles, Y, omegas, run, at):
        """
        Take samples from the start of cycles, Y, omegas in one ``filter_run`` call.

        Fills ``run`` from row ``at``; returns (samples taken, (grid cycles, states, sample
        index)).
        """
        n, N = cycles.size, self.N
        # the steps nearest the phases (those the run can reach: each within max_gap_periods)
        reach = int(math.ceil(n * self.config.max_gap_periods * N)) + n
        with np.errstate(invalid='ignore', over='ignore'):
            phase_steps = np.clip(np.nan_to_num(cycles * N), self.step_index - reach,
                                  self.step_index + reach)
        targets = np.rint(phase_steps).astype(np.int64)
        capacity = (max(int(targets.max()), self.step_index) - self.step_index) \
            // self._record_every + 1
        est, var = np.empty((n, N_EST)), np.empty((n, N_EST))
        inn, nis = np.empty((n, self.m)), np.empty(n)
        steps, counts = np.empty(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        records, record_steps = np.empty((capacity, 6)), np.empty(capacity, dtype=np.int64)
        saved_x, saved_C, done = np.empty(N_EST), np.empty((N_EST, N_EST)), np.zeros(3, np.int64)
        step, high = np.array([self.step_index]), np.array([self._high_nis])
        last = np.array([self.last_cycle], dtype=float)
        lanes = self._lanes
        cfg = self.config
        try:
            compiled_run.filter_run(
                (self.x, self.P, step, high, last, cfg.method == 'ukf', self._wm, self._wc,
                 self._ukf_scale,
                 float(cfg.process_noise), float(self._backlash_noise),
                 bool(cfg.estimate_backlash), float(self.prior_backlash), self._noise_var,
                 self._channel_codes, self._packed, self._tab, self._harm, N,
                 self._record_every),
                (lanes.Z, lanes.P, lanes.h, lanes.tabs, lanes.harms, lanes.maps,
                 lanes.map_index),
                (_OMEGA_RANGE[0], _OMEGA_RANGE[1], _BACKLASH_RANGE[0], _BACKLASH_RANGE[1],
                 MAX_STEPS, float(cfg.max_gap_periods), self._saturation, DIVERGENCE_LIMIT, EPS,
                 float(cfg.divergence_nis), int(cfg.divergence_samples)),
                (cycles, targets, Y, omegas),
                (est, var, inn, nis, steps, records, record_steps, counts, saved_x, saved_C,
                 done))
        except np.linalg.LinAlgError:          # the sample in progress goes the Python path
            self.x[:], self.P[:] = saved_x, saved_C
            step[0] = done[2]
        taken = int(done[0])
        if not taken:
            return 0, (np.empty(0), np.empty((0, 6)), np.empty(0, dtype=np.int64))
        n_rec = int(done[1])
        lanes.step_index = int(step[0])
        lanes.set_operating_point(float(omegas[taken - 1]), lanes.P[P_B].copy())
        self.step_index, self._high_nis = int(step[0]), int(high[0])
        self._omega = float(omegas[taken - 1])
        self.last_cycle = float(cycles[taken - 1])
        counts_since = self.samples_since_restart + np.arange(1, taken + 1)
        self.samples_since_restart += taken
        levels, reasons = [OK] * taken, [''] * taken
        sums, dofs, p_value = self._results(
            nis[:taken], np.full(taken, self.m, dtype=np.int64), np.ones(taken, dtype=bool),
            counts_since, cycles[:taken], est[:taken, B_INDEX], var[:taken, B_INDEX], levels,
            reasons)
        rows = slice(at, at + taken)
        run.estimate[rows], run.cov_diag[rows] = est[:taken], var[:taken]
        run.innovation[rows], run.nis[rows] = inn[:taken], nis[:taken]
        run.nis_sum[rows], run.nis_dof[rows], run.p_value[rows] = sums, dofs, p_value
        run.cycle[rows] = steps[:taken] / N
        run.level[rows], run.reason[rows] = levels, reasons
        grid = (record_steps[:n_rec] / N, records[:n_rec].copy(),
                np.repeat(np.arange(taken), counts[:taken]))
        return taken, grid

    def _update_sample(self, cycle: float, y: NDArray[np.float64],
                       omega: float) -> ObserverUpdate:
        """Take one sample on the Python path (``update``, its input already numbers)."""
        nan_inn = np.full(self.m, np.nan)
        self._records, self._record_steps = np.empty((0, 6)), np.empty(0, dtype=np.int64)
        cycle, omega = float(cycle), float(omega)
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
        if not abs(cycle) * self.N < MAX_STEPS:
            self.rejected += 1
            return self._result(nan_inn, math.nan, ERROR,
                                f'rejected: phase {cycle:g} cycles beyond the filter\'s range '
                                f'({MAX_STEPS / self.N:g})', False)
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
        level = ERROR if restarted else OK
        if not restarted and lost:
            level, reason = WARN, f'channel(s) {lost}: left out'
        return self._result(innovation, nis, level, reason, restarted,
                            dof if math.isfinite(nis) else 0)


@dataclass
class FilterRun:
    """
    The updates of n samples as arrays (``GearObserver.update_many``; rows: samples).

    The fields of ``ObserverUpdate``, a row each: cycle (n,), estimate and cov_diag (n, 7),
    innovation (n, m), nis, nis_sum, p_value (n,), nis_dof (n,) int, level and reason (lists
    of n), restarted (n,) bool; and the grid points of all samples in order: grid_cycles (g,),
    grid_states (g, 6), grid_sample (g,) the sample whose prediction passed each.
    """

    cycle: NDArray[np.float64]
    estimate: NDArray[np.float64]
    cov_diag: NDArray[np.float64]
    innovation: NDArray[np.float64]
    nis: NDArray[np.float64]
    nis_sum: NDArray[np.float64]
    nis_dof: NDArray[np.int64]
    p_value: NDArray[np.float64]
    level: list
    reason: list
    restarted: NDArray[np.bool_]
    grid_cycles: NDArray[np.float64]
    grid_states: NDArray[np.float64]
    grid_sample: NDArray[np.int64]

    @classmethod
    def empty(cls, n: int, m: int) -> FilterRun:
        """Return a run of n samples of m channels to fill (no grid points)."""
        return cls(np.empty(n), np.empty((n, N_EST)), np.empty((n, N_EST)), np.empty((n, m)),
                   np.empty(n), np.empty(n), np.zeros(n, dtype=np.int64), np.empty(n),
                   [OK] * n, [''] * n, np.zeros(n, dtype=bool), np.empty(0),
                   np.empty((0, 6)), np.empty(0, dtype=np.int64))

    def put(self, i: int, u: ObserverUpdate) -> None:
        """Set row i from one sample's update (its grid points are the caller's to add)."""
        self.cycle[i], self.estimate[i], self.cov_diag[i] = u.cycle, u.estimate, u.cov_diag
        self.innovation[i], self.nis[i], self.nis_sum[i] = u.innovation, u.nis, u.nis_sum
        self.nis_dof[i], self.p_value[i] = u.nis_dof, u.p_value
        self.level[i], self.reason[i], self.restarted[i] = u.level, u.reason, u.restarted

    def sample(self, i: int) -> ObserverUpdate:
        """Return row i as an ``ObserverUpdate`` with its grid points."""
        mine = self.grid_sample == i
        return ObserverUpdate(self.estimate[i].copy(), self.cov_diag[i].copy(),
                              self.innovation[i].copy(), float(self.nis[i]),
                              float(self.nis_sum[i]), int(self.nis_dof[i]),
                              float(self.p_value[i]), self.level[i], self.reason[i],
                              bool(self.restarted[i]), float(self.cycle[i]),
                              self.grid_cycles[mine], self.grid_states[mine])

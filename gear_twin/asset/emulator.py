"""
An emulated gear rig: the seed model integrated on its own (``model``), measured like a rig.

``AssetEmulator(params, ...).run(duration_s)`` returns what a rig's sensors would give
(``streams`` asset interface, physical units: bearing accelerations, transmission error, the
driving shaft's angle, speed and load torque, tachometer pulses) together with the hidden truth
(z1..z6, omega, the forcing phase, the backlash). Consecutive calls continue one trajectory: the
result does not depend on how a duration is cut into calls (the solver's steps do not stop at a
call's end), and with the same ``seed`` two emulators give the same numbers.

The operating point follows ``Profile`` s of physical time: the speed as nondimensional omega
(``geometry.shaft_speed_from_omega`` for rad/s), the load torque in N m (f_m =
``geometry.mean_force_from_torque``), the hidden backlash b / b_c. Between knots each is linear,
and the forcing phase is the integral of omega over nondimensional time (``model.Segment``), so
a speed ramp or step changes the frequency without a jump in the phase.

Sensor noise: white Gaussian noise on each vibration channel, its standard deviation
``rms 10^(-snr_db / 20)`` fixed at the start from the channel's RMS about its mean (the mean of
the transmission error is the backlash and static deflection, not vibration) over
``REFERENCE_PERIODS`` forcing periods of the starting operating point: a sensor's noise floor does
not follow the signal. The shaft angle, speed and torque are exact (encoders and a torque
flange are far better than the vibration sensors).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Mapping, Optional, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core import geometry
from ..core.geometry import GearPairDesign, MEASURED_CHANNELS, Scales
from ..core.params import check_state, GearParams
from .model import KinkedFlow, Segment

DEFAULT_SAMPLE_RATE_HZ = 51200.0
"""A usual vibration DAQ rate (51.2 kS/s): 11.7 samples per mesh period at omega 2.3 with the
seed's scales (mesh frequency 4.37 kHz)."""
DEFAULT_WARMUP_PERIODS = 1000
"""Forcing periods integrated before time 0 (the seed's transient from rest lasts hundreds)."""
REFERENCE_PERIODS = 32
"""Forcing periods (after the warm-up) over which each channel's RMS sets its noise level."""
STATE_LIMIT = 1e6
"""|z_i| at or above this: the asset diverged (``run`` raises RuntimeError)."""


@dataclass(frozen=True)
class Profile:
    """
    A value against physical time, linear between knots.

    Constant before the first knot and after the last; two knots at one time make a step (the
    later value holds from that time on). ``times_s`` (n,) non-decreasing, s from the
    emulator's start; ``values`` (n,).
    """

    times_s: tuple
    values: tuple

    def __post_init__(self):
        times = tuple(float(t) for t in self.times_s)
        values = tuple(float(v) for v in self.values)
        if not times or len(times) != len(values):
            raise ValueError('a profile needs as many values as times, at least one')
        if not all(map(math.isfinite, times + values)):
            raise ValueError('profile times and values must be finite')
        if any(b < a for a, b in zip(times, times[1:])) or times[0] < 0:
            raise ValueError('profile times must be >= 0 and non-decreasing')
        object.__setattr__(self, 'times_s', times)
        object.__setattr__(self, 'values', values)

    @classmethod
    def constant(cls, value: float) -> Profile:
        """Return a constant profile."""
        return cls((0.0,), (value,))

    @classmethod
    def ramp(cls, start: float, end: float, duration_s: float, at_s: float = 0.0) -> Profile:
        """Return ``start`` until ``at_s``, linear to ``end`` over ``duration_s``, then ``end``."""
        if not duration_s > 0:
            raise ValueError(f'ramp duration must be > 0 s, got {duration_s!r}')
        return cls((at_s, at_s + duration_s), (start, end))

    @classmethod
    def steps(cls, values: Sequence[float], every_s: float) -> Profile:
        """Return ``values[0]``, then each next value for ``every_s`` s, as steps."""
        if not every_s > 0:
            raise ValueError(f'step duration must be > 0 s, got {every_s!r}')
        times, out = [0.0], [values[0]]
        for i, v in enumerate(values[1:], start=1):
            times += [i * every_s] * 2
            out += [out[-1], v]
        return cls(tuple(times), tuple(out))

    def __call__(self, time_s: ArrayLike) -> NDArray[np.float64]:
        """Return the values at ``time_s`` (right-continuous at a step)."""
        t = np.asarray(time_s, dtype=float)
        times, values = np.array(self.times_s), np.array(self.values)
        i = np.searchsorted(times, t, side='right')       # after every knot at or before t
        lo, hi = np.clip(i - 1, 0, times.size - 1), np.clip(i, 0, times.size - 1)
        span = np.where(hi > lo, times[hi] - times[lo], 1.0)
        frac = np.where(hi > lo, (t - times[lo]) / span, 0.0)
        return np.where(i == 0, values[0], values[lo] + (values[hi] - values[lo]) * frac)

    def piece(self, time_s: float) -> tuple[float, float]:
        """Return (value just after ``time_s``, slope per s) on the piece from ``time_s``."""
        times, values = self.times_s, self.values
        i = int(np.searchsorted(times, time_s, side='right'))     # knots at or before time_s
        if i == 0:
            return values[0], 0.0
        if i == len(times):
            return values[-1], 0.0
        t0, t1, v0, v1 = times[i - 1], times[i], values[i - 1], values[i]
        slope = (v1 - v0) / (t1 - t0)
        return v0 + slope * (time_s - t0), slope

    def knots_after(self, time_s: float) -> list[float]:
        """Return the knot times later than ``time_s``."""
        return [t for t in self.times_s if t > time_s]


@dataclass
class AssetRun:
    """
    What one ``AssetEmulator.run`` produced; n samples at the sample rate, m tachometer pulses.

    ``time_s`` (n,): the asset's time, s; ``channels`` (n, 3): the measured channels
    (``channel_names`` = ``geometry.MEASURED_CHANNELS``: m/s^2, m/s^2, m) with noise, ``clean``
    the same without; ``t`` (n,): nondimensional time omega_n time_s; ``state`` (n, 6): the
    true z1..z6; ``omega``, ``phase`` (rad, the integral of omega), ``backlash`` (b / b_c),
    ``f_m`` (n,): the true operating point, nondimensional; ``shaft_angle_rad``,
    ``shaft_speed_rad_s``, ``load_torque_n_m`` (n,): the driving shaft; ``tach_s`` (m,): the
    times (s) at which the shaft angle passed 2 pi k; ``section_t_s`` (K,) and
    ``section_state`` (K, 6): with ``run(..., section_points=p)``, the true state at the
    forcing phases 2 pi (k + j / p) in the same interval (p = 0: none).
    """

    time_s: np.ndarray
    channels: np.ndarray
    clean: np.ndarray
    t: np.ndarray
    state: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    backlash: np.ndarray
    f_m: np.ndarray
    shaft_angle_rad: np.ndarray
    shaft_speed_rad_s: np.ndarray
    load_torque_n_m: np.ndarray
    tach_s: np.ndarray
    channel_names: tuple = MEASURED_CHANNELS
    section_t_s: np.ndarray = field(default_factory=lambda: np.empty(0))
    section_state: np.ndarray = field(default_factory=lambda: np.empty((0, 6)))


def _phase_grid(seg, t_lo, t_hi, step):
    """
    Return the times (m,) in [t_lo, t_hi) of segment ``seg`` where the forcing phase is k step.

    Nondimensional times, ``t_hi`` finite, ``step`` > 0 in rad; none for an empty interval.
    The candidates k run one beyond each end and are kept by their times, so a rounding of the
    phase at an end neither loses nor doubles one.
    """
    lo, hi = max(t_lo, seg.t0), t_hi
    if hi <= lo:
        return np.empty(0)
    ks = np.arange(math.floor(float(seg.phase(lo)) / step),
                   math.floor(float(seg.phase(hi)) / step) + 1)
    times = seg.phase_times(ks * step)
    return times[(times >= lo) & (times < hi)]


def rest_state(params: GearParams) -> NDArray[np.float64]:
    """
    Return the state at rest under the mean load, teeth in contact (6,): the start of a warm-up.

    Mesh: k33 (z5 - b) = f_m. Bearings: k11 f_b1(z1) = f_b1 - k13 (z5 - b), k22 f_b2(z3) =
    f_b2 + k23 (z5 - b), with f_bi the clearance's dead zone when it is on.
    """
    deflection = params.f_m / params.k33
    out = np.zeros(6)
    out[4] = params.backlash + deflection
    for i, force, k, clearance in (
            (0, params.f_b1 - params.k13 * deflection, params.k11, params.clearance_1),
            (2, params.f_b2 + params.k23 * deflection, params.k22, params.clearance_2)):
        gap = clearance if params.bearing_clearances else 0.0
        out[i] = force / k + math.copysign(gap, force) if k > 0 else 0.0
    return out


class AssetEmulator:
    """
    A stand-in for a gear rig (module docstring), integrated independently of the twin's kernel.

    Parameters
    ----------
    params : GearParams
        The asset's constants; its omega, backlash and f_m are the defaults of the profiles.
    design : GearPairDesign, optional
        The pair (default ``geometry.seed_design()``): teeth, base radius.
    scales : Scales, optional
        omega_n, b_c, m_c between the asset's physical units and ``params`` (default
        ``geometry.seed_scales(design, params.k33)``, the sim's). A model-mismatch test gives
        the twin's scales here, so a different k33 is a different physical stiffness, not a
        different time unit.
    sample_rate_hz : float
        Vibration samples per second of the asset's time.
    snr_db : float or mapping channel -> float or None
        Signal-to-noise ratio of each vibration channel (module docstring); None: no noise;
        a mapping names the channels with noise (``geometry.MEASURED_CHANNELS``).
    profile : Profile, optional
        Speed as nondimensional omega against time (default: ``params.omega``).
    load_torque : Profile, optional
        Load torque on the driving shaft, N m (default: that of ``params.f_m``).
    backlash_drift : Profile, optional
        The hidden half backlash b / b_c against time (default: ``params.backlash``).
    initial_state : array_like (6,), optional
        The state the warm-up starts from (default ``rest_state``).
    warmup_periods : int
        Forcing periods at the starting operating point integrated before time 0.
    seed : int
        Seed of the noise (numpy's default generator).

    """

    def __init__(self, params: GearParams, design: Optional[GearPairDesign] = None,
                 scales: Optional[Scales] = None,
                 sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ,
                 snr_db: Union[None, float, Mapping[str, float]] = None,
                 profile: Optional[Profile] = None, load_torque: Optional[Profile] = None,
                 backlash_drift: Optional[Profile] = None,
                 initial_state: Optional[ArrayLike] = None,
                 warmup_periods: int = DEFAULT_WARMUP_PERIODS, seed: int = 0) -> None:
        self.params = params
        self.design = design or geometry.seed_design()
        self.scales = scales or geometry.seed_scales(self.design, params.k33)
        if not (isinstance(sample_rate_hz, (int, float)) and math.isfinite(sample_rate_hz)
                and sample_rate_hz > 0):
            raise ValueError(f'sample_rate_hz must be a finite number > 0, got '
                             f'{sample_rate_hz!r}')
        if isinstance(warmup_periods, bool) or not isinstance(warmup_periods, int) \
                or warmup_periods < 0:
            raise ValueError(f'warmup_periods must be an integer >= 0, got {warmup_periods!r}')
        self.sample_rate_hz = float(sample_rate_hz)
        self.speed = profile or Profile.constant(params.omega)
        self.load = load_torque or Profile.constant(float(geometry.torque_from_mean_force(
            params.f_m, self.design, self.scales)))
        self.backlash = backlash_drift or Profile.constant(params.backlash)
        self._check_profiles()
        self._snr = self._snr_by_channel(snr_db)
        self._rng = np.random.default_rng(seed)
        self._flow = KinkedFlow(params)
        self._next_sample = 0
        self._time_s = 0.0
        z = rest_state(params) if initial_state is None else \
            check_state(initial_state, STATE_LIMIT, 'initial_state')
        z, rms = self._warm_up(z, warmup_periods)
        self.channel_rms = rms
        """Each channel's RMS about its mean at the start (m/s^2, m/s^2, m; 0 without noise)."""
        self.noise_std = np.array([rms[i] * 10.0 ** (-self._snr[c] / 20.0)
                                   if c in self._snr else 0.0
                                   for i, c in enumerate(MEASURED_CHANNELS)])
        """The standard deviation of each vibration channel's noise (channel units)."""
        self._flow.start(self._segment(0.0, 0.0), 0.0, z)

    # -- set-up ----------------------------------------------------------------------------
    def _check_profiles(self):
        """Raise ValueError (naming the parameter) unless every knot value is a valid one."""
        for name, prof in (('omega', self.speed), ('backlash', self.backlash)):
            for v in prof.values:
                self.params.with_changes(**{name: v})
        for v in self.load.values:
            self.params.with_changes(f_m=float(geometry.mean_force_from_torque(
                v, self.design, self.scales)))

    @staticmethod
    def _snr_by_channel(snr_db):
        if snr_db is None:
            return {}
        if not isinstance(snr_db, Mapping):
            snr_db = {c: snr_db for c in MEASURED_CHANNELS}
        unknown = set(snr_db) - set(MEASURED_CHANNELS)
        if unknown:
            raise ValueError(f'snr_db: no channel {", ".join(sorted(unknown))} (channels: '
                             f'{", ".join(MEASURED_CHANNELS)})')
        for c, v in snr_db.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f'snr_db of {c} must be a finite number (dB), got {v!r}')
        return {c: float(v) for c, v in snr_db.items()}

    def _segment(self, t0, phase0):
        """Return the Segment from nondimensional ``t0`` (phase ``phase0``) to the next knot."""
        w_n = self.scales.omega_n_rad_s
        s0 = t0 / w_n
        knots = [k for p in (self.speed, self.load, self.backlash) for k in p.knots_after(s0)]
        t1 = min(knots) * w_n if knots else math.inf
        omega, d_omega = self.speed.piece(s0)
        b, db = self.backlash.piece(s0)
        torque, d_torque = self.load.piece(s0)
        f_m = float(geometry.mean_force_from_torque(torque, self.design, self.scales))
        df_m = float(geometry.mean_force_from_torque(d_torque, self.design, self.scales))
        return Segment(t0, t1, omega, d_omega / w_n, phase0, b, db / w_n, f_m, df_m / w_n)

    def _warm_up(self, z, periods):
        """Integrate ``periods`` (and the noise reference) at the starting point; t ends at 0."""
        start = self._segment(0.0, 0.0)
        reference = REFERENCE_PERIODS if self._snr else 0
        total = periods + reference
        if total == 0:
            return np.asarray(z, dtype=float), np.zeros(len(MEASURED_CHANNELS))
        period = 2.0 * math.pi / start.omega0
        t_start = -total * period
        fixed = Segment(t_start, 0.0, start.omega0, 0.0, 0.0, start.b0, 0.0, start.f_m0, 0.0)
        flow = self._flow
        flow.start(fixed, t_start, z)
        flow.keep_from = -reference * period
        rms = np.zeros(len(MEASURED_CHANNELS))
        if reference:
            w_n = self.scales.omega_n_rad_s
            n = max(int(reference * period / w_n * self.sample_rate_hz), 2)
            times = np.linspace(-reference * period, 0.0, n, endpoint=False)
            flow.advance_to(times[-1])
            states = flow.state_at(times)
            clean = geometry.measured_channels(states, flow.derivatives(times, states),
                                               fixed.phase(times), self.params.epsilon,
                                               self.scales)
            rms = clean.std(axis=0)
        flow.advance_to(0.0)
        return flow.y.copy(), rms

    # -- running ---------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Return the asset's time (s) at the end of the last ``run``."""
        return self._time_s

    def run(self, duration_s: float, section_points: int = 0) -> AssetRun:
        """
        Emulate ``duration_s`` more seconds of the asset's time; return its samples and pulses.

        The samples are those at k / sample_rate_hz in [time_s, time_s + duration_s); the
        tachometer pulses those in the same interval. ``section_points`` p > 0: also the true
        state at every forcing phase 2 pi (k + j / p) in the interval, read from the same
        steps' dense output (the samples are the same, bit for bit, with or without). A
        RuntimeError if the asset diverged.
        """
        if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s)
                and duration_s >= 0):
            raise ValueError(f'duration_s must be a finite number >= 0, got {duration_s!r}')
        if isinstance(section_points, bool) or not isinstance(section_points, int) \
                or section_points < 0:
            raise ValueError(f'section_points must be an integer >= 0, got '
                             f'{section_points!r}')
        w_n = self.scales.omega_n_rad_s
        start_s, end_s = self._time_s, self._time_s + duration_s
        k_end = max(math.ceil(end_s * self.sample_rate_hz - 1e-9), self._next_sample)
        time_s = np.arange(self._next_sample, k_end) / self.sample_rate_hz
        self._next_sample = k_end
        times = time_s * w_n
        n = times.size
        state, dz = np.empty((n, 6)), np.empty((n, 6))
        omega, phase, backlash, f_m = (np.empty(n) for _ in range(4))
        flow, i = self._flow, 0
        t_lo, t_hi = start_s * w_n, end_s * w_n
        section_t, section_state = [], []
        while True:
            seg = flow.segment
            j = int(np.searchsorted(times, seg.t1, side='left'))
            extra = _phase_grid(seg, t_lo, min(seg.t1, t_hi), 2.0 * math.pi / section_points) \
                if section_points else np.empty(0)
            if j > i or extra.size:
                both = np.concatenate([times[i:j], extra])
                order = np.argsort(both, kind='stable')
                flow.advance_to(float(both.max()))
                states = np.empty((both.size, 6))
                states[order] = flow.state_at(both[order])
                state[i:j] = states[:j - i]
                dz[i:j] = flow.derivatives(times[i:j], state[i:j])
                omega[i:j], phase[i:j] = seg.omega(times[i:j]), seg.phase(times[i:j])
                backlash[i:j], f_m[i:j] = seg.backlash(times[i:j]), seg.f_m(times[i:j])
                section_t.append(extra)
                section_state.append(states[j - i:])
                i = j
            if not (i < n or (section_points and seg.t1 < t_hi)):
                break
            self._next_segment()
        if n and not (np.all(np.isfinite(state)) and np.max(np.abs(state)) < STATE_LIMIT):
            raise RuntimeError(f'the asset diverged before t = {times[-1]:.6g}')
        clean = geometry.measured_channels(state, dz, phase, self.params.epsilon, self.scales)
        noise = self._rng.standard_normal((n, len(MEASURED_CHANNELS))) * self.noise_std
        self._time_s = end_s
        return AssetRun(
            time_s=time_s, channels=clean + noise, clean=clean, t=times, state=state,
            omega=omega, phase=phase, backlash=backlash, f_m=f_m,
            shaft_angle_rad=geometry.shaft_angle_from_forcing_phase(phase, self.design),
            shaft_speed_rad_s=geometry.shaft_speed_from_omega(omega, self.design, self.scales),
            load_torque_n_m=self.load(time_s), tach_s=self._pulses(start_s, end_s),
            section_t_s=np.concatenate([np.empty(0)] + section_t) / w_n,
            section_state=np.concatenate([np.empty((0, 6))] + section_state))

    def _next_segment(self):
        """Integrate to the end of the segment in force and go on in the next one."""
        flow = self._flow
        seg = flow.segment
        flow.advance_to(seg.t1)
        flow.start(self._segment(seg.t1, float(seg.phase(seg.t1))), seg.t1, flow.y)

    def _pulses(self, start_s, end_s):
        """Return the times (s) in [start_s, end_s) at which the shaft angle passes 2 pi k."""
        w_n, teeth = self.scales.omega_n_rad_s, self.design.teeth_1
        rev = 2.0 * math.pi * teeth                   # forcing phase of one revolution
        out, t, phase = [], 0.0, 0.0
        t_end = end_s * w_n
        while t < t_end:                              # the phase is analytic: from t = 0
            seg = self._segment(t, phase)
            t1 = min(seg.t1, t_end)
            out.append(_phase_grid(seg, start_s * w_n, t1, rev))
            t, phase = t1, float(seg.phase(t1))
        return np.concatenate([np.empty(0)] + out) / w_n

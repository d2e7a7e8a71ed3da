"""
The twin of a measured asset, ROS-free: the operating-point follower and the observer together.

``AssetObserver`` takes what a rig publishes (``streams`` asset interface, physical units): the
driving shaft's joint states, tachometer pulses and vibration batches, and returns per
vibration batch the rows the observer node publishes: the estimate on the twin's regular phase
grid as ``streams.STATE`` rows (/gear/state, what the monitor analyses in twin mode), one
``streams.OBSERVER`` row per sample (estimate, covariance diagonal, innovations, NIS), and the
batch's worst level with its reason. The conversions to the model's units are ``geometry``'s.

The published /gear/state is a trajectory of the twin's own model (a stepper of its own, at the
estimated backlash and the followed omega), re-seeded from the estimate whenever it strays
more than ``DISPLAY_SIGMAS`` standard deviations from it: the filtered estimate itself jumps
by its correction at every sample, and the monitor's period test (1e-3 of the range) would read
those jumps as a loss of periodicity. So the stream holds within 3 sigma of the estimate and is,
between re-seeds, an exact model trajectory whose Poincare samples repeat on a periodic orbit.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Sequence

import numpy as np
from scipy import special

from . import geometry, streams
from .geometry import GearPairDesign, MEASURED_CHANNELS, Scales
from .integrate.display import display_run, Trajectory
from .observer import ERROR, FilterRun, GearObserver, N_EST, ObserverConfig, OK, WARN
from .operating_point import FollowerConfig, OperatingPointFollower
from .params import FIELD_INFO, GearParams
from .stepper import DIVERGENCE_LIMIT

DISPLAY_FALSE_RESEED = 1e-6
"""Probability per grid point that an estimate whose errors follow its own covariance strays
beyond DISPLAY_SIGMAS from an exact trajectory of the asset (a needless re-seed): at 16 grid
points per period, one in about 60 000 periods."""
DISPLAY_SIGMAS = float(-special.ndtri(DISPLAY_FALSE_RESEED / (2 * 6)))
"""The published trajectory is the twin's own, re-seeded from the estimate where it strays more
than this many of the estimate's standard deviations from it (any of z1..z6; 5.23: both
Gaussian tails of six components at DISPLAY_FALSE_RESEED). A 3-sigma bound re-seeded the seed's
period-1 orbit at omega 3.0 42 times in 1024 periods on the estimate's own scatter (0.27 % per
component and grid point), each a jump the monitor's period test reads (docs/observer.md)."""
LEVEL_ORDER = {OK: 0, WARN: 1, ERROR: 2}
_BACKLASH_RANGE = FIELD_INFO['backlash'][1]
OVERRUN_LOAD = 1.0
"""A load (processing time over the wall time the data span) above this is an overrun: the
observer falls behind the asset and its queue grows without bound."""


class LoadMeter:
    """
    The observer's load: processing time over the wall time the data it processed spans.

    ``add(busy_s, data_end_s)`` after each batch: the processing time (s of a clock) and the
    asset time (s) of the batch's last sample; the data's span is the asset time since the
    previous batch's last sample (the first batch only starts the count), its wall time that
    over the asset's ``time_scale`` (asset time = wall time x time_scale; 1 for a real rig).
    ``take()`` returns the load since the last ``take`` (NaN without data) and starts again. A
    load of 1 needs one whole core to keep up; above ``OVERRUN_LOAD`` the observer falls behind.
    """

    def __init__(self, time_scale: float = 1.0) -> None:
        if not (math.isfinite(time_scale) and time_scale > 0):
            raise ValueError(f'time_scale must be a finite number > 0, got {time_scale!r}')
        self.time_scale = float(time_scale)
        self._last_end = None
        self._busy = self._span = 0.0

    def add(self, busy_s: float, data_end_s: float) -> None:
        """Count one batch: ``busy_s`` of processing, its last sample at ``data_end_s``."""
        self._busy += busy_s
        if self._last_end is not None and math.isfinite(data_end_s) \
                and data_end_s > self._last_end:
            self._span += (data_end_s - self._last_end) / self.time_scale
        if math.isfinite(data_end_s) and (self._last_end is None or data_end_s > self._last_end):
            self._last_end = data_end_s

    def take(self) -> float:
        """Return the load since the last call (NaN if no data span was counted) and reset."""
        load = self._busy / self._span if self._span > 0 else math.nan
        self._busy = self._span = 0.0
        return load


def _worst(levels: Sequence[str], reasons: Sequence[str]) -> tuple[str, str, int]:
    """
    Return a batch's worst level, its reason and the sample that gave it.

    The level is the highest of ``levels`` (OK < WARN < ERROR), the reason the first non-empty
    one among the samples at that level (in order), the sample that one's index (-1: none).
    """
    worst = max(levels, key=LEVEL_ORDER.__getitem__, default=OK)
    for i, (level, reason) in enumerate(zip(levels, reasons)):
        if level == worst and reason:
            return worst, reason, i
    return worst, '', -1


def to_model_units(scales: Scales) -> np.ndarray:
    """Return the factors (3,) from ``MEASURED_CHANNELS``' units to nondimensional values."""
    accel = 1.0 / (scales.b_c_m * scales.omega_n_rad_s ** 2)
    return np.array([accel, accel, 1.0 / scales.b_c_m])


@dataclass
class BatchResult:
    """
    What one vibration batch gave.

    state_rows (k, len(STATE)): the estimate on the regular grid; observer_rows
    (n, len(OBSERVER)): one row per sample taken; level, reason: the worst of the batch's
    samples (OK, WARN, ERROR) and its reason; restarts: restarts in the batch (each with a new
    epoch); rejected: samples not used (no operating point yet, or the observer refused them).
    """

    state_rows: np.ndarray
    observer_rows: np.ndarray
    level: str
    reason: str
    restarts: int
    rejected: int


class AssetObserver:
    """
    Follow an asset's operating point and estimate its state from its measured channels.

    ``params``: the twin's model (its backlash the prior); ``channels``: which of
    ``MEASURED_CHANNELS`` to read; ``noise_std``: their noise standard deviations in their own
    units (m/s^2, m); ``design``, ``scales``: the pair and the scales (default the seed's for
    ``params.k33``). ``config_changes`` go to ``ObserverConfig``.
    """

    def __init__(self, params: GearParams, channels: Sequence[str], noise_std: Sequence[float],
                 design: Optional[GearPairDesign] = None, scales: Optional[Scales] = None,
                 follower: Optional[FollowerConfig] = None, **config_changes) -> None:
        self.design = design or geometry.seed_design()
        self.scales = scales or geometry.seed_scales(self.design, params.k33)
        self.channels = tuple(channels)
        unknown = [c for c in self.channels if c not in MEASURED_CHANNELS]
        if unknown:
            raise ValueError(f'unknown channel(s) {", ".join(unknown)} (known: '
                             f'{", ".join(MEASURED_CHANNELS)})')
        self._index = [MEASURED_CHANNELS.index(c) for c in self.channels]
        self._factor = to_model_units(self.scales)[self._index]
        noise = np.asarray(noise_std, dtype=float) * self._factor
        self.config = ObserverConfig(channels=self.channels, noise_std=tuple(noise),
                                     **config_changes)
        self.follower = OperatingPointFollower(self.design, self.scales, follower)
        self.params = params
        self.observer = None
        self.epoch = 0
        self.since_cycle = math.nan
        self._display = Trajectory.new()
        """The published trajectory and the grid's clock (``integrate.display.display_run``)."""
        self._reseeds = np.zeros(1, dtype=np.int64)

    # -- the operating point -------------------------------------------------------------
    def joint_state(self, time_s: float, position_rad: Optional[float],
                    velocity_rad_s: Optional[float], effort_n_m: Optional[float]) -> str:
        """Take the driving shaft's state (``streams.ASSET_JOINT_STATE_TOPIC``); '' or why not."""
        return self.follower.add_joint_state(time_s, position_rad, velocity_rad_s, effort_n_m)

    def tach(self, time_s: float) -> str:
        """Take a tachometer pulse (the shaft passed 2 pi k at ``time_s``); '' or why not."""
        return self.follower.add_tach(time_s)

    # -- the vibration -------------------------------------------------------------------
    def vibration(self, names: Sequence[str], rows: np.ndarray) -> BatchResult:
        """
        Take one vibration batch: ``rows`` (n, c) laid out as ``names`` (time_s and channels).

        ValueError if the batch lacks a channel this observer reads or ``time_s``.
        """
        names = list(names)
        missing = [c for c in ('time_s',) + self.channels if c not in names]
        if missing:
            raise ValueError(f'vibration batch lacks {", ".join(missing)} (has '
                             f'{", ".join(names)})')
        rows = np.asarray(rows, dtype=float)
        times = rows[:, names.index('time_s')]
        Y = np.ascontiguousarray(rows[:, [names.index(c) for c in self.channels]] * self._factor)
        omegas, cycles = self.follower.omega_at(times), self.follower.cycle_at(times)
        with np.errstate(invalid='ignore'):
            usable = np.isfinite(omegas) & (omegas > 0) & np.isfinite(cycles) \
                & self.follower.phase_locked
        taken = np.flatnonzero(usable)
        state_rows = np.empty((0, len(streams.STATE)))
        observer_rows = np.empty((0, len(streams.OBSERVER)))
        levels, reasons, restarts, rejected = [], [], 0, int(times.size - taken.size)
        if taken.size:
            if self.observer is None:
                first = taken[0]
                try:
                    model = self.params.with_changes(omega=float(omegas[first]))
                except ValueError:      # outside the model's range: the observer refuses it
                    model = self.params
                self.observer = GearObserver(model, self.config)
                self._start(cycles[first], omegas[first], float(times[first]))
            f_m = self.follower.f_m
            if f_m is not None and f_m != self.observer.params.f_m:
                try:
                    self.observer.set_params(self.observer.params.with_changes(f_m=f_m))
                except ValueError:
                    pass                    # a torque outside the model's range: keep f_m
            refused = self.observer.rejected
            run = self.observer.update_many(cycles[taken], Y[taken], omegas[taken])
            rejected += self.observer.rejected - refused
            state_rows, t_now = self._published(run, omegas[taken], times[taken])
            restarts = int(run.restarted.sum())
            innovation = np.full((taken.size, len(MEASURED_CHANNELS)), np.nan)
            innovation[:, self._index] = run.innovation
            observer_rows = np.column_stack([t_now, run.cycle, run.estimate, run.cov_diag,
                                             innovation, run.nis, run.nis_sum, run.nis_dof,
                                             run.p_value])
            levels, reasons = run.level, run.reason
        level, reason, at = _worst(levels, reasons)
        if taken.size < times.size:             # samples without an operating point: ERROR
            first = int(np.flatnonzero(~usable)[0])
            if level != ERROR or taken[at] > first:
                level = ERROR
                if not self.follower.started or not self.follower.phase_locked:
                    reason = 'no operating point: waiting for the shaft angle and speed'
                elif not (np.isfinite(omegas[first]) and omegas[first] > 0):
                    reason = f'operating point omega = {omegas[first]:g}'
                else:
                    reason = (f'operating point phase {cycles[first]:g} cycles at time '
                              f'{times[first]:.9g} s')
        return BatchResult(state_rows, observer_rows, level, reason, restarts, rejected)

    def _published(self, run: FilterRun, omegas: np.ndarray,
                   times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the /gear/state rows (g, len(STATE)) of a run's grid points and each sample's t.

        The published trajectory (``integrate.display.display_run``), its grid clock and a
        new epoch at each restart.
        """
        obs = self.observer
        n = run.cycle.size
        counts = np.bincount(run.grid_sample, minlength=n)
        steps = np.rint(run.grid_cycles * self.config.steps_per_period).astype(np.int64)
        rows = np.empty((steps.size, len(streams.STATE)))
        t_now = np.empty(n)
        ends = np.concatenate([[0], np.cumsum(counts)])
        backlash = np.ascontiguousarray(run.estimate[:, N_EST - 1])
        omegas = np.ascontiguousarray(omegas)
        starts = list(np.flatnonzero(run.restarted)) + [n]
        segment = 0
        for stop in starts:
            if stop > segment:
                part = slice(segment, stop)
                points = slice(ends[segment], ends[stop])
                display_run(self._display,
                            obs.model_arrays + (self.config.steps_per_period, DISPLAY_SIGMAS,
                                                _BACKLASH_RANGE[0], _BACKLASH_RANGE[1],
                                                DIVERGENCE_LIMIT),
                            (steps[points], run.grid_states[points], counts[part]),
                            (run.cov_diag[part], backlash[part], omegas[part],
                             run.cycle[part]),
                            (rows[points], t_now[part], self._reseeds))
            if stop < n:                           # a restart: a new epoch from this sample
                self.epoch += 1
                self._start(run.cycle[stop], omegas[stop], float(times[stop]))
                self._display.started[0] = 0
            segment = stop
        return rows, t_now

    @property
    def reseeds(self) -> int:
        """Return the times the published trajectory was re-seeded from the estimate."""
        return int(self._reseeds[0])

    def _start(self, cycle: float, omega: float, time_s: float) -> None:
        """
        Begin an epoch at ``cycle`` (the sample at the asset's ``time_s``): the grid restarts.

        The grid's t continues across epochs; the first epoch starts it at the asset's own
        nondimensional time (omega_n time_s, less the part of a grid step before the sample),
        so the twin's timeline is the asset's.
        """
        self.since_cycle = float(cycle)
        grid = math.floor(cycle * self.config.samples_per_period) \
            / self.config.samples_per_period
        clock = self._display.clock
        if not math.isfinite(clock[0]):
            clock[0] = float(self.scales.nondimensional_time(time_s)) \
                - (cycle - grid) * 2.0 * math.pi / omega
        clock[1] = grid

    def current_params(self) -> Optional[GearParams]:
        """Return the model with the estimated backlash and the followed omega and f_m."""
        if self.observer is None:
            return None
        o = self.observer
        b = float(o.x[N_EST - 1])
        try:
            return o.params.with_changes(omega=float(o.omega), backlash=b)
        except ValueError:
            return o.params


def compile_kernels(params: GearParams, channels: Sequence[str], **config_changes) -> None:
    """
    Compile (or load from numba's cache) the asset observer's kernels now: a throwaway's batch.

    ``AssetObserver(params, channels, ...)`` with ``config_changes`` is given a shaft speed at
    ``params.omega``, a tachometer pulse and a batch of 8 samples, so the filter's per-sample
    path, its compiled run of samples and the published trajectory are compiled. On a fresh
    cache this takes about 68 s on top of the stepper's kernel (the per-sample path 7 s, the
    run of samples 40 s, the published trajectory 21 s: each compiles the model's step); a
    node calls it at start-up so that its first data do not wait for it.
    """
    ao = AssetObserver(params, channels, [1.0] * len(channels), **config_changes)
    speed = float(geometry.shaft_speed_from_omega(params.omega, ao.design, ao.scales))
    ao.joint_state(0.0, 0.0, speed, None)
    ao.tach(0.0)
    times = np.arange(8) / (ao.config.samples_per_period * ao.scales.mesh_frequency_hz(
        params.omega))
    rows = np.column_stack([times, np.zeros((times.size, len(MEASURED_CHANNELS)))])
    ao.vibration(('time_s',) + MEASURED_CHANNELS, rows)

"""
The observer against the asset emulator, offline: the twin following a rig it cannot see inside.

``track`` runs an ``asset.AssetEmulator`` (its own DOP853 integration, sensor noise at an SNR)
and feeds what a rig would publish, in physical units, to an ``OperatingPointFollower`` and a
``GearObserver``, as the observer node does; the emulator's hidden truth is kept beside the
estimate for the comparison. ``observer_windows`` feeds such a record to the observer node's
own ``AssetObserver`` and its gear/state to the monitor's ``WindowTracker``. The bench
(``bench/bench_asset.py``) and the tests use them.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Sequence, TYPE_CHECKING

import numpy as np

from ..asset.emulator import AssetEmulator, AssetRun, Profile
from ..core import geometry
from ..core.asset_observer import AssetObserver, to_model_units
from ..core.observer import DEFAULT_METHOD, FilterRun, GearObserver, ObserverConfig
from ..core.operating_point import OperatingPointFollower
from ..core.params import GearParams, Z5

if TYPE_CHECKING:
    from ..core.window import WindowEvent, WindowTracker


@dataclass
class Tracking:
    """
    One run of ``track``: the filter's output, the asset's truth at the same samples.

    run: the ``FilterRun``; truth (n, 6): the asset's z1..z6; backlash (n,): its hidden b;
    cycle (n,): the measured forcing cycle of each sample; omega_true, omega (n,): the asset's
    and the follower's omega; z5_range: the asset's z5 range over the run.
    """

    run: FilterRun
    truth: np.ndarray
    backlash: np.ndarray
    cycle: np.ndarray
    omega_true: np.ndarray
    omega: np.ndarray
    z5_range: float

    def z5_rms(self, from_period: float, to_period: float = math.inf) -> float:
        """Return the RMS of the z5 error over periods [from, to) of the run, / the z5 range."""
        rows = self._rows(from_period, to_period)
        err = self.run.estimate[rows, Z5] - self.truth[rows, Z5]
        return float(np.sqrt(np.mean(err ** 2)) / self.z5_range)

    def z5_std(self, from_period: float, to_period: float = math.inf) -> float:
        """Return the filter's own RMS standard deviation of z5 there, / the z5 range."""
        rows = self._rows(from_period, to_period)
        return float(np.sqrt(np.mean(self.run.cov_diag[rows, Z5])) / self.z5_range)

    def _rows(self, from_period, to_period):
        c = self.cycle - self.cycle[0]
        rows = (c >= from_period) & (c < to_period)
        if not rows.any():
            raise ValueError(f'no samples in periods [{from_period}, {to_period})')
        return rows

    def first_warn(self, reason_prefix: str = 'model mismatch') -> Optional[float]:
        """Return the period (from the run's start) of the first mismatch WARN, or None."""
        for i, reason in enumerate(self.run.reason):
            if reason.startswith(reason_prefix):
                return float(self.cycle[i] - self.cycle[0])
        return None


def track(asset_params: GearParams, twin_params: GearParams, channels: Sequence[str],
          periods: float, snr_db: float = 30.0, method: str = DEFAULT_METHOD, seed: int = 0,
          backlash_drift: Optional[Profile] = None, warmup_periods: int = 300,
          config: Optional[ObserverConfig] = None, **config_changes) -> Tracking:
    """
    Run the emulated asset for ``periods`` forcing periods and the observer on its channels.

    ``asset_params``: the asset (its backlash the hidden one); ``twin_params``: the twin's
    model (its backlash the prior); ``channels``: which of ``geometry.MEASURED_CHANNELS`` the
    observer reads. The noise standard deviations the observer assumes are the emulator's
    (a rig's data sheet: ``asset/info``), the scales the twin's (the seed's for its k33), so
    an asset with another k33 is another physical stiffness. ``config_changes`` go to
    ``ObserverConfig`` (or give a whole ``config``).
    """
    design = geometry.seed_design()
    scales = geometry.seed_scales(design, twin_params.k33)
    emu = AssetEmulator(asset_params, design, scales, snr_db=snr_db, seed=seed,
                        backlash_drift=backlash_drift, warmup_periods=warmup_periods)
    period_s = 2.0 * math.pi / (asset_params.omega * scales.omega_n_rad_s)
    data = emu.run(periods * period_s)
    index = [geometry.MEASURED_CHANNELS.index(c) for c in channels]
    to_model = to_model_units(scales)[index]
    Y = data.channels[:, index] * to_model
    if config is None:
        config = ObserverConfig(channels=tuple(channels),
                                noise_std=tuple(emu.noise_std[index] * to_model),
                                method=method, **config_changes)
    follower = OperatingPointFollower(design, scales)
    cycle = np.empty(data.time_s.size)
    omega = np.empty(data.time_s.size)
    pulses = iter(data.tach_s)
    pulse = next(pulses, None)
    for i, t in enumerate(data.time_s):
        while pulse is not None and pulse <= t:
            follower.add_tach(float(pulse))
            pulse = next(pulses, None)
        follower.add_joint_state(float(t), data.shaft_angle_rad[i], data.shaft_speed_rad_s[i],
                                 data.load_torque_n_m[i])
        cycle[i] = follower.cycle(float(t))
        omega[i] = follower.omega(float(t))
    observer = GearObserver(twin_params.with_changes(omega=float(omega[0])), config)
    run = observer.update_many(cycle, Y, omega)
    return Tracking(run, data.state, data.backlash, cycle, data.omega, omega,
                    float(np.ptp(data.state[:, Z5])))


def observer_windows(observer: AssetObserver, data: AssetRun, tracker: WindowTracker,
                     batch: int = 64) -> list[WindowEvent]:
    """
    Feed an emulated record to ``observer`` as the observer node receives it; return windows.

    Per vibration batch of ``batch`` samples: each sample's joint state (and the tachometer
    pulses up to it) first, then the batch (``AssetObserver.vibration``); the batch's
    gear/state rows go to ``tracker`` (the monitor's ``WindowTracker``), which takes the
    observer's model (estimated backlash, followed omega) at each new epoch, as the monitor
    takes it from /gear/params. Returns the tracker's window events in order.
    """
    names = ['time_s'] + list(geometry.MEASURED_CHANNELS)
    table = np.column_stack([data.time_s, data.channels])
    pulses = list(data.tach_s)[::-1]
    events, epoch = [], None
    for start in range(0, data.time_s.size, batch):
        for i in range(start, min(start + batch, data.time_s.size)):
            while pulses and pulses[-1] <= data.time_s[i]:
                observer.tach(float(pulses.pop()))
            observer.joint_state(float(data.time_s[i]), data.shaft_angle_rad[i],
                                 data.shaft_speed_rad_s[i], data.load_torque_n_m[i])
        res = observer.vibration(names, table[start:start + batch])
        if observer.observer is not None and observer.epoch != epoch:
            epoch = observer.epoch
            tracker.set_params(observer.current_params(), observer.config.steps_per_period,
                               observer.config.samples_per_period, epoch=epoch,
                               since_cycle=observer.since_cycle)
        if res.state_rows.shape[0]:
            events += tracker.add(res.state_rows)
    return events

"""
The operating point of a measured asset: omega, the forcing phase and f_m from its driving shaft.

Physical units in (``streams`` asset interface: the driving shaft's angle in rad, its speed in
rad/s, the load torque in N m, tachometer pulses once per revolution, times in s), nondimensional
out, through ``geometry`` (``omega_from_shaft_speed``, ``forcing_phase_from_shaft_angle``,
``mean_force_from_torque``).

The shaft's angle theta, speed and angular acceleration are the state of a small Kalman filter
with a constant-acceleration model (white jerk of spectral density ``jerk_density``): an angle,
a speed and a tachometer pulse (theta = 2 pi k at its time, k the revolution nearest the
prediction) each update it, and between updates it extrapolates. So omega and the phase move
continuously, with no step at a sample, and a speed ramp is followed without a lag (the model
holds the acceleration); without an angle or a tachometer the phase is the integral of the
speed and cannot lock. Hand-written: three states and scalar updates, where a filtering library
would add a dependency for ten lines. The load torque goes through a first-order low-pass of
time constant ``torque_time_constant_s``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from . import geometry
from .geometry import GearPairDesign, Scales

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class FollowerConfig:
    """
    Settings of an ``OperatingPointFollower`` (physical units).

    angle_std_rad, speed_std_rad_s: measurement noise of the shaft angle and speed;
    tach_std_s: timing jitter of a tachometer pulse (s); jerk_density: spectral density of the
    shaft's angular jerk (rad^2 / s^5), how fast the speed may change its slope;
    torque_time_constant_s: the load torque's low-pass; max_gap_s: a longer silence restarts
    the filter from the next measurement.
    """

    angle_std_rad: float = 1e-4
    speed_std_rad_s: float = 1e-2
    tach_std_s: float = 1e-6
    jerk_density: float = 1e9
    torque_time_constant_s: float = 0.01
    max_gap_s: float = 1.0


class OperatingPointFollower:
    """
    Follow the driving shaft of an asset; give omega, the forcing phase and f_m at any time.

    ``design`` and ``scales`` convert to the model's units (default: the seed's). Feed
    ``add_joint_state`` and ``add_tach`` in time order; each returns '' or why the
    measurement was not used (never raises). Read ``omega(time_s)``, ``phase(time_s)``,
    ``cycle(time_s)`` and ``f_m`` (None until a torque was measured).
    """

    def __init__(self, design: Optional[GearPairDesign] = None,
                 scales: Optional[Scales] = None,
                 config: Optional[FollowerConfig] = None) -> None:
        self.design = design or geometry.seed_design()
        self.scales = scales or geometry.seed_scales(self.design)
        self.config = config or FollowerConfig()
        self.restarts = 0
        self.rejected = 0
        self._torque = None
        self._torque_time = None
        self.reset()

    def reset(self) -> None:
        """Forget the shaft's state (the next angle or speed starts it again)."""
        self.x = None               # (theta rad, speed rad/s, acceleration rad/s^2)
        self.P = None
        self.time_s = None
        self.phase_locked = False

    @property
    def started(self) -> bool:
        """Return whether a speed has been measured (omega is known)."""
        return self.x is not None

    # -- the filter ----------------------------------------------------------------------
    def _state_at(self, time_s):
        """Return (angle rad, speed rad/s, acceleration rad/s^2) at ``time_s`` (s, or an array)."""
        dt = time_s - self.time_s
        angle, speed, acceleration = (float(v) for v in self.x)
        return angle + dt * speed + 0.5 * dt * dt * acceleration, speed + dt * acceleration, \
            acceleration

    def _predict_to(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Return (x, P) extrapolated to ``time_s`` (the constant-acceleration model)."""
        dt = time_s - self.time_s
        F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        q = self.config.jerk_density
        Q = q * np.array([[dt ** 5 / 20, dt ** 4 / 8, dt ** 3 / 6],
                          [dt ** 4 / 8, dt ** 3 / 3, dt ** 2 / 2],
                          [dt ** 3 / 6, dt ** 2 / 2, dt]])
        return np.array(self._state_at(time_s)), F @ self.P @ F.T + Q

    def _scalar_update(self, row: int, value: float, var: float) -> None:
        """Update with a measurement of state component ``row`` of variance ``var``."""
        S = self.P[row, row] + var
        K = self.P[:, row] / S
        self.x = self.x + K * (value - self.x[row])
        self.P = self.P - np.outer(K, self.P[row, :])
        self.P = 0.5 * (self.P + self.P.T)

    def _check_time(self, time_s) -> str:
        if not (isinstance(time_s, (int, float)) and math.isfinite(time_s)):
            return f'time {time_s!r} is not a finite number'
        if self.time_s is not None and time_s < self.time_s:
            return f'time went back from {self.time_s:.9g} s to {time_s:.9g} s'
        return ''

    def _advance(self, time_s: float) -> None:
        """Move the filter to ``time_s`` (restart after a gap above max_gap_s)."""
        if self.x is not None and time_s - self.time_s > self.config.max_gap_s:
            self.reset()
            self.restarts += 1
        if self.x is not None:
            self.x, self.P = self._predict_to(time_s)
            self.time_s = time_s

    def add_joint_state(self, time_s: float, position_rad: Optional[float] = None,
                        velocity_rad_s: Optional[float] = None,
                        effort_n_m: Optional[float] = None) -> str:
        """
        Take a measurement of the driving shaft (angle rad, speed rad/s > 0, torque N m).

        Any of the three may be None or NaN (not measured). Returns '' or the reason the
        sample (or a part of it) was not used.
        """
        why = self._check_time(time_s)
        if why:
            self.rejected += 1
            return why
        time_s = float(time_s)
        problems = []

        def value(v, name):
            if v is None:
                return None
            try:
                v = float(v)
            except (TypeError, ValueError):
                problems.append(f'{name} {v!r} is not a number')
                return None
            return v if math.isfinite(v) else None
        angle = value(position_rad, 'angle')
        speed = value(velocity_rad_s, 'speed')
        torque = value(effort_n_m, 'torque')
        if speed is not None and not speed > 0:
            problems.append(f'speed {speed:g} rad/s is not positive')
            speed = None
        if angle is None and speed is None and torque is None:
            self.rejected += 1
            return '; '.join(problems) or 'no usable angle, speed or torque'
        if self.x is None:
            if speed is None:
                self.rejected += 1
                return '; '.join(problems + ['waiting for a positive speed'])
            c = self.config
            self.x = np.array([angle if angle is not None else 0.0, speed, 0.0])
            self.P = np.diag([c.angle_std_rad ** 2 if angle is not None else math.pi ** 2,
                              c.speed_std_rad_s ** 2, (0.1 * speed) ** 2])
            self.time_s = time_s
            self.phase_locked = angle is not None
        else:
            self._advance(time_s)
            if self.x is None:                      # restarted after a gap
                return self.add_joint_state(time_s, angle, speed, torque)
            if angle is not None:
                self._scalar_update(0, angle, self.config.angle_std_rad ** 2)
                self.phase_locked = True
            if speed is not None:
                self._scalar_update(1, speed, self.config.speed_std_rad_s ** 2)
        if torque is not None:
            self._filter_torque(time_s, torque)
        if self.x[1] <= 0:
            problems.append('filtered speed not positive: restarted')
            self.reset()
            self.restarts += 1
        return '; '.join(problems)

    def add_tach(self, time_s: float) -> str:
        """
        Take a tachometer pulse: the shaft angle passed 2 pi k at ``time_s`` (s).

        The pulse may be up to ``max_gap_s`` older than the last measurement (pulses and joint
        states arrive on separate topics).
        """
        if not (isinstance(time_s, (int, float)) and math.isfinite(time_s)):
            self.rejected += 1
            return f'time {time_s!r} is not a finite number'
        if self.x is None:
            self.rejected += 1
            return 'tachometer pulse before a speed'
        time_s = float(time_s)
        if time_s < self.time_s - self.config.max_gap_s:
            self.rejected += 1
            return f'tachometer pulse at {time_s:.9g} s, long before {self.time_s:.9g} s'
        if time_s > self.time_s:
            self._advance(time_s)
            if self.x is None:
                self.rejected += 1
                return 'tachometer pulse after a gap, before a speed'
        # A pulse a little older than the filter's time (it travels on its own topic) is a
        # measurement of the current state: theta(t_p) = theta + speed dt + accel dt^2 / 2.
        dt = time_s - self.time_s
        H = np.array([1.0, dt, 0.5 * dt * dt])
        k = round(float(H @ self.x) / TWO_PI)
        var = (self.config.tach_std_s * self.x[1]) ** 2
        if not self.phase_locked:
            self.x[0] += TWO_PI * k - float(H @ self.x)
            self.P[0, :] = self.P[:, 0] = 0.0
            self.P[0, 0] = var
        S = float(H @ self.P @ H) + var
        K = self.P @ H / S
        self.x = self.x + K * (TWO_PI * k - float(H @ self.x))
        self.P = self.P - np.outer(K, H @ self.P)
        self.P = 0.5 * (self.P + self.P.T)
        self.phase_locked = True
        return ''

    def _filter_torque(self, time_s: float, torque: float) -> None:
        if self._torque is None:
            self._torque = torque
        else:
            dt = max(0.0, time_s - self._torque_time)
            a = 1.0 - math.exp(-dt / self.config.torque_time_constant_s) \
                if self.config.torque_time_constant_s > 0 else 1.0
            self._torque += a * (torque - self._torque)
        self._torque_time = time_s

    # -- outputs -------------------------------------------------------------------------
    def shaft(self, time_s: float) -> tuple[float, float]:
        """Return the shaft's (angle rad, speed rad/s) at ``time_s`` (NaN before a start)."""
        if self.x is None or not math.isfinite(time_s):
            return math.nan, math.nan
        angle, speed, _ = self._state_at(float(time_s))
        return angle, speed

    def shaft_at(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Return ``shaft`` at each of times_s (n,): (angles rad, speeds rad/s).

        NaN where ``shaft`` gives NaN; the same numbers as ``shaft`` time by time.
        """
        times_s = np.asarray(times_s, dtype=float)
        if self.x is None:
            return np.full(times_s.shape, np.nan), np.full(times_s.shape, np.nan)
        with np.errstate(over='ignore', invalid='ignore'):      # far times: inf, as a float
            angle, speed, _ = self._state_at(np.where(np.isfinite(times_s), times_s, np.nan))
        return angle, speed

    def omega_at(self, times_s: np.ndarray) -> np.ndarray:
        """Return ``omega`` at each of times_s (n,) (s)."""
        with np.errstate(over='ignore', invalid='ignore'):      # inf or NaN, as a float
            return geometry.omega_from_shaft_speed(self.shaft_at(times_s)[1], self.design,
                                                   self.scales)

    def cycle_at(self, times_s: np.ndarray) -> np.ndarray:
        """Return ``cycle`` at each of times_s (n,) (s)."""
        with np.errstate(over='ignore', invalid='ignore'):
            return geometry.forcing_phase_from_shaft_angle(self.shaft_at(times_s)[0],
                                                           self.design) / TWO_PI

    def omega(self, time_s: float) -> float:
        """Return nondimensional omega at ``time_s`` (s); NaN before the first speed."""
        return float(geometry.omega_from_shaft_speed(self.shaft(time_s)[1], self.design,
                                                     self.scales))

    def phase(self, time_s: float) -> float:
        """Return the forcing phase at ``time_s`` (rad, unwrapped); NaN before a start."""
        return float(geometry.forcing_phase_from_shaft_angle(self.shaft(time_s)[0],
                                                             self.design))

    def cycle(self, time_s: float) -> float:
        """Return the forcing phase in cycles (mesh periods) at ``time_s``."""
        return self.phase(time_s) / TWO_PI

    @property
    def torque_n_m(self) -> Optional[float]:
        """Return the filtered load torque (N m), None until one was measured."""
        return self._torque

    @property
    def f_m(self) -> Optional[float]:
        """Return the nondimensional mean force of the filtered torque, None without one."""
        if self._torque is None:
            return None
        return float(geometry.mean_force_from_torque(self._torque, self.design, self.scales))

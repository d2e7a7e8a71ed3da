"""
``gear_asset``: an emulated gear rig, publishing only what a rig would (the asset interface).

A stand-in for a physical test rig: ``gear_twin.asset.AssetEmulator`` (the seed equations on
their own DOP853 integration, not the twin's kernel) advanced in lockstep with the wall clock,
asset time = wall time x ``time_scale``, published in physical units (``streams`` asset
interface, docs/ros_interface.md "Asset interface"):

- ``asset/joint_states``: sensor_msgs/JointState of the driving shaft ``shaft_1`` (angle rad,
  speed rad/s, load torque N m) at ``joint_state_rate`` wall Hz, stamped at the sample's time;
- ``asset/vibration``: batches ``time_s,bearing_accel_1_m_s2,bearing_accel_2_m_s2,
  transmission_error_m`` at ``sample_rate_hz`` of asset time, with noise at ``snr_db``;
- ``asset/bearing_1/imu``, ``asset/bearing_2/imu``: sensor_msgs/Imu per sample (``imu`` true);
- ``asset/tach``: sensor_msgs/TimeReference, one per revolution of the driving shaft;
- ``asset/info``: std_msgs/String JSON, transient_local: sample rate, channels, units, noise,
  teeth, ``time_origin`` (the ROS time of asset time 0);
- ``asset/true_state``: batches of the hidden truth (z1..z6, omega, phase, backlash, f_m), for
  tests only;
- ``/diagnostics``: ``<namespace>/gear_asset: emulation`` at 1 Hz (OK emulating, WARN overruns,
  ERROR diverged).

The speed follows ``speed_profile`` (constant at ``omega``; ``ramp`` from ``speed_values[0]`` to
``speed_values[1]``; ``steps`` through ``speed_values``), the hidden backlash drifts by
``backlash_drift`` (relative) over ``backlash_drift_s``; profile times are wall-clock s from the
first sample (x ``time_scale`` in asset time). Every parameter is read-only after start; a bad
start-up value prints one line and exits 2.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any, Iterable, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from sensor_msgs.msg import Imu, JointState, TimeReference
from std_msgs.msg import Float64MultiArray, String

from ..asset.emulator import AssetEmulator, DEFAULT_SAMPLE_RATE_HZ, DEFAULT_WARMUP_PERIODS, \
    Profile
from ..core import geometry, streams
from ..core.geometry import MEASURED_CHANNELS
from ..core.params import FIELD_INFO
from ..core.presets import PRESET_NAMES, preset
from . import common, runtime

NODE_NAME = 'gear_asset'
STATUS_NAME = streams.status_name(NODE_NAME, streams.ASSET_TASK)
"""The asset's status under its default name, in the root namespace."""
DEFAULT_TIME_SCALE = 0.004
"""As the sim's: the forcing at ~17 Hz on the wall clock at omega 2.3."""
MAX_CHUNK_TICKS = 3
"""A chunk emulates at most this many publish periods; beyond, an overrun (time falls behind)."""
SPEED_PROFILES = ('constant', 'ramp', 'steps')


class GearAsset(Node):
    """The emulated rig (module docstring)."""

    def __init__(self, overrides: Iterable[Any] = ()):
        super().__init__(NODE_NAME, parameter_overrides=list(overrides))
        self._status_name = streams.status_name(self.get_fully_qualified_name(),
                                                streams.ASSET_TASK)
        self._declare()
        g = lambda name: self.get_parameter(name).value   # noqa: E731
        self._time_scale = g('time_scale')
        self._hardware_id = g('hardware_id')
        self._imu = g('imu')
        self._asset = self._emulator()
        self._design, self._scales = self._asset.design, self._asset.scales
        self._frame = f'{self.get_namespace().rstrip("/")}/'.lstrip('/')
        self._origin_ns = self.get_clock().now().nanoseconds
        self._diverged = None
        self._pub = {t: self.create_publisher(Float64MultiArray, t, common.SAMPLE_QOS)
                     for t in streams.ASSET_BATCH_LAYOUTS}
        self._joint_pub = self.create_publisher(JointState, streams.ASSET_JOINT_STATE_TOPIC, 50)
        self._tach_pub = self.create_publisher(TimeReference, streams.ASSET_TACH_TOPIC, 100)
        self._imu_pub = {t: self.create_publisher(Imu, t, 1000) for t in streams.ASSET_IMU_TOPICS
                         } if self._imu else {}
        self._info_pub = self.create_publisher(String, streams.ASSET_INFO_TOPIC,
                                               common.LATCHED_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, streams.DIAGNOSTICS_TOPIC,
                                               common.DIAGNOSTICS_QOS)
        self._joint_due = -math.inf
        self._stats = {'busy_s': 0.0, 'asset_s': 0.0, 'samples': 0}
        self._totals = {'overruns': 0, 'samples': 0, 'pulses': 0}
        self._interval_overruns = 0
        self._last_diag_wall = time.monotonic()
        self._owed_s = 0.0
        self._last_wall = time.monotonic()
        self._timer = self.create_timer(1.0 / g('publish_rate'), self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self._info_pub.publish(String(data=self._info_json()))
        omega = self._asset.speed(0.0)
        self.get_logger().info(
            f'gear_asset: omega {float(omega):g} (shaft '
            f'{float(geometry.shaft_speed_from_omega(omega, self._design, self._scales)):.1f} '
            f'rad/s), {self._asset.sample_rate_hz:g} samples/s, time_scale '
            f'{self._time_scale:g}, speed profile {g("speed_profile")}')

    # -- parameters ----------------------------------------------------------------------
    def _declare(self):
        d = common.descriptor
        ro = dict(read_only=True)
        self.declare_parameter('preset', 'seed', d(
            f'the asset\'s base parameter set ({", ".join(PRESET_NAMES)}); the model parameters '
            'below override it', **ro))
        base = preset(self.get_parameter('preset').value)
        for name, (text, rng) in FIELD_INFO.items():
            self.declare_parameter(name, common.ros_value(base, name), d(text, rng, **ro))
        try:
            self.get_parameter('stiffness_harmonics')
        except ParameterUninitializedException:
            # An empty list at start-up arrives untyped (as in the sim): no harmonics.
            self.set_parameters([Parameter('stiffness_harmonics', Parameter.Type.DOUBLE_ARRAY,
                                           [])])
        self.declare_parameter('time_scale', DEFAULT_TIME_SCALE, d(
            'asset seconds per wall-clock second (1.0 = real time)', (1e-6, 10.0), **ro))
        self.declare_parameter('publish_rate', 50.0, d(
            'chunks (vibration batches) per wall-clock second, Hz', (1.0, 1000.0), **ro))
        self.declare_parameter('sample_rate_hz', DEFAULT_SAMPLE_RATE_HZ, d(
            'vibration samples per second of asset time', (1.0, 1e7), **ro))
        self.declare_parameter('snr_db', 30.0, d(
            'signal-to-noise ratio of every vibration channel, dB (relative to the channel\'s '
            'RMS about its mean at the start)', (-40.0, 200.0), **ro))
        self.declare_parameter('noise', True, d('false: no sensor noise', **ro))
        self.declare_parameter('speed_profile', 'constant', d(
            f'one of {", ".join(SPEED_PROFILES)}: constant at omega; ramp from speed_values[0] '
            'to speed_values[1] over speed_duration_s from speed_start_s; steps through '
            'speed_values, speed_duration_s each', **ro))
        self.declare_parameter('speed_values', [2.3, 3.0], d(
            'omega values of the ramp or the steps (nondimensional)', **ro))
        self.declare_parameter('speed_start_s', 0.0, d(
            'wall-clock s from the first sample at which the ramp starts', (0.0, 1e6), **ro))
        self.declare_parameter('speed_duration_s', 60.0, d(
            'wall-clock s of the ramp, or of each step', (1e-3, 1e6), **ro))
        self.declare_parameter('backlash_drift', 0.0, d(
            'hidden relative change of the backlash over backlash_drift_s (0.05: +5 %)',
            (-0.5, 1.0), **ro))
        self.declare_parameter('backlash_drift_s', 600.0, d(
            'wall-clock s of the backlash drift', (1e-3, 1e7), **ro))
        self.declare_parameter('warmup_periods', DEFAULT_WARMUP_PERIODS, d(
            'forcing periods emulated before the first sample', integer_range=(0, 1000000),
            **ro))
        self.declare_parameter('seed', 0, d('seed of the sensor noise',
                                            integer_range=(0, 2 ** 31 - 1), **ro))
        self.declare_parameter('imu', False, d(
            'also publish every bearing acceleration sample as sensor_msgs/Imu', **ro))
        self.declare_parameter('joint_state_rate', 50.0, d(
            f'rate of {streams.ASSET_JOINT_STATE_TOPIC}, wall-clock Hz (at most one per '
            'chunk)', (0.1, 1000.0), **ro))
        self.declare_parameter('hardware_id', 'gear_asset', d(
            'hardware_id of the /diagnostics status', **ro))

    def _emulator(self):
        """Build the AssetEmulator of the parameters; ValueError names a bad one."""
        g = lambda name: self.get_parameter(name).value   # noqa: E731
        current = {name: p.value for name, p in self.get_parameters_by_prefix('').items()}
        reason = common.validated(current, {})
        if reason:
            raise ValueError(reason)
        base = preset(g('preset'))
        params = base.with_changes(**{name: common.model_value(name, g(name))
                                      for name in FIELD_INFO})
        scale = self._time_scale
        kind, values = g('speed_profile'), [float(v) for v in g('speed_values')]
        start_s, span_s = g('speed_start_s') * scale, g('speed_duration_s') * scale
        if kind == 'constant':
            profile = Profile.constant(params.omega)
        elif kind == 'ramp':
            if len(values) != 2:
                raise ValueError(f'speed_values of a ramp must be 2 omegas (from, to), got '
                                 f'{values}')
            profile = Profile.ramp(values[0], values[1], span_s, at_s=start_s)
        elif kind == 'steps':
            if not values:
                raise ValueError('speed_values of steps must hold at least one omega')
            profile = Profile.steps(values, span_s)
        else:
            raise ValueError(f'speed_profile must be one of {", ".join(SPEED_PROFILES)}, got '
                             f'{kind!r}')
        drift = g('backlash_drift')
        backlash = Profile.ramp(params.backlash, params.backlash * (1.0 + drift),
                                g('backlash_drift_s') * scale) if drift else None
        return AssetEmulator(params, sample_rate_hz=g('sample_rate_hz'),
                             snr_db=g('snr_db') if g('noise') else None, profile=profile,
                             backlash_drift=backlash, warmup_periods=g('warmup_periods'),
                             seed=g('seed'))

    # -- running -------------------------------------------------------------------------
    def _stamp(self, time_s):
        """Return the header stamp (builtin_interfaces/Time) of asset time ``time_s``."""
        return Time(nanoseconds=self._origin_ns + int(round(time_s * 1e9))).to_msg()

    def _tick(self):
        now = time.monotonic()
        wall0 = time.perf_counter()
        self._owed_s += (now - self._last_wall) * self._time_scale
        self._last_wall = now
        if self._diverged:
            return
        limit = MAX_CHUNK_TICKS * self._timer.timer_period_ns * 1e-9 * self._time_scale
        due = self._owed_s - self._asset.time_s
        if due > limit:
            self._totals['overruns'] += 1
            self._interval_overruns += 1
            due = limit
            self._owed_s = self._asset.time_s + due
        if due <= 0:
            return
        try:
            run = self._asset.run(due)
        except RuntimeError as exc:
            self._diverged = str(exc)
            self.get_logger().error(f'{exc}: emulation stopped')
            self._publish_diagnostics()
            return
        self._publish(run)
        self._stats['busy_s'] += time.perf_counter() - wall0
        self._stats['asset_s'] += due
        self._stats['samples'] += run.time_s.size

    def _publish(self, run):
        n = run.time_s.size
        self._totals['samples'] += n
        if n:
            self._pub[streams.ASSET_VIBRATION_TOPIC].publish(common.batch_message(
                streams.ASSET_VIBRATION, np.column_stack([run.time_s, run.channels])))
            true_pub = self._pub[streams.ASSET_TRUE_STATE_TOPIC]
            if true_pub.get_subscription_count() > 0:
                true_pub.publish(common.batch_message(streams.ASSET_TRUE_STATE, np.column_stack(
                    [run.time_s, run.t, run.state, run.omega, run.phase, run.backlash,
                     run.f_m])))
            self._publish_joint_state(run)
            for topic, column in zip(streams.ASSET_IMU_TOPICS, (0, 1)):
                if topic in self._imu_pub:
                    self._publish_imu(topic, run.time_s, run.channels[:, column],
                                      self._asset.noise_std[column])
        for pulse in run.tach_s:
            msg = TimeReference(source=streams.ASSET_JOINT, time_ref=self._stamp(pulse))
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = self._frame + streams.ASSET_JOINT
            self._tach_pub.publish(msg)
            self._totals['pulses'] += 1

    def _publish_joint_state(self, run):
        """Publish the chunk's last sample at joint_state_rate Hz on average, one per chunk."""
        now = time.monotonic()
        if now < self._joint_due:
            return
        period = 1.0 / self.get_parameter('joint_state_rate').value
        self._joint_due = self._joint_due + period if now - self._joint_due < period \
            else now + period
        msg = JointState(name=[streams.ASSET_JOINT],
                         position=[float(run.shaft_angle_rad[-1])],
                         velocity=[float(run.shaft_speed_rad_s[-1])],
                         effort=[float(run.load_torque_n_m[-1])])
        msg.header.stamp = self._stamp(run.time_s[-1])
        msg.header.frame_id = self._frame + streams.ASSET_JOINT
        self._joint_pub.publish(msg)

    def _publish_imu(self, topic, time_s, accel, noise_std):
        frame = self._frame + topic.split('/')[-2]
        for t, a in zip(time_s, accel):
            msg = Imu()
            msg.header.stamp = self._stamp(t)
            msg.header.frame_id = frame
            msg.orientation_covariance[0] = -1.0
            msg.angular_velocity_covariance[0] = -1.0
            msg.linear_acceleration.x = float(a)
            msg.linear_acceleration_covariance[0] = float(noise_std) ** 2
            self._imu_pub[topic].publish(msg)

    # -- outputs -------------------------------------------------------------------------
    def _info_json(self):
        """JSON of asset/info: what a rig's data sheet and DAQ configuration would say."""
        origin = Time(nanoseconds=self._origin_ns).seconds_nanoseconds()
        return json.dumps({
            'sample_rate_hz': self._asset.sample_rate_hz,
            'channels': list(MEASURED_CHANNELS),
            'units': [streams.ASSET_VIBRATION.units[streams.ASSET_VIBRATION[c]]
                      for c in MEASURED_CHANNELS],
            'noise_std': [float(x) for x in self._asset.noise_std],
            'joint': streams.ASSET_JOINT, 'teeth_1': self._design.teeth_1,
            'teeth_2': self._design.teeth_2, 'base_radius_1_m': self._design.base_radius_1_m,
            'base_radius_2_m': self._design.base_radius_2_m, 'time_scale': self._time_scale,
            'time_origin': list(origin), 'imu': bool(self._imu)})

    def _publish_diagnostics(self):
        now = time.monotonic()
        wall = max(now - self._last_diag_wall, 1e-9)
        s = self._stats
        level, message = DiagnosticStatus.OK, 'emulating'
        if self._interval_overruns:
            level, message = DiagnosticStatus.WARN, \
                f'{self._interval_overruns} overrun(s): asset time fell behind the clock'
        if self._diverged:
            level, message = DiagnosticStatus.ERROR, f'{self._diverged}: emulation stopped'
        t = self._asset.time_s
        omega = float(self._asset.speed(t))
        values = {
            'time_scale': self._time_scale,
            'real_time_factor': s['asset_s'] / wall / self._time_scale,
            'busy_fraction': s['busy_s'] / wall, 'samples_per_s': s['samples'] / wall,
            'samples': self._totals['samples'], 'tach_pulses': self._totals['pulses'],
            'overruns': self._totals['overruns'], 'time_s': t,
            'shaft_speed_rad_s': float(geometry.shaft_speed_from_omega(omega, self._design,
                                                                       self._scales)),
            'load_torque_n_m': float(self._asset.load(t)),
        }
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [common.status(self._status_name, level, message, values,
                                    self._hardware_id)]
        self._diag_pub.publish(arr)
        self._stats = {'busy_s': 0.0, 'asset_s': 0.0, 'samples': 0}
        self._interval_overruns = 0
        self._last_diag_wall = now


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run gear_asset; ``args``: the full argv (default sys.argv); return the exit status."""
    return runtime.run(GearAsset, args)


if __name__ == '__main__':
    raise SystemExit(main())

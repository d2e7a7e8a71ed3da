"""
``gear_observer``: the twin of a measured asset. Estimates the state from the asset's channels.

Subscribes the asset interface (``core.streams``, physical units): ``asset/info`` (the data
sheet: noise of each channel, the time origin of the stamps), ``asset/joint_states`` (the
driving shaft: angle, speed, load torque), ``asset/tach`` (once-per-revolution pulses) and
``asset/vibration`` (batches of the measured channels). The operating point follows the shaft
(``core.operating_point``: omega from the speed, the forcing phase locked to the shaft angle and
the pulses, f_m from the torque); the state z1..z6 and the backlash are estimated by the
observer (``core.observer``, an unscented Kalman filter over the twin's own stepper) from the
channels named by ``channels`` alone. Nothing numerical lives here: ``core.asset_observer``
does the work, batch by batch.

Publishes:

- ``gear/state``: z1..z6 on the regular phase grid (``samples_per_period`` per forcing period,
  the Poincare section among them), laid out as the sim's (``streams.STATE``): the twin's own
  trajectory, re-seeded from the estimate where it strays more than 3 standard deviations from
  it (``core.asset_observer``), with the omega and backlash it was integrated with per row, so
  ``gear_monitor`` in twin mode analyses the asset unchanged (exponents, periods, residual);
- ``gear/params``: std_msgs/String JSON, transient_local, as the sim's: the model with the
  estimated backlash and the followed omega, ``epoch`` (a new one at every observer restart),
  ``since_cycle``, ``steps_per_period``, ``samples_per_period``, ``omega_n_rad_s``, ``b_c_m``,
  ``source`` = 'observer'; at 1 Hz and at every restart;
- ``gear/observer``: one row per sample (``streams.OBSERVER``): the estimate, its covariance
  diagonal, the innovations, the NIS and its windowed chi-square test;
- ``/diagnostics``: ``<namespace>/gear_observer: observer`` at 1 Hz and at once on a change of
  level: OK tracking (or converging), WARN model mismatch (the NIS test rejects), a channel
  left out (missing, saturated) or 'overrun' (over the last second the processing took longer
  than the wall time the data spans, ``core.asset_observer.LoadMeter``: the observer falls
  behind the asset), ERROR diverged / restarted / lost (with the reason), STALE no vibration
  for ``stale_timeout`` s or no ``asset/info`` yet. Its values hold ``load``, the processing
  time per wall second of data (1: one whole core), and ``overruns``.

A malformed message is logged (each kind at most once per 5 s) and skipped; no message stops
the node.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any, Iterable, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray, String

from ..core import streams
from ..core.asset_observer import AssetObserver, compile_kernels, LEVEL_ORDER, LoadMeter, \
    OVERRUN_LOAD
from ..core.geometry import MEASURED_CHANNELS
from ..core.observer import DEFAULT_METHOD, ERROR, OK, WARN
from ..core.presets import PRESET_NAMES, preset
from . import common, runtime

NODE_NAME = 'gear_observer'
LEVELS = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}


def _stamp_s(stamp: Any) -> float:
    """Return a builtin_interfaces/Time as float seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


class GearObserverNode(Node):

    def __init__(self, overrides: Iterable[Any] = ()):
        super().__init__(NODE_NAME, parameter_overrides=list(overrides))
        self._status_name = streams.status_name(self.get_fully_qualified_name(),
                                                streams.OBSERVER_TASK)
        d = common.descriptor
        self.declare_parameter('preset', 'seed', d(
            f'the twin\'s model ({", ".join(PRESET_NAMES)}); read-only', read_only=True))
        self.declare_parameter('backlash', preset(self.get_parameter('preset').value).backlash,
                               d('prior half backlash b / b_c (estimated from there on)',
                                 (1e-3, 10.0), read_only=True))
        self.declare_parameter('channels', list(MEASURED_CHANNELS[2:]), d(
            f'measured channels the observer reads, of {", ".join(MEASURED_CHANNELS)}',
            read_only=True))
        self.declare_parameter('noise_std', [0.0], d(
            'noise standard deviation of each channel in its unit (m/s^2, m); 0 or an empty '
            'list: asset/info\'s noise_std', read_only=True))
        self.declare_parameter('method', DEFAULT_METHOD, d("'ekf' or 'ukf'", read_only=True))
        self.declare_parameter('steps_per_period', 128, d(
            'RK4 steps per forcing period of the observer\'s stepper', integer_range=(8, 4096),
            read_only=True))
        self.declare_parameter('samples_per_period', 16, d(
            'gear/state samples per forcing period; must divide steps_per_period',
            integer_range=(1, 4096), read_only=True))
        self.declare_parameter('stale_timeout', 2.0, d(
            'seconds without a vibration batch before the status is STALE', (0.01, 3600.0)))
        self.declare_parameter('hardware_id', 'gear_twin', d(
            'hardware_id of the /diagnostics status', read_only=True))
        g = self.get_parameter
        self._model = preset(g('preset').value).with_changes(backlash=g('backlash').value)
        self._channels = tuple(g('channels').value)
        bad = [c for c in self._channels if c not in MEASURED_CHANNELS]
        if bad or not self._channels:
            raise ValueError(f'channels must name some of {", ".join(MEASURED_CHANNELS)}, '
                             f'got {list(self._channels)}')
        noise = [float(x) for x in g('noise_std').value]
        self._noise = noise if noise and all(x > 0 for x in noise) else None
        if self._noise is not None and len(self._noise) != len(self._channels):
            raise ValueError(f'noise_std must give {len(self._channels)} values, got '
                             f'{len(self._noise)}')
        self._settings = dict(method=g('method').value,
                              steps_per_period=g('steps_per_period').value,
                              samples_per_period=g('samples_per_period').value)
        AssetObserver(self._model, self._channels, [1.0] * len(self._channels),
                      **self._settings)                  # the settings checked at start-up
        compile_kernels(self._model, self._channels, **self._settings)
        self._hardware_id = g('hardware_id').value
        self._tracker: Optional[AssetObserver] = None
        self._time_origin: Optional[float] = None
        self._log = common.RateLimitedLog(self.get_logger())
        self._counts = {'batches': 0, 'samples': 0, 'rejected': 0, 'restarts': 0,
                        'malformed': 0, 'overruns': 0}
        self._busy_clock = time.perf_counter  # the processing clock (s)
        self._load_meter = LoadMeter()
        self._load = math.nan
        self._level, self._reason = None, 'waiting for asset/info'
        self._last_batch = None
        self._last_published_level = None
        self._epoch_published = -1

        self._state_pub = self.create_publisher(Float64MultiArray, streams.STATE_TOPIC,
                                                common.SAMPLE_QOS)
        self._observer_pub = self.create_publisher(Float64MultiArray, streams.OBSERVER_TOPIC,
                                                   common.BATCH_QOS)
        self._params_pub = self.create_publisher(String, streams.PARAMS_TOPIC,
                                                 common.LATCHED_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, streams.DIAGNOSTICS_TOPIC,
                                               common.DIAGNOSTICS_QOS)
        self.create_subscription(String, streams.ASSET_INFO_TOPIC, self._on_info,
                                 common.LATCHED_QOS)
        self.create_subscription(JointState, streams.ASSET_JOINT_STATE_TOPIC,
                                 self._on_joint_state, 50)
        self.create_subscription(TimeReference, streams.ASSET_TACH_TOPIC, self._on_tach, 50)
        self.create_subscription(Float64MultiArray, streams.ASSET_VIBRATION_TOPIC,
                                 self._on_vibration, common.BATCH_QOS)
        self.create_timer(1.0, self._on_timer)
        self.get_logger().info(f'gear_observer: reading {", ".join(self._channels)} '
                               f'({self._settings["method"]}), prior backlash '
                               f'{self._model.backlash:g}')

    # -- inputs --------------------------------------------------------------------------
    def _malformed(self, kind: str, text: str) -> None:
        self._counts['malformed'] += 1
        self._log(kind, text)

    def _on_info(self, msg: String) -> None:
        try:
            info = streams.load_json_object(msg.data)
            origin = info.get('time_origin', [0, 0])
            origin = float(origin[0]) + 1e-9 * float(origin[1])
            time_scale = float(info.get('time_scale', 1.0))
            meter = LoadMeter(time_scale)
            noise = self._noise
            if noise is None:
                table = dict(zip(info['channels'], info['noise_std']))
                noise = [float(table[c]) for c in self._channels]
                if not all(math.isfinite(x) and x > 0 for x in noise):
                    raise ValueError(f'noise_std of {self._channels} must be positive, got '
                                     f'{noise} (set the noise_std parameter)')
        except (ValueError, KeyError, TypeError, IndexError, ArithmeticError) as exc:
            self._malformed('info', f'asset/info rejected: {exc}')
            return
        if self._tracker is not None and origin == self._time_origin:
            return
        self._time_origin = origin
        self._load_meter = meter
        self._tracker = AssetObserver(self._model, self._channels, noise, **self._settings)
        self._level, self._reason = None, 'waiting for the first asset/vibration'
        self.get_logger().info(f'asset/info: noise std {noise}, time origin {origin:.9g} s')

    def _on_joint_state(self, msg: JointState) -> None:
        if self._tracker is None:
            return
        try:
            i = list(msg.name).index(streams.ASSET_JOINT) if msg.name else 0

            def field(values):
                return float(values[i]) if len(values) > i else None
            why = self._tracker.joint_state(_stamp_s(msg.header.stamp) - self._time_origin,
                                            field(msg.position), field(msg.velocity),
                                            field(msg.effort))
        except (ValueError, IndexError) as exc:
            self._malformed('joint_state', f'asset/joint_states skipped: {exc}')
            return
        if why:
            self._log('joint_state', f'asset/joint_states: {why}')

    def _on_tach(self, msg: TimeReference) -> None:
        if self._tracker is None:
            return
        why = self._tracker.tach(_stamp_s(msg.time_ref) - self._time_origin)
        if why:
            self._log('tach', f'asset/tach: {why}')

    def _on_vibration(self, msg: Float64MultiArray) -> None:
        if self._tracker is None:
            self._log('vibration', 'asset/vibration before asset/info: skipped')
            return
        started = self._busy_clock()
        try:
            names, rows = common.read_batch(msg)
            result = self._tracker.vibration(names, rows)
        except ValueError as exc:
            self._malformed('vibration', f'asset/vibration skipped: {exc}')
            return
        self._last_batch = time.monotonic()
        c = self._counts
        c['batches'] += 1
        c['samples'] += rows.shape[0]
        c['rejected'] += result.rejected
        c['restarts'] += result.restarts
        if result.restarts or self._tracker.epoch != self._epoch_published:
            self._publish_params()
            if result.restarts:
                self.get_logger().warning(f'observer restarted: {result.reason}')
        if result.state_rows.shape[0]:
            self._state_pub.publish(common.batch_message(streams.STATE, result.state_rows))
        if result.observer_rows.shape[0]:
            self._observer_pub.publish(common.batch_message(streams.OBSERVER,
                                                            result.observer_rows))
        self._level, self._reason = result.level, result.reason
        if self._level != self._last_published_level:
            self._publish_diagnostics()
        if rows.shape[0]:
            self._load_meter.add(self._busy_clock() - started,
                                 float(rows[-1, names.index('time_s')]))

    # -- outputs -------------------------------------------------------------------------
    def _publish_params(self) -> None:
        t = self._tracker
        params = t.current_params() if t is not None else None
        if params is None:
            return
        cfg = t.config
        self._params_pub.publish(String(data=json.dumps({
            'params': params.as_dict(), 'preset': self.get_parameter('preset').value,
            'epoch': t.epoch, 'since_cycle': t.since_cycle,
            'steps_per_period': cfg.steps_per_period,
            'samples_per_period': cfg.samples_per_period,
            'omega_n_rad_s': t.scales.omega_n_rad_s, 'b_c_m': t.scales.b_c_m,
            'mesh_frequency_hz': t.scales.mesh_frequency_hz(params.omega),
            'source': 'observer'})))
        self._epoch_published = t.epoch

    def _on_timer(self) -> None:
        self._load = self._load_meter.take()
        if self._load > OVERRUN_LOAD:
            self._counts['overruns'] += 1
            self._log('overrun', f'overrun: {self._load:.3g} s of processing per second of '
                      'data, the observer falls behind the asset')
        self._publish_params()
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        timeout = self.get_parameter('stale_timeout').value
        if self._tracker is None:
            level, message = DiagnosticStatus.STALE, 'waiting for asset/info'
        elif self._last_batch is None:
            level, message = DiagnosticStatus.STALE, 'waiting for the first asset/vibration'
        elif time.monotonic() - self._last_batch > timeout:
            level, message = DiagnosticStatus.STALE, \
                f'no asset/vibration for {time.monotonic() - self._last_batch:.1f} s'
        else:
            level = LEVELS[self._level]
            message = self._reason or 'tracking'
            if self._load > OVERRUN_LOAD:
                level = max(level, DiagnosticStatus.WARN)
                message = (f'overrun: {self._load:.3g} s of processing per second of data '
                           f'(falls behind the asset); {message}')
        values = dict(self._counts, load=self._load)
        t = self._tracker
        obs = t.observer if t is not None else None
        if obs is not None:
            est = obs.estimate
            values.update(omega=obs.omega, backlash=float(est[-1]),
                          backlash_std=math.sqrt(max(obs.P[-1, -1], 0.0)),
                          cycle=obs.cycle, epoch=t.epoch,
                          restart_reason=obs.restart_reason or streams.NONE_VALUE)
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [common.status(self._status_name, level, message, values,
                                    self._hardware_id)]
        self._diag_pub.publish(arr)
        self._last_published_level = self._level


assert set(LEVELS) == set(LEVEL_ORDER)


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run gear_observer; ``args``: the full argv (default sys.argv); return the exit status."""
    return runtime.run(GearObserverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

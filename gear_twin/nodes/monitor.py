"""
``gear_monitor``: the twin. Classifies the regime of the received stream, window by window.

Twin mode (default): ``core.window.WindowTracker`` keeps a sliding window of
``window_periods`` forcing periods of ``/gear/state`` and analyses it every ``hop_periods``
periods of received data (data-driven, so ``gear-twin replay`` of a recording repeats it) with
``core.window.analyse_window``:
finite-time lambda_1, lambda_2 from the tangent equations integrated along the received
trajectory (a shadow stepper re-seeded at every received Poincare sample, tangent vectors carried
over; see ``core.window``), Poincare period detection on the received section samples (integer
``cycle``), the 0-1 test and ``core.regime.classify``. The shadow's one-period-ahead predictions
against the received section give the twin residual.

Data mode (``mode:=data``): the same windows over z5 = p / b_c of ``/gear/displacement`` alone,
what a displacement sensor would give, analysed by ``core.window.analyse_series``: the period
test on a delay-coordinate Poincare section decides periodic orbits, Rosenstein's time-series
exponent (which reads positive on periodic orbits too) decides the rest; no lambda_2, no residual.

An alert (the regime on /diagnostics) changes only after the same regime held for
``hysteresis_windows`` consecutive windows. The window is emptied when /gear/params announces a
new epoch (parameter change, reset, divergence), when the sample cycle or time jumps, goes
backwards or has a gap, and when no data arrived for ``stale_timeout`` s (STALE); every reset is
logged. A window never spans a reset, so a gap cannot raise a chaos alert.

Outputs:

- ``/gear/lle``: batch ``t,lle1,lle2,lle_mesh`` (one row per window; t = the window's end,
  exponents per unit of nondimensional time)
- ``/gear/residual``: batch ``t,residual,residual_rel`` (one row per newly analysed period:
  max |z_pred - z| in units of b_c, and relative to the window's z5 range)
- ``/gear/regime``: diagnostic_msgs/DiagnosticStatus, transient_local, one per window
- ``/diagnostics``: ``gear_monitor: regime`` at 1 Hz and at once on change: OK periodic, WARN
  quasi-periodic or intermittent, ERROR chaotic, STALE no data or no regime yet
"""

import json
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, String

from ..core import streams
from ..core.analysis import DEFAULT_PERIOD_RTOL, MAX_PERIOD
from ..core.params import GearParams
from ..core.presets import preset
from ..core.stepper import GearStepper
from ..core.window import CYCLE_TOL, MIN_WINDOW_PERIODS, WindowTracker
from . import common

LEVELS = {'periodic': DiagnosticStatus.OK, 'quasi-periodic': DiagnosticStatus.WARN,
          'intermittent': DiagnosticStatus.WARN, 'chaotic': DiagnosticStatus.ERROR}
NODE_NAME = 'gear_monitor'
STATUS_NAME = streams.status_name(NODE_NAME, streams.REGIME_TASK)
"""The regime status of a monitor under its default name, in the root namespace."""


class GearMonitor(Node):

    def __init__(self):
        super().__init__(NODE_NAME)
        self._status_name = streams.status_name(self.get_fully_qualified_name(),
                                                streams.REGIME_TASK)
        d = common.descriptor
        self.declare_parameter('mode', 'twin', d(
            "'twin': exponents from the model along /gear/state; 'data': from z5 of "
            '/gear/displacement alone (time-series exponent, sign decided by the period test)',
            read_only=True))
        self.declare_parameter('window_periods', 64, d(
            'window length in forcing periods', integer_range=(MIN_WINDOW_PERIODS, 100000),
            read_only=True))
        self.declare_parameter('hop_periods', 16, d(
            'forcing periods between two analysed windows', integer_range=(1, 100000),
            read_only=True))
        self.declare_parameter('hysteresis_windows', 2, d(
            'consecutive windows a regime must hold before the alert changes',
            integer_range=(1, 1000), read_only=True))
        self.declare_parameter('stale_timeout', 2.0, d(
            'wall-clock s without /gear/state after which the status is STALE', (0.05, 3600.0)))
        self.declare_parameter('period_rtol', DEFAULT_PERIOD_RTOL, d(
            'Poincare points n periods apart must agree to this fraction of the z5 range',
            (1e-9, 0.5), read_only=True))
        self.declare_parameter('max_period', MAX_PERIOD, d(
            'longest Poincare period looked for', integer_range=(1, 1000), read_only=True))
        g = self.get_parameter
        self._mode = g('mode').value
        self._tracker = WindowTracker(g('window_periods').value, g('hop_periods').value,
                                      g('hysteresis_windows').value, g('period_rtol').value,
                                      g('max_period').value, mode=self._mode)
        warm = GearStepper(preset('seed'), 256)
        warm.enable_tangent()
        warm.advance(0)                    # compile (or load) the kernel now
        self._info = None                  # the last /gear/params JSON, parsed
        self._logged_resets = 0
        self._last = None                  # the last WindowEvent
        self._last_residual_cycle = -np.inf
        self._last_rx = None
        self._started = time.monotonic()
        self._stale = False

        if self._mode == 'twin':
            self.create_subscription(Float64MultiArray, streams.STATE_TOPIC, self._on_state,
                                     common.BATCH_QOS)
        else:
            self.create_subscription(Float64MultiArray, streams.DISPLACEMENT_TOPIC,
                                     self._on_displacement, common.BATCH_QOS)
        self.create_subscription(String, streams.PARAMS_TOPIC, self._on_params,
                                 common.LATCHED_QOS)
        self._lle_pub = self.create_publisher(Float64MultiArray, streams.LLE_TOPIC,
                                              common.BATCH_QOS)
        self._residual_pub = self.create_publisher(Float64MultiArray, streams.RESIDUAL_TOPIC,
                                                   common.BATCH_QOS)
        self._regime_pub = self.create_publisher(DiagnosticStatus, streams.REGIME_TOPIC,
                                                 common.LATCHED_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, streams.DIAGNOSTICS_TOPIC,
                                               common.DIAGNOSTICS_QOS)
        self.create_timer(0.1, self._check_stale)
        self.create_timer(1.0, self._publish_diagnostics)

    # -- input ---------------------------------------------------------------------------
    def _log_resets(self):
        for why in self._tracker.resets[self._logged_resets:]:
            self.get_logger().info(f'window reset: {why}')
        self._logged_resets = len(self._tracker.resets)

    def _on_params(self, msg):
        try:
            info = json.loads(msg.data)
            self._tracker.set_params(GearParams.from_dict(info['params']),
                                     info['steps_per_period'], info['samples_per_period'],
                                     info.get('epoch'), info.get('since_cycle', 0.0))
        except (ValueError, KeyError, TypeError) as exc:
            self.get_logger().error(f'unreadable /gear/params: {exc}')
            return
        self._info = info
        self._log_resets()

    def _on_state(self, msg):
        try:
            channels, rows = common.read_batch(msg)
            rows = streams.STATE.take(channels, rows)
        except ValueError as exc:
            self.get_logger().error(f'unreadable /gear/state batch: {exc}', once=True)
            return
        self._receive(rows)

    def _on_displacement(self, msg):
        """Feed the data mode: z5 = p / b_c, t = omega_n time_s from the sensor-like topic."""
        if self._info is None:
            return
        try:
            channels, rows = common.read_batch(msg)
            cols = [channels.index(c) for c in ('time_s', 'p_m', 'cycle')]
        except ValueError as exc:
            self.get_logger().error(f'unreadable /gear/displacement batch: {exc}', once=True)
            return
        rows = rows[:, cols] * np.array([self._info['omega_n_rad_s'], 1.0 / self._info['b_c_m'],
                                         1.0])
        self._receive(rows)

    def _receive(self, rows):
        self._last_rx = time.monotonic()
        if self._stale:
            self._stale = False
            self.get_logger().info('data again after a stale period')
            self._publish_diagnostics()
        events = self._tracker.add(rows)
        self._log_resets()
        for event in events:
            self._last = event
            self._publish_window(event)
            if event.alert_changed:
                self.get_logger().info(f'regime alert: {event.alert}')
                self._publish_diagnostics()

    def _check_stale(self):
        timeout = self.get_parameter('stale_timeout').value
        since = self._last_rx if self._last_rx is not None else self._started
        if not self._stale and time.monotonic() - since > timeout:
            self._stale = True
            self._tracker.reset(f'no /gear/state for {timeout:g} s: stale', clear_alert=True)
            self._log_resets()
            self.get_logger().warning(f'no /gear/state for {timeout:g} s: STALE')
            self._publish_diagnostics()

    # -- output --------------------------------------------------------------------------
    def _publish_window(self, event):
        result = event.result
        self._lle_pub.publish(common.batch_message(
            ('t', 'lle1', 'lle2', 'lle_mesh'),
            np.array([[event.t_end, result.lle, result.lle2, result.lle_mesh]])))
        if self._mode == 'twin':
            self._publish_residual(event)
        level = LEVELS.get(event.alert, DiagnosticStatus.STALE)
        self._regime_pub.publish(common.status(self._status_name, level,
                                               event.alert or 'undecided', self._values()))

    def _publish_residual(self, event):
        """Publish the one-period prediction gaps of the periods not published yet."""
        result = event.result
        on_section = event.rows[event.section[1:]]
        new = on_section[:, 7] > self._last_residual_cycle + CYCLE_TOL
        if new.any():
            scale = result.scale if result.scale > 0 else 1.0
            res = result.residual[new]
            self._residual_pub.publish(common.batch_message(
                ('t', 'residual', 'residual_rel'),
                np.column_stack([on_section[new, 0], res, res / scale])))
            self._last_residual_cycle = on_section[-1, 7]

    def _values(self):
        tracker = self._tracker
        values = {'regime': tracker.alert or 'undecided', 'mode': self._mode,
                  'windows': tracker.windows, 'windows_since_reset': tracker.windows_since_reset,
                  'window_resets': len(tracker.resets)}
        if self._last is not None:
            r = self._last.result
            values.update({
                'window_regime': r.regime, 'period': r.period, 'lle': r.lle, 'lle2': r.lle2,
                'lle_mesh': r.lle_mesh, 'zero_one': r.zero_one, 'confidence': r.confidence,
                'window': r.n_periods, 't_start': repr(self._last.t_start),
                't_end': repr(self._last.t_end),   # exact: replay matches windows by it
                'residual_max': float(np.max(r.residual)) if r.residual.size else None,
                'reason': r.reason})
        if tracker.params is not None:
            values.update({'omega': tracker.params.omega, 'backlash': tracker.params.backlash,
                           'epoch': tracker.epoch})
        return values

    def _publish_diagnostics(self):
        if self._stale:
            level, message = DiagnosticStatus.STALE, 'no data on /gear/state'
        elif self._tracker.alert is None:
            level, message = DiagnosticStatus.STALE, 'collecting the first windows'
        else:
            level, message = LEVELS[self._tracker.alert], self._tracker.alert
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [common.status(self._status_name, level, message, self._values())]
        self._diag_pub.publish(arr)


def main(args=None):
    return common.run(GearMonitor, args)


if __name__ == '__main__':
    raise SystemExit(main())

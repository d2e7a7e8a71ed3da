"""
``gear_monitor``: the twin. Classifies the regime of the received stream, window by window.

Twin mode (the only mode so far): a sliding window of ``window_periods`` forcing periods of
``/gear/state``, analysed every ``hop_periods`` periods by ``core.window.analyse_window``:
finite-time lambda_1, lambda_2 from the tangent equations integrated along the received
trajectory (a shadow stepper re-seeded at every received Poincare sample, tangent vectors carried
over; see ``core.window``), Poincare period detection on the received section samples (integer
``cycle``), the 0-1 test and ``core.regime.classify``. The shadow's one-period-ahead predictions
against the received section give the twin residual.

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

from ..core.analysis import DEFAULT_PERIOD_RTOL, MAX_PERIOD
from ..core.params import STATE_NAMES, preset
from ..core.stepper import GearStepper
from ..core.window import MIN_WINDOW_PERIODS, analyse_window, section_indices
from . import common

STATE_CHANNELS = ('t',) + STATE_NAMES + ('cycle',)
LEVELS = {'periodic': DiagnosticStatus.OK, 'quasi-periodic': DiagnosticStatus.WARN,
          'intermittent': DiagnosticStatus.WARN, 'chaotic': DiagnosticStatus.ERROR}
CYCLE_TOL = 1e-6
STATUS_NAME = 'gear_monitor: regime'


class GearMonitor(Node):

    def __init__(self):
        super().__init__('gear_monitor')
        d = common.descriptor
        self.declare_parameter('mode', 'twin', d(
            "'twin': exponents from the model along /gear/state (data mode, from z5 alone, is "
            'not implemented yet)', read_only=True))
        self.declare_parameter('window_periods', 64, d(
            'window length in forcing periods', integer_range=(MIN_WINDOW_PERIODS, 100000)))
        self.declare_parameter('hop_periods', 16, d(
            'forcing periods between two analysed windows', integer_range=(1, 100000)))
        self.declare_parameter('hysteresis_windows', 2, d(
            'consecutive windows a regime must hold before the alert changes',
            integer_range=(1, 1000)))
        self.declare_parameter('stale_timeout', 2.0, d(
            'wall-clock s without /gear/state after which the status is STALE', (0.05, 3600.0)))
        self.declare_parameter('period_rtol', DEFAULT_PERIOD_RTOL, d(
            'Poincare points n periods apart must agree to this fraction of the z5 range',
            (1e-9, 0.5)))
        self.declare_parameter('max_period', MAX_PERIOD, d(
            'longest Poincare period looked for', integer_range=(1, 1000)))
        self.declare_parameter('analysis_rate', 20.0, d(
            'how often (Hz) the monitor checks whether a window is due', (0.1, 1000.0)))
        if self.get_parameter('mode').value != 'twin':
            raise ValueError("only mode 'twin' is implemented")

        self._info = None                  # the last /gear/params JSON, parsed
        self._params = None
        self._shadow = GearStepper(preset('seed'), 256)
        self._shadow.enable_tangent()
        self._shadow.advance(0)            # compile (or load) the kernel now
        self._shadow.disable_tangent()
        self._clear_window()
        self._alert = None                 # the regime on /diagnostics (after hysteresis)
        self._candidate, self._candidate_count = None, 0
        self._last = None                  # the last WindowResult and its window times
        self._last_rx = None
        self._started = time.monotonic()
        self._stale = False
        self._counts = {'windows': 0, 'skipped_hops': 0, 'resets': 0}

        self.create_subscription(Float64MultiArray, '/gear/state', self._on_state,
                                 common.BATCH_QOS)
        self.create_subscription(String, '/gear/params', self._on_params, common.LATCHED_QOS)
        self._lle_pub = self.create_publisher(Float64MultiArray, '/gear/lle', common.BATCH_QOS)
        self._residual_pub = self.create_publisher(Float64MultiArray, '/gear/residual',
                                                   common.BATCH_QOS)
        self._regime_pub = self.create_publisher(DiagnosticStatus, '/gear/regime',
                                                 common.LATCHED_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                               common.DIAGNOSTICS_QOS)
        self.create_timer(1.0 / self.get_parameter('analysis_rate').value, self._analyse)
        self.create_timer(1.0, self._publish_diagnostics)

    # -- input ---------------------------------------------------------------------------
    def _clear_window(self):
        self._rows = np.empty((0, len(STATE_CHANNELS)))
        self._last_end_cycle = None
        self._last_residual_cycle = -np.inf
        self._epoch_windows = 0

    def _reset_window(self, why):
        if self._rows.shape[0]:
            self.get_logger().info(f'window reset: {why}')
        else:
            self.get_logger().debug(f'window reset: {why}')
        self._counts['resets'] += 1
        self._clear_window()
        self._candidate, self._candidate_count = None, 0

    def _on_params(self, msg):
        try:
            info = json.loads(msg.data)
            params = common.params_from_dict(info['params'])
        except (ValueError, KeyError, TypeError) as exc:
            self.get_logger().error(f'unreadable /gear/params: {exc}')
            return
        new_epoch = self._info is None or info.get('epoch') != self._info.get('epoch')
        self._info, self._params = info, params
        if new_epoch:
            self._reset_window(f'new parameters (epoch {info.get("epoch")}, omega '
                               f'{params.omega:g}, backlash {params.backlash:g}) from cycle '
                               f'{info.get("since_cycle", 0):g}')

    def _on_state(self, msg):
        try:
            channels, rows = common.read_batch(msg)
            rows = rows[:, [channels.index(c) for c in STATE_CHANNELS]]
        except ValueError as exc:
            self.get_logger().error(f'unreadable /gear/state batch: {exc}', once=True)
            return
        self._last_rx = time.monotonic()
        if self._stale:
            self._stale = False
            self.get_logger().info('data again after a stale period')
            self._publish_diagnostics()
        if self._info is None or rows.shape[0] == 0:
            return
        rows = rows[rows[:, 7] >= self._info.get('since_cycle', 0.0) - CYCLE_TOL]
        if rows.shape[0] == 0:
            return
        step = 1.0 / self._info['samples_per_period']
        joined = np.concatenate([self._rows[-1:], rows])
        dc, dt = np.diff(joined[:, 7]), np.diff(joined[:, 0])
        bad = np.flatnonzero((np.abs(dc - step) > CYCLE_TOL) | ~(dt > 0))
        if bad.size:
            j = bad[-1]
            self._reset_window(f'sample stream not continuous: cycle {joined[j, 7]:.6g} -> '
                               f'{joined[j + 1, 7]:.6g}, t {joined[j, 0]:.6g} -> '
                               f'{joined[j + 1, 0]:.6g} (expected a cycle step of {step:g})')
            self._rows = joined[j + 1:]
        else:
            self._rows = np.concatenate([self._rows, rows])
        keep = (self.get_parameter('window_periods').value + 2) * self._info['samples_per_period']
        if self._rows.shape[0] > 2 * keep:
            self._rows = self._rows[-keep:]

    # -- analysis ------------------------------------------------------------------------
    def _analyse(self):
        self._check_stale()
        if self._params is None or self._rows.shape[0] == 0:
            return
        W = self.get_parameter('window_periods').value
        hop = self.get_parameter('hop_periods').value
        rows = self._rows
        sec = section_indices(rows[:, 7])
        if sec.size < W + 1:
            return
        end_cycle = rows[sec[-1], 7]
        if self._last_end_cycle is not None:
            due = (end_cycle - self._last_end_cycle) / hop
            if due < 1.0:
                return
            self._counts['skipped_hops'] += int(due) - 1
        self._last_end_cycle = end_cycle
        window = rows[sec[-(W + 1)]:sec[-1] + 1]
        N = self._info['steps_per_period']
        if self._shadow.steps_per_period != N:
            self._shadow = GearStepper(self._params, N)
        result = analyse_window(self._params, N, window[:, 1:7], window[:, 7],
                                self.get_parameter('period_rtol').value,
                                self.get_parameter('max_period').value, stepper=self._shadow)
        self._counts['windows'] += 1
        self._epoch_windows += 1
        t_start, t_end = float(window[0, 0]), float(window[-1, 0])
        self._last = (result, t_start, t_end)
        self._rows = rows[sec[-(W + 1)]:]
        self._publish_window(result, window, sec[-(W + 1):] - sec[-(W + 1)], t_end)
        self._update_alert(result.regime)

    def _update_alert(self, regime):
        if regime == self._candidate:
            self._candidate_count += 1
        else:
            self._candidate, self._candidate_count = regime, 1
        needed = self.get_parameter('hysteresis_windows').value
        if self._candidate_count >= needed and regime != self._alert:
            old, self._alert = self._alert, regime
            self.get_logger().info(f'regime alert: {old} -> {regime}')
            self._publish_diagnostics()

    def _check_stale(self):
        timeout = self.get_parameter('stale_timeout').value
        since = self._last_rx if self._last_rx is not None else self._started
        if not self._stale and time.monotonic() - since > timeout:
            self._stale = True
            self._alert = None
            self._reset_window(f'no /gear/state for {timeout:g} s: stale')
            self.get_logger().warning(f'no /gear/state for {timeout:g} s: STALE')
            self._publish_diagnostics()

    # -- output --------------------------------------------------------------------------
    def _publish_window(self, result, window, section, t_end):
        self._lle_pub.publish(common.batch_message(
            ('t', 'lle1', 'lle2', 'lle_mesh'),
            np.array([[t_end, result.lle, result.lle2, result.lle_mesh]])))
        cycles = window[section[1:], 7]
        new = cycles > self._last_residual_cycle + CYCLE_TOL
        if new.any():
            scale = result.scale if result.scale > 0 else 1.0
            res = result.residual[new]
            self._residual_pub.publish(common.batch_message(
                ('t', 'residual', 'residual_rel'),
                np.column_stack([window[section[1:], 0][new], res, res / scale])))
            self._last_residual_cycle = cycles[-1]
        values = self._values()
        level = LEVELS.get(self._alert, DiagnosticStatus.STALE)
        self._regime_pub.publish(common.status('gear_twin/regime', level,
                                               self._alert or 'undecided', values))

    def _values(self):
        values = {'regime': self._alert or 'undecided', 'mode': 'twin',
                  'windows': self._counts['windows'], 'windows_since_reset': self._epoch_windows,
                  'skipped_hops': self._counts['skipped_hops'],
                  'window_resets': self._counts['resets']}
        if self._last is not None:
            r, t_start, t_end = self._last
            values.update({
                'window_regime': r.regime, 'period': r.period, 'lle': r.lle, 'lle2': r.lle2,
                'lle_mesh': r.lle_mesh, 'zero_one': r.zero_one, 'confidence': r.confidence,
                'window': r.n_periods, 't_start': t_start, 't_end': t_end,
                'residual_max': float(np.max(r.residual)), 'reason': r.reason})
        if self._params is not None:
            values.update({'omega': self._params.omega, 'backlash': self._params.backlash,
                           'epoch': self._info.get('epoch')})
        return values

    def _publish_diagnostics(self):
        if self._stale:
            level, message = DiagnosticStatus.STALE, 'no data on /gear/state'
        elif self._alert is None:
            level, message = DiagnosticStatus.STALE, 'collecting the first windows'
        else:
            level, message = LEVELS[self._alert], self._alert
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [common.status(STATUS_NAME, level, message, self._values())]
        self._diag_pub.publish(arr)


def main(args=None):
    return common.run(GearMonitor, args)


if __name__ == '__main__':
    raise SystemExit(main())

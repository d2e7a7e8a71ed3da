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
- ``/gear/regime``: diagnostic_msgs/DiagnosticStatus, transient_local depth 10, one per window
  (at most one per received batch: the latest window; at the physical time scale a batch
  completes many)

The windows one received batch completes go out in one message per topic.
- ``/diagnostics``: ``<namespace>/gear_monitor: regime`` (the name on /gear/regime too) at 1 Hz
  and at once on change: OK periodic, WARN quasi-periodic or intermittent, ERROR chaotic, STALE
  "waiting for the first gear/state" (start-up), no data, no regime yet, or no window since the
  last window reset (e.g. a divergence loop). After a parameter change (a new epoch with other
  parameters) the status is WARN "settling after parameter change" (with the reading so far)
  until a periodic alert of the new parameters, or until ``settling_periods`` forcing periods of
  them are analysed: the transient after a change is not reported as chaos, nor the old alert
  as the new one. After another window reset the alert from before it stands only as the
  worse of it and the latest window ("... unconfirmed since the window reset") until
  ``hysteresis_windows`` windows confirm one; during the first ``settling_windows`` windows a
  chaotic reading is a WARN ("settling"). ERROR "gear/params rejected: ..." while no valid
  /gear/params arrived; ERROR "N publishers on gear/state: ..." while more than one node
  publishes the analysed topic (two twins on one domain without namespaces interleave their
  streams, and no window completes).

Twin mode also publishes ``<namespace>/gear_monitor: stability`` on /diagnostics: the Floquet
multipliers of the latest periodic window's orbit (``core.floquet``, at most once per second):
OK, WARN "approaching period doubling" (fold, torus) with the multiplier as a value, while a
real multiplier lies within ``bifurcation_distance`` of -1 (+1), STALE while no periodic orbit
is read.

Measured regime (``measured_regime:=true``, either mode): the monitor also reads the asset
interface (``asset/info``, ``asset/tach``, ``asset/joint_states``, ``asset/vibration``) and
reads the regime of one measured channel (``measured_channel``; default the transmission
error where the asset has it) from the data alone, window by window
(``core.measured_window``: order tracking and ``core.measured_regime``'s tests, no model). The
analysis runs in a worker thread and skips ahead so that the reader, its analyses and its
intake of the batches, takes at most ``measured_cpu_share`` of a core on average
(``coverage`` in the status: the fraction of the samples analysed). Outputs:
``gear/measured_regime`` (DiagnosticStatus per analysed window, transient_local depth 10, its
own ``sequence``) and on /diagnostics
``<namespace>/gear_monitor: measured regime`` (OK periodic or undecided, WARN quasi-periodic,
noise or a window that could not be read, with the reason: tachometer dropouts are counted,
jittered, stopped or reversed pulses, a constant channel, NaN are named, never read as chaos;
ERROR chaotic; STALE before the first window or without vibration for ``stale_timeout``) and
``<namespace>/gear_monitor: regime mismatch`` (``core.measured_window.RegimeComparison``: each
data window against the twin's windows over the same asset time; WARN after
``hysteresis_windows`` consecutive disagreements, OK when they agree, STALE while either side
is missing or the data window is undecided or noise).

Every received message is validated: a malformed /gear/params or batch is logged (each kind at
most once per 5 s, with a count) and skipped; batches go through ``core.ingest.StreamIngest``,
the offline re-analysis's ingest too: rows holding NaN or inf are dropped (the window resets
there, with the reason), a repeated batch is dropped, rows the model rejects reset the window.
No message stops the node. The status's keys are ``core.streams.RegimeStatus``.
"""

from __future__ import annotations

import time
from typing import Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.time import Time
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray, String

from ..core import measured_window as mw
from ..core import streams
from ..core.analysis import DEFAULT_PERIOD_RTOL, MAX_PERIOD
from ..core.envelope import read_envelope
from ..core.floquet import DEFAULT_WARN_DISTANCE, stability_reading
from ..core.presets import preset
from ..core.ingest import StreamIngest
from ..core.stepper import GearStepper
from ..core.window import CYCLE_TOL, MIN_WINDOW_PERIODS, WindowTracker
from . import common, envelope_service, runtime

MEASURED_LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN,
                   'error': DiagnosticStatus.ERROR, 'stale': DiagnosticStatus.STALE}
"""``core.measured_window`` levels as DiagnosticStatus levels."""
LEVELS = {'periodic': DiagnosticStatus.OK, 'quasi-periodic': DiagnosticStatus.WARN,
          'intermittent': DiagnosticStatus.WARN, 'chaotic': DiagnosticStatus.ERROR}
LEVEL_RANK = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)
"""The regime levels from the best to the worst."""
NODE_NAME = 'gear_monitor'
STATUS_NAME = streams.status_name(NODE_NAME, streams.REGIME_TASK)
STABILITY_INTERVAL_S = 1.0
"""Wall-clock s between two Floquet analyses of the latest periodic window (a few ms each)."""
STABILITY_LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN,
                    'stale': DiagnosticStatus.STALE}
"""The regime status of a monitor under its default name, in the root namespace."""


class GearMonitor(Node):

    def __init__(self, overrides=()):
        super().__init__(NODE_NAME, parameter_overrides=list(overrides))
        self._status_name = streams.status_name(self.get_fully_qualified_name(),
                                                streams.REGIME_TASK)
        self._stability_name = streams.status_name(self.get_fully_qualified_name(),
                                                   streams.STABILITY_TASK)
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
        self.declare_parameter('settling_windows', 4, d(
            'windows after a window reset during which a chaotic reading is reported as WARN '
            '(settling), not ERROR', integer_range=(0, 100000), read_only=True))
        self.declare_parameter('max_batch_bytes', streams.MAX_BATCH_BYTES, d(
            'largest serialized batch analysed, bytes: a larger one is skipped unread',
            integer_range=(1024, 2 ** 31 - 1), read_only=True))
        self.declare_parameter('settling_periods', 1000, d(
            'forcing periods after a parameter change during which a reading other than '
            "periodic is a WARN 'settling after parameter change', not its own level (a "
            'periodic alert ends the settling at once)', integer_range=(0, 10 ** 7),
            read_only=True))
        self.declare_parameter('bifurcation_distance', DEFAULT_WARN_DISTANCE, d(
            "the stability status warns 'approaching period doubling' (fold) when a Floquet "
            'multiplier of the periodic orbit lies within this distance of -1 (+1)',
            (1e-6, 2.0)))
        self.declare_parameter('envelope_file', '', d(
            "an envelope.json of 'gear-twin envelope' for this twin: the stability status "
            "names the band to avoid nearest the operating point ('' = none)", read_only=True))
        self.declare_parameter('hardware_id', 'gear_twin', d(
            'hardware_id of the /diagnostics and /gear/regime status', read_only=True))
        g = self.get_parameter
        self._mode = g('mode').value
        if self._mode not in ('twin', 'data'):
            raise ValueError(f"mode must be 'twin' or 'data', got {self._mode!r}")
        self._settling = g('settling_windows').value
        self._settling_periods = g('settling_periods').value
        self._hardware_id = g('hardware_id').value
        self._max_batch_bytes = g('max_batch_bytes').value
        self._stale_timeout = g('stale_timeout').value
        self._bifurcation_distance = g('bifurcation_distance').value
        envelope_file = g('envelope_file').value
        self._envelope = read_envelope(envelope_file) if envelope_file else None
        self._envelope_cache = envelope_service.attach(self, lambda: self._tracker.params)
        self._stability = None             # the StabilityReading of the latest periodic look
        self._stability_at = -np.inf       # monotonic time of that look
        self._reject = common.RateLimitedLog(self.get_logger())
        self._reset_log = common.RateLimitedLog(self.get_logger(), interval_s=1.0)
        self._tracker = WindowTracker(g('window_periods').value, g('hop_periods').value,
                                      g('hysteresis_windows').value, g('period_rtol').value,
                                      g('max_period').value, mode=self._mode)
        source = streams.STATE_TOPIC if self._mode == 'twin' else streams.DISPLACEMENT_TOPIC
        self._source = self.resolve_topic_name(source)
        self._ingest = StreamIngest(self._tracker, self._source)
        warm = GearStepper(preset('seed'), 256)
        warm.enable_tangent()
        warm.advance(0)                    # compile (or load) the kernel now
        self._info = None                  # the last /gear/params JSON, parsed
        self._params_rejected = None       # why the last /gear/params was rejected
        self._source_publishers = None     # publishers of the source topic at the last look
        self._breaks = 0                   # the tracker's stream breaks at the last look
        self._change_cycle = None          # the cycle of a parameter change still settling
        self._waiting_logged = False
        self._logged_resets = 0
        self._last = None                  # the last WindowEvent
        self._last_residual_cycle = -np.inf
        self._last_rx = None
        self._started = time.monotonic()
        self._stale = False
        self._published_level = None
        self._regime_sequence = 0

        if self._mode == 'twin':
            self.create_subscription(Float64MultiArray, streams.STATE_TOPIC, self._on_state,
                                     common.BATCH_QOS, raw=True)
        else:
            self.create_subscription(Float64MultiArray, streams.DISPLACEMENT_TOPIC,
                                     self._on_displacement, common.BATCH_QOS, raw=True)
        self.create_subscription(String, streams.PARAMS_TOPIC, self._on_params,
                                 common.LATCHED_QOS)
        self._lle_pub = self.create_publisher(Float64MultiArray, streams.LLE_TOPIC,
                                              common.BATCH_QOS)
        self._residual_pub = self.create_publisher(Float64MultiArray, streams.RESIDUAL_TOPIC,
                                                   common.BATCH_QOS)
        self._regime_pub = self.create_publisher(DiagnosticStatus, streams.REGIME_TOPIC,
                                                 common.REGIME_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, streams.DIAGNOSTICS_TOPIC,
                                               common.DIAGNOSTICS_QOS)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self.create_timer(0.1, self._check_stale)
        self.create_timer(1.0, self._every_second)
        self._init_measured()
        self.get_logger().info(
            f'gear_monitor: {self._mode} mode on {self._source}, windows of '
            f"{g('window_periods').value} periods every {g('hop_periods').value}, status "
            f'{self._status_name!r}')

    # -- parameters ----------------------------------------------------------------------
    def _on_set_parameters(self, parameters):
        reason = common.validated({p.name: p.value for p in parameters}, {})
        return SetParametersResult(successful=reason is None, reason=reason or '')

    def _on_parameters_set(self, parameters):
        self._stale_timeout = self.get_parameter('stale_timeout').value
        self._bifurcation_distance = self.get_parameter('bifurcation_distance').value

    # -- input ---------------------------------------------------------------------------
    def _log_resets(self, logged=''):
        """Log the window resets not logged yet (but those already said in ``logged``)."""
        for why in self._tracker.resets[self._logged_resets:]:
            if why not in logged:
                self._reset_log(' '.join(why.split()[:2]), f'window reset: {why}', level='info')
        self._logged_resets = len(self._tracker.resets)

    def _on_params(self, msg):
        tracker = self._tracker
        before, epoch = tracker.params, tracker.epoch
        try:
            info = streams.parse_params(msg.data, self._mode)
            tracker.set_params(info['model'], info['steps_per_period'],
                               info['samples_per_period'], info.get('epoch'),
                               info['since_cycle'])
        except (ValueError, TypeError, KeyError) as exc:
            self._params_rejected = str(exc)
            self._reject(self._reject.kind_of('params', exc), f'/gear/params skipped: {exc}')
            if self._tracker.params is None:
                self._publish_diagnostics()
            return
        self._params_rejected = None
        self._info = info
        if before is not None and info.get('epoch') != epoch:
            # a new epoch with other parameters starts a transient; one with the same (a state
            # reset, a divergence) only restarts the window
            self._change_cycle = info['since_cycle'] if info['model'] != before else None
        self._log_resets()
        self._publish_diagnostics()

    def _read(self, raw, layout):
        """
        Return the rows of a serialized batch ``raw`` (CDR bytes) in ``layout``, or None.

        A batch above ``max_batch_bytes`` is rejected before it is decoded or copied; one that
        does not decode or lacks a channel is rejected too (each logged, rate-limited).
        """
        if len(raw) > self._max_batch_bytes:
            self._reject(f'{self._source}:oversize',
                         f'{self._source} batch of {len(raw)} bytes skipped unread: more than '
                         f'max_batch_bytes ({self._max_batch_bytes})')
            return None
        try:
            channels, rows = common.read_batch(deserialize_message(raw, Float64MultiArray))
            return layout.take(channels, rows)
        except Exception as exc:   # noqa: B902 - a CDR decoder raises anything on bad bytes
            self._reject(self._reject.kind_of(self._source, exc),
                         f'{self._source} batch skipped: {exc}')
            return None

    def _on_state(self, raw):
        """Feed the twin mode from a serialized /gear/state batch."""
        rows = self._read(raw, streams.STATE)
        if rows is not None:
            self._receive(rows)

    def _on_displacement(self, raw):
        """Feed the data mode: z5 = p / b_c, t = omega_n time_s from the sensor-like topic."""
        if self._info is None:
            return
        rows = self._read(raw, streams.DISPLACEMENT)
        if rows is None:
            return
        rows = rows[:, [streams.DISPLACEMENT[c] for c in ('time_s', 'p_m', 'cycle')]]
        rows = rows * np.array([self._info['omega_n_rad_s'], 1.0 / self._info['b_c_m'], 1.0])
        self._receive(rows)

    def _receive(self, rows):
        """Feed a batch in the tracker's layout through the ingest; publish what it gives."""
        self._last_rx = time.monotonic()
        if self._stale:
            self._stale = False
            self.get_logger().info('data again after a stale period')
            self._publish_diagnostics()
        try:
            got = self._ingest.add(rows)
        except Exception as exc:   # noqa: B902 - no message may stop the monitor
            why = f'{self._source} batch rejected ({type(exc).__name__}: {exc})'
            self._tracker.reset(why)
            self._reject(self._reject.kind_of('model', exc), f'window reset: {why}')
            self._logged_resets = len(self._tracker.resets)
            return
        if got.problem is not None:
            self._reject(self._reject.kind_of(got.kind, got.problem), got.problem)
        self._log_resets(got.problem or '')
        if self._tracker.discontinuities != self._breaks:
            self._breaks = self._tracker.discontinuities
            self._check_publishers()            # a second twin on the topic breaks the stream
        events = got.events
        for event in events:
            if event.alert_changed:
                self.get_logger().info(f'regime alert: {event.alert}')
        if events:
            self._last = events[-1]
            self._measured_twin_windows(events)
            self._settle()
            self._publish_windows(events)
            changed = self._check_stability()
            if changed or self._level()[0] != self._published_level:
                self._publish_diagnostics()     # at once on every change of level

    def _check_stability(self):
        """
        Read the Floquet multipliers of the latest window's orbit; return whether the level moved.

        Twin mode only, at most once per STABILITY_INTERVAL_S.
        """
        now = time.monotonic()
        tracker, last = self._tracker, self._last
        if self._mode != 'twin' or tracker.params is None or \
                now - self._stability_at < STABILITY_INTERVAL_S:
            return False
        self._stability_at = now
        z = last.rows[last.section[-1], streams.STATE['z1']:streams.STATE['z6'] + 1] \
            if len(last.section) else None
        before = self._stability.level if self._stability is not None else None
        self._stability = stability_reading(
            tracker.params, tracker.steps_per_period, last.result.regime, last.result.period,
            z if z is not None else np.full(6, np.nan), self._bifurcation_distance)
        if self._stability.level == 'warn' and before != 'warn':
            self.get_logger().warning(f'{self._stability_name}: {self._stability.message}')
        return self._stability.level != before

    def _settle(self):
        """End the settling after a parameter change once the windows since allow it."""
        tracker = self._tracker
        if self._change_cycle is None or not tracker.alert_current:
            return
        end = float(self._last.rows[-1, tracker.layout['cycle']])
        if tracker.alert == 'periodic' or end - self._change_cycle >= self._settling_periods:
            self._change_cycle = None

    def _check_stale(self):
        self._check_measured_stale()
        timeout = self._stale_timeout
        if self._last_rx is None:           # nothing yet: waiting, not stale (the status says)
            if not self._waiting_logged and time.monotonic() - self._started > timeout:
                self._waiting_logged = True
                self.get_logger().info(f'waiting for the first {self._source}')
            return
        if not self._stale and time.monotonic() - self._last_rx > timeout:
            self._stale = True
            self._tracker.reset(f'no {self._source} for {timeout:g} s: stale',
                                clear_alert=True)
            self._change_cycle = None
            self._stability = None
            self._log_resets()
            self.get_logger().warning(f'no {self._source} for {timeout:g} s: STALE')
            self._publish_diagnostics()

    def _check_publishers(self):
        """Count the source topic's publishers; say it when there is more than one."""
        n = self.count_publishers(self._source)
        if n != self._source_publishers:
            if n > 1:
                self.get_logger().error(self._publishers_problem(n))
            elif self._source_publishers is not None and self._source_publishers > 1:
                self.get_logger().info(f'{n} publisher(s) on {self._source} now')
            self._source_publishers = n
            self._publish_diagnostics()

    def _publishers_problem(self, n):
        return (f'{n} publishers on {self._source}: their batches interleave and reset the '
                'window (two twins on one domain? give each a namespace: -r __ns:=/NAME)')

    # -- output --------------------------------------------------------------------------
    def _publish_windows(self, events):
        """
        Publish the windows that one received batch completed: one message per topic.

        At the physical time scale a batch completes tens of windows; one gear/lle and one
        gear/residual message carry all their rows, gear/regime the latest window.
        """
        self._lle_pub.publish(common.batch_message(streams.LLE, np.array(
            [[e.t_end, e.result.lle, e.result.lle2, e.result.lle_mesh] for e in events])))
        if self._mode == 'twin':
            rows = [r for r in map(self._new_residuals, events) if r is not None]
            if rows:
                self._residual_pub.publish(common.batch_message(streams.RESIDUAL,
                                                                np.concatenate(rows)))
        level, message = self._level()
        self._regime_sequence += 1
        self._regime_pub.publish(common.status(self._status_name, level, message,
                                               self._values(), self._hardware_id))

    def _new_residuals(self, event):
        """Return the rows (t, residual, residual_rel) of the periods not published yet."""
        result = event.result
        on_section = event.rows[event.section[1:]]
        cycle = streams.STATE['cycle']
        new = on_section[:, cycle] > self._last_residual_cycle + CYCLE_TOL
        if not new.any():
            return None
        scale = result.scale if result.scale > 0 else 1.0
        res = result.residual[new]
        self._last_residual_cycle = on_section[-1, cycle]
        return np.column_stack([on_section[new, streams.STATE['t']], res, res / scale])

    def _values(self):
        """Return the regime status's key-value pairs (``streams.RegimeStatus``)."""
        tracker = self._tracker
        status = streams.RegimeStatus(
            regime=(tracker.alert if self._change_cycle is None or tracker.alert_current
                    else None) or 'undecided', mode=self._mode,
            settling=self._change_cycle is not None or (
                tracker.alert is not None and 0 < tracker.windows_since_reset <= self._settling),
            rejected_messages=sum(self._reject.counts.values()), windows=tracker.windows,
            windows_since_reset=tracker.windows_since_reset, window_resets=len(tracker.resets),
            stream_start=tracker.stream_start, publishers=self._source_publishers,
            sequence=self._regime_sequence or None,
            stream_breaks=tracker.discontinuities, params_rejected=self._params_rejected)
        if self._last is not None:
            r = self._last.result
            status.window_regime, status.period = r.regime, r.period
            status.lle, status.lle2, status.lle_mesh = r.lle, r.lle2, r.lle_mesh
            status.zero_one, status.confidence, status.window = r.zero_one, r.confidence, \
                r.n_periods
            status.t_start, status.t_end = self._last.t_start, self._last.t_end
            status.residual_max = float(np.max(r.residual)) if r.residual.size else None
            status.reason = r.reason
        if tracker.params is not None:
            status.omega, status.backlash = tracker.params.omega, tracker.params.backlash
            status.epoch = tracker.epoch
        return status.to_values()

    def _level(self):
        """Return (level, message) of the regime status now."""
        tracker = self._tracker
        if tracker.params is None and self._params_rejected:
            return DiagnosticStatus.ERROR, f'gear/params rejected: {self._params_rejected}'
        if self._source_publishers is not None and self._source_publishers > 1:
            return DiagnosticStatus.ERROR, self._publishers_problem(self._source_publishers)
        if self._stale:
            return DiagnosticStatus.STALE, f'no data on {self._source}'
        if self._last_rx is None:
            return DiagnosticStatus.STALE, f'waiting for the first {self._source}'
        if self._change_cycle is not None:
            last = self._last if self._last is not None and float(
                self._last.rows[-1, tracker.layout['cycle']]) > self._change_cycle else None
            return DiagnosticStatus.WARN, 'settling after parameter change' + (
                f': {tracker.alert} so far' if tracker.alert_current
                else f' (last window: {last.result.regime})' if last is not None else '')
        if tracker.alert is None:
            return DiagnosticStatus.STALE, 'collecting the first windows'
        if tracker.windows_since_reset == 0:
            return DiagnosticStatus.STALE, f'no window since the window reset ' \
                                           f'({tracker.resets[-1] if tracker.resets else ""})'
        level, message = LEVELS[tracker.alert], tracker.alert
        if not tracker.alert_current and self._last is not None:
            # the alert is from before the window reset and no hysteresis run of windows has
            # confirmed it since: the worse of it and the latest window stands, said as such
            window = self._last.result.regime
            level = max(level, LEVELS[window], key=LEVEL_RANK.index)
            message = (f'{window} in the last window, unconfirmed since the window reset '
                       f'({tracker.alert} before it)')
        if level == DiagnosticStatus.ERROR and tracker.windows_since_reset <= self._settling:
            return DiagnosticStatus.WARN, f'settling: {message}'
        return level, message

    def _every_second(self):
        self._check_publishers()
        self._publish_diagnostics()

    def _nearest_band(self, omega):
        """Return the status values naming the envelope's band nearest ``omega``."""
        found = self._envelope.nearest(omega)
        if found is None:
            return {'nearest_band': 'none'}
        band, distance = found
        rpm_per_omega = band.rpm_low / band.omega_low      # rpm is proportional to omega
        return {'nearest_band': f'{band.kind} {band.rpm_low:.1f}-{band.rpm_high:.1f} rpm',
                'band_distance_omega': f'{distance:.6g}',
                'band_distance_rpm': f'{distance * rpm_per_omega:.6g}'}

    def _publish_diagnostics(self):
        level, message = self._level()
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [common.status(self._status_name, level, message, self._values(),
                                    self._hardware_id)]
        if self._mode == 'twin':
            reading = self._stability
            values = dict(reading.values) if reading else {}
            if self._envelope_cache is not None and self._tracker.params is not None:
                values.update(self._envelope_cache.status_values(self._tracker.params))
            if self._envelope is not None and self._tracker.params is not None:
                values.update(self._nearest_band(self._tracker.params.omega))
            arr.status.append(common.status(
                self._stability_name, STABILITY_LEVELS[reading.level] if reading
                else DiagnosticStatus.STALE, reading.message if reading
                else 'no window analysed yet', values, self._hardware_id))
        arr.status.extend(self._measured_statuses())
        self._published_level = level
        self._diag_pub.publish(arr)

    # -- measured regime: the asset's data, model-free (core.measured_window) -------------
    def _init_measured(self):
        """Declare the measured-regime parameters; with ``measured_regime`` subscribe the asset."""
        d = common.descriptor
        self.declare_parameter('measured_regime', False, d(
            'also read the regime of a measured asset channel alone (asset/* topics) and '
            "compare it with the twin's ('regime mismatch')", read_only=True))
        self.declare_parameter('measured_channel', '', d(
            "the asset/vibration channel read ('' = transmission_error_m where the asset has "
            'it, else its first channel)', read_only=True))
        self.declare_parameter('measured_window_cycles', mw.DEFAULT_WINDOW_CYCLES, d(
            'mesh cycles per measured window', integer_range=(mw.mr.MIN_CYCLES + 4, 100000),
            read_only=True))
        self.declare_parameter('measured_cpu_share', mw.DEFAULT_CPU_SHARE, d(
            'mean share of a core the measured analysis may take, its intake of the batches '
            'included: it skips ahead after each window to stay within it (0 = analyse every '
            'window, may fall behind)',
            (0.0, 1.0), read_only=True))
        self.declare_parameter('measured_phase', 'tach', d(
            "mesh phase of the measured channel: 'tach' (the pulses) or 'joint' (the joint "
            "states' angle and speed)", read_only=True))
        g = self.get_parameter
        self._measured = None                  # the MeasuredWindows, once asset/info came
        self._measured_on = g('measured_regime').value
        if not self._measured_on:
            return
        if g('measured_phase').value not in mw.PHASE_SOURCES:
            raise ValueError(f'measured_phase must be one of {", ".join(mw.PHASE_SOURCES)}, '
                             f'got {g("measured_phase").value!r}')
        hysteresis = g('hysteresis_windows').value
        self._measured_log = common.RateLimitedLog(self.get_logger())
        self._measured_alert = mw.MeasuredAlert(hysteresis)
        self._comparison = mw.RegimeComparison(hysteresis)
        self._measured_origin = None           # ROS time (s) of the asset's time_s = 0
        self._measured_problem = 'waiting for asset/info'
        self._measured_rx = None               # monotonic time of the last vibration batch
        self._measured_stale = False
        self._measured_sequence = 0
        self._measured_levels = None           # the levels last published
        self._measured_name = streams.status_name(self.get_fully_qualified_name(),
                                                  streams.MEASURED_REGIME_TASK)
        self._mismatch_name = streams.status_name(self.get_fully_qualified_name(),
                                                  streams.REGIME_MISMATCH_TASK)
        self._measured_pub = self.create_publisher(
            DiagnosticStatus, streams.MEASURED_REGIME_TOPIC, common.REGIME_QOS)
        self.create_subscription(String, streams.ASSET_INFO_TOPIC, self._on_asset_info,
                                 common.LATCHED_QOS)
        self.create_subscription(TimeReference, streams.ASSET_TACH_TOPIC, self._on_asset_tach,
                                 50)
        self.create_subscription(JointState, streams.ASSET_JOINT_STATE_TOPIC,
                                 self._on_asset_joint_state, 50)
        self.create_subscription(Float64MultiArray, streams.ASSET_VIBRATION_TOPIC,
                                 self._on_asset_vibration, common.BATCH_QOS, raw=True)
        self.create_timer(0.05, self._collect_measured)

    def _asset_time(self, stamp):
        """Return a builtin_interfaces/Time as the asset's time_s (s since its time origin)."""
        return Time.from_msg(stamp).nanoseconds * 1e-9 - self._measured_origin

    def _on_asset_info(self, msg):
        g = self.get_parameter
        try:
            info = streams.load_json_object(msg.data)
            channels = info.get('channels')
            if not (isinstance(channels, list) and channels
                    and all(isinstance(c, str) for c in channels)):
                raise ValueError(f'channels must be a list of names, got {channels!r}')
            channel = g('measured_channel').value or (
                mw.PREFERRED_CHANNEL if mw.PREFERRED_CHANNEL in channels else channels[0])
            if channel not in channels:
                raise ValueError(f'measured_channel {channel!r} is not among the asset\'s '
                                 f'channels ({", ".join(channels)})')
            teeth = streams.positive_int_field(info, 'teeth_1', 100000)
            scale = streams.finite_field(info, 'time_scale', 1.0, positive=True)
            origin = info.get('time_origin', [0, 0])
            origin = float(origin[0]) + 1e-9 * float(origin[1])
            if not np.isfinite(origin):
                raise ValueError(f'time_origin {origin!r} is not finite')
            windows = mw.MeasuredWindows(
                channel, teeth, g('measured_window_cycles').value,
                g('measured_cpu_share').value, scale, g('measured_phase').value,
                background=True)
        except (ValueError, KeyError, TypeError, IndexError) as exc:
            self._measured_problem = f'asset/info rejected: {exc}'
            self._measured_log('asset_info', self._measured_problem)
            self._publish_diagnostics()
            return
        if self._measured is not None:
            if origin == self._measured_origin and channel == self._measured.channel:
                windows.close()
                return                              # the same data sheet again
            self._measured.close()
        self._measured, self._measured_origin = windows, origin
        self._measured_problem = 'waiting for the first asset/vibration'
        self.get_logger().info(f'measured regime: {channel}, windows of '
                               f'{windows.window_cycles} mesh cycles, phase from '
                               f'{windows.phase_source}')
        self._publish_diagnostics()

    def _on_asset_tach(self, msg):
        if self._measured is None:
            return
        try:
            why = self._measured.add_tach(self._asset_time(msg.time_ref))
        except (ValueError, TypeError, AttributeError) as exc:
            why = f'asset/tach skipped: {exc}'
        if why:
            self._measured_log('asset_tach', f'asset/tach: {why}')

    def _on_asset_joint_state(self, msg):
        if self._measured is None or self._measured.phase_source != 'joint':
            return
        try:
            i = list(msg.name).index(streams.ASSET_JOINT) if msg.name else 0
            why = self._measured.add_joint_state(
                self._asset_time(msg.header.stamp),
                float(msg.position[i]) if len(msg.position) > i else None,
                float(msg.velocity[i]) if len(msg.velocity) > i else None)
        except (ValueError, TypeError, AttributeError) as exc:
            why = f'skipped: {exc}'
        if why:
            self._measured_log('asset_joint_state', f'asset/joint_states: {why}')

    def _on_asset_vibration(self, raw):
        """Feed a serialized asset/vibration batch to the measured windows."""
        if self._measured is None:
            self._measured_log('asset_vibration',
                               'asset/vibration before a valid asset/info: skipped')
            return
        if len(raw) > self._max_batch_bytes:
            self._measured_log('asset_vibration', f'asset/vibration batch of {len(raw)} '
                               'bytes skipped unread: more than max_batch_bytes')
            return
        try:
            c0 = time.thread_time()
            names, rows = common.read_batch(deserialize_message(raw, Float64MultiArray))
            why = self._measured.add_batch(names, rows, decode_s=time.thread_time() - c0)
        except Exception as exc:   # noqa: B902 - a CDR decoder raises anything on bad bytes
            why = f'asset/vibration batch skipped: {exc}'
        self._measured_rx = time.monotonic()
        if self._measured_stale:
            self._measured_stale = False
            self._publish_diagnostics()
        self._measured_problem = why or self._measured.problem
        if why:
            self._measured_log(self._reject.kind_of('asset_vibration', why), why)

    def _collect_measured(self):
        """Publish the measured windows finished since the last look (the worker's results)."""
        if self._measured is None:
            return
        for w in self._measured.poll():
            if self._measured_alert.add(w):
                self.get_logger().info(f'measured regime alert: {self._measured_alert.alert}')
            self._comparison.add_data(w)
            self._measured_sequence += 1
            level, message = self._measured_level()
            self._measured_pub.publish(common.status(
                self._measured_name, level, message, self._measured_values(),
                self._hardware_id))
        if self._measured_problem != self._measured.problem and self._measured.problem:
            self._measured_problem = self._measured.problem
        levels = (self._measured_level()[0], self._mismatch_level()[0])
        if levels != self._measured_levels:
            self._publish_diagnostics()             # at once on every change of level

    def _measured_twin_windows(self, events):
        """Hand the twin's windows to the comparison (placed on the asset's time)."""
        if not self._measured_on:
            return
        omega_n = (self._info or {}).get('omega_n_rad_s')
        if not (isinstance(omega_n, (int, float)) and omega_n > 0):
            return
        for e in events:
            self._comparison.add_twin(e.t_start / omega_n, e.t_end / omega_n,
                                      mw.regime_name(e.result.regime, e.result.period))

    def _check_measured_stale(self):
        if not self._measured_on or self._measured_rx is None or self._measured_stale:
            return
        if time.monotonic() - self._measured_rx > self._stale_timeout:
            self._measured_stale = True
            if self._measured is not None:
                self._measured.reset(f'no asset/vibration for {self._stale_timeout:g} s')
            self.get_logger().warning(f'no asset/vibration for {self._stale_timeout:g} s: '
                                      'measured regime STALE')
            self._publish_diagnostics()

    def _measured_missing(self):
        """Return why the data side has no current input ('' if it has)."""
        if self._measured is None or self._measured_rx is None:
            return self._measured_problem
        if self._measured_stale:
            return f'no asset/vibration for {self._stale_timeout:g} s'
        return ''

    def _measured_level(self):
        """Return (level, message) of the measured regime status."""
        missing = self._measured_missing()
        if missing:
            return DiagnosticStatus.STALE, missing
        level, message = self._measured_alert.level()
        latest = self._measured_alert.latest
        problem = self._measured_problem      # the latest batch's or phase's
        if level in ('ok', 'stale') and problem and (
                latest is None or not mw.is_bad_input(latest.regime)):
            return DiagnosticStatus.WARN, f'measured input: {problem}'
        return MEASURED_LEVELS[level], message

    def _measured_values(self):
        """Return the measured regime status's key-value pairs (text)."""
        m, alert = self._measured, self._measured_alert
        label = alert.alert or 'undecided'
        values = {'regime': 'periodic' if label.startswith('period-') else label,
                  'alert': label, 'sequence': str(self._measured_sequence)}
        if m is not None:
            values.update(channel=m.channel, windows=str(m.windows),
                          coverage=f'{m.coverage:.4g}', samples_received=str(m.received),
                          samples_skipped=str(m.skipped), samples_dropped=str(m.dropped),
                          analysis_cpu_s=f'{m.cpu_s:.4g}',
                          intake_cpu_s=f'{m.intake_cpu_s:.4g}', cpu_share=f'{m.cpu_share:g}',
                          problem=m.problem or streams.NONE_VALUE)
        if alert.latest is not None:
            values.update(mw.window_values(alert.latest))
            values['time_s'] = repr(alert.latest.t_end_s)
        return values

    def _mismatch_level(self):
        """Return (level, message) of the regime mismatch status."""
        twin = ''
        if self._tracker.params is None:
            twin = 'no twin: waiting for gear/params'
        elif self._stale or self._last_rx is None:
            twin = f'no twin data on {self._source}'
        elif not isinstance((self._info or {}).get('omega_n_rad_s'), (int, float)):
            twin = "the twin's gear/params has no omega_n_rad_s: its windows have no asset time"
        elif self._last is None:
            twin = 'no twin window yet'
        level, message = self._comparison.level(self._measured_missing(), twin)
        return MEASURED_LEVELS[level], message

    def _measured_statuses(self):
        """Return the measured regime and regime mismatch statuses ([] when not enabled)."""
        if not self._measured_on:
            return []
        level, message = self._measured_level()
        mismatch, why = self._mismatch_level()
        self._measured_levels = (level, mismatch)
        return [common.status(self._measured_name, level, message, self._measured_values(),
                              self._hardware_id),
                common.status(self._mismatch_name, mismatch, why, self._comparison.values(),
                              self._hardware_id)]

    def destroy_node(self):
        """Stop the measured analysis' worker thread, then destroy the node."""
        if getattr(self, '_measured', None) is not None:
            self._measured.close()
        return super().destroy_node()


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run gear_monitor; ``args``: the full argv (default sys.argv); return the exit status."""
    return runtime.run(GearMonitor, args)


if __name__ == '__main__':
    raise SystemExit(main())

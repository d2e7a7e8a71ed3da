"""
``gear_sim``: the plant. Advances the core stepper in lockstep with the wall clock.

Simulated physical time = wall time x ``time_scale``; nondimensional time t = omega_n tau with
omega_n from the seed geometry (``geometry.seed_scales`` for the current k33). At
``time_scale`` 1.0 the mesh frequency is ~4.4 kHz (omega 2.3); the default 0.004 shows the forcing
at ~17 Hz of wall time. Every ``1 / publish_rate`` s the node advances by the steps owed to the
clock (one chunk), then publishes every record of the chunk, ``samples_per_period`` per forcing
period, one of them on the Poincare section (phase 0). Parameter changes apply at the next chunk.
Start-up values and live changes pass the same checks (``GearSim._settings``), the RK4 step among
them: omega below ``core.step_stability.min_omega`` (the step 2 pi / (omega steps_per_period)
must keep the stiffest mode in RK4's stability region) is refused with the lowest value.

Topics (batches: ``common.batch_message`` layout, channel names in ``layout.dim[1].label``):

- ``/gear/state``: ``t,z1,z2,z3,z4,z5,z6,cycle,omega,backlash`` (nondimensional; cycle = forcing
  cycles since the start, integer on the Poincare section: the twin's phase reference; omega and
  backlash as the chunk was computed, so a live ramp is in the data)
- ``/gear/displacement``: ``time_s,y_g1_m,y_g2_m,p_m,cycle`` (s, m, m, m, -)
- ``/gear/force``: ``time_s,mesh_force_n,bearing_force_1_n,bearing_force_2_n,load_factor``
- ``/gear/poincare``: as ``/gear/state``, the section samples only
- ``/gear/params``: std_msgs/String JSON, transient_local (see ``GearSim._params_json``)
- ``/gear/joint_states``: sensor_msgs/JointState at ``joint_state_rate`` Hz (the latest sample:
  y_g1, y_g2, p in m and their velocities in m/s; stamp = this node's clock), for rqt_plot,
  PlotJuggler and Foxglove
- ``/diagnostics``: ``<namespace>/gear_sim: simulation`` status at 1 Hz and at once on divergence

Topic names are relative (``streams``): ``-r __ns:=/left`` moves the whole twin.

Time alignment: the batch topics are std_msgs/Float64MultiArray, which has no header, and stay
so (recordings, rosbags' decoding and every reader depend on the type). Each row carries its own
time: ``t`` (nondimensional, t = omega_n tau) or ``time_s`` (simulated s), so consumers align
batches by that column, not by a stamp. ``/gear/joint_states`` is the stamped topic (header
stamp = this node's clock: sim time under ``use_sim_time``) for message_filters and plot tools
that need a header.

Before it publishes, the sim integrates ``warmup_periods`` forcing periods off the clock, so the
stream starts on the attractor rather than in the start-up transient.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any, Iterable, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from ..core import streams
from ..core.geometry import seed_design, seed_scales
from ..core.observables import forces_n
from ..core.params import check_state, FIELD_INFO, STUDY_PARAMETERS, Z1, Z2, Z3, Z4, Z5, Z6
from ..core.presets import PRESET_NAMES, preset
from ..core.step_stability import check_step
from ..core.stepper import DEFAULT_STEPS_PER_PERIOD, DIVERGENCE_LIMIT, GearStepper, \
    static_equilibrium
from . import common, runtime

NODE_NAME = 'gear_sim'
STATUS_NAME = streams.status_name(NODE_NAME, streams.SIM_TASK)
"""The sim's status under its default name, in the root namespace."""
DEFAULT_TIME_SCALE = 0.004
MAX_CHUNK_TICKS = 3
"""
A chunk owes at most this many publish periods of simulated time; beyond that the node counts
an overrun and lets simulated time fall behind the clock (it stays continuous)."""
RAMP_PUBLISH_INTERVAL_S = 1.0
DEFAULT_WARMUP_PERIODS = 1000
"""The study's transient (``StudySettings``): the seed's start-up transient from the static
equilibrium lasts hundreds of forcing periods."""
JOINT_NAMES = ('y_g1', 'y_g2', 'p')
"""/gear/joint_states: the three displacements (m) and their velocities (m/s)."""


class GearSim(Node):

    def __init__(self, overrides: Iterable[Any] = ()):
        super().__init__(NODE_NAME, parameter_overrides=list(overrides))
        self._status_name = streams.status_name(self.get_fully_qualified_name(),
                                                streams.SIM_TASK)
        self._declare()
        g = self.get_parameter
        self._base = preset(g('preset').value)
        # Start-up values pass the same checks as live changes.
        current = {name: p.value for name, p in self.get_parameters_by_prefix('').items()}
        settings = self._settings(current, g('steps_per_period').value, self._base)
        self._model, self._spp = settings['model'], settings['spp']
        self._initial_state, self._ramp = settings['state'], settings['ramp']
        self._design = seed_design()
        self._scales = seed_scales(self._design, self._model.k33)
        self._time_scale = g('time_scale').value
        self._hardware_id = g('hardware_id').value
        self._ramp_started_wall = None
        self._effective = self._model
        self._stepper = GearStepper(self._model, g('steps_per_period').value,
                                    self._start_state(self._model))
        self._stepper.advance(0, record_every=1)       # compile (or load) the kernel now
        self._t = 0.0                                  # nondimensional time, continuous
        self._time_s = 0.0                             # simulated physical time, s
        self._warm_up(g('warmup_periods').value)
        self._epoch = 0
        self._since_cycle = self._stepper.step_index / self._stepper.steps_per_period
        self._resets = 0
        self._dirty = self._layout_changed = self._reset_requested = False
        self._last_params_pub = -math.inf

        self._pub = {topic: self.create_publisher(Float64MultiArray, topic, common.SAMPLE_QOS)
                     for topic in (streams.STATE_TOPIC, streams.DISPLACEMENT_TOPIC,
                                   streams.FORCE_TOPIC, streams.POINCARE_TOPIC)}
        self._params_pub = self.create_publisher(String, streams.PARAMS_TOPIC,
                                                 common.LATCHED_QOS)
        self._joint_pub = self.create_publisher(JointState, streams.JOINT_STATE_TOPIC, 10)
        self._joint_due = -math.inf                   # monotonic s the next JointState is due
        self._diag_pub = self.create_publisher(DiagnosticArray, streams.DIAGNOSTICS_TOPIC,
                                               common.DIAGNOSTICS_QOS)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._stats = {'busy_s': 0.0, 'cpu_s': 0.0, 'sim_s': 0.0, 'samples': 0}
        self._totals = {'overruns': 0, 'divergences': 0, 'chunks': 0}
        self._interval_overruns = 0
        self._interval_divergence = None
        self._last_diag_wall = time.monotonic()
        self._last_diag_cpu = time.process_time()
        self._owed = self._t                           # nondim time the clock asks for
        self._last_wall = time.monotonic()
        self._timer = self.create_timer(1.0 / g('publish_rate').value, self._tick)
        self._diag_timer = self.create_timer(1.0, self._publish_diagnostics)
        self._publish_params()
        self.get_logger().info(
            f'gear_sim: omega {self._model.omega:g}, time_scale {self._time_scale:g} '
            f'(mesh {self._scales.mesh_frequency_hz(self._model.omega):.1f} Hz physical, '
            f'{self._scales.mesh_frequency_hz(self._model.omega) * self._time_scale:.3g} Hz '
            f'on the wall clock), {self._spp} samples per period, warm start after '
            f'{self._since_cycle:g} periods')

    # -- parameters ----------------------------------------------------------------------
    def _declare(self):
        d = common.descriptor
        self.declare_parameter('preset', 'seed', d(
            f'named base parameter set ({", ".join(PRESET_NAMES)}); the model parameters '
            'below override it; read-only after start', read_only=True))
        base = preset(self.get_parameter('preset').value)
        for name, (text, rng) in FIELD_INFO.items():
            self.declare_parameter(name, common.ros_value(base, name), d(text, rng))
        try:
            self.get_parameter('stiffness_harmonics')
        except ParameterUninitializedException:
            # An empty list at start-up (-p stiffness_harmonics:=[], or a dumped params file)
            # arrives untyped: it is the empty double array a live change gives.
            self.set_parameters([Parameter('stiffness_harmonics', Parameter.Type.DOUBLE_ARRAY,
                                           [])])
        self.declare_parameter('time_scale', DEFAULT_TIME_SCALE, d(
            'simulated physical seconds per wall-clock second (1.0 = real time, mesh ~4.4 kHz; '
            f'default {DEFAULT_TIME_SCALE}: forcing at ~17 Hz on the wall clock)', (1e-6, 10.0)))
        self.declare_parameter('publish_rate', 50.0, d(
            'chunks (and messages per topic) per wall-clock second, Hz', (1.0, 1000.0)))
        self.declare_parameter('steps_per_period', DEFAULT_STEPS_PER_PERIOD, d(
            'RK4 steps per forcing period, dead-zone kinks located (read-only after start)',
            integer_range=(4, streams.MAX_STEPS_PER_PERIOD),
            read_only=True))
        self.declare_parameter('samples_per_period', 32, d(
            'published samples per forcing period; must divide steps_per_period',
            integer_range=(1, streams.MAX_SAMPLES_PER_PERIOD)))
        self.declare_parameter(
            'initial_state', Parameter.Type.DOUBLE_ARRAY,
            d('state z1..z6 (in b_c, velocities per unit t) used at start and by ~/reset; '
              f'each below {DIVERGENCE_LIMIT:g} in magnitude; empty: the static equilibrium'))
        try:
            self.get_parameter('initial_state')
        except ParameterUninitializedException:
            # Every parameter has a value (ros2 param dump asks for all of them at once).
            self.set_parameters([Parameter('initial_state', Parameter.Type.DOUBLE_ARRAY, [])])
        self.declare_parameter('warmup_periods', DEFAULT_WARMUP_PERIODS, d(
            'forcing periods integrated off the clock before the first sample is published '
            '(0: publish from the initial state); read-only after start',
            integer_range=(0, 1000000), read_only=True))
        self.declare_parameter('joint_state_rate', 10.0, d(
            f'rate of {streams.JOINT_STATE_TOPIC} (sensor_msgs/JointState of the latest '
            'sample), wall-clock Hz', (0.1, 100.0)))
        self.declare_parameter('hardware_id', 'gear_twin', d(
            'hardware_id of the /diagnostics status (the plant this twin stands for)',
            read_only=True))
        self.declare_parameter('ramp_parameter', '', d(
            f'live ramp of one of {", ".join(STUDY_PARAMETERS)} (empty: no ramp). Setting it '
            'starts the ramp from ramp_start to ramp_end over ramp_duration; at the end the '
            'parameter keeps ramp_end and ramp_parameter is cleared'))
        self.declare_parameter('ramp_start', float(base.omega), d(
            "ramp start value; must lie in the ramped parameter's own range", (0.0, 20.0)))
        self.declare_parameter('ramp_end', float(base.omega), d(
            "ramp end value; must lie in the ramped parameter's own range", (0.0, 20.0)))
        self.declare_parameter('ramp_duration', 10.0, d('ramp duration, wall-clock s',
                                                        (1e-3, 1e6)))

    @staticmethod
    def _checked_state(value):
        if value is None or len(value) == 0:
            return None
        return check_state(value, DIVERGENCE_LIMIT, 'initial_state')

    def _start_state(self, params):
        return static_equilibrium(params) if self._initial_state is None else self._initial_state

    def _warm_up(self, periods):
        """Integrate ``periods`` forcing periods off the clock (simulated time moves on)."""
        st = self._stepper
        for _ in range(int(periods) // 100 + 1):
            n = min(100, int(periods) - st.step_index // st.steps_per_period)
            if n <= 0:
                break
            st.advance(n * st.steps_per_period)
            if st.diverged()[0]:
                st.reset(self._start_state(self._model), step_index=st.step_index)
                self.get_logger().warning('diverged during the warm start: state reset')
        n = st.step_index
        self._t = n * float(st.h[0])
        self._time_s = self._t / self._scales.omega_n_rad_s

    def _settings(self, changes, steps_per_period, model):
        """
        Return the settings (model, spp, state, ramp) after ``changes`` (name -> value).

        ValueError / TypeError name what is wrong. The model's own ranges are GearParams';
        beyond them: the static equilibrium must be finite and within the divergence limit
        (a subnormal k11 passes the range and makes it infinite), ``samples_per_period`` must
        divide ``steps_per_period``, ``initial_state`` must be usable, a ramp's ends must lie in
        the ramped parameter's range.
        """
        reason = common.validated(changes, {})
        if reason:
            raise ValueError(reason)

        def get(name):
            return changes[name] if name in changes else self.get_parameter(name).value
        model = model.with_changes(**{name: common.model_value(name, get(name))
                                      for name in FIELD_INFO})
        check_state(static_equilibrium(model), DIVERGENCE_LIMIT,
                    'the static equilibrium of these parameters')
        check_step(model, steps_per_period)
        spp = get('samples_per_period')
        if steps_per_period % spp:
            raise ValueError(f'samples_per_period must divide steps_per_period '
                             f'({steps_per_period}), got {spp}')
        state = self._checked_state(get('initial_state'))
        ramp = {'parameter': get('ramp_parameter'), 'start': float(get('ramp_start')),
                'end': float(get('ramp_end')), 'duration_s': float(get('ramp_duration'))}
        if ramp['parameter'] not in ('',) + STUDY_PARAMETERS:
            raise ValueError('ramp_parameter must be empty or one of '
                             f'{", ".join(STUDY_PARAMETERS)}, got {ramp["parameter"]!r}')
        if ramp['parameter']:
            low, high = FIELD_INFO[ramp['parameter']][1]
            for key in ('start', 'end'):
                if not low <= ramp[key] <= high:
                    raise ValueError(f'ramp_{key} must lie in the range of '
                                     f'{ramp["parameter"]}, [{low:g}, {high:g}], got '
                                     f'{ramp[key]:g}')
                check_step(model.with_changes(**{ramp['parameter']: ramp[key]}),
                           steps_per_period)
        return {'model': model, 'spp': spp, 'state': state, 'ramp': ramp}

    def _on_set_parameters(self, parameters):
        """Validate a change set (GearParams does the model's); nothing changes here."""
        changes = {p.name: p.value for p in parameters}
        try:
            self._settings(changes, self._stepper.steps_per_period, self._base)
        except (ValueError, TypeError) as exc:
            self.get_logger().warning(f'rejected parameter change {changes}: {exc}',
                                      throttle_duration_sec=1.0)
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, parameters):
        """Apply an accepted change set (post-set: every on-set callback agreed); next chunk."""
        names = {p.name for p in parameters}
        s = self._settings({}, self._stepper.steps_per_period, self._base)
        if s['spp'] != self._spp:
            self._layout_changed = True
        self._model, self._spp, self._initial_state = s['model'], s['spp'], s['state']
        if s['ramp']['parameter'] and s['ramp']['parameter'] != self._ramp['parameter']:
            self._ramp_started_wall = None            # (re)start at the next chunk
        self._ramp = s['ramp']
        self._time_scale = self.get_parameter('time_scale').value
        if 'publish_rate' in names:
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / self.get_parameter('publish_rate').value,
                                            self._tick)
        self._dirty = True

    def _on_reset(self, request, response):
        self._reset_requested = True
        response.success = True
        response.message = 'state re-initialised at the next chunk'
        return response

    # -- the loop ------------------------------------------------------------------------
    def _ramped(self, now):
        """(effective parameters, whether this is a step of a running ramp)."""
        ramp = self._ramp
        if not ramp['parameter']:
            return self._model, False
        running = self._ramp_started_wall is not None
        if not running:
            self._ramp_started_wall = now
        progress = min(1.0, (now - self._ramp_started_wall) / ramp['duration_s'])
        value = ramp['start'] + (ramp['end'] - ramp['start']) * progress
        effective = self._model.with_changes(**{ramp['parameter']: value})
        if progress >= 1.0:
            self._ramp_started_wall = None
            self.set_parameters([Parameter(ramp['parameter'], value=float(ramp['end'])),
                                 Parameter('ramp_parameter', value='')])
            self.get_logger().info(f'ramp of {ramp["parameter"]} done at {ramp["end"]:g}')
        return effective, running

    def _apply_changes(self, now):
        """Bring the stepper up to date with the parameters, ramp and reset requests."""
        effective, ramp_step = self._ramped(now)
        new_epoch = self._layout_changed or self._reset_requested
        if effective != self._effective:
            if effective.k33 != self._effective.k33:
                self._scales = seed_scales(self._design, effective.k33)
            self._stepper.set_params(effective)
            self._effective = effective
            new_epoch = new_epoch or not ramp_step
        if self._reset_requested:
            self._reset_state('~/reset called')     # starts a new epoch
        elif new_epoch:
            self._new_epoch()
        elif self._dirty or (ramp_step and now - self._last_params_pub
                             >= RAMP_PUBLISH_INTERVAL_S):
            self._publish_params()
        self._dirty = self._layout_changed = self._reset_requested = False

    def _new_epoch(self):
        self._epoch += 1
        self._since_cycle = self._stepper.step_index / self._stepper.steps_per_period
        self._publish_params()

    def _reset_state(self, why):
        self._stepper.reset(self._start_state(self._effective),
                            step_index=self._stepper.step_index)
        self._resets += 1
        self._new_epoch()
        self.get_logger().info(f'state reset ({why}) at t = {self._t:.6g}',
                               throttle_duration_sec=1.0)

    def _tick(self):
        now = time.monotonic()
        cpu0, wall0 = time.process_time(), time.perf_counter()
        self._apply_changes(now)
        st = self._stepper
        h = float(st.h[0])
        pace = self._time_scale * self._scales.omega_n_rad_s   # nondim time per wall second
        self._owed += (now - self._last_wall) * pace
        self._last_wall = now
        n = int((self._owed - self._t) / h)
        max_steps = max(1, int(MAX_CHUNK_TICKS * self._timer.timer_period_ns * 1e-9 * pace / h))
        if n > max_steps:
            self._totals['overruns'] += 1
            self._interval_overruns += 1
            n = max_steps
            self._owed = self._t + n * h
        if n <= 0:
            return
        k0, t0, s0 = st.step_index, self._t, self._time_s
        res = st.advance(n, record_every=st.steps_per_period // self._spp)
        self._t += n * h
        self._time_s += n * h / self._scales.omega_n_rad_s
        self._totals['chunks'] += 1
        if st.diverged()[0]:
            self._on_divergence()
        elif res.records.shape[0]:
            self._publish_chunk(res, k0, t0, s0, h)
        self._stats['busy_s'] += time.perf_counter() - wall0
        self._stats['cpu_s'] += time.process_time() - cpu0
        self._stats['sim_s'] += n * h / self._scales.omega_n_rad_s

    def _publish_chunk(self, res, k0, t0, s0, h):
        """Publish the chunk's records on every topic that has a subscriber."""
        N = self._stepper.steps_per_period
        z = res.records[:, :, 0]
        offset = (res.record_steps - k0) * h
        cycle = res.record_steps / N
        pub = {name: p for name, p in self._pub.items() if p.get_subscription_count() > 0}
        if streams.STATE_TOPIC in pub or streams.POINCARE_TOPIC in pub:
            e = self._effective
            state = np.column_stack([t0 + offset, z, cycle, np.full_like(cycle, e.omega),
                                     np.full_like(cycle, e.backlash)])
            if streams.STATE_TOPIC in pub:
                pub[streams.STATE_TOPIC].publish(common.batch_message(streams.STATE, state))
            on_section = res.record_steps % N == 0
            if streams.POINCARE_TOPIC in pub and on_section.any():
                pub[streams.POINCARE_TOPIC].publish(
                    common.batch_message(streams.STATE, state[on_section]))
        time_s = s0 + offset / self._scales.omega_n_rad_s
        if streams.DISPLACEMENT_TOPIC in pub:
            b_c = self._scales.b_c_m
            disp = np.column_stack([time_s, z[:, Z1] * b_c, z[:, Z3] * b_c, z[:, Z5] * b_c, cycle])
            pub[streams.DISPLACEMENT_TOPIC].publish(
                common.batch_message(streams.DISPLACEMENT, disp))
        if streams.FORCE_TOPIC in pub:
            f = forces_n(self._effective, z, cycle, self._scales, self._design)
            pub[streams.FORCE_TOPIC].publish(
                common.batch_message(streams.FORCE, np.column_stack([time_s, f])))
        self._stats['samples'] += z.shape[0]
        self._publish_joint_state(z[-1], time_s[-1])

    def _publish_joint_state(self, z, time_s):
        """
        Publish the latest sample as sensor_msgs/JointState at joint_state_rate Hz on average.

        Chunks end every 1 / publish_rate s, so "a period since the last one" stretched every
        interval to the next chunk (~9 Hz for 10): the next one is due a period after this one
        was due, unless the chunks fell a whole period behind. At most one per chunk.
        """
        now = time.monotonic()
        if self._joint_pub.get_subscription_count() == 0 or now < self._joint_due:
            return
        period = 1.0 / self.get_parameter('joint_state_rate').value
        self._joint_due = self._joint_due + period if now - self._joint_due < period \
            else now + period
        b_c, w_n = self._scales.b_c_m, self._scales.omega_n_rad_s
        msg = JointState(name=list(JOINT_NAMES),
                         position=[float(z[i]) * b_c for i in (Z1, Z3, Z5)],
                         velocity=[float(z[i]) * b_c * w_n for i in (Z2, Z4, Z6)])
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = f'{self.get_namespace().rstrip("/")}/gear'.lstrip('/')
        self._joint_pub.publish(msg)

    def _on_divergence(self):
        self._totals['divergences'] += 1
        self._interval_divergence = f'diverged at t = {self._t:.6g} (omega ' \
                                    f'{self._effective.omega:g}); state reset'
        self.get_logger().error(f'numerical divergence: {self._interval_divergence}',
                                throttle_duration_sec=1.0)
        self._reset_state('divergence')
        self._publish_diagnostics()

    # -- outputs -------------------------------------------------------------------------
    def _params_json(self):
        """
        JSON of /gear/params.

        ``params``: GearParams.as_dict() of the effective parameters (ramp applied);
        ``epoch``: increments whenever the stream stops being one trajectory of one parameter
        set (a parameter change, a reset, a divergence, a new samples_per_period; not the steps
        of a live ramp); ``since_cycle``: the forcing cycle from which the epoch holds.
        """
        ramp = dict(self._ramp, active=bool(self._ramp['parameter']))
        return json.dumps({
            'params': self._effective.as_dict(), 'preset': self.get_parameter('preset').value,
            'epoch': self._epoch, 'since_cycle': self._since_cycle, 'resets': self._resets,
            'steps_per_period': self._stepper.steps_per_period,
            'samples_per_period': self._spp, 'time_scale': self._time_scale,
            'omega_n_rad_s': self._scales.omega_n_rad_s, 'b_c_m': self._scales.b_c_m,
            'mesh_frequency_hz': self._scales.mesh_frequency_hz(self._effective.omega),
            'ramp': ramp})

    def _publish_params(self):
        self._params_pub.publish(String(data=self._params_json()))
        self._last_params_pub = time.monotonic()

    def _publish_diagnostics(self):
        now, cpu = time.monotonic(), time.process_time()
        wall = max(now - self._last_diag_wall, 1e-9)
        s = self._stats
        sim_s = s['sim_s']
        level, message = DiagnosticStatus.OK, 'running'
        if self._interval_overruns:
            level, message = DiagnosticStatus.WARN, \
                f'{self._interval_overruns} overrun(s): simulated time fell behind the clock'
        if self._interval_divergence:
            level, message = DiagnosticStatus.ERROR, self._interval_divergence
        values = {
            'time_scale': self._time_scale,
            'real_time_factor': sim_s / wall / self._time_scale,
            'busy_fraction': s['busy_s'] / wall,
            'cpu_fraction': (cpu - self._last_diag_cpu) / wall,
            'busy_s_per_sim_s': s['busy_s'] / sim_s if sim_s > 0 else float('nan'),
            'samples_per_s': s['samples'] / wall,
            'overruns': self._totals['overruns'], 'divergences': self._totals['divergences'],
            'resets': self._resets, 'epoch': self._epoch, 't': self._t,
            'sim_time_s': self._time_s, 'omega': self._effective.omega,
            'backlash': self._effective.backlash,
            'mesh_frequency_hz': self._scales.mesh_frequency_hz(self._effective.omega),
        }
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [common.status(self._status_name, level, message, values,
                                    self._hardware_id)]
        self._diag_pub.publish(arr)
        self._stats = {'busy_s': 0.0, 'cpu_s': 0.0, 'sim_s': 0.0, 'samples': 0}
        self._interval_overruns, self._interval_divergence = 0, None
        self._last_diag_wall, self._last_diag_cpu = now, cpu


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run gear_sim; ``args``: the full argv (default sys.argv); return the exit status."""
    return runtime.run(GearSim, args)


if __name__ == '__main__':
    raise SystemExit(main())

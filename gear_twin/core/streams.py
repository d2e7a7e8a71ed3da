"""
The stream schema of gear_twin: topic names, channel layouts, units and status names.

ROS-free, so that the nodes, the recorder, the offline re-analysis, the Rerun export and the
tests name the same things the same way instead of spelling strings or indexing columns.

Topic names are *relative* (``gear/state``): a node resolves them in its namespace, so
``-r __ns:=/left`` moves a whole twin to ``/left/gear/state`` ... . ``/diagnostics`` stays
absolute, as the ROS diagnostics convention has it (one aggregator per domain). A recording
names the resolved topics; ``resolve(name, namespace)`` gives them for offline readers.

Batch topics are ``std_msgs/Float64MultiArray`` with the channel names in the layout
(``io.batch``); a ``Layout`` gives each channel's column index by name (``STATE['cycle']``).
"""

from dataclasses import dataclass

from .params import STATE_NAMES

STATE_TOPIC = 'gear/state'
DISPLACEMENT_TOPIC = 'gear/displacement'
FORCE_TOPIC = 'gear/force'
POINCARE_TOPIC = 'gear/poincare'
JOINT_STATE_TOPIC = 'gear/joint_states'
PARAMS_TOPIC = 'gear/params'
LLE_TOPIC = 'gear/lle'
RESIDUAL_TOPIC = 'gear/residual'
REGIME_TOPIC = 'gear/regime'
DIAGNOSTICS_TOPIC = '/diagnostics'
CLOCK_TOPIC = '/clock'
TOPIC_PREFIX = 'gear/'
"""Every gear_twin topic but /diagnostics and /clock lives under ``<namespace>/gear/``."""

SIM_TASK = 'simulation'
"""The sim's diagnostic task: status name ``<node>: simulation``."""
REGIME_TASK = 'regime'
"""The monitor's diagnostic task: status name ``<node>: regime`` (on /gear/regime too)."""


@dataclass(frozen=True)
class Layout:
    """Channel names and units of one batch topic; ``layout[name]`` is the column index."""

    channels: tuple
    units: tuple

    def __post_init__(self):
        assert len(self.channels) == len(self.units), self.channels

    def __getitem__(self, name):
        """Return the column index of channel ``name`` (KeyError names the channel)."""
        try:
            return self.channels.index(name)
        except ValueError:
            raise KeyError(f'no channel {name!r} in {",".join(self.channels)}') from None

    def __len__(self):
        return len(self.channels)

    def __iter__(self):
        return iter(self.channels)

    def take(self, channels, rows):
        """
        Return the columns of ``rows`` (laid out as ``channels``) in this layout's order.

        A received batch may carry more channels, in any order; a missing one raises ValueError
        naming it.
        """
        missing = [c for c in self.channels if c not in channels]
        if missing:
            raise ValueError(f'batch lacks channel(s) {",".join(missing)} '
                             f'(has {",".join(channels)})')
        return rows[:, [list(channels).index(c) for c in self.channels]]


STATE = Layout(('t',) + STATE_NAMES + ('cycle', 'omega', 'backlash'),
               ('1',) * 7 + ('cycle', '1', '1'))
"""/gear/state and /gear/poincare, all nondimensional: t = omega_n tau, z in b_c (velocities per
unit t), the forcing cycle (step index / steps_per_period, an integer on the Poincare section),
and the plant's omega and backlash when the sample was computed (they change along a live ramp;
the twin integrates each period with the plant's values)."""
DISPLACEMENT = Layout(('time_s', 'y_g1_m', 'y_g2_m', 'p_m', 'cycle'),
                      ('s', 'm', 'm', 'm', 'cycle'))
"""/gear/displacement: simulated physical time and the three displacements in metres."""
FORCE = Layout(('time_s', 'mesh_force_n', 'bearing_force_1_n', 'bearing_force_2_n',
                'load_factor'), ('s', 'N', 'N', 'N', '1'))
"""/gear/force: mesh force (elastic + mesh damping), bearing forces; load factor = mesh force /
mean force."""
LLE = Layout(('t', 'lle1', 'lle2', 'lle_mesh'), ('1', '1/t', '1/t', '1/t'))
"""/gear/lle: one row per window (t = the window's end); exponents per unit of nondimensional
time (multiply by omega_n for 1/s)."""
RESIDUAL = Layout(('t', 'residual', 'residual_rel'), ('1', 'b_c', '1'))
"""/gear/residual: one row per period, max |z_pred - z| in b_c and relative to the window's z5
range."""
SERIES = Layout(('t', 'z5', 'cycle'), ('1', 'b_c', 'cycle'))
"""The monitor's data mode: nondimensional time, z5 = p / b_c (measured), forcing cycle."""

BATCH_LAYOUTS = {STATE_TOPIC: STATE, POINCARE_TOPIC: STATE, DISPLACEMENT_TOPIC: DISPLACEMENT,
                 FORCE_TOPIC: FORCE, LLE_TOPIC: LLE, RESIDUAL_TOPIC: RESIDUAL}
"""Batch topic -> layout: what a reader checks a received batch against."""

BATCH_TYPE = 'std_msgs/msg/Float64MultiArray'
TOPIC_TYPES = {**{t: BATCH_TYPE for t in BATCH_LAYOUTS},
               PARAMS_TOPIC: 'std_msgs/msg/String',
               REGIME_TOPIC: 'diagnostic_msgs/msg/DiagnosticStatus',
               JOINT_STATE_TOPIC: 'sensor_msgs/msg/JointState',
               DIAGNOSTICS_TOPIC: 'diagnostic_msgs/msg/DiagnosticArray',
               CLOCK_TOPIC: 'rosgraph_msgs/msg/Clock'}
"""The message type each topic carries: readers skip a recorded topic of another type."""


def resolve(name, namespace='/'):
    """
    Return the absolute topic of ``name`` in ``namespace`` (absolute names stay as they are).

    >>> resolve(STATE_TOPIC), resolve(STATE_TOPIC, '/left')
    ('/gear/state', '/left/gear/state')
    """
    if name.startswith('/'):
        return name
    namespace = '/' + namespace.strip('/')
    return (namespace.rstrip('/') + '/' + name) if namespace != '/' else '/' + name


def stream_name(topic, namespace='/'):
    """
    Return the stream name (``gear/state``) of a resolved ``topic`` in ``namespace``, or None.

    The inverse of ``resolve`` for the readers of a recording: ``/left/gear/state`` in ``/left``
    is ``gear/state``; absolute streams (/diagnostics) are returned as they are.
    """
    if topic in (DIAGNOSTICS_TOPIC, CLOCK_TOPIC):
        return topic
    prefix = resolve('', namespace)
    return topic[len(prefix):] if topic.startswith(prefix) else None


def status_name(node_name, task):
    """
    Return the diagnostic status name ``"<node>: <task>"`` from a fully qualified node name.

    The leading slash is dropped, as diagnostic_updater does: ``/left/gear_sim`` gives
    ``left/gear_sim: simulation``.
    """
    return f'{node_name.lstrip("/")}: {task}'

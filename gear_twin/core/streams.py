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

from __future__ import annotations

from dataclasses import dataclass
import json
import math
from typing import Any, Iterator, Optional, Sequence

import numpy as np

from .params import STATE_NAMES, GearParams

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
        object.__setattr__(self, '_index', {c: i for i, c in enumerate(self.channels)})

    def __getitem__(self, name: str) -> int:
        """Return the column index of channel ``name`` (KeyError names the channel)."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f'no channel {name!r} in {",".join(self.channels)}') from None

    def __len__(self) -> int:
        return len(self.channels)

    def __iter__(self) -> Iterator[str]:
        return iter(self.channels)

    def take(self, channels: Sequence[str], rows: np.ndarray) -> np.ndarray:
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


MAX_STEPS_PER_PERIOD = MAX_SAMPLES_PER_PERIOD = 8192
"""Bounds of the sim's steps_per_period and samples_per_period, checked by every reader."""
DATA_MODE_SAMPLES_DIVISOR = 4
"""Data mode's delay coordinate is a quarter period: samples_per_period must be a multiple."""


def positive_int_field(info: dict, name: str, high: int) -> int:
    """Return ``info[name]`` if it is an integer in [1, ``high``]; ValueError names it."""
    value = info.get(name)
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
        raise ValueError(f'{name} must be an integer in [1, {high}], got {value!r}')
    return value


def finite_field(info: dict, name: str, default: Optional[float] = None,
                 positive: bool = False) -> float:
    """Return ``info[name]`` (or ``default``) as a finite (positive) float; ValueError names it."""
    value = info.get(name, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or (positive and not value > 0):
        raise ValueError(f'{name} must be a finite{" positive" if positive else ""} number, '
                         f'got {value!r}')
    return float(value)


def parse_params(text: str, mode: str = 'twin') -> dict[str, Any]:
    """
    Return the /gear/params JSON ``text`` as a dict checked for ``mode``; ValueError says why.

    The one check of a parameter announcement, for the live monitor and the offline
    re-analysis alike; ``info['model']`` holds the GearParams.

    Checked: a JSON object; ``params`` valid GearParams; ``steps_per_period`` and
    ``samples_per_period`` integers in the sim's ranges, the second dividing the first (and a
    multiple of 4 in data mode); ``epoch`` an integer or absent; ``since_cycle`` finite;
    in data mode ``omega_n_rad_s`` and ``b_c_m`` finite and positive.
    """
    try:
        info = json.loads(text)
    except ValueError as exc:
        raise ValueError(f'not JSON: {exc}') from None
    if not isinstance(info, dict):
        raise ValueError(f'not a JSON object: {type(info).__name__}')
    if 'params' not in info:
        raise ValueError("no 'params'")
    info['model'] = GearParams.from_dict(info['params'])
    steps = positive_int_field(info, 'steps_per_period', MAX_STEPS_PER_PERIOD)
    spp = positive_int_field(info, 'samples_per_period', MAX_SAMPLES_PER_PERIOD)
    if steps % spp:
        raise ValueError(f'samples_per_period {spp} does not divide steps_per_period {steps}')
    if mode == 'data':
        if spp % DATA_MODE_SAMPLES_DIVISOR:
            raise ValueError(f'data mode needs samples_per_period divisible by '
                             f'{DATA_MODE_SAMPLES_DIVISOR}, got {spp}')
        finite_field(info, 'omega_n_rad_s', positive=True)
        finite_field(info, 'b_c_m', positive=True)
    epoch = info.get('epoch')
    if epoch is not None and (isinstance(epoch, bool) or not isinstance(epoch, int)):
        raise ValueError(f'epoch must be an integer, got {epoch!r}')
    info['since_cycle'] = finite_field(info, 'since_cycle', 0.0)
    return info


def resolve(name: str, namespace: str = '/') -> str:
    """
    Return the absolute topic of ``name`` in ``namespace`` (absolute names stay as they are).

    >>> resolve(STATE_TOPIC), resolve(STATE_TOPIC, '/left')
    ('/gear/state', '/left/gear/state')
    """
    if name.startswith('/'):
        return name
    namespace = '/' + namespace.strip('/')
    return (namespace.rstrip('/') + '/' + name) if namespace != '/' else '/' + name


def stream_name(topic: str, namespace: str = '/') -> Optional[str]:
    """
    Return the stream name (``gear/state``) of a resolved ``topic`` in ``namespace``, or None.

    The inverse of ``resolve`` for the readers of a recording: ``/left/gear/state`` in ``/left``
    is ``gear/state``; absolute streams (/diagnostics) are returned as they are.
    """
    if topic in (DIAGNOSTICS_TOPIC, CLOCK_TOPIC):
        return topic
    prefix = resolve('', namespace)
    return topic[len(prefix):] if topic.startswith(prefix) else None


def status_name(node_name: str, task: str) -> str:
    """
    Return the diagnostic status name ``"<node>: <task>"`` from a fully qualified node name.

    The leading slash is dropped, as diagnostic_updater does: ``/left/gear_sim`` gives
    ``left/gear_sim: simulation``.
    """
    return f'{node_name.lstrip("/")}: {task}'

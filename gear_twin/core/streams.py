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

from dataclasses import dataclass, fields
import json
import math
import re
from typing import Any, Iterator, Mapping, Optional, Sequence

import numpy as np

from .geometry import MEASURED_CHANNELS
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
MEASURED_REGIME_TOPIC = 'gear/measured_regime'
"""The monitor's model-free regime of a measured asset channel (``core.measured_window``):
DiagnosticStatus per window, as /gear/regime, with its own ``sequence``."""
DIAGNOSTICS_TOPIC = '/diagnostics'
CLOCK_TOPIC = '/clock'
TOPIC_PREFIX = 'gear/'
"""Every gear_twin topic but /diagnostics and /clock lives under ``<namespace>/gear/``."""

SIM_TASK = 'simulation'
"""The sim's diagnostic task: status name ``<node>: simulation``."""
REGIME_TASK = 'regime'
"""The monitor's diagnostic task: status name ``<node>: regime`` (on /gear/regime too)."""
STABILITY_TASK = 'stability'
"""The monitor's early-warning task: ``<node>: stability`` (``core.floquet``)."""
MEASURED_REGIME_TASK = 'measured regime'
"""The monitor's model-free regime of the asset's data: ``<node>: measured regime``."""
REGIME_MISMATCH_TASK = 'regime mismatch'
"""The data's regime against the twin's: ``<node>: regime mismatch``."""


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
        naming it. A batch laid out in this order already is returned as it is (no copy).
        """
        if tuple(channels) == self.channels:
            return rows
        missing = [c for c in self.channels if c not in channels]
        if missing:
            raise ValueError(f'batch lacks channel(s) {",".join(missing)} '
                             f'(has {",".join(channels)})')
        return rows[:, [list(channels).index(c) for c in self.channels]]

    def columns(self, channels: Sequence[str], rows: np.ndarray,
                *names: str) -> tuple[Optional[np.ndarray], ...]:
        """
        Return the columns of ``rows`` (laid out as ``channels``) holding channels ``names``.

        Each an array (n,), one per name, None where the batch lacks the channel (a viewer
        shows what there is); a name that is not a channel of this layout raises KeyError.
        """
        for name in names:
            self[name]
        where = {c: i for i, c in enumerate(channels)}
        return tuple(rows[:, where[n]] if n in where else None for n in names)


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
               MEASURED_REGIME_TOPIC: 'diagnostic_msgs/msg/DiagnosticStatus',
               JOINT_STATE_TOPIC: 'sensor_msgs/msg/JointState',
               DIAGNOSTICS_TOPIC: 'diagnostic_msgs/msg/DiagnosticArray',
               CLOCK_TOPIC: 'rosgraph_msgs/msg/Clock'}
"""The message type each topic carries: readers skip a recorded topic of another type."""


# -- The asset interface: what a rig (or ``gear_twin.asset``'s emulator) publishes ------------
#
# Physical units only; the twin converts with ``geometry`` (omega_from_shaft_speed,
# mean_force_from_torque, measured_channels). Times: ``time_s`` is the asset's time in s since
# its start (simulated s for the emulator; ``time_origin`` on ASSET_INFO_TOPIC is the ROS time
# of time_s = 0); header stamps are time_origin + time_s of the sample (the asset's clock: at
# time_scale 1 the ROS clock).

ASSET_PREFIX = 'asset/'
"""Every asset topic lives under ``<namespace>/asset/`` (the twin's namespace)."""
ASSET_JOINT_STATE_TOPIC = 'asset/joint_states'
"""sensor_msgs/JointState of the driving shaft (joint ``ASSET_JOINT``): position = shaft angle
(rad, unwrapped, 0 at the tachometer's mark), velocity = shaft speed (rad/s, > 0), effort = load
torque on the driving shaft (N m); the form ros2_control's joint_state_broadcaster and encoder
drivers publish."""
ASSET_VIBRATION_TOPIC = 'asset/vibration'
"""Batches (``ASSET_VIBRATION``): the measured channels, one row per sample at the asset's
sample rate (``sample_rate_hz`` on ASSET_INFO_TOPIC), each row with its own time."""
ASSET_IMU_TOPICS = ('asset/bearing_1/imu', 'asset/bearing_2/imu')
"""Per-sample sensor_msgs/Imu of the accelerometers on bearing 1 and 2 (one driver, one topic
each): linear_acceleration.x = the transverse acceleration (``ASSET_IMU_CHANNELS``, m/s^2,
gravity removed), y = z = 0; no orientation or angular velocity (their covariance[0] = -1);
linear_acceleration_covariance[0] = the noise variance (m^2/s^4)."""
ASSET_IMU_CHANNELS = dict(zip(ASSET_IMU_TOPICS, MEASURED_CHANNELS[:2]))
"""Imu topic -> the vibration channel its linear_acceleration.x carries."""
ASSET_TACH_TOPIC = 'asset/tach'
"""sensor_msgs/TimeReference, one per revolution of the driving shaft: ``time_ref`` = the time
the shaft angle passed 2 pi k (time_origin + time_s), ``source`` = ``ASSET_JOINT``; the type GPS
drivers publish pulse-per-second times in."""
ASSET_TRUE_STATE_TOPIC = 'asset/true_state'
"""Batches (``ASSET_TRUE_STATE``): the emulator's true state, for tests only (no rig has it)."""
ASSET_INFO_TOPIC = 'asset/info'
"""std_msgs/String JSON, transient_local: the asset's data sheet (``sample_rate_hz``;
``channels``: the measured channels, ``MEASURED_CHANNELS``; ``units`` and ``noise_std`` (the
noise's standard deviation, 0 without noise) as lists in that order; ``joint``, ``teeth_1``,
``teeth_2``, ``base_radius_1_m``, ``base_radius_2_m``, ``time_scale``, ``imu``;
``time_origin`` = [sec, nanosec], the ROS time of time_s = 0)."""
ASSET_JOINT = 'shaft_1'
"""The JointState name of the driving shaft (gear 1's)."""
ASSET_TASK = 'emulation'
"""The asset emulator's diagnostic task: status name ``<node>: emulation``."""

ASSET_VIBRATION = Layout(('time_s',) + MEASURED_CHANNELS, ('s', 'm/s^2', 'm/s^2', 'm'))
"""/asset/vibration: the asset's time and the measured channels (``geometry.MEASURED_CHANNELS``
defines each: which quantity, which scale)."""
ASSET_TRUE_STATE = Layout(('time_s', 't') + STATE_NAMES + ('omega', 'phase', 'backlash', 'f_m'),
                          ('s', '1') + ('1',) * 6 + ('1', 'rad', '1', '1'))
"""/asset/true_state, at the vibration samples: the asset's time (s), t = omega_n time_s, the
true z1..z6 (b_c, per unit t), omega, the forcing phase (rad, unwrapped: the integral of omega
over t), the hidden backlash b / b_c and the mean force f_m, all nondimensional."""

ASSET_BATCH_LAYOUTS = {ASSET_VIBRATION_TOPIC: ASSET_VIBRATION,
                       ASSET_TRUE_STATE_TOPIC: ASSET_TRUE_STATE}
"""Asset batch topic -> layout."""
ASSET_TOPIC_TYPES = {**{t: BATCH_TYPE for t in ASSET_BATCH_LAYOUTS},
                     **{t: 'sensor_msgs/msg/Imu' for t in ASSET_IMU_TOPICS},
                     ASSET_JOINT_STATE_TOPIC: 'sensor_msgs/msg/JointState',
                     ASSET_TACH_TOPIC: 'sensor_msgs/msg/TimeReference',
                     ASSET_INFO_TOPIC: 'std_msgs/msg/String'}
"""The message type of each asset topic (kept apart from ``TOPIC_TYPES``, the twin's own)."""

# -- The observer: the twin of an asset (``core.asset_observer``, ``nodes.observer``) ---------

OBSERVER_TOPIC = 'gear/observer'
"""Batches (``OBSERVER``): one row per vibration sample the observer took. The estimate itself
also goes out as the twin's own /gear/state (on the regular phase grid) and /gear/params, so
the monitor analyses an observed asset as it does the sim."""
OBSERVER_TASK = 'observer'
"""The observer's diagnostic task: status name ``<node>: observer``."""
OBSERVER = Layout(
    ('t', 'cycle') + STATE_NAMES + ('backlash',)
    + tuple(f'var_{n}' for n in STATE_NAMES + ('backlash',))
    + tuple(f'innovation_{c}' for c in MEASURED_CHANNELS)
    + ('nis', 'nis_sum', 'nis_dof', 'p_value'),
    ('1', 'cycle') + ('1',) * 7 + ('1',) * 7 + ('1',) * len(MEASURED_CHANNELS)
    + ('1', '1', '1', '1'))
"""/gear/observer, all nondimensional: t and the forcing cycle of the sample, the estimate
z1..z6 and b after the update (b_c, per unit t), its covariance diagonal (var_*), the
innovation of each measured channel (measured minus predicted, over b_c omega_n^2 for the
accelerations and b_c for the transmission error; NaN for a channel not read or not usable),
the sample's normalised innovation squared, the windowed NIS sum with its degrees of freedom
and the chi-square probability of a sum at least that large (the model-mismatch test)."""


NONE_VALUE = 'none'
"""How an absent value is written in a status's key-value pairs."""


@dataclass
class RegimeStatus:
    """
    The key-value pairs of the monitor's regime status (/gear/regime and /diagnostics).

    The field names are the keys. Always present: ``regime`` (the alert after hysteresis,
    'undecided' before one), ``mode`` ('twin' or 'data'), ``settling`` (the plant may still be
    in a transient: the first windows after a window reset or a parameter change),
    ``rejected_messages``, ``windows`` (analysed so far), ``windows_since_reset``,
    ``window_resets``, ``stream_start`` (section cycle where the tangent vectors last started),
    ``publishers`` (publishers of the analysed batch topic), ``sequence`` (the status's number on
    /gear/regime: 1, 2, ... from the node's start, so a gap says a status was lost; the
    /diagnostics copy carries the last one published), ``stream_breaks`` (window resets
    because the received stream was not continuous), ``params_rejected`` (why the last
    /gear/params was rejected; absent once a valid one followed). Of the last window (absent before
    one): ``window_regime``, ``period``, ``lle``, ``lle2``, ``lle_mesh`` (per unit t),
    ``zero_one``, ``confidence``, ``window`` (periods), ``t_start``, ``t_end`` (nondimensional,
    written exactly: a replay matches windows by them), ``residual_max`` (b_c), ``reason``. Of
    the parameters (absent before /gear/params): ``omega``, ``backlash`` (nondimensional),
    ``epoch``.
    """

    regime: Optional[str] = None
    mode: Optional[str] = None
    settling: Optional[bool] = None
    rejected_messages: Optional[int] = None
    windows: Optional[int] = None
    windows_since_reset: Optional[int] = None
    window_resets: Optional[int] = None
    stream_start: Optional[int] = None
    publishers: Optional[int] = None
    sequence: Optional[int] = None
    stream_breaks: Optional[int] = None
    params_rejected: Optional[str] = None
    window_regime: Optional[str] = None
    period: Optional[int] = None
    lle: Optional[float] = None
    lle2: Optional[float] = None
    lle_mesh: Optional[float] = None
    zero_one: Optional[float] = None
    confidence: Optional[float] = None
    window: Optional[int] = None
    t_start: Optional[float] = None
    t_end: Optional[float] = None
    residual_max: Optional[float] = None
    reason: Optional[str] = None
    omega: Optional[float] = None
    backlash: Optional[float] = None
    epoch: Optional[int] = None

    ALWAYS = ('regime', 'mode', 'settling', 'rejected_messages', 'windows',
              'windows_since_reset', 'window_resets', 'stream_start', 'publishers',
              'sequence', 'stream_breaks')
    """The keys written even when their value is absent (as NONE_VALUE)."""
    EXACT = ('t_start', 't_end')
    """Floats written with every digit (``repr``); the others with 6 significant digits."""

    def to_values(self) -> dict[str, str]:
        """Return the key-value pairs as text: None as NONE_VALUE, absent groups left out."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                if f.name in self.ALWAYS:
                    out[f.name] = NONE_VALUE
                continue
            if isinstance(value, float) and f.name in self.EXACT:
                out[f.name] = repr(float(value))
            elif isinstance(value, float):
                out[f.name] = f'{value:.6g}' if math.isfinite(value) else str(value)
            else:
                out[f.name] = str(value)
        return out

    @classmethod
    def from_values(cls, values: Mapping[str, str]) -> RegimeStatus:
        """
        Read key-value pairs (key -> text) back; missing keys and NONE_VALUE give None.

        Unknown keys are ignored; a value that does not read as its field's type raises
        ValueError naming the key.
        """
        kwargs = {}
        for f in fields(cls):
            text = values.get(f.name)
            if text is None or text == NONE_VALUE:
                continue
            kind = f.type.replace('Optional[', '').rstrip(']')
            try:
                if kind == 'bool':
                    if text not in ('True', 'False'):
                        raise ValueError(text)
                    kwargs[f.name] = text == 'True'
                elif kind == 'int':
                    kwargs[f.name] = int(text)
                elif kind == 'float':
                    kwargs[f.name] = float(text)
                else:
                    kwargs[f.name] = str(text)
            except ValueError:
                raise ValueError(f'status value {f.name}={text!r} is not a {kind}') from None
        return cls(**kwargs)

    @classmethod
    def from_message(cls, status: Any) -> RegimeStatus:
        """Read a DiagnosticStatus (anything with ``values`` of ``key`` / ``value``)."""
        return cls.from_values({kv.key: kv.value for kv in status.values})


MAX_STEPS_PER_PERIOD = MAX_SAMPLES_PER_PERIOD = 8192
"""Bounds of the sim's steps_per_period and samples_per_period, checked by every reader."""
MAX_BATCH_BYTES = 8 * 2 ** 20
"""Default bound of a serialized batch a monitor or viewer reads (bytes): about 100 000
/gear/state rows; the sim at time_scale 1 with 32 samples per period and 50 batches a second
sends about 2 800. A larger batch is skipped before it is decoded."""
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


MAX_PARAMS_CHARS = 65536
"""Longest /gear/params text read (the sim's announcements hold about 1.5 kB)."""
MAX_JSON_DEPTH = 16
"""Deepest nesting of arrays and objects read in a /gear/params text (the sim's: 3)."""
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def load_json_object(text: str, max_chars: int = MAX_PARAMS_CHARS,
                     max_depth: int = MAX_JSON_DEPTH) -> dict[str, Any]:
    """
    Return the JSON object in ``text``; ValueError says why not (size, depth, syntax, type).

    The size and the nesting depth are checked before parsing: the json module has no depth
    bound and recurses, so a deeply nested text from any node would raise RecursionError.
    """
    if not isinstance(text, str):
        raise ValueError(f'not a JSON text: {type(text).__name__}')
    if len(text) > max_chars:
        raise ValueError(f'JSON text of {len(text)} characters, more than the '
                         f'{max_chars} read')
    bare = _JSON_STRING.sub('""', text)          # brackets inside strings do not nest
    depth = deepest = 0
    for piece in re.findall(r'[\[{\]}]+', bare):
        for ch in piece:
            depth += 1 if ch in '[{' else -1
            deepest = max(deepest, depth)
        if deepest > max_depth:
            raise ValueError(f'JSON nested deeper than {max_depth} levels')
    try:
        info = json.loads(text)
    except ValueError as exc:
        raise ValueError(f'not JSON: {exc}') from None
    if not isinstance(info, dict):
        raise ValueError(f'not a JSON object: {type(info).__name__}')
    return info


@dataclass(frozen=True)
class ParamsHeader:
    """
    What a viewer shows of a /gear/params announcement; each field None when absent or invalid.

    ``omega_n_rad_s``: the natural frequency (rad/s) dividing nondimensional time;
    ``samples_per_period``: samples per forcing period; ``epoch``: the parameter epoch;
    ``omega``, ``backlash``: nondimensional; ``mesh_frequency_hz``: in Hz.
    """

    omega_n_rad_s: Optional[float] = None
    samples_per_period: Optional[int] = None
    epoch: Optional[int] = None
    omega: Optional[float] = None
    backlash: Optional[float] = None
    mesh_frequency_hz: Optional[float] = None

    @classmethod
    def from_text(cls, text: str) -> ParamsHeader:
        """Read the header of a /gear/params text (``load_json_object``; ValueError if none)."""
        info = load_json_object(text)
        params = info.get('params') if isinstance(info.get('params'), dict) else {}

        def number(d, name, positive=False):
            try:
                return finite_field(d, name, positive=positive)
            except ValueError:
                return None

        def integer(d, name, high):
            try:
                return positive_int_field(d, name, high)
            except ValueError:
                return None
        epoch = info.get('epoch')
        return cls(number(info, 'omega_n_rad_s', True),
                   integer(info, 'samples_per_period', MAX_SAMPLES_PER_PERIOD),
                   epoch if isinstance(epoch, int) and not isinstance(epoch, bool) else None,
                   number(params, 'omega'), number(params, 'backlash'),
                   number(info, 'mesh_frequency_hz'))


def parse_params(text: str, mode: str = 'twin') -> dict[str, Any]:
    """
    Return the /gear/params JSON ``text`` as a dict checked for ``mode``; ValueError says why.

    The one check of a parameter announcement, for the live monitor and the offline
    re-analysis alike; ``info['model']`` holds the GearParams.

    Checked: a JSON object of bounded size and depth (``load_json_object``); ``params`` a
    complete, valid GearParams; ``steps_per_period`` and
    ``samples_per_period`` integers in the sim's ranges, the second dividing the first (and a
    multiple of 4 in data mode); ``epoch`` an integer or absent; ``since_cycle`` finite;
    in data mode ``omega_n_rad_s`` and ``b_c_m`` finite and positive.
    """
    info = load_json_object(text)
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


def remap_rule(text: str) -> tuple[str, str]:
    """
    Parse one topic remapping ``FROM:=TO`` (the ROS command-line form) into ``(FROM, TO)``.

    Raises ValueError naming the text when either side is empty or ``:=`` is missing.

    >>> remap_rule('/plant/state:=/gear/state')
    ('/plant/state', '/gear/state')
    """
    src, sep, dst = text.partition(':=')
    if not sep or not src or not dst:
        raise ValueError(f'a remapping takes FROM:=TO, got {text!r}')
    return src, dst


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

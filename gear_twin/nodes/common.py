"""
Plumbing shared by the gear_twin nodes: parameter descriptors, batch messages, QoS, ``main``.

Batch messages (encode / decode) live in ``gear_twin.io.batch``; re-exported here.
"""

import math
import sys

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..core.params import GearParams
from ..io.batch import batch_message, read_batch  # noqa: F401 (the nodes' batch API)

BATCH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""Sample batches: reliable, so a receiver sees gaps only when it falls 50 messages behind."""
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Latest-value topics (/gear/params, /gear/regime): late subscribers get the last message."""
DIAGNOSTICS_QOS = QoSProfile(depth=10)

LEVEL_NAMES = {DiagnosticStatus.OK: 'OK', DiagnosticStatus.WARN: 'WARN',
               DiagnosticStatus.ERROR: 'ERROR', DiagnosticStatus.STALE: 'STALE'}

# name -> (description, (from, to) or None). All nondimensional (units of b_c, t = omega_n tau).
MODEL_PARAMETERS = {
    'omega': ('forcing (mesh) frequency / omega_n, nondimensional', (0.01, 20.0)),
    'backlash': ('half backlash b / b_c', (0.0, 10.0)),
    'clearance_1': ('half radial bearing clearance of gear 1, b_1 / b_c', (0.0, 10.0)),
    'clearance_2': ('half radial bearing clearance of gear 2, b_2 / b_c', (0.0, 10.0)),
    'bearing_clearances': ('true: bearing restoring forces with dead zones b_1, b_2; '
                           'false: linear bearings', None),
    'zeta11': ('damping ratio of bearing 1', (0.0, 1.0)),
    'zeta22': ('damping ratio of bearing 2', (0.0, 1.0)),
    'zeta13': ('mesh damping coupling into gear 1', (-1.0, 1.0)),
    'zeta23': ('mesh damping coupling into gear 2', (-1.0, 1.0)),
    'zeta33': ('mesh damping ratio', (0.0, 1.0)),
    'k11': ('bearing stiffness of gear 1 (per m_1 omega_n^2)', (0.0, 1000.0)),
    'k22': ('bearing stiffness of gear 2 (per m_2 omega_n^2)', (0.0, 1000.0)),
    'k13': ('mesh stiffness seen by gear 1 (k33 m_c / m_1)', (0.0, 1000.0)),
    'k23': ('mesh stiffness seen by gear 2 (k33 m_c / m_2)', (0.0, 1000.0)),
    'k33': ('mean mesh stiffness (per m_c omega_n^2); also sets omega_n from the geometry',
            (0.01, 1000.0)),
    'f_m': ('mean transmitted force f_m (per m_c b_c omega_n^2)', (-100.0, 100.0)),
    'f_b1': ('static bearing force on gear 1', (-100.0, 100.0)),
    'f_b2': ('static bearing force on gear 2', (-100.0, 100.0)),
    'f_at': ('load fluctuation amplitude: F(t) includes f_at omega^2 sin(omega t)',
             (-100.0, 100.0)),
    'epsilon': ('static transmission error amplitude e(t) = epsilon cos(omega t), / b_c',
                (-100.0, 100.0)),
    'stiffness_harmonics': ('mesh stiffness variation g(t) = 1 + sum a_r cos(r omega t + phi_r) '
                            'as a flat list [a_1, phi_1, a_2, phi_2, ...] (phases in rad)', None),
}
assert set(MODEL_PARAMETERS) == set(GearParams.__dataclass_fields__)


def descriptor(description, value_range=None, integer_range=None, read_only=False):
    """Build a ParameterDescriptor with an optional inclusive float or integer range."""
    d = ParameterDescriptor(description=description, read_only=read_only)
    if value_range is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(value_range[0]),
                                                     to_value=float(value_range[1]), step=0.0)]
    if integer_range is not None:
        d.integer_range = [IntegerRange(from_value=int(integer_range[0]),
                                        to_value=int(integer_range[1]), step=1)]
    return d


def ros_value(params, name):
    """Return a GearParams field as a ROS parameter value (harmonics flattened)."""
    value = getattr(params, name)
    if name == 'stiffness_harmonics':
        return [float(x) for pair in value for x in pair]
    if name == 'bearing_clearances':
        return bool(value)
    return float(value)


def model_value(name, value):
    """Convert a ROS parameter value to a GearParams field value (ValueError: malformed)."""
    if name == 'stiffness_harmonics':
        flat = [float(x) for x in value]
        if len(flat) % 2:
            raise ValueError('stiffness_harmonics must hold (amplitude, phase) pairs: '
                             f'an even number of values, got {len(flat)}')
        return tuple(zip(flat[0::2], flat[1::2]))
    return value


def params_from_dict(d):
    """Rebuild GearParams from its ``as_dict`` form (as carried in /gear/params)."""
    d = dict(d)
    d['stiffness_harmonics'] = tuple(tuple(p) for p in d.get('stiffness_harmonics', ()))
    return GearParams(**d)


def key_values(values):
    """Convert a dict to KeyValues (floats with 6 significant digits, None as 'none')."""
    out = []
    for k, v in values.items():
        if v is None:
            s = 'none'
        elif isinstance(v, float):
            s = f'{v:.6g}' if math.isfinite(v) else str(v)
        else:
            s = str(v)
        out.append(KeyValue(key=str(k), value=s))
    return out


def status(name, level, message, values, hardware_id='gear_twin'):
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=key_values(values))


def run(node_factory, args=None):
    """Run a node (the nodes' ``main``): SIGINT / SIGTERM end it with exit code 0."""
    import numba
    import rclpy
    from rclpy.executors import ExternalShutdownException

    # Single-lane steppers gain nothing from threads, and a parallel region waits for a worker
    # thread that a busy machine may not schedule for milliseconds.
    numba.set_num_threads(1)
    from rclpy.exceptions import ParameterException

    rclpy.init(args=args)
    node = None
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterException, ValueError) as exc:
        if node is not None:
            raise
        # A bad parameter override or configuration at start-up: one line, no traceback.
        print(f'{node_factory.__name__}: cannot start: {exc}', file=sys.stderr)
        return 2
    except Exception:
        if rclpy.ok():
            raise
        # SIGTERM while the node was being built: the context is gone, the exit is clean.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0

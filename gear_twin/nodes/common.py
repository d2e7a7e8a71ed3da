"""
Plumbing shared by the gear_twin nodes: parameter descriptors, batch messages, QoS, ``main``.

Batch messages (encode / decode) live in ``gear_twin.io.batch``; re-exported here.
"""

import math
import sys

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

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

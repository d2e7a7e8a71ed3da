"""
Plumbing shared by the gear_twin nodes: parameter descriptors, batch messages, QoS, statuses.

The process side of an executable (signals, start-up errors, spinning) is ``runtime``.

Batch messages (encode / decode) live in ``gear_twin.io.batch``; re-exported here.
"""

from __future__ import annotations

import math
import re
import time
from typing import TYPE_CHECKING, Any, Callable, Mapping, Optional

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..io.batch import batch_message, read_batch  # noqa: F401 (the nodes' batch API)

if TYPE_CHECKING:
    from rclpy.impl.rcutils_logger import RcutilsLogger

    from ..core.params import GearParams

BATCH_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""Sample batches: reliable, so a receiver sees gaps only when it falls 50 messages behind."""
SAMPLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The sim's sample streams as published: BATCH_QOS, and a subscriber that asks for
transient_local and joins late (discovery takes seconds) still gets the last 50 batches. A
recorder adopts the offered QoS, so it records the stream from the sim's first published batch
even when the monitor matched first, and the replay can start where the monitor started (the
window exponents carry their tangent vectors along the stream: ``offline.reanalyse``). Volatile
subscribers (BATCH_QOS: the monitor, viz, the probe, any node) are compatible and get no
history."""
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""/gear/params: a late subscriber gets the last message (a new one starts a new epoch)."""
REGIME_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""/gear/regime: a late subscriber gets up to the last 10 statuses (its own depth decides: 1 =
the latest), and a subscriber that falls behind a burst of statuses loses none of the last 10
(with depth 1 the writer replaced a status not yet acknowledged, and DDS reported it lost)."""
DIAGNOSTICS_QOS = QoSProfile(depth=10)

LEVEL_NAMES = {DiagnosticStatus.OK: 'OK', DiagnosticStatus.WARN: 'WARN',
               DiagnosticStatus.ERROR: 'ERROR', DiagnosticStatus.STALE: 'STALE'}


def descriptor(description: str, value_range: Optional[tuple[float, float]] = None,
               integer_range: Optional[tuple[int, int]] = None,
               read_only: bool = False) -> ParameterDescriptor:
    """Build a ParameterDescriptor with an optional inclusive float or integer range."""
    d = ParameterDescriptor(description=description, read_only=read_only)
    if value_range is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(value_range[0]),
                                                     to_value=float(value_range[1]), step=0.0)]
    if integer_range is not None:
        d.integer_range = [IntegerRange(from_value=int(integer_range[0]),
                                        to_value=int(integer_range[1]), step=1)]
    return d


def ros_value(params: GearParams, name: str) -> Any:
    """Return a GearParams field as a ROS parameter value (harmonics flattened)."""
    value = getattr(params, name)
    if name == 'stiffness_harmonics':
        return [float(x) for pair in value for x in pair]
    if name == 'bearing_clearances':
        return bool(value)
    return float(value)


def model_value(name: str, value: Any) -> Any:
    """Convert a ROS parameter value to a GearParams field value (ValueError: malformed)."""
    if name == 'stiffness_harmonics':
        flat = [float(x) for x in value]
        if len(flat) % 2:
            raise ValueError('stiffness_harmonics must hold (amplitude, phase) pairs: '
                             f'an even number of values, got {len(flat)}')
        return tuple(zip(flat[0::2], flat[1::2]))
    return value


def key_values(values: Mapping[Any, Any]) -> list[KeyValue]:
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


class RateLimitedLog:
    """
    Log each kind of event at most once per ``interval_s``; the next line counts the rest.

    For input a node rejects (a malformed message from any node on the domain can arrive at
    any rate): every kind is reported, none floods the log.
    """

    def __init__(self, logger: RcutilsLogger, interval_s: float = 5.0):
        self._logger, self._interval = logger, interval_s
        self._last = {}          # kind -> [monotonic time of the last line, suppressed count]
        self.counts = {}         # kind -> events seen

    @staticmethod
    def kind_of(where: str, exc: BaseException) -> str:
        """Return a kind for ``exc`` at ``where``: its message with numbers and quotes masked."""
        return where + ':' + re.sub(r"[-+]?\d[\w.+-]*|'[^']*'|\"[^\"]*\"", '#', str(exc))[:60]

    def __call__(self, kind: str, text: str, level: str = 'warning') -> None:
        now = time.monotonic()
        self.counts[kind] = self.counts.get(kind, 0) + 1
        entry = self._last.get(kind)
        if entry is not None and now - entry[0] < self._interval:
            entry[1] += 1
            return
        more = f' ({entry[1]} more like it in the last {now - entry[0]:.0f} s)' \
            if entry is not None and entry[1] else ''
        text += more
        # One call site per severity: rclpy refuses a severity change at one call site.
        if level == 'info':
            self._logger.info(text)
        elif level == 'error':
            self._logger.error(text)
        else:
            self._logger.warning(text)
        self._last[kind] = [now, 0]


def status(name: str, level: bytes, message: str, values: Mapping[Any, Any],
           hardware_id: str = 'gear_twin') -> DiagnosticStatus:
    """Build a DiagnosticStatus; ``values`` as ``key_values`` converts them."""
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=key_values(values))


def validated(changes: Mapping[str, Any],
              validators: Mapping[str, Callable[[Mapping[str, Any]], object]]) -> Optional[str]:
    """
    Check a parameter change set; return the reason it must be rejected, or None.

    ``validators`` maps a parameter name to a function of the whole change set (name ->
    value) raising ValueError or TypeError; names with no validator are accepted as
    declared (type and range are checked by rclpy from the descriptor). Non-finite floats and
    empty names are always rejected.
    """
    try:
        for name, v in changes.items():
            if not name:
                raise ValueError('empty parameter name')
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f'{name} must be finite, got {v!r}')
            if isinstance(v, (list, tuple)) and any(
                    isinstance(x, float) and not math.isfinite(x) for x in v):
                raise ValueError(f'{name} must hold finite values, got {list(v)!r}')
        done = set()
        for name in changes:
            check = validators.get(name)
            if check is not None and check not in done:
                done.add(check)
                check(changes)
    except (ValueError, TypeError) as exc:
        return str(exc)
    return None

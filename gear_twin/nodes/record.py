"""
``gear_recorder``: records the gear topics to MCAP, serialized, the way ``ros2 bag record`` does.

Subscriptions take the CDR bytes as they arrive (``raw=True``; nothing is decoded) and hand them
to ``gear_twin.io.bag.McapLogWriter``: log time = this node's clock at arrival, publish
time = the publisher's source timestamp. Topics are discovered every ``discovery_interval_s``;
a topic is subscribed once it has publishers, with their QoS (reliable / transient_local only
when every publisher offers it, as rosbag2 does), so latched topics (/gear/params,
/gear/regime) deliver their last message. SIGINT / SIGTERM close the file (summary, indexes,
metadata.yaml); a kill -9 loses at most the last ``flush_interval_s``.

Parameters (``--ros-args -p name:=value``) and the same as options (``--output PATH`` etc.,
which win over ``-p``):

- ``output`` / ``--output``: ``*.mcap`` = one bare MCAP file; anything else = a rosbag2 directory
  (``metadata.yaml`` + ``<name>_0.mcap``, ...; must not exist or be empty). Default
  ``gear_twin_<YYYY_MM_DD-HH_MM_SS>`` (a directory) in the working directory.
- ``topics`` / ``--topics T ...``: topics to record (absolute names, or relative to the
  recorder's namespace); default (empty): every gear_twin topic of every namespace (a name that
  contains ``/gear/``: ``/gear/state``, ``/left/gear/state`` ...), every asset topic (``/asset/``:
  the measurements of a twinned machine, ``streams.ASSET_TOPIC_TYPES``) plus /diagnostics, as
  they appear.
- ``split_size_mb`` / ``--split-size-mb``: start a new file after this many MB (10^6 bytes);
  0 = never. ``split_duration_s`` / ``--split-duration-s``: after this much log time; 0 = never.
- ``flush_interval_s`` / ``--flush-interval-s``: close the open chunk and flush at least this
  often (default 1.0 s). ``chunk_size_kib``: uncompressed chunk size (768 KiB).
- ``compression``: 'zstd' (default), 'lz4' or 'none' (per chunk).
- ``discovery_interval_s``: how often the graph is searched for new topics (1.0 s; > 0).
- ``queue_depth``: the subscriptions' keep-last depth (default 200; >= 1).
- ``overload_lag_s``: shed the derived streams when every message of an interval arrived this
  late (default 5.0 s; 0 = never shed); see "Overload".
- ``hardware_id``: hardware_id of the /diagnostics status.

Bad values (a non-positive interval, a negative depth or size, a non-finite number) stop the
recorder before it creates any file: one line, exit status 2.

Loss: nothing is lost silently. Every batch stream with a ``cycle`` channel is checked for
continuity topic by topic (``io.bag.losses.Continuity``: a batch must start one sample step
after the last one ended), /gear/params for its ``epoch`` and /gear/regime for its status
``sequence``; DDS message-lost, incompatible-QoS and incompatible-type events are counted where
the middleware reports them. A topic whose continuity is followed counts what its continuity
shows: DDS also reports, as lost, latched history that a publisher replaced while the recorder
was joining (history a late subscriber is not owed); on the other topics DDS's count stands.
A stream topic is recorded with its stream's type (``STREAM_TYPES``) only: a foreign
publisher of another type, seen beside the stream's publisher or before it, does not stop it.

- ``/diagnostics``: ``<namespace>/gear_recorder: recording`` at 1 Hz, and at once when a loss
  is first seen: OK, WARN (messages lost, or streams shed), ERROR (cannot write: the file
  ended at its last good flush and stays readable; the recorder keeps running and counts what
  it could not write). Values: the totals and, per topic, ``<topic>: received / written /
  lost / gaps``, ``write_backlog_bytes`` (taken, not yet flushed), ``receive_lag_s`` (how late
  the least late message of the last interval arrived), ``bytes_written``.
- A warning at most every 5 s while losses grow; the totals on stdout at stop.
- The counts go into the recording (``custom_data`` key ``gear_twin.recorder``: every file's
  rosbag2 metadata record and metadata.yaml); ``io.bag.losses.recorder_counts`` reads them.

Overload: when, for 3 consecutive 1 s intervals, every message on some topic arrived more than
``overload_lag_s`` late (the recorder falls behind its publishers; DDS queues fill and then
drop; a topic's first 10 s, when its latched history arrives, do not count), the recorder
stops subscribing to the derived dense streams, /gear/displacement and
/gear/force of every namespace (``SHED_FIRST``): they are recomputed from /gear/state and
/gear/params (``core.observables``), and a sim skips publishing a stream nobody subscribes.
The section, state, params, regime, exponent and diagnostics streams stay whole as long as the
rest keeps up; a shed stream stays shed until the recorder restarts (the status and the counts
list it). What is lost anyway is counted.
"""

from __future__ import annotations

import math
import sys
import time
from typing import TYPE_CHECKING, Any, Iterable, Mapping, Optional, Sequence

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidHandle, ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..core import streams
from ..io.bag import DEFAULT_CHUNK_SIZE, DEFAULT_FLUSH_INTERVAL_S, McapLogWriter, \
    message_class
from ..io.bag.losses import CONTINUITY_STREAMS, Continuity, COUNTS_KEY, counts_text, \
    TopicCounts
from ..io.bag.rostypes import missing_definitions, require_definitions
from ..io.bag.writer import LogWriteError
from . import common, runtime

if TYPE_CHECKING:
    import argparse

    from rclpy.topic_endpoint_info import TopicEndpointInfo

DEFAULT_MARKERS = ('/' + streams.TOPIC_PREFIX, '/' + streams.ASSET_PREFIX)
"""A topic whose name contains one of these is recorded by default: the twin's and the asset's."""
DEFAULT_TOPICS = (streams.DIAGNOSTICS_TOPIC,)
STREAM_TYPES = {**streams.TOPIC_TYPES, **streams.ASSET_TOPIC_TYPES}
"""The type of every stream the recorder knows by name: the twin's and the asset's."""
NODE_NAME = 'gear_recorder'
RECORDER_TASK = 'recording'
"""The recorder's diagnostic task: status name ``<node>: recording``."""
STATUS_NAME = streams.status_name(NODE_NAME, RECORDER_TASK)
"""The recorder's status under its default name, in the root namespace."""
SHED_FIRST = (streams.DISPLACEMENT_TOPIC, streams.FORCE_TOPIC)
"""Streams given up first under overload: both are functions of gear/state and gear/params."""
DEFAULT_OVERLOAD_LAG_S = 5.0
"""A quarter of what the default queue holds at 10 batches per second (200 / 10 Hz = 20 s)."""
OVERLOAD_INTERVALS = 3
"""Consecutive late 1 s intervals that make an overload (a start-up's burst does not)."""
LAG_GRACE_S = 10.0
"""A topic's lag counts from this long after it was subscribed: a latched or transient_local
history arrives late by design."""
LOSS_LOG_INTERVAL_S = 5.0
DRAIN_FACTOR = 4
"""At a stop, each subscription's queue is taken up to this many times its depth."""


def default_selection(topic: str) -> bool:
    """
    Return whether ``topic`` is recorded by default: the gear and asset topics of every namespace.

    >>> [default_selection(t) for t in ('/gear/state', '/left/gear/state', '/diagnostics',
    ...                                  '/left/asset/vibration', '/rosout', '/gearbox/x')]
    [True, True, True, True, False, False]
    """
    return any(marker in topic for marker in DEFAULT_MARKERS) or topic in DEFAULT_TOPICS


def request_qos(endpoints: Iterable[TopicEndpointInfo], depth: int) -> QoSProfile:
    """Return the subscription QoS that matches every publisher (rosbag2's adaptation rule)."""
    profiles = [e.qos_profile for e in endpoints]
    reliable = bool(profiles) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


class GearRecorder(Node):
    """Record the selected topics to MCAP as they arrive (module docstring)."""

    def __init__(self, overrides: Iterable[Any] = ()):
        super().__init__(NODE_NAME, parameter_overrides=list(overrides))
        self._status_name = streams.status_name(self.get_fully_qualified_name(),
                                                RECORDER_TASK)
        d = ParameterDescriptor
        self.declare_parameter('output', '', d(
            description="'*.mcap': a bare MCAP file; else a rosbag2 directory; '' = "
                        'gear_twin_<date-time> in the working directory', read_only=True))
        # Not read_only in the descriptor, so that an unset value can be made [] below; the
        # on-set callback keeps every parameter read-only after start.
        self.declare_parameter('topics', Parameter.Type.STRING_ARRAY, d(
            description='topics to record; empty = the gear topics of every namespace (names '
                        'containing /gear/) plus /diagnostics; read-only after start'))
        try:
            self.get_parameter('topics')
        except ParameterUninitializedException:
            # Every parameter has a value (ros2 param dump asks for all of them at once).
            self.set_parameters([Parameter('topics', Parameter.Type.STRING_ARRAY, [])])
        self.declare_parameter('split_size_mb', 0.0, d(
            description='new file after this many MB (10^6 bytes); 0 = never', read_only=True))
        self.declare_parameter('split_duration_s', 0.0, d(
            description='new file after this much log time (s); 0 = never', read_only=True))
        self.declare_parameter('flush_interval_s', DEFAULT_FLUSH_INTERVAL_S, d(
            description='close the open chunk and flush the file at least this often (s)',
            read_only=True))
        self.declare_parameter('chunk_size_kib', DEFAULT_CHUNK_SIZE // 1024, d(
            description='uncompressed MCAP chunk size (KiB)', read_only=True))
        self.declare_parameter('compression', 'zstd', d(
            description="chunk compression: 'zstd', 'lz4' or 'none'", read_only=True))
        self.declare_parameter('discovery_interval_s', 1.0, d(
            description='how often the graph is searched for new topics (s)', read_only=True))
        self.declare_parameter('queue_depth', 200, d(
            description='keep-last depth of the recording subscriptions', read_only=True))
        self.declare_parameter('overload_lag_s', DEFAULT_OVERLOAD_LAG_S, d(
            description='shed the derived streams (gear/displacement, gear/force) when every '
                        'message of a 1 s interval arrived this late (s); 0 = never',
            read_only=True))
        self.declare_parameter('hardware_id', 'gear_twin', d(
            description='hardware_id of the /diagnostics status', read_only=True))
        self.add_on_set_parameters_callback(lambda parameters: SetParametersResult(
            successful=False, reason="gear_recorder's parameters are read-only after start"))
        g = lambda name: self.get_parameter(name).value   # noqa: E731
        settings = {name: g(name) for name in (
            'split_size_mb', 'split_duration_s', 'flush_interval_s', 'chunk_size_kib',
            'discovery_interval_s', 'queue_depth', 'overload_lag_s')}
        check_settings(settings)
        self._topics = {self.resolve_topic_name(t) for t in g('topics') if t} or None
        # Without the installed definitions every schema and type hash would be stored empty.
        require_definitions(sorted(set(STREAM_TYPES.values())))
        output = g('output') or time.strftime('gear_twin_%Y_%m_%d-%H_%M_%S')
        flush = settings['flush_interval_s']
        self._depth = int(settings['queue_depth'])
        self._overload_lag_ns = int(settings['overload_lag_s'] * 1e9)
        self._hardware_id = g('hardware_id')
        self._writer = McapLogWriter(
            output, chunk_size=int(settings['chunk_size_kib']) * 1024, flush_interval_s=flush,
            split_size_bytes=int(settings['split_size_mb'] * 1e6),
            split_duration_s=settings['split_duration_s'], compression=g('compression'))
        self._subscriptions_by_topic = {}
        self._counts = {}                  # topic -> TopicCounts
        self._lag_ns = {}                  # topic -> least lag of the interval (ns)
        self._interval_lags = {}           # the same of the last complete interval
        self._overloaded_intervals = 0
        self._subscribed_at = {}           # topic -> monotonic time of its subscription
        self._continuity = Continuity()
        self._events = {'message_lost': 0, 'incompatible_qos': 0, 'incompatible_type': 0}
        self._dds_lost = {}                # topic -> messages DDS reported lost
        self._warned = set()
        self._log = common.RateLimitedLog(self.get_logger(), LOSS_LOG_INTERVAL_S)
        self._reported_lost = 0
        self._diag_pub = self.create_publisher(DiagnosticArray, streams.DIAGNOSTICS_TOPIC,
                                               common.DIAGNOSTICS_QOS)
        self.get_logger().info(f'recording to {self._writer.path}')
        self._discover()
        self.create_timer(settings['discovery_interval_s'], self._discover)
        self.create_timer(max(flush, 0.05), self._flush)
        self.create_timer(1.0, self._on_interval)

    @property
    def writer(self) -> McapLogWriter:
        """Return the McapLogWriter of the recording: its files, counts and error."""
        return self._writer

    def _wanted(self, topic):
        return topic in self._topics if self._topics is not None else default_selection(topic)

    def _stream(self, topic):
        """Return the stream name (``gear/state``) of a recorded topic, or None."""
        for name in STREAM_TYPES:
            if topic == name or topic.endswith('/' + name):
                return name
        return None

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subscriptions_by_topic or not self._wanted(topic) \
                    or self._counts.get(topic, TopicCounts()).shed:
                continue
            stream = self._stream(topic)
            known = STREAM_TYPES.get(stream)
            if known is not None and known not in types:
                # only a foreign publisher so far (discovery order): wait for the stream's own
                self._warn_once(f'{topic} (foreign)', f'{topic} has type(s) {types}, not its '
                                f'stream type {known}: not recorded until a {known} publisher '
                                'appears')
                continue
            if len(types) != 1:
                if known is None:
                    self._warn_once(topic, f'{topic} has several types {types}: not recorded '
                                           f'while they share it')
                    continue
                self._warn_once(topic, f'{topic} has several types {types}: recording its '
                                       f'stream type {known}')
                types = [known]
            endpoints = [e for e in self.get_publishers_info_by_topic(topic)
                         if e.topic_type == types[0]]
            if not endpoints:
                continue       # only subscribers so far: wait for a publisher and its QoS
            try:
                cls = message_class(types[0])
            except (ImportError, ValueError) as exc:
                self._warn_once(topic, f'{topic}: type {types[0]} not importable ({exc}): '
                                       f'not recorded')
                continue
            if missing_definitions(types[:1]):
                self._warn_once(topic, f'{topic}: no installed definition of {types[0]}: '
                                       f'not recorded')
                continue
            self._writer.add_topic(topic, types[0], [e.qos_profile for e in endpoints])
            self._counts.setdefault(topic, TopicCounts())
            self._subscribed_at[topic] = time.monotonic()
            self._subscriptions_by_topic[topic] = self.create_subscription(
                cls, topic, self._callback(topic, stream), request_qos(endpoints, self._depth),
                raw=True, event_callbacks=self._event_callbacks(topic))
            self.get_logger().info(f'recording {topic} ({types[0]})')

    def _event_callbacks(self, topic):
        def lost(info):
            self._events['message_lost'] += info.total_count_change
            self._dds_lost[topic] = info.total_count
            self._on_loss(topic, f'DDS reports {info.total_count_change} lost message(s)')

        def incompatible(kind):
            def on_event(info):
                self._events[kind] += info.total_count_change
                what = kind.replace('_', ' ')
                self._log(f'{kind}:{topic}', f'{topic}: a publisher with an {what} '
                                             f'({info.total_count} so far): not recorded')
            return on_event
        return SubscriptionEventCallbacks(
            message_lost=lost, incompatible_qos=incompatible('incompatible_qos'),
            incompatible_type=incompatible('incompatible_type'))

    def _warn_once(self, topic, text):
        if topic not in self._warned:
            self._warned.add(topic)
            self.get_logger().warning(text)

    def _callback(self, topic, stream):
        writer, clock, counts = self._writer, self.get_clock(), self._counts[topic]
        checked = stream in CONTINUITY_STREAMS + (streams.PARAMS_TOPIC, streams.REGIME_TOPIC)
        check = self._continuity.check

        def on_message(data, info):
            counts.received += 1
            sent = info.get('source_timestamp')
            if sent:
                lag = time.time_ns() - sent       # the publishers' clock: the system's
                if lag < self._lag_ns.get(topic, math.inf):
                    self._lag_ns[topic] = lag
            if checked:
                gaps, lost = check(stream, topic, data)
                if gaps:
                    counts.gaps += gaps
                    counts.lost += lost
                    self._on_loss(topic, f'{lost} message(s) missing before this one')
            if writer.error is None:
                try:
                    writer.write(topic, data, clock.now().nanoseconds, sent)
                except LogWriteError as exc:
                    self._on_write_error(exc)
                    return
                counts.written += 1
        return on_message

    def _on_loss(self, topic, what):
        total = sum(c.lost for c in self._counts.values())
        self._log('loss', f'lost messages: {total} so far ({topic}: {what}); see the '
                          f'{self._status_name!r} status')
        if self._reported_lost == 0:
            self._publish_status()             # at once on the first loss

    def _on_write_error(self, exc):
        self.get_logger().error(f'{exc}: the file ends at its last flush; still counting')
        self._sync_written()
        self._publish_status()

    def _sync_written(self):
        """After a failed write: written = what the files hold."""
        held = self._writer.topic_counts()
        for topic, c in self._counts.items():
            c.written = held.get(topic, 0)

    def _flush(self):
        try:
            self._writer.flush()
        except LogWriteError as exc:
            self._on_write_error(exc)

    # -- overload and status -----------------------------------------------------------
    def _on_interval(self):
        settled = time.monotonic() - LAG_GRACE_S
        late = [t for t, lag in self._lag_ns.items() if lag > self._overload_lag_ns
                and self._subscribed_at.get(t, 0.0) <= settled]
        self._interval_lags, self._lag_ns = self._lag_ns, {}
        self._overloaded_intervals = self._overloaded_intervals + 1 if late else 0
        if self._overload_lag_ns and self._overloaded_intervals >= OVERLOAD_INTERVALS:
            self._shed(late)
        self._publish_status()

    def _shed(self, late):
        """Stop recording the derived streams (SHED_FIRST) of every namespace."""
        shed = [t for t in self._subscriptions_by_topic if self._stream(t) in SHED_FIRST]
        for topic in shed:
            self.destroy_subscription(self._subscriptions_by_topic.pop(topic))
            self._counts[topic].shed = True
        if shed:
            self.get_logger().warning(
                f'overloaded (every message on {", ".join(sorted(late)[:3])} arrived more than '
                f'{self._overload_lag_ns * 1e-9:g} s late): no longer recording '
                f'{", ".join(sorted(shed))} (derived from gear/state and gear/params)')

    def counts(self) -> dict[str, TopicCounts]:
        """
        Return {topic: TopicCounts}: lost = never received + received but not written.

        Never received: what the stream's continuity found where it is followed, else what
        DDS reported (module docstring: DDS also counts history replaced while joining).
        """
        out = {}
        for topic, c in self._counts.items():
            unwritten = c.received - c.written if self._writer.error is not None else 0
            missing = c.lost if self._continuity.follows(topic) else max(
                c.lost, self._dds_lost.get(topic, 0))
            out[topic] = TopicCounts(c.received, c.written, missing + unwritten, c.gaps, c.shed)
        return out

    def _status(self):
        counts = self.counts()
        lost = sum(c.lost for c in counts.values())
        shed = sorted(t for t, c in counts.items() if c.shed)
        if self._writer.error is not None:
            level, message = DiagnosticStatus.ERROR, f'cannot write: {self._writer.error}'
        elif lost:
            level = DiagnosticStatus.WARN
            message = (f'lost messages: {lost} on '
                       f'{sum(1 for c in counts.values() if c.lost)} topic(s)')
        elif shed:
            level, message = DiagnosticStatus.WARN, f'overloaded: {len(shed)} stream(s) shed'
        else:
            level, message = DiagnosticStatus.OK, 'recording'
        lags = list(self._interval_lags.values())
        values = {
            'received': sum(c.received for c in counts.values()),
            'written': sum(c.written for c in counts.values()),
            'lost': lost, 'gaps': sum(c.gaps for c in counts.values()),
            'write_backlog_bytes': self._writer.pending_bytes,
            'bytes_written': self._writer.bytes_written,
            'receive_lag_s': max(lags) * 1e-9 if lags else None,
            'topics': len(counts), 'shed': ','.join(shed) or None,
            'dds_message_lost': self._events['message_lost'],
            'incompatible_qos': self._events['incompatible_qos'],
            'incompatible_type': self._events['incompatible_type'],
            'files': len(self._writer.files),
        }
        for topic, c in sorted(counts.items()):
            for name in ('received', 'written', 'lost', 'gaps'):
                values[f'{topic}: {name}'] = getattr(c, name)
        return level, message, values, counts

    def _publish_status(self):
        level, message, values, counts = self._status()
        self._reported_lost = values['lost']
        self._writer.custom_data[COUNTS_KEY] = counts_text(counts, self._writer.error)
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [common.status(self._status_name, level, message, values,
                                    self._hardware_id)]
        self._diag_pub.publish(arr)

    def drain(self) -> int:
        """
        Record the messages the subscriptions hold that the executor had not taken yet.

        A stop (SIGINT) ends the spin loop between two callbacks: messages already received
        by DDS, and acknowledged to their publishers, would otherwise be lost at the close.
        Takes each subscription's queue until it is empty (at most ``DRAIN_FACTOR`` times its
        depth, so a publisher that keeps sending cannot hold the stop); returns how many.
        """
        taken = 0
        for sub in list(self._subscriptions_by_topic.values()):
            for _ in range(DRAIN_FACTOR * max(self._depth, 1)):
                try:
                    with sub.handle:
                        message = sub.handle.take_message(sub.msg_type, sub.raw)
                except InvalidHandle:
                    break
                if message is None:
                    break
                sub.callback(*message)          # (message, info), as the executor passes
                taken += 1
        return taken

    def destroy_node(self) -> None:
        """Record what is still queued, close the log (summary, indexes, metadata.yaml)."""
        self.drain()
        counts = self.counts()
        self._writer.custom_data[COUNTS_KEY] = counts_text(counts, self._writer.error)
        try:
            files = self._writer.close()
        except LogWriteError as exc:
            self.get_logger().error(f'{exc}: the file ends at its last flush')
            files = self._writer.files
        total = {k: sum(getattr(c, k) for c in counts.values())
                 for k in ('received', 'written', 'lost', 'gaps')}
        lossy = sorted(t for t, c in counts.items() if c.lost)
        print(f'gear_recorder: {self._writer.message_count} messages in '
              + ', '.join(str(f) for f in files)
              + f'; received {total["received"]}, written {total["written"]}, '
                f'lost {total["lost"]} in {total["gaps"]} gap(s)'
              + (f' on {", ".join(lossy)}' if lossy else '')
              + (f'; shed {", ".join(t for t, c in counts.items() if c.shed)}'
                 if any(c.shed for c in counts.values()) else '')
              + (f'; cannot write: {self._writer.error}' if self._writer.error else ''),
              flush=True)
        super().destroy_node()


def check_settings(settings: Mapping[str, Any]) -> None:
    """
    Check the recorder's numeric parameters (name -> value); ValueError names the first bad one.

    Intervals and sizes must be finite; ``discovery_interval_s`` > 0, ``queue_depth`` and
    ``chunk_size_kib`` >= 1, the others >= 0.
    """
    for name, value in settings.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            raise ValueError(f'{name} must be a finite number, got {value!r}')
    for name in ('discovery_interval_s',):
        if not settings[name] > 0:
            raise ValueError(f'{name} must be > 0 s, got {settings[name]!r}')
    for name in ('queue_depth', 'chunk_size_kib'):
        if not settings[name] >= 1:
            raise ValueError(f'{name} must be >= 1, got {settings[name]!r}')
    for name in ('split_size_mb', 'split_duration_s', 'flush_interval_s', 'overload_lag_s'):
        if not settings[name] >= 0:
            raise ValueError(f'{name} must be >= 0, got {settings[name]!r}')


def parser(prog: str = 'gear_recorder') -> argparse.ArgumentParser:
    """Return the recorder's own options (they win over the same ``-p`` parameters)."""
    p = runtime.node_parser(prog, __doc__)
    p.add_argument('--output', help="'*.mcap' bare file, else a rosbag2 directory")
    p.add_argument('--topics', nargs='+', help='topics to record (default: every namespace\'s '
                                               'gear topics, /diagnostics)')
    p.add_argument('--split-size-mb', type=float, help='new file after this many MB')
    p.add_argument('--split-duration-s', type=float, help='new file after this many s')
    p.add_argument('--flush-interval-s', type=float, help='flush at least this often (s)')
    p.add_argument('--compression', choices=('zstd', 'lz4', 'none'))
    return p


def overrides(options: argparse.Namespace) -> list[Parameter]:
    """Return the parameter overrides given by the parsed options."""
    out = []
    for name in ('output', 'topics', 'split_size_mb', 'split_duration_s', 'flush_interval_s',
                 'compression'):
        value = getattr(options, name)
        if value is not None:
            out.append(Parameter(name, value=value))
    return out


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run the recorder; ``args`` is a full argv (program name first), default sys.argv."""
    argv = sys.argv if args is None else args
    prog = argv[0].rsplit('/', 1)[-1] if argv and argv[0] else 'gear_recorder'
    return runtime.run(GearRecorder, argv, parser(prog), overrides)


if __name__ == '__main__':
    sys.exit(main())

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
  contains ``/gear/``: ``/gear/state``, ``/left/gear/state`` ...) plus /diagnostics, as they
  appear.
- ``split_size_mb`` / ``--split-size-mb``: start a new file after this many MB (10^6 bytes);
  0 = never. ``split_duration_s`` / ``--split-duration-s``: after this much log time; 0 = never.
- ``flush_interval_s`` / ``--flush-interval-s``: close the open chunk and flush at least this
  often (default 1.0 s). ``chunk_size_kib``: uncompressed chunk size (768 KiB).
- ``compression``: 'zstd' (default), 'lz4' or 'none' (per chunk).
- ``discovery_interval_s``: how often the graph is searched for new topics (1.0 s).
- ``queue_depth``: the subscriptions' keep-last depth (default 200).
"""

import sys
import time

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..core import streams
from ..io.bag import DEFAULT_CHUNK_SIZE, DEFAULT_FLUSH_INTERVAL_S, McapLogWriter, \
    message_class
from . import runtime

DEFAULT_MARKER = '/' + streams.TOPIC_PREFIX
DEFAULT_TOPICS = (streams.DIAGNOSTICS_TOPIC,)


def default_selection(topic):
    """
    Return whether ``topic`` is recorded by default: the gear topics of every namespace.

    >>> [default_selection(t) for t in ('/gear/state', '/left/gear/state', '/diagnostics',
    ...                                  '/rosout', '/gearbox/x')]
    [True, True, True, False, False]
    """
    return DEFAULT_MARKER in topic or topic in DEFAULT_TOPICS


def request_qos(endpoints, depth):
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

    def __init__(self, overrides=()):
        super().__init__('gear_recorder', parameter_overrides=list(overrides))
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
        self.add_on_set_parameters_callback(lambda parameters: SetParametersResult(
            successful=False, reason="gear_recorder's parameters are read-only after start"))
        g = lambda name: self.get_parameter(name).value   # noqa: E731
        self._topics = {self.resolve_topic_name(t) for t in g('topics') if t} or None
        output = g('output') or time.strftime('gear_twin_%Y_%m_%d-%H_%M_%S')
        flush = g('flush_interval_s')
        self._depth = int(g('queue_depth'))
        self._writer = McapLogWriter(
            output, chunk_size=int(g('chunk_size_kib')) * 1024, flush_interval_s=flush,
            split_size_bytes=int(g('split_size_mb') * 1e6),
            split_duration_s=g('split_duration_s'), compression=g('compression'))
        self._subscriptions_by_topic = {}
        self._warned = set()
        self.get_logger().info(f'recording to {self._writer.path}')
        self._discover()
        self.create_timer(g('discovery_interval_s'), self._discover)
        self.create_timer(max(flush, 0.05), self._writer.flush)

    @property
    def writer(self):
        return self._writer

    def _wanted(self, topic):
        return topic in self._topics if self._topics is not None else default_selection(topic)

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subscriptions_by_topic or not self._wanted(topic):
                continue
            if len(types) != 1:
                self._warn_once(topic, f'{topic} has several types {types}: not recorded')
                continue
            endpoints = self.get_publishers_info_by_topic(topic)
            if not endpoints:
                continue       # only subscribers so far: wait for a publisher and its QoS
            try:
                cls = message_class(types[0])
            except (ImportError, ValueError) as exc:
                self._warn_once(topic, f'{topic}: type {types[0]} not importable ({exc}): '
                                       f'not recorded')
                continue
            self._writer.add_topic(topic, types[0], [e.qos_profile for e in endpoints])
            self._subscriptions_by_topic[topic] = self.create_subscription(
                cls, topic, self._callback(topic), request_qos(endpoints, self._depth),
                raw=True)
            self.get_logger().info(f'recording {topic} ({types[0]})')

    def _warn_once(self, topic, text):
        if topic not in self._warned:
            self._warned.add(topic)
            self.get_logger().warning(text)

    def _callback(self, topic):
        write, clock = self._writer.write, self.get_clock()

        def on_message(data, info):
            write(topic, data, clock.now().nanoseconds, info.get('source_timestamp'))
        return on_message

    def destroy_node(self):
        """Close the log (summary, indexes, metadata.yaml) before the node goes."""
        files = self._writer.close()
        print(f'gear_recorder: {self._writer.message_count} messages in '
              + ', '.join(str(f) for f in files), flush=True)
        super().destroy_node()


def parser(prog='gear_recorder'):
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


def overrides(options):
    """Return the parameter overrides given by the parsed options."""
    out = []
    for name in ('output', 'topics', 'split_size_mb', 'split_duration_s', 'flush_interval_s',
                 'compression'):
        value = getattr(options, name)
        if value is not None:
            out.append(Parameter(name, value=value))
    return out


def main(args=None):
    """Run the recorder; ``args`` is a full argv (program name first), default sys.argv."""
    argv = sys.argv if args is None else args
    prog = argv[0].rsplit('/', 1)[-1] if argv and argv[0] else 'gear_recorder'
    return runtime.run(GearRecorder, argv, parser(prog), overrides)


if __name__ == '__main__':
    sys.exit(main())

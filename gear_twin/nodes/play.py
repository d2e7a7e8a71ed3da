"""
``gear_replay``: republish a recording to its original topics, like ``ros2 bag play``.

``gear-twin replay LOG --publish [--rate R]`` or ``ros2 run gear_twin replay LOG [RATE]``.
Messages go out serialized (as recorded) at their recorded log-time spacing divided by ``rate``,
with ``/clock`` (rosgraph_msgs/Clock) carrying the recorded log time, so a live monitor (and any
node with ``use_sim_time``) can run on the recording. Topics recorded as transient_local
(``/gear/params``, ``/gear/regime``) are republished transient_local.
"""

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ..io.bag import LogReader, message_class


def _qos(metadata):
    """Return the QoS to republish with: transient_local if the recording offered it."""
    offered = metadata.get('offered_qos_profiles', '')
    latched = 'transient_local' in offered
    return QoSProfile(depth=100 if not latched else 1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def play(path, rate=1.0, remap=None, wait_for_subscribers_s=5.0):
    """Publish every message of the log at ``path``; return the ReadReport."""
    if not rate > 0:
        raise ValueError(f'--rate must be > 0, got {rate}')
    reader = LogReader(path, remap=remap)
    metadata = reader.channel_metadata()
    node = rclpy.create_node('gear_replay')
    clock_pub = node.create_publisher(Clock, '/clock', 10)
    pubs = {}
    for topic, type_name in reader.topics_and_types().items():
        pubs[topic] = node.create_publisher(message_class(type_name), topic,
                                            _qos(metadata.get(topic, {})))
    deadline = time.monotonic() + wait_for_subscribers_s
    while time.monotonic() < deadline and not any(p.get_subscription_count() for p in
                                                  pubs.values()):
        rclpy.spin_once(node, timeout_sec=0.05)
    start_wall = first = None
    try:
        for msg in reader:
            if first is None:
                first, start_wall = msg.log_time_ns, time.monotonic()
            due = start_wall + (msg.log_time_ns - first) * 1e-9 / rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(msg.log_time_ns, 10 ** 9)
            clock_pub.publish(clock)
            pubs[msg.topic].publish(msg.data)
    finally:
        node.destroy_node()
    return reader.report


def main(args=None, rate=None, remap=None):
    """Run the player: argv ``[prog, LOG, RATE]`` (ros2 run), or a LOG path (from the CLI)."""
    if isinstance(args, str):
        path = args
    else:
        argv = [a for a in (args if args is not None else sys.argv)[1:] if a != '--ros-args']
        if not argv:
            print('usage: replay LOG [RATE]', file=sys.stderr)
            return 2
        path, rate = argv[0], float(argv[1]) if len(argv) > 1 else 1.0
    rclpy.init()
    try:
        report = play(path, rate or 1.0, remap)
        print(report)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except ValueError as exc:
        print(f'replay: error: {exc}', file=sys.stderr)
        return 2
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())

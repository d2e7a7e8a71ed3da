"""
``gear_player``: republish a recording to its original topics, like ``ros2 bag play``.

``ros2 run gear_twin play LOG [RATE] [--remap FROM:=TO ...]``, or ``gear-twin play`` with the
same arguments (``gear-twin replay`` re-analyses a recording offline instead).
Messages go out serialized (as recorded) at their recorded log-time spacing divided by ``rate``,
with ``/clock`` (rosgraph_msgs/Clock) carrying the recorded log time, so a live monitor (and any
node with ``use_sim_time``) can run on the recording. Topics recorded as transient_local
(``/gear/params``, ``/gear/regime``) are republished transient_local. The recorded (resolved)
topic names are kept: a recording of ``/left/gear/state`` is replayed on ``/left/gear/state``
(``--remap FROM:=TO`` moves it).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any, Iterable, Mapping, Optional, Sequence

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from ..core import streams
from ..io.bag import LogReader, message_class
from . import runtime

WAIT_FOR_SUBSCRIBERS_S = 5.0


def _qos(metadata):
    """Return the QoS to republish with: transient_local if the recording offered it."""
    offered = metadata.get('offered_qos_profiles', '')
    latched = 'transient_local' in offered
    return QoSProfile(depth=100 if not latched else 1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


class GearPlayer(Node):
    """Publish every message of a log at its recorded pace; ``finished`` completes at the end."""

    def __init__(self, path: str, rate: float = 1.0, remap: Optional[Mapping[str, str]] = None,
                 wait_for_subscribers_s: float = WAIT_FOR_SUBSCRIBERS_S,
                 overrides: Iterable[Any] = ()):
        if not rate > 0:
            raise ValueError(f'--rate must be > 0, got {rate}')
        super().__init__('gear_player', parameter_overrides=list(overrides))
        self._reader = LogReader(path, remap=remap)
        metadata = self._reader.channel_metadata()
        self._clock_pub = self.create_publisher(Clock, streams.CLOCK_TOPIC, 10)
        self._pubs = {topic: self.create_publisher(message_class(type_name), topic,
                                                   _qos(metadata.get(topic, {})))
                      for topic, type_name in self._reader.topics_and_types().items()}
        self._rate = rate
        self._messages = iter(self._reader)
        self._pending = None
        self._start_wall = self._first = None
        self._wait_until = time.monotonic() + wait_for_subscribers_s
        self.finished = Future()
        self.exit_code = 0
        self._timer = self.create_timer(0.002, self._step)

    @property
    def report(self) -> Any:
        """Return the reader's ``ReadReport``: what was read, what was damaged."""
        return self._reader.report

    def _step(self):
        """Publish the messages now due (the first once a subscriber is there or after 5 s)."""
        if self._first is None and time.monotonic() < self._wait_until and not any(
                p.get_subscription_count() for p in self._pubs.values()):
            return
        deadline = time.monotonic() + 0.05
        while time.monotonic() < deadline:
            if self._pending is None:
                self._pending = next(self._messages, None)
                if self._pending is None:
                    self._timer.cancel()
                    self.finished.set_result(self._reader.report)
                    return
            msg = self._pending
            if self._first is None:
                self._first, self._start_wall = msg.log_time_ns, time.monotonic()
            due = self._start_wall + (msg.log_time_ns - self._first) * 1e-9 / self._rate
            if due > time.monotonic():
                return
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(msg.log_time_ns, 10 ** 9)
            self._clock_pub.publish(clock)
            self._pubs[msg.topic].publish(msg.data)
            self._pending = None

    def destroy_node(self) -> None:
        """Print the read report when the whole log was played, then destroy the node."""
        if self.finished.done():
            print(self._reader.report, flush=True)
        super().destroy_node()


def _remap_rule(text):
    """``streams.remap_rule`` for argparse (its message, not argparse's generic one)."""
    try:
        return streams.remap_rule(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parser(prog: str = 'play') -> argparse.ArgumentParser:
    """Return the player's option parser: LOG, RATE and ``--remap``."""
    p = runtime.node_parser(prog, __doc__)
    p.add_argument('log', help='bare .mcap file or rosbag2 directory')
    p.add_argument('rate', nargs='?', type=float, default=1.0,
                   help='playback rate (default 1.0)')
    p.add_argument('--remap', nargs='*', type=_remap_rule, default=[], metavar='FROM:=TO',
                   help='publish the recorded topic FROM on TO')
    return p


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run the player; ``args`` the full argv ``[prog, LOG, RATE, ...]`` (default sys.argv)."""
    argv = list(sys.argv if args is None else args)
    options = {}

    def factory(overrides):
        return GearPlayer(options['log'], options['rate'], options['remap'],
                          overrides=overrides)

    def keep(parsed):
        options.update(log=parsed.log, rate=parsed.rate, remap=dict(parsed.remap))
        return []
    prog = os.path.basename(argv[0]) if argv and argv[0] else 'play'
    return runtime.run(factory, argv, parser(prog), keep)


if __name__ == '__main__':
    sys.exit(main())

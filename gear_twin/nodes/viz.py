"""
``gear_viz``: the live streams in Rerun (``gear_twin.io.rerun_log``'s blueprint and entities).

Parameters: ``rrd`` (path: save an .rrd, closed cleanly on SIGINT / SIGTERM; '' = serve the web
viewer over gRPC, headless-friendly: open the printed address in a browser), ``web_port``
(9090), ``grpc_port`` (9876), ``spectrum_periods`` (forcing periods per spectrum, 64).

The served viewer listens on every interface: the Rerun SDK (0.41) has no bind address, so a
warning says so; on a shared network write an ``rrd`` instead.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, String

from ..core import streams
from ..io import rerun_log
from . import common

BATCH_TOPICS = (streams.STATE_TOPIC, streams.POINCARE_TOPIC, streams.FORCE_TOPIC,
                streams.LLE_TOPIC)


class GearViz(Node):

    def __init__(self, overrides=()):
        super().__init__('gear_viz', parameter_overrides=list(overrides))
        d = common.descriptor
        self.declare_parameter('rrd', '', d("save to this .rrd; '' = serve the web viewer",
                                            read_only=True))
        self.declare_parameter('web_port', 9090, d('web viewer port', integer_range=(1, 65535),
                                                   read_only=True))
        self.declare_parameter('grpc_port', 9876, d('gRPC port of the served stream',
                                                    integer_range=(1, 65535), read_only=True))
        self.declare_parameter('spectrum_periods', 64, d(
            'forcing periods of z5 per spectrum', integer_range=(4, 100000), read_only=True))
        g = lambda name: self.get_parameter(name).value   # noqa: E731
        if g('rrd'):
            self._rec = rerun_log.new_stream('gear_twin', g('rrd'), rerun_log.blueprint())
            self.get_logger().info(f"logging to {g('rrd')}")
        else:
            self._rec, uri = rerun_log.serve(web_port=g('web_port'), grpc_port=g('grpc_port'))
            self.get_logger().info(f"web viewer on http://localhost:{g('web_port')} "
                                   f'(stream {uri})')
            self.get_logger().warning(
                f"ports {g('web_port')} and {g('grpc_port')} listen on every interface (the "
                'Rerun SDK has no bind address): reachable from other hosts')
        self._logger = rerun_log.TwinLogger(self._rec, g('spectrum_periods'))
        self._reject = common.RateLimitedLog(self.get_logger())
        for topic in BATCH_TOPICS:
            self.create_subscription(Float64MultiArray, topic, self._on(topic), common.BATCH_QOS)
        self.create_subscription(String, streams.PARAMS_TOPIC, self._on(streams.PARAMS_TOPIC),
                                 common.LATCHED_QOS)
        self.create_subscription(DiagnosticStatus, streams.REGIME_TOPIC,
                                 self._on(streams.REGIME_TOPIC), common.LATCHED_QOS)
        self.create_subscription(DiagnosticArray, streams.DIAGNOSTICS_TOPIC,
                                 self._on(streams.DIAGNOSTICS_TOPIC), common.DIAGNOSTICS_QOS)

    def _on(self, topic):
        def log(msg):
            try:
                self._logger.log(topic, msg)
            except (ValueError, TypeError, KeyError, IndexError) as exc:
                self._reject(topic, f'{topic} message not logged: {exc}')
        return log

    def destroy_node(self):
        rerun_log.finish(self._rec)
        super().destroy_node()


def main(args=None):
    """Run gear_viz; ``args``: the full argv (default sys.argv)."""
    return common.run(GearViz, args)


if __name__ == '__main__':
    import sys
    sys.exit(main())

"""
``TwinProbe``: an rclpy node, spun in a background thread, that records the twin's topics.

Used by the process tests and the benchmarks (and handy in a notebook): it records every
message of the batch topics, /gear/params, /gear/regime and /diagnostics with its arrival time,
and calls /gear_sim's services.
"""

import json
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from ..core import streams
from ..nodes import common

BATCH_TOPICS = ('state', 'displacement', 'force', 'poincare')


def wait_until(predicate, timeout, what):
    """Poll ``predicate`` until it returns something true; TimeoutError after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.01)
    raise TimeoutError(f'timed out after {timeout} s waiting for {what}')


def parameter_value(value):
    """Return the rcl_interfaces ParameterValue of a Python value."""
    if isinstance(value, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    if isinstance(value, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    if isinstance(value, list):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=value)
    raise TypeError(f'no ROS parameter type for {value!r}')


class TwinProbe:
    """Record every message of the twin's topics (own context, domain ``domain_id``)."""

    def __init__(self, domain_id, name='gear_twin_probe'):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.lock = threading.Lock()
        self.batches = {topic: [] for topic in BATCH_TOPICS}
        self.params, self.diagnostics, self.regimes = [], [], []
        for topic in self.batches:
            self.node.create_subscription(Float64MultiArray, streams.TOPIC_PREFIX + topic,
                                          self._recorder(self.batches[topic]), common.BATCH_QOS)
        self.node.create_subscription(String, streams.PARAMS_TOPIC, self._recorder(self.params),
                                      common.LATCHED_QOS)
        self.node.create_subscription(DiagnosticArray, streams.DIAGNOSTICS_TOPIC,
                                      self._recorder(self.diagnostics), 50)
        self.node.create_subscription(DiagnosticStatus, streams.REGIME_TOPIC,
                                      self._recorder(self.regimes), common.LATCHED_QOS)
        self.set_client = self.node.create_client(SetParameters, '/gear_sim/set_parameters')
        self.reset_client = self.node.create_client(Trigger, '/gear_sim/reset')
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.running and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:       # shutdown while waiting
                break

    def _recorder(self, store):
        def record(msg):
            with self.lock:
                store.append((time.monotonic(), msg))
        return record

    def since(self, store, t0):
        """Return the messages of ``store`` that arrived at or after monotonic time ``t0``."""
        with self.lock:
            return [m for t, m in store if t >= t0]

    def statuses(self, name, t0=0.0):
        """Return (arrival time, DiagnosticStatus) of every /diagnostics status ``name``."""
        with self.lock:
            return [(t, s) for t, arr in self.diagnostics if t >= t0
                    for s in arr.status if s.name == name]

    def latest_params(self):
        """Return the last /gear/params JSON, parsed (None before the first)."""
        with self.lock:
            return json.loads(self.params[-1][1].data) if self.params else None

    def call(self, client, request, timeout=10.0):
        """Call a service and wait for its reply."""
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f'{client.srv_name} not available')
        future = client.call_async(request)
        wait_until(future.done, timeout, f'a reply from {client.srv_name}')
        return future.result()

    def set_parameter(self, name, value):
        """Set one /gear_sim parameter through its set_parameters service; return the result."""
        request = SetParameters.Request(parameters=[ParameterMsg(name=name,
                                                                 value=parameter_value(value))])
        (result,) = self.call(self.set_client, request).results
        return result

    def close(self):
        """Stop spinning and shut the probe's context down."""
        self.running = False
        self.thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

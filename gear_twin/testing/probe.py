"""
``TwinProbe``: an rclpy node, spun in a background thread, that records the twin's topics.

Used by the process tests and the benchmarks (and handy in a notebook): it records every
message of one twin's batch topics, gear/params, gear/regime (in ``namespace``) and /diagnostics
(all of it) with its arrival time, calls the twin's gear_sim services, and reads any node's
parameters the way ``ros2 param dump`` does.
"""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import threading
import time
from typing import TYPE_CHECKING, Any, Callable, Iterator, Mapping, Optional, TypeVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from ..core import streams
from ..nodes import common
from ..nodes.sim import NODE_NAME as SIM_NODE

BATCH_TOPICS = ('state', 'displacement', 'force', 'poincare')

if TYPE_CHECKING:
    T = TypeVar('T')


def stop(proc: subprocess.Popen, timeout: float = 60) -> None:
    """
    Stop a child process as a terminal's Ctrl-C would: SIGINT, then SIGKILL after ``timeout`` s.

    A node (or ``gear-twin fleet``, whose processes run in sessions of their own) stops cleanly
    only on SIGINT / SIGTERM; a SIGKILL is the last resort.
    """
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


@contextlib.contextmanager
def killed_on_exit(proc: subprocess.Popen) -> Iterator[subprocess.Popen]:
    """Yield ``proc``; kill it at the end if the ``with`` body did not stop it (a failed test)."""
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def isolated_node(domain_id: int, name: str) -> Iterator[Any]:
    """Yield an rclpy node ``name`` in a context of its own on ``domain_id``; destroy both."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node(name, context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


TIMEOUT_SLACK = 3.0
"""Factor on the tests' wait ceilings (``wait_for``). A wait ends as soon as its condition holds,
so a generous ceiling costs nothing when things work, and a loaded machine that runs the suite
at half speed does not fail the ROS tests on their ceilings."""


def wait_for(predicate: Callable[[], T], timeout: float, what: str) -> T:
    """``wait_until`` with TIMEOUT_SLACK x ``timeout`` (s); a timeout fails the pytest test."""
    import pytest
    try:
        return wait_until(predicate, TIMEOUT_SLACK * timeout, what)
    except TimeoutError as exc:
        pytest.fail(str(exc))


def wait_until(predicate: Callable[[], T], timeout: float, what: str) -> T:
    """
    Poll ``predicate`` until it returns something true, and return that.

    Polls every 10 ms; TimeoutError after ``timeout`` s, its message naming ``what``.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.01)
    raise TimeoutError(f'timed out after {timeout} s waiting for {what}')


def parameter_value(value: Any) -> ParameterValue:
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
    """
    Record every message of the twin in ``namespace`` (own context, domain ``domain_id``).

    The probe node itself lives in ``namespace`` too, so the twin's relative topic names
    resolve as the twin's nodes resolve them.
    """

    def __init__(self, domain_id: int, name: str = 'gear_twin_probe', namespace: str = '/'):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.namespace = '/' + namespace.strip('/')
        self.node = rclpy.create_node(name, context=self.context, namespace=self.namespace)
        self.lock = threading.Lock()
        self.batches = {topic: [] for topic in BATCH_TOPICS}
        self.params, self.diagnostics, self.regimes = [], [], []
        for topic in self.batches:
            self.node.create_subscription(Float64MultiArray,
                                          streams.resolve(streams.TOPIC_PREFIX + topic,
                                                          self.namespace),
                                          self._recorder(self.batches[topic]), common.BATCH_QOS)
        self.node.create_subscription(String, streams.resolve(streams.PARAMS_TOPIC,
                                                              self.namespace),
                                      self._recorder(self.params), common.LATCHED_QOS)
        self.node.create_subscription(DiagnosticArray, streams.DIAGNOSTICS_TOPIC,
                                      self._recorder(self.diagnostics), 50)
        self.node.create_subscription(DiagnosticStatus, streams.resolve(streams.REGIME_TOPIC,
                                                                        self.namespace),
                                      self._recorder(self.regimes), common.LATCHED_QOS)
        self.sim = streams.resolve(SIM_NODE, self.namespace)
        self.set_client = self.node.create_client(SetParameters, self.sim + '/set_parameters')
        self.reset_client = self.node.create_client(Trigger, self.sim + '/reset')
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

    def since(self, store: list[tuple[float, Any]], t0: float) -> list[Any]:
        """Return the messages of ``store`` that arrived at or after monotonic time ``t0``."""
        with self.lock:
            return [m for t, m in store if t >= t0]

    def statuses(self, name: str, t0: float = 0.0) -> list[tuple[float, DiagnosticStatus]]:
        """Return (arrival time, DiagnosticStatus) of every /diagnostics status ``name``."""
        with self.lock:
            return [(t, s) for t, arr in self.diagnostics if t >= t0
                    for s in arr.status if s.name == name]

    def latest_params(self) -> Optional[dict[str, Any]]:
        """Return the last /gear/params JSON, parsed (None before the first)."""
        with self.lock:
            return json.loads(self.params[-1][1].data) if self.params else None

    def call(self, client: Any, request: Any, timeout: float = 10.0) -> Any:
        """Call a service and wait for its reply (TimeoutError after ``timeout`` s)."""
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f'{client.srv_name} not available')
        future = client.call_async(request)
        wait_until(future.done, timeout, f'a reply from {client.srv_name}')
        return future.result()

    def set_parameter(self, name: str, value: Any) -> Any:
        """Set one /gear_sim parameter through its set_parameters service; return the result."""
        request = SetParameters.Request(parameters=[ParameterMsg(name=name,
                                                                 value=parameter_value(value))])
        (result,) = self.call(self.set_client, request).results
        return result

    def set_parameters(self, node: str, parameters: Mapping[str, Any]) -> list[Any]:
        """Set parameters (name -> value) of any node in one request; return the results."""
        client = self.node.create_client(SetParameters, node + '/set_parameters')
        try:
            request = SetParameters.Request(parameters=[
                ParameterMsg(name=n, value=v if isinstance(v, ParameterValue)
                             else parameter_value(v)) for n, v in parameters.items()])
            return self.call(client, request).results
        finally:
            self.node.destroy_client(client)

    def dump_parameters(self, node: str) -> dict[str, ParameterValue]:
        """
        Return {name: ParameterValue} of every parameter of ``node`` (a fully qualified name).

        As ``ros2 param dump`` does it: ListParameters, then one GetParameters for all the
        names. rclpy answers an empty list when any name has no value, so an empty answer
        for a non-empty list raises AssertionError.
        """
        lister = self.node.create_client(ListParameters, node + '/list_parameters')
        getter = self.node.create_client(GetParameters, node + '/get_parameters')
        try:
            names = list(self.call(lister, ListParameters.Request()).result.names)
            values = self.call(getter, GetParameters.Request(names=names)).values
        finally:
            self.node.destroy_client(lister)
            self.node.destroy_client(getter)
        assert len(values) == len(names), \
            f'{node}: GetParameters answered {len(values)} values for {len(names)} names'
        return dict(zip(names, values))

    def close(self) -> None:
        """Stop spinning and shut the probe's context down."""
        self.running = False
        self.thread.join(5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

"""
The recorder as a real process: a test node publishes, ``gear_recorder`` records, a signal ends it.

Discovery is waited for (the publishers see the recorder's subscriptions; reliable samples are
acknowledged) rather than slept through.
"""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402

from gear_twin.io.bag import decode, decode_batch, read_log  # noqa: E402
from gear_twin.nodes import common  # noqa: E402
from gear_twin.testing.probe import killed_on_exit, wait_for  # noqa: E402

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GEAR_TWIN = os.path.join(os.path.dirname(sys.executable), 'gear-twin')
DOMAIN_ID = 101 + os.getpid() % 100
STATE = ('t', 'z1', 'z2', 'z3', 'z4', 'z5', 'z6', 'cycle')


def probe_parameters(node, target):
    """ros2 param dump's calls: ListParameters, then GetParameters of every name."""
    from rcl_interfaces.srv import GetParameters, ListParameters
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    lister = node.create_client(ListParameters, target + '/list_parameters')
    getter = node.create_client(GetParameters, target + '/get_parameters')
    assert lister.wait_for_service(timeout_sec=10) and getter.wait_for_service(timeout_sec=10)
    future = lister.call_async(ListParameters.Request())
    executor.spin_until_future_complete(future, timeout_sec=10)
    names = list(future.result().result.names)
    future = getter.call_async(GetParameters.Request(names=names))
    executor.spin_until_future_complete(future, timeout_sec=10)
    values = future.result().values
    executor.remove_node(node)
    executor.shutdown()
    assert len(values) == len(names) > 5, (names, values)
    return {n: rclpy.parameter.parameter_value_to_python(v) for n, v in zip(names, values)}


@pytest.fixture
def node():
    """Yield a test node in its own context on the test's domain; destroy it afterwards."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    test_node = rclpy.create_node('gear_twin_record_test', context=context)
    yield test_node
    test_node.destroy_node()
    rclpy.shutdown(context=context)


@contextlib.contextmanager
def recorder(tmp_path, bag):
    """
    Run ``gear-twin record --output BAG`` (SIGINT at its default) for the ``with`` body.

    Its output goes to ``tmp_path / 'recorder.log'``; a recorder the body left running is killed.
    """
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''),
               PYTHONUNBUFFERED='1')
    with open(tmp_path / 'recorder.log', 'w') as log:
        proc = subprocess.Popen([GEAR_TWIN, 'record', '--output', str(bag), '--flush-interval-s',
                                 '0.2', '--ros-args', '-p', 'discovery_interval_s:=0.2'],
                                cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        with killed_on_exit(proc):
            yield proc


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_recorder_records_everything_and_finalises_on_signal(tmp_path, node, sig):
    state_pub = node.create_publisher(Float64MultiArray, '/gear/state', common.BATCH_QOS)
    left_pub = node.create_publisher(Float64MultiArray, '/left/gear/state', common.BATCH_QOS)
    params_pub = node.create_publisher(String, '/gear/params', common.LATCHED_QOS)
    diag_pub = node.create_publisher(DiagnosticArray, '/diagnostics', common.DIAGNOSTICS_QOS)
    other_pub = node.create_publisher(String, '/not_recorded', 10)
    params = json.dumps({'epoch': 3})
    params_pub.publish(String(data=params))       # before the recorder exists: latched
    bag = tmp_path / 'bag'
    with recorder(tmp_path, bag) as proc:
        for pub in (state_pub, left_pub, params_pub, diag_pub):
            wait_for(lambda: pub.get_subscription_count() > 0 or proc.poll() is not None, 30,
                     f'the recorder to subscribe {pub.topic_name}')
        assert proc.poll() is None, (tmp_path / 'recorder.log').read_text()
        sent = []
        for i in range(40):
            columns = [np.arange(4.0) + 4 * i] + [np.full(4, i + j) for j in range(7)]
            rows = np.column_stack(columns)
            state_pub.publish(common.batch_message(STATE, rows))
            left_pub.publish(common.batch_message(STATE, rows[:1]))
            sent.append(rows)
            if i % 10 == 0:
                diag_pub.publish(DiagnosticArray(status=[common.status('test', 0, f'{i}', {})]))
            other_pub.publish(String(data='x'))
            time.sleep(0.05)
        for pub in (state_pub, left_pub, diag_pub):
            assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        dump = probe_parameters(node, '/gear_recorder')
        assert dump['topics'] == [] and dump['output'] == str(bag), dump
        proc.send_signal(sig)
        assert proc.wait(20) == 0
    output = (tmp_path / 'recorder.log').read_text()
    assert 'Traceback' not in output, output
    got, report = read_log(bag)
    assert report.ok, str(report)
    assert (bag / 'metadata.yaml').exists()
    topics = [m.topic for m in got]
    assert '/not_recorded' not in topics
    assert topics.count('/gear/params') == 1 and topics.count('/diagnostics') == 4
    assert decode('std_msgs/msg/String', got[topics.index('/gear/params')].data).data == params
    states = [decode_batch(m.data)[1] for m in got if m.topic == '/gear/state']
    assert len(states) == len(sent)
    assert topics.count('/left/gear/state') == len(sent)     # every namespace by default
    for rows, want in zip(states, sent):
        np.testing.assert_array_equal(rows, want)
    times = [m.log_time_ns for m in got]
    assert times == sorted(times)
    highlevel = pytest.importorskip('rosbags.highlevel')
    with highlevel.AnyReader([bag]) as reader:
        assert sum(1 for c, t, raw in reader.messages()
                   if reader.deserialize(raw, c.msgtype) is not None) == len(got)


def test_a_recorder_killed_by_sigkill_is_repaired_by_reindex(tmp_path, node):
    """After kill -9 (no summary, no metadata.yaml) ``gear-twin reindex`` makes it whole."""
    highlevel = pytest.importorskip('rosbags.highlevel')
    state_pub = node.create_publisher(Float64MultiArray, '/gear/state', common.BATCH_QOS)
    bag = tmp_path / 'bag'
    sent = []
    with recorder(tmp_path, bag) as proc:
        wait_for(lambda: state_pub.get_subscription_count() > 0 or proc.poll() is not None, 30,
                 'the recorder to subscribe /gear/state')
        assert proc.poll() is None, (tmp_path / 'recorder.log').read_text()
        for i in range(30):
            columns = [np.arange(4.0) + 4 * i] + [np.full(4, i + j) for j in range(7)]
            rows = np.column_stack(columns)
            state_pub.publish(common.batch_message(STATE, rows))
            sent.append(rows)
            time.sleep(0.02)
        assert state_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        wait_for(lambda: len(read_log(bag)[0]) == len(sent), 10, 'a flush of every message')
        proc.send_signal(signal.SIGKILL)
        proc.wait(20)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(Exception):            # noqa: B017 - rosbags needs what kill -9 lost
        with highlevel.AnyReader([bag]) as reader:
            list(reader.messages())
    out = subprocess.run([GEAR_TWIN, 'reindex', str(bag)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0 and 'Traceback' not in out.stderr, out.stderr
    got, report = read_log(bag)
    assert report.ok, str(report)
    with highlevel.AnyReader([bag]) as reader:
        states = [reader.deserialize(raw, c.msgtype) for c, t, raw in reader.messages()
                  if c.topic == '/gear/state']
    assert len(states) == len(sent)
    for msg, want in zip(states, sent):
        np.testing.assert_array_equal(np.asarray(msg.data).reshape(want.shape), want)

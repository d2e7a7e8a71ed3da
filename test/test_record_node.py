"""
The recorder as a real process: a test node publishes, ``gear_recorder`` records, a signal ends it.

Discovery is waited for (the publishers see the recorder's subscriptions; reliable samples are
acknowledged) rather than slept through.
"""

import contextlib
import json
import os
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402

from gear_twin.core import streams  # noqa: E402
from gear_twin.io.bag import decode, decode_batch, read_log  # noqa: E402
from gear_twin.io.bag.losses import recorder_counts  # noqa: E402
from gear_twin.nodes import common  # noqa: E402
from gear_twin.testing.probe import isolated_node, killed_on_exit, wait_for  # noqa: E402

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
    with isolated_node(DOMAIN_ID, 'gear_twin_record_test') as test_node:
        yield test_node


@contextlib.contextmanager
def recorder(tmp_path, bag, file_size_limit=None):
    """
    Run ``gear-twin record --output BAG`` (SIGINT at its default) for the ``with`` body.

    Its output goes to ``tmp_path / 'recorder.log'``; a recorder the body left running is killed.
    ``file_size_limit``: the recorder's RLIMIT_FSIZE (bytes): a larger file fails to write.
    """
    def child():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if file_size_limit is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (file_size_limit, file_size_limit))

    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''),
               PYTHONUNBUFFERED='1')
    with open(tmp_path / 'recorder.log', 'w') as log:
        proc = subprocess.Popen([GEAR_TWIN, 'record', '--output', str(bag), '--flush-interval-s',
                                 '0.2', '--ros-args', '-p', 'discovery_interval_s:=0.2'],
                                cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
                                preexec_fn=child)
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
    assert topics.count('/gear/params') == 1
    tests = [m for m in got if m.topic == '/diagnostics'
             and decode('diagnostic_msgs/msg/DiagnosticArray', m.data).status[0].name == 'test']
    assert len(tests) == 4         # and the recorder's own status beside them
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
        wait_for(lambda: sum(m.topic == '/gear/state' for m in read_log(bag)[0]) == len(sent),
                 10, 'a flush of every message')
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


RECORDER_STATUS = 'gear_recorder: recording'


def spin_for(node, predicate, timeout, what):
    """Spin ``node`` until ``predicate()`` holds (``wait_for``'s ceiling and failure)."""
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        def spun():
            executor.spin_once(timeout_sec=0.02)
            return predicate()
        return wait_for(spun, timeout, what)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def recorder_statuses(node):
    """Subscribe /diagnostics; return the list that the recorder's statuses are appended to."""
    got = []
    node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: got.extend(s for s in m.status if s.name == RECORDER_STATUS), 50)
    return got


def values(status):
    return {kv.key: kv.value for kv in status.values}


def state_rows(first_sample, rows=8, spp=4):
    """STATE rows: ``rows`` consecutive samples from sample ``first_sample``, cycle step 1/spp."""
    out = np.random.default_rng(first_sample).normal(size=(rows, len(streams.STATE)))
    out[:, streams.STATE['cycle']] = (first_sample + np.arange(rows)) / spp
    out[:, streams.STATE['t']] = out[:, streams.STATE['cycle']]
    return out


def rosbags_gaps(bag, topic, spp=4):
    """Count the cycle discontinuities of ``topic`` as read by rosbags (an independent reader)."""
    highlevel = pytest.importorskip('rosbags.highlevel')
    cycles = []
    with highlevel.AnyReader([bag]) as reader:
        for c, t, raw in reader.messages([x for x in reader.connections if x.topic == topic]):
            msg = reader.deserialize(raw, c.msgtype)
            names = msg.layout.dim[1].label.split(',')
            rows = np.asarray(msg.data).reshape(-1, len(names))
            cycles.append(rows[:, names.index('cycle')])
    return int(np.sum(np.abs(np.diff(np.concatenate(cycles)) - 1.0 / spp) > 1e-9))


def test_recorder_reports_the_batches_it_never_got(tmp_path, node):
    """Batches that never arrive are counted (status, log, recording) as a reader finds them."""
    statuses = recorder_statuses(node)
    state_pub = node.create_publisher(Float64MultiArray, '/gear/state', common.BATCH_QOS)
    bag = tmp_path / 'bag'
    skipped = {10, 11, 12, 25}
    with recorder(tmp_path, bag) as proc:
        spin_for(node, lambda: state_pub.get_subscription_count() > 0 or proc.poll() is not None,
                 30, 'the recorder to subscribe /gear/state')
        assert proc.poll() is None, (tmp_path / 'recorder.log').read_text()
        for k in range(40):
            if k not in skipped:
                state_pub.publish(common.batch_message(streams.STATE.channels, state_rows(8 * k)))
        assert state_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        status = spin_for(node, lambda: next((s for s in statuses
                                              if values(s).get('lost') == '4'), None),
                          10, 'a recorder status with the 4 lost batches')
        proc.send_signal(signal.SIGINT)
        assert proc.wait(20) == 0
    assert status.level == DiagnosticStatus.WARN and 'lost messages: 4' in status.message
    kv = values(status)
    assert kv['/gear/state: gaps'] == '2' and kv['/gear/state: received'] == '36', kv
    assert int(kv['bytes_written']) >= 0 and 'write_backlog_bytes' in kv
    output = (tmp_path / 'recorder.log').read_text()
    assert 'Traceback' not in output and 'lost messages: 3' in output, output
    assert 'lost 4 in 2 gap(s) on /gear/state' in output, output
    stored = recorder_counts(bag)['topics']['/gear/state']
    assert stored == {'received': 36, 'written': 36, 'lost': 4, 'gaps': 2, 'shed': False}
    assert rosbags_gaps(bag, '/gear/state') == stored['gaps']


@pytest.mark.parametrize('foreign_alone_first', [False, True])
def test_a_publisher_of_another_type_does_not_stop_the_recording(tmp_path, node,
                                                                 foreign_alone_first):
    """
    A String publisher on /gear/state, there before the recorder, leaves the batches whole.

    With ``foreign_alone_first`` the recorder sees the String publisher alone first (it says it
    waits for the stream's type) and the batches' publisher only then.
    """
    foreign = rclpy.Context()
    rclpy.init(context=foreign, domain_id=DOMAIN_ID)
    stranger = rclpy.create_node('gear_twin_stranger', context=foreign)
    bag = tmp_path / 'bag'
    try:
        wrong = stranger.create_publisher(String, '/gear/state', 10)
        if not foreign_alone_first:
            state_pub = node.create_publisher(Float64MultiArray, '/gear/state',
                                              common.BATCH_QOS)
            wait_for(lambda: len(dict(node.get_topic_names_and_types()).get('/gear/state', ()))
                     == 2, 30, 'both types of /gear/state in the graph')
        with recorder(tmp_path, bag) as proc:
            if foreign_alone_first:
                wait_for(lambda: 'not recorded until a std_msgs/msg/Float64MultiArray publisher'
                         in (tmp_path / 'recorder.log').read_text() or proc.poll() is not None,
                         30, 'the recorder to see the String publisher alone')
                state_pub = node.create_publisher(Float64MultiArray, '/gear/state',
                                                  common.BATCH_QOS)
            spin_for(node, lambda: state_pub.get_subscription_count() > 0
                     or proc.poll() is not None, 30, 'the recorder to subscribe /gear/state')
            for k in range(30):
                state_pub.publish(common.batch_message(streams.STATE.channels,
                                                       state_rows(8 * k)))
                wrong.publish(String(data='not a batch'))
            assert state_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
            proc.send_signal(signal.SIGINT)
            assert proc.wait(20) == 0
    finally:
        stranger.destroy_node()
        rclpy.shutdown(context=foreign)
    # The recorder says 'several types' when its own discovery has seen both publishers by the
    # time it subscribes; that depends on discovery order, the recording's wholeness does not.
    output = (tmp_path / 'recorder.log').read_text()
    assert 'Traceback' not in output, output
    got, report = read_log(bag)
    states = [decode_batch(m.data)[1] for m in got if m.topic == '/gear/state']
    assert len(states) == 30
    assert recorder_counts(bag)['topics']['/gear/state']['lost'] == 0


def test_a_full_disk_stops_the_writing_not_the_recorder(tmp_path, node):
    """At a write error: ERROR status, still running, a clean stop and a file rosbags reads."""
    statuses = recorder_statuses(node)
    state_pub = node.create_publisher(Float64MultiArray, '/gear/state', common.BATCH_QOS)
    bag = tmp_path / 'bag'
    limit = 1_500_000         # bytes per file (RLIMIT_FSIZE): writes beyond fail with EFBIG
    with recorder(tmp_path, bag, file_size_limit=limit) as proc:
        spin_for(node, lambda: state_pub.get_subscription_count() > 0 or proc.poll() is not None,
                 30, 'the recorder to subscribe /gear/state')
        assert proc.poll() is None, (tmp_path / 'recorder.log').read_text()
        sent = 0
        for k in range(200):
            state_pub.publish(common.batch_message(streams.STATE.channels,
                                                   state_rows(500 * k, rows=500)))
            sent += 1
            spin_for(node, lambda: True, 1, 'a spin')
            if any(s.level == DiagnosticStatus.ERROR for s in statuses):
                break
        error = spin_for(node, lambda: next((s for s in statuses
                                             if s.level == DiagnosticStatus.ERROR), None),
                         10, 'an ERROR status of the recorder')
        assert proc.poll() is None, (tmp_path / 'recorder.log').read_text()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(20) == 0
    assert error.message == 'cannot write: File too large', error.message
    output = (tmp_path / 'recorder.log').read_text()
    assert 'Traceback' not in output, output
    stored = recorder_counts(bag)
    assert stored['error'] == 'File too large'
    written = stored['topics']['/gear/state']['written']
    assert 0 < written < sent and stored['topics']['/gear/state']['lost'] == sent - written
    highlevel = pytest.importorskip('rosbags.highlevel')
    with highlevel.AnyReader([bag]) as reader:
        assert sum(1 for c, t, raw in reader.messages() if c.topic == '/gear/state') == written


@pytest.mark.parametrize('arguments,name', [
    (['--ros-args', '-p', 'discovery_interval_s:=0.0'], 'discovery_interval_s'),
    (['--ros-args', '-p', 'discovery_interval_s:=-1.0'], 'discovery_interval_s'),
    (['--ros-args', '-p', 'queue_depth:=-1'], 'queue_depth'),
    (['--flush-interval-s', 'nan'], 'flush_interval_s'),
], ids=['discovery-0', 'discovery-negative', 'depth-negative', 'flush-nan'])
def test_bad_recorder_parameters_stop_it_with_one_line_and_no_file(tmp_path, arguments, name):
    bag = tmp_path / 'bag'
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    out = subprocess.run([GEAR_TWIN, 'record', '--output', str(bag)] + arguments, cwd=ROOT,
                         env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and 'Traceback' not in out.stderr, out.stderr
    assert not bag.exists()

"""
The documented pip form: ``gear-twin record`` from the venv's bin, with no ROS workspace sourced.

The PyPI ROS wheels install the message definitions under ``<venv>/share``; without
``AMENT_PREFIX_PATH`` the recorder must still store every schema and type hash, so that an
independent reader (rosbags, decoding from the stored definitions) reads the recording.
"""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402

from gear_twin.io.bag import rostypes  # noqa: E402
from gear_twin.nodes import common  # noqa: E402
from gear_twin.testing.probe import isolated_node, killed_on_exit, wait_for  # noqa: E402

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.dirname(sys.executable)
DOMAIN_ID = 11 + os.getpid() % 90
STATE = ('t', 'z1', 'z2', 'z3', 'z4', 'z5', 'z6', 'cycle')


def plain_env():
    """Return the environment of a plain venv: its bin first on PATH, no ROS workspace."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(('AMENT_', 'COLCON_', 'CMAKE_PREFIX_PATH'))}
    env.update(PATH=BIN + os.pathsep + os.environ.get('PATH', ''), ROS_DOMAIN_ID=str(DOMAIN_ID),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    return env


@pytest.fixture
def node():
    """Yield a test node in its own context on the test's domain; destroy it afterwards."""
    with isolated_node(DOMAIN_ID, 'gear_twin_plain_venv_test') as test_node:
        yield test_node


def test_record_without_ament_prefix_path_is_decodable_by_rosbags(tmp_path, node):
    state_pub = node.create_publisher(Float64MultiArray, '/gear/state', common.BATCH_QOS)
    params_pub = node.create_publisher(String, '/gear/params', common.LATCHED_QOS)
    regime_pub = node.create_publisher(DiagnosticStatus, '/gear/regime', common.LATCHED_QOS)
    params = json.dumps({'epoch': 1})
    params_pub.publish(String(data=params))
    regime = DiagnosticStatus(level=b'\x00', name='monitor: regime', message='periodic',
                              values=[KeyValue(key='period', value='1')])
    regime_pub.publish(regime)
    bag = tmp_path / 'bag'
    log_path = tmp_path / 'recorder.log'
    # The command line the README documents for a pip install, run through env -u as a user
    # in a fresh shell would have it.
    command = ['env', '-u', 'AMENT_PREFIX_PATH', 'gear-twin', 'record', '--output', str(bag),
               '--flush-interval-s', '0.2', '--ros-args', '-p', 'discovery_interval_s:=0.2']
    sent = []
    with open(log_path, 'w') as log:
        proc = subprocess.Popen(command, cwd=tmp_path, env=plain_env(), stdout=log,
                                stderr=subprocess.STDOUT,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        with killed_on_exit(proc):
            for pub in (state_pub, params_pub, regime_pub):
                wait_for(lambda: pub.get_subscription_count() > 0 or proc.poll() is not None,
                         30, f'the recorder to subscribe {pub.topic_name}')
            assert proc.poll() is None, log_path.read_text()
            for i in range(5):
                rows = np.column_stack([np.arange(3.0) + 3 * i]
                                       + [np.full(3, i + j / 8) for j in range(7)])
                state_pub.publish(common.batch_message(STATE, rows))
                sent.append(rows)
            for pub in (state_pub, params_pub, regime_pub):      # latched ones included
                assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
            proc.send_signal(signal.SIGINT)
            assert proc.wait(30) == 0, log_path.read_text()
    output = log_path.read_text()
    assert 'Traceback' not in output, output

    got = {}
    with AnyReader([bag]) as reader:
        for connection in reader.connections:
            assert connection.digest.startswith('RIHS01_'), (connection.topic, connection.digest)
        for connection, _, raw in reader.messages():
            got.setdefault(connection.topic, []).append(reader.deserialize(raw,
                                                                           connection.msgtype))
    assert [m.data for m in got['/gear/params']] == [params]
    assert [(m.message, m.values[0].key, m.values[0].value) for m in got['/gear/regime']] \
        == [('periodic', 'period', '1')]
    assert len(got['/gear/state']) == len(sent)
    for msg, rows in zip(got['/gear/state'], sent):
        assert [d.label for d in msg.layout.dim] == ['sample', ','.join(STATE)]
        np.testing.assert_array_equal(np.asarray(msg.data).reshape(rows.shape), rows)


def test_missing_definitions_are_named_in_one_line(monkeypatch, tmp_path):
    monkeypatch.setattr(rostypes, 'prefixes', lambda: [str(tmp_path)])
    rostypes.message_definition.cache_clear()
    rostypes.type_hash.cache_clear()
    try:
        assert rostypes.missing_definitions(['std_msgs/msg/String']) == ['std_msgs/msg/String']
        with pytest.raises(ValueError) as info:
            rostypes.require_definitions(['std_msgs/msg/String', 'rosgraph_msgs/msg/Clock'])
        text = str(info.value)
        assert '\n' not in text and 'std_msgs/msg/String' in text \
            and 'rosgraph_msgs/msg/Clock' in text and str(tmp_path) in text, text
    finally:
        rostypes.message_definition.cache_clear()
        rostypes.type_hash.cache_clear()


def test_recorder_refuses_to_start_without_definitions(tmp_path):
    """A recorder that would write empty schemas exits 2 with one line naming the types."""
    empty = tmp_path / 'empty_prefix'
    empty.mkdir()
    code = ('import sys; from gear_twin.io.bag import rostypes; '
            f'rostypes.prefixes = lambda: [{str(empty)!r}]; '
            'from gear_twin.nodes import record; '
            f'sys.exit(record.main(["gear_recorder", "--output", {str(tmp_path / "bag")!r}]))')
    result = subprocess.run([sys.executable, '-c', code], cwd=ROOT, env=plain_env(),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'std_msgs/msg/Float64MultiArray' in lines[0], result.stderr
    assert 'Traceback' not in result.stderr
    assert not (tmp_path / 'bag').exists() or not any((tmp_path / 'bag').iterdir())

"""``gear-twin replay`` on the committed sample logs, intact and damaged."""

import json
import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BAG = os.path.join(ROOT, 'bags', 'point_omega_3.0')


GEAR_TWIN = shutil.which('gear-twin') or os.path.join(
    os.path.dirname(sys.executable), 'gear-twin')


def _replay(*args):
    return subprocess.run([GEAR_TWIN, 'replay', *map(str, args)], capture_output=True,
                          text=True, timeout=300)


def _windows(stdout):
    """Return the window count of the table output's summary line ('N windows, ...')."""
    (line,) = [s for s in stdout.splitlines() if ' windows, ' in s]
    return int(line.split(' windows,')[0])


@pytest.mark.skipif(not os.path.isdir(BAG), reason='sample log missing')
def test_replay_of_a_sample_log_prints_the_timeline_as_json(tmp_path):
    proc = _replay(BAG, '--json', '--csv', str(tmp_path / 't.csv'))
    assert proc.returncode == 0, proc.stderr
    timeline = json.loads(proc.stdout)
    assert timeline and all(set(s) == {'start', 'end', 'regime', 'period', 'lle'}
                            for s in timeline)
    assert all(a['end'] == b['start'] for a, b in zip(timeline, timeline[1:]))
    # omega = 3.0 settles on the period-1 orbit after its chaotic start-up transient.
    assert (timeline[-1]['regime'], timeline[-1]['period']) == ('periodic', 1)
    assert (tmp_path / 't.csv').read_text().splitlines()[0] == 'start,end,regime,period,lle'


@pytest.mark.skipif(not os.path.isdir(BAG), reason='sample log missing')
def test_replay_of_a_truncated_log_warns_and_uses_what_is_readable(tmp_path):
    damaged = tmp_path / 'damaged'
    shutil.copytree(BAG, damaged)
    (mcap,) = damaged.glob('*.mcap')
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) * 2 // 3])
    proc = _replay(str(damaged))
    assert proc.returncode == 0, proc.stderr
    assert 'Traceback' not in proc.stderr and 'warning' in proc.stderr
    assert str(mcap) in proc.stderr and 'truncated' in proc.stderr
    intact = _replay(BAG)
    assert intact.returncode == 0 and intact.stderr == '', intact.stderr
    # Two thirds of the file: windows found, fewer than in the whole recording.
    assert 0 < _windows(proc.stdout) < _windows(intact.stdout)
    timeline = json.loads(_replay(str(damaged), '--json').stdout)
    whole = json.loads(_replay(BAG, '--json').stdout)
    assert timeline and timeline[0]['start'] == whole[0]['start']
    assert timeline[-1]['end'] < whole[-1]['end']


@pytest.mark.skipif(not os.path.isdir(BAG), reason='sample log missing')
def test_replay_without_rclpy_decodes_with_mcap_ros2():
    """Offline replay imports no rclpy: the recorded definitions decode the messages."""
    code = ('import sys; sys.modules["rclpy"] = None\n'
            'from gear_twin.offline.reanalyse import replay\n'
            f'r = replay({BAG!r})\n'
            'assert "rclpy" not in [m for m in sys.modules if sys.modules[m] is not None]\n'
            'print(r.windows, r.state_rows, len(r.timeline), r.report.ok)\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    windows, rows, segments, ok = proc.stdout.split()
    assert int(windows) > 0 and int(rows) > 0 and int(segments) > 0 and ok == 'True'


def test_replay_of_no_log_is_one_line_and_exit_2(tmp_path):
    proc = _replay(str(tmp_path / 'missing'))
    assert proc.returncode == 2
    assert 'Traceback' not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert str(tmp_path / 'missing') in proc.stderr and 'no such file' in proc.stderr
    if os.path.isdir(BAG):              # an output that cannot be written: one line, named
        csv = tmp_path / 'no_such_dir' / 't.csv'
        proc = _replay(BAG, '--csv', csv)
        assert proc.returncode == 2 and 'Traceback' not in proc.stderr
        assert str(csv) in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.skipif(not os.path.isdir(BAG), reason='sample log missing')
def test_replay_of_a_log_written_by_another_tool_with_remapped_topics(tmp_path):
    """Re-record the sample log with rosbags (an independent writer) under /plant/* names."""
    rosbag2 = pytest.importorskip('rosbags.rosbag2')
    from rosbags.typesys import Stores, get_typestore

    from gear_twin.io.bag import LogReader
    typestore = get_typestore(Stores.ROS2_JAZZY)
    out = tmp_path / 'foreign'
    with rosbag2.Writer(out, version=9, storage_plugin=rosbag2.StoragePlugin.MCAP) as writer:
        connections = {}
        for msg in LogReader(BAG):
            topic = msg.topic.replace('/gear/', '/plant/')
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, msg.type_name,
                                                           typestore=typestore)
            writer.write(connections[topic], msg.log_time_ns, msg.data)
    original = json.loads(_replay(BAG, '--json').stdout)
    proc = _replay(str(out), '--json', '--remap', '/plant/state:=/gear/state',
                   '/plant/params:=/gear/params', '/plant/regime:=/gear/regime')
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == original


@pytest.mark.skipif(not os.path.isdir(BAG), reason='sample log missing')
@pytest.mark.parametrize('command', ['replay', 'play'])
@pytest.mark.parametrize('rule', ['/plant/state', '/plant/state:=', ':=/gear/state'])
def test_a_bad_remapping_is_one_line_naming_it(command, rule):
    """Both the re-analysis and the player read FROM:=TO with the same rule."""
    proc = subprocess.run([GEAR_TWIN, command, BAG, '--remap', rule], capture_output=True,
                          text=True, timeout=120, env=dict(os.environ, PYTHONPATH=ROOT))
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr, proc.stderr
    assert f'FROM:=TO, got {rule!r}' in proc.stderr, proc.stderr


@pytest.mark.ros
@pytest.mark.skipif(not os.path.isdir(BAG), reason='sample log missing')
def test_publish_replays_the_topics_with_clock():
    pytest.importorskip('rclpy')
    from rosgraph_msgs.msg import Clock

    from gear_twin.testing.probe import TwinProbe, wait_for
    domain = 131 + os.getpid() % 60
    probe = TwinProbe(domain, 'gear_twin_replay_probe')
    clocks = []
    probe.node.create_subscription(Clock, '/clock', clocks.append, 10)
    env = dict(os.environ, PYTHONPATH=ROOT, ROS_DOMAIN_ID=str(domain))
    proc = subprocess.Popen([GEAR_TWIN, 'play', BAG, '4'], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: len(probe.batches['state']) >= 20, 60, 'republished /gear/state')
        assert proc.wait(60) == 0, proc.stderr.read()
        assert clocks and probe.latest_params()['params']['omega'] == 3.0
        stamps = [c.clock.sec + c.clock.nanosec * 1e-9 for c in clocks]
        assert all(b >= a for a, b in zip(stamps, stamps[1:]))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        probe.close()

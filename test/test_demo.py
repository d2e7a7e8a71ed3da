"""The README's main job end to end: a twin following an asset (or its own sim), replay, Rerun."""

import os
import re
import subprocess
import sys

import pytest

from gear_twin.testing.rrd import assert_valid_rrd

pytest.importorskip('rclpy')
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.ros
def test_demo_records_and_the_replay_repeats_the_live_windows(tmp_path):
    env = dict(os.environ, PYTHONPATH=ROOT, ROS_DOMAIN_ID=str(101 + os.getpid() % 100))
    proc = subprocess.run([sys.executable, '-m', 'gear_twin.demo', '--self-contained',
                           '--duration', '15', '--out', str(tmp_path), '--name', 'run'], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "exit codes: {'sim': 0, 'monitor': 0, 'recorder': 0}" in proc.stdout
    both, same = map(int, re.search(r'offline: (\d+), with the same regime: (\d+)',
                                    proc.stdout).groups())
    assert both >= 5 and same == both, proc.stdout
    # The independent rosbags library reads the rosbag2 directory and decodes every message.
    from rosbags.highlevel import AnyReader
    from pathlib import Path
    with AnyReader([Path(tmp_path / 'run')]) as reader:
        topics = {c.topic for c in reader.connections}
        count = 0
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            count += 1
    assert {'/gear/state', '/gear/params', '/gear/regime', '/diagnostics'} <= topics
    assert count > 100
    assert_valid_rrd(tmp_path / 'run.rrd')


@pytest.mark.ros
def test_demo_twin_follows_the_asset_and_finds_its_backlash(tmp_path):
    """The default demo: asset + observer + monitor + recorder; the hidden backlash is found."""
    env = dict(os.environ, PYTHONPATH=ROOT, ROS_DOMAIN_ID=str(151 + os.getpid() % 80))
    proc = subprocess.run([sys.executable, '-m', 'gear_twin.demo', '--duration', '25',
                           '--out', str(tmp_path), '--name', 'run'], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "exit codes: {'asset': 0, 'observer': 0, 'monitor': 0, 'recorder': 0}" in proc.stdout
    estimate, std, hidden = map(float, re.search(
        r'backlash estimate (\S+) \+- (\S+) b_c against the hidden (\S+)', proc.stdout).groups())
    # within 4 of the filter's own standard deviations, and the goal of 2 %
    assert abs(estimate - hidden) <= 4 * std and abs(estimate - hidden) < 0.02 * hidden
    both, same = map(int, re.search(r'offline: (\d+), with the same regime: (\d+)',
                                    proc.stdout).groups())
    assert both >= 5 and same == both, proc.stdout
    from gear_twin.io.bag import LogReader
    topics = set(LogReader(tmp_path / 'run').topics_and_types())
    assert {'/asset/vibration', '/asset/true_state', '/gear/observer', '/gear/state',
            '/gear/regime'} <= topics, topics
    assert_valid_rrd(tmp_path / 'run.rrd')

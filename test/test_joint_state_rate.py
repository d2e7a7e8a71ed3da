"""
``gear/joint_states`` keeps its nominal rate.

A sim at publish_rate 50 and joint_state_rate 10 sends one JointState per 0.1 s on average
(header stamps), not one per "at least 0.1 s since the last", which the 20 ms chunk grid
stretched to about 0.11 s.
"""

import os
import signal
import subprocess
import sys

import pytest

rclpy = pytest.importorskip('rclpy')

from sensor_msgs.msg import JointState  # noqa: E402

from gear_twin.testing.probe import killed_on_exit, wait_for  # noqa: E402

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GEAR_TWIN = os.path.join(os.path.dirname(sys.executable), 'gear-twin')
DOMAIN_ID = 150 + os.getpid() % 30
RATE_HZ = 10.0
COUNT = 41


def test_joint_states_arrive_at_the_nominal_rate(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    node = rclpy.create_node('gear_twin_joint_rate_test', context=context)
    got = []
    node.create_subscription(JointState, '/gear/joint_states', got.append, 100)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    log_path = tmp_path / 'sim.log'
    try:
        with open(log_path, 'w') as log:
            proc = subprocess.Popen(
                [GEAR_TWIN, 'sim', '--ros-args', '-p', 'time_scale:=0.05', '-p',
                 'warmup_periods:=10', '-p', 'publish_rate:=50.0', '-p',
                 f'joint_state_rate:={RATE_HZ}'], cwd=ROOT, env=env, stdout=log,
                stderr=subprocess.STDOUT,
                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
            with killed_on_exit(proc):
                def enough():
                    executor.spin_once(timeout_sec=0.05)
                    return len(got) >= COUNT + 1 or proc.poll() is not None
                wait_for(enough, 120 + 3 * COUNT / RATE_HZ, f'{COUNT + 1} JointStates')
                assert proc.poll() is None, log_path.read_text()
                proc.send_signal(signal.SIGINT)
                assert proc.wait(20) == 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in got[1:COUNT + 1]]
    mean_interval = (stamps[-1] - stamps[0]) / (len(stamps) - 1)
    # One chunk (20 ms) of lateness spread over 40 intervals is 0.5 ms.
    assert abs(mean_interval - 1 / RATE_HZ) < 0.04 / RATE_HZ, mean_interval

"""
``gear-twin asset`` as a real process: the asset interface it publishes, in physical units.

One emulated rig in namespace /rig (time_scale 0.01, omega 3.0, 8 samples per forcing period,
30 dB noise, per-sample Imu on) and a listener node; every number is checked against the
asset's own true state through ``geometry`` (the single definitions of the conversions and the
measured channels). Discovery is waited for, never slept through.
"""

import json
import math
import os
import subprocess
import sys
import threading

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import Imu, JointState, TimeReference  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402

from gear_twin.asset.model import derivatives, model_vector, Segment  # noqa: E402
from gear_twin.core import geometry, streams  # noqa: E402
from gear_twin.core.presets import preset  # noqa: E402
from gear_twin.nodes import common  # noqa: E402
from gear_twin.testing.probe import isolated_node, killed_on_exit, stop, wait_for  # noqa: E402

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GEAR_TWIN = os.path.join(os.path.dirname(sys.executable), 'gear-twin')
DOMAIN_ID = 40 + os.getpid() % 20
NAMESPACE = '/rig'
OMEGA, SPP, TIME_SCALE = 3.0, 8, 0.01
PARAMS = preset().with_changes(omega=OMEGA)
DESIGN, SCALES = geometry.seed_design(), geometry.seed_scales(k33=PARAMS.k33)
RATE_HZ = SPP * SCALES.mesh_frequency_hz(OMEGA)
STARTUP_S = 120.0   # a cold numba cache compiles the asset's right-hand side


def node_env():
    return dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''),
                NUMBA_CACHE_DIR=os.environ.get('NUMBA_CACHE_DIR',
                                               os.path.join(ROOT, '.cache', 'numba')),
                PYTHONUNBUFFERED='1')


def _since(stamp, info):
    """Return the asset time (s) of a stamp: its difference to the data sheet's time origin."""
    sec, nanosec = info['time_origin']
    return (stamp.sec - sec) + 1e-9 * (stamp.nanosec - nanosec)


@pytest.fixture(scope='module')
def heard(tmp_path_factory):
    """Run the asset until the listener has every kind of message; return what it heard."""
    got = {name: [] for name in ('info', 'joint', 'vibration', 'truth', 'tach', 'diag',
                                 'imu_1', 'imu_2')}
    log = tmp_path_factory.mktemp('asset') / 'asset.log'
    args = ['-r', f'__ns:={NAMESPACE}', '-p', f'time_scale:={TIME_SCALE}', '-p',
            f'omega:={OMEGA}', '-p', f'sample_rate_hz:={RATE_HZ!r}', '-p', 'snr_db:=30.0',
            '-p', 'warmup_periods:=300', '-p', 'imu:=true', '-p', 'publish_rate:=20.0']
    with isolated_node(DOMAIN_ID, 'asset_listener') as node:
        topic = lambda name: streams.resolve(name, NAMESPACE)   # noqa: E731
        subs = [
            node.create_subscription(String, topic(streams.ASSET_INFO_TOPIC),
                                     got['info'].append, common.LATCHED_QOS),
            node.create_subscription(JointState, topic(streams.ASSET_JOINT_STATE_TOPIC),
                                     got['joint'].append, 50),
            node.create_subscription(Float64MultiArray, topic(streams.ASSET_VIBRATION_TOPIC),
                                     got['vibration'].append, common.BATCH_QOS),
            node.create_subscription(Float64MultiArray, topic(streams.ASSET_TRUE_STATE_TOPIC),
                                     got['truth'].append, common.BATCH_QOS),
            node.create_subscription(TimeReference, topic(streams.ASSET_TACH_TOPIC),
                                     got['tach'].append, 100),
            node.create_subscription(DiagnosticArray, streams.DIAGNOSTICS_TOPIC,
                                     got['diag'].append, 10)]
        subs += [node.create_subscription(Imu, topic(t), got[f'imu_{i}'].append, 5000)
                 for i, t in enumerate(streams.ASSET_IMU_TOPICS, start=1)]
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        done = threading.Event()

        def spin():
            while not done.is_set():
                executor.spin_once(timeout_sec=0.05)
        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        try:
            with open(log, 'w') as out, killed_on_exit(subprocess.Popen(
                    [GEAR_TWIN, 'asset', '--ros-args', *args], cwd=ROOT, env=node_env(),
                    stdout=out, stderr=subprocess.STDOUT)) as proc:
                wait_for(lambda: got['info'] and len(got['truth']) >= 60 and got['joint']
                         and len(got['tach']) >= 3 and got['imu_2'] and _statuses(got)
                         or proc.poll() is not None, STARTUP_S, 'every asset topic')
                stop(proc)
                got['returncode'] = proc.returncode
        finally:
            done.set()
            spinner.join()
            executor.shutdown()
    got['log'] = log.read_text()
    return got


def _statuses(got):
    name = streams.status_name(NAMESPACE + '/gear_asset', streams.ASSET_TASK)
    return [s for arr in got['diag'] for s in arr.status if s.name == name]


def _rows(batches, layout):
    out = []
    for msg in batches:
        channels, rows = common.read_batch(msg)
        assert tuple(channels) == layout.channels
        out.append(rows)
    return np.concatenate(out)


def test_the_asset_runs_and_stops_cleanly(heard):
    assert heard['returncode'] == 0, heard['log']
    assert 'Traceback' not in heard['log'], heard['log']
    assert _statuses(heard)[-1].message == 'emulating'
    assert _statuses(heard)[0].name == 'rig/gear_asset: emulation'


def test_the_data_sheet_names_the_channels_and_their_noise(heard):
    info = json.loads(heard['info'][-1].data)
    assert info['channels'] == list(geometry.MEASURED_CHANNELS)
    assert info['units'] == ['m/s^2', 'm/s^2', 'm']
    assert info['sample_rate_hz'] == pytest.approx(RATE_HZ)
    assert info['teeth_1'] == DESIGN.teeth_1 and info['time_scale'] == TIME_SCALE
    assert all(x > 0 for x in info['noise_std'])


def test_the_vibration_channels_are_the_true_state_measured(heard):
    """
    The measured channels less ``geometry.measured_channels`` of the true state: the noise.

    The accelerations' derivatives come from the asset model's own right-hand side at the true
    state; the residual's standard deviation is the announced noise_std (5 standard errors of
    a sample standard deviation, 1/sqrt(2 n)).
    """
    info = json.loads(heard['info'][-1].data)
    vib = _rows(heard['vibration'], streams.ASSET_VIBRATION)
    truth = _rows(heard['truth'], streams.ASSET_TRUE_STATE)
    assert np.allclose(np.diff(vib[:, 0]), 1 / RATE_HZ, rtol=1e-6)
    common_s, iv, it = np.intersect1d(vib[:, 0], truth[:, 0], return_indices=True)
    assert common_s.size > 1000
    T = streams.ASSET_TRUE_STATE
    rows = truth[it]
    z = rows[:, T['z1']:T['z6'] + 1]
    m, harmonics = model_vector(PARAMS)
    dz = np.empty_like(z)
    for i, row in enumerate(rows):          # the operating point of each row, held
        seg = Segment(row[T['t']], math.inf, row[T['omega']], 0.0, row[T['phase']],
                      row[T['backlash']], 0.0, row[T['f_m']], 0.0).vector()
        dz[i] = derivatives(rows[i:i + 1, T['t']].copy(), z[i:i + 1].copy(), m, harmonics,
                            seg)[0]
    clean = geometry.measured_channels(z, dz, rows[:, T['phase']], PARAMS.epsilon, SCALES)
    noise = vib[iv, 1:] - clean
    n = noise.shape[0]
    assert np.allclose(noise.std(axis=0), info['noise_std'], rtol=5 / math.sqrt(2 * n))
    assert np.allclose(rows[:, T['t']], SCALES.nondimensional_time(common_s), rtol=1e-12)


def test_the_shaft_joint_state_is_omega_and_the_phase_through_geometry(heard):
    info = json.loads(heard['info'][-1].data)
    truth = _rows(heard['truth'], streams.ASSET_TRUE_STATE)
    T = streams.ASSET_TRUE_STATE
    matched = 0
    for msg in heard['joint']:
        assert list(msg.name) == [streams.ASSET_JOINT]
        assert msg.header.frame_id == 'rig/' + streams.ASSET_JOINT
        omega = geometry.omega_from_shaft_speed(msg.velocity[0], DESIGN, SCALES)
        assert omega == pytest.approx(OMEGA, rel=1e-12)
        assert msg.effort[0] == pytest.approx(
            geometry.torque_from_mean_force(PARAMS.f_m, DESIGN, SCALES), rel=1e-12)
        time_s = _since(msg.header.stamp, info)
        i = np.flatnonzero(np.abs(truth[:, 0] - time_s) < 0.25 / RATE_HZ)
        if i.size:
            phase = geometry.forcing_phase_from_shaft_angle(msg.position[0], DESIGN)
            assert phase == pytest.approx(truth[i[0], T['phase']], rel=1e-9)
            matched += 1
    assert matched


def test_tachometer_pulses_come_once_per_revolution(heard):
    info = json.loads(heard['info'][-1].data)
    pulses = np.array([_since(m.time_ref, info) for m in heard['tach']])
    assert all(m.source == streams.ASSET_JOINT for m in heard['tach'])
    revolution_s = 2 * math.pi / geometry.shaft_speed_from_omega(OMEGA, DESIGN, SCALES)
    revolutions = pulses / revolution_s
    assert np.allclose(revolutions, np.round(revolutions), atol=1e-6)
    assert np.all(np.diff(np.round(revolutions)) == 1)


def test_imu_messages_carry_the_bearing_accelerations(heard):
    info = json.loads(heard['info'][-1].data)
    vib = _rows(heard['vibration'], streams.ASSET_VIBRATION)
    for k, name in ((1, 'imu_1'), (2, 'imu_2')):
        msgs = heard[name]
        assert msgs and msgs[0].header.frame_id == f'rig/bearing_{k}'
        times = np.array([_since(m.header.stamp, info) for m in msgs])
        accel = np.array([m.linear_acceleration.x for m in msgs])
        assert all(m.orientation_covariance[0] == -1 for m in msgs)
        assert msgs[0].linear_acceleration_covariance[0] == pytest.approx(
            info['noise_std'][k - 1] ** 2)
        j = np.searchsorted(vib[:, 0], times - 0.25 / RATE_HZ)
        ok = (j < len(vib)) & (np.abs(vib[np.minimum(j, len(vib) - 1), 0] - times)
                               < 0.25 / RATE_HZ)
        assert ok.sum() > 100
        assert np.array_equal(accel[ok], vib[j[ok], k])


@pytest.mark.parametrize('args, word', [
    (['-p', 'sample_rate_hz:=0.0'], 'sample_rate_hz'),
    (['-p', 'speed_profile:=zigzag'], 'speed_profile'),
    (['-p', 'speed_profile:=ramp', '-p', 'speed_values:=[3.0, 0.0]'], 'omega'),
])
def test_a_bad_start_up_parameter_gives_one_line_and_exit_2(args, word):
    proc = subprocess.run([GEAR_TWIN, 'asset', '--ros-args', *args], cwd=ROOT, env=node_env(),
                          capture_output=True, text=True, timeout=STARTUP_S)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stderr and word in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr

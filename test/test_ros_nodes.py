"""
End to end with real processes: gear_sim and gear_monitor as subprocesses, a test client node.

The pair runs fast (time_scale 0.05: ~250 forcing periods per wall second) with short windows
(40 periods, hop 10) so that every alert arrives within seconds. Tests run in file order on one
pair of processes; the last ones stop them. Discovery is waited for, never slept through.
"""

import contextlib
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from gear_twin.nodes import common  # noqa: E402
from gear_twin.nodes.monitor import STATUS_NAME  # noqa: E402
from gear_twin.nodes.sim import STATUS_NAME as SIM_STATUS  # noqa: E402
from gear_twin.testing.probe import TwinProbe, wait_until  # noqa: E402

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOMAIN_ID = 1 + os.getpid() % 100
SIM_ARGS = ['-p', 'time_scale:=0.05', '-p', 'omega:=3.0', '-p', 'samples_per_period:=16',
            '-p', 'publish_rate:=50.0']
WINDOW, HOP, HYSTERESIS = 40, 10, 2
MONITOR_ARGS = ['-p', f'window_periods:={WINDOW}', '-p', f'hop_periods:={HOP}',
                '-p', f'hysteresis_windows:={HYSTERESIS}', '-p', 'stale_timeout:=1.5']
STARTUP_S = 120.0   # first start compiles the numba kernels when the cache is cold


def node_env():
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=ROOT + os.pathsep + env.get('PYTHONPATH', ''),
               NUMBA_CACHE_DIR=env.get('NUMBA_CACHE_DIR', os.path.join(ROOT, '.cache', 'numba')),
               ROS_LOG_DIR=env.get('ROS_LOG_DIR', os.path.join(ROOT, '.cache', 'ros_log')),
               PYTHONUNBUFFERED='1')
    return env


def start(module, args, log_dir):
    log = open(os.path.join(log_dir, module.rsplit('.', 1)[-1] + '.log'), 'w')
    proc = subprocess.Popen([sys.executable, '-m', module, '--ros-args', *args], cwd=ROOT,
                            env=node_env(), stdout=log, stderr=subprocess.STDOUT)
    proc.log_path = log.name
    return proc


@contextlib.contextmanager
def running(module, args, log_dir):
    """Start a node for the ``with`` body; kill it at the end if the body did not stop it."""
    proc = start(module, args, log_dir)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def stop(proc, sig, timeout=20.0):
    """Send ``sig``; return the exit code (kills and fails on a hang)."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f'{proc.args[2]} did not exit within {timeout} s of {sig!r}')


def wait_for(predicate, timeout, what):
    """Poll until ``predicate`` gives something true; a timeout fails the test."""
    try:
        return wait_until(predicate, timeout, what)
    except TimeoutError as exc:
        pytest.fail(str(exc))


def values(status):
    return {kv.key: kv.value for kv in status.values}


def latest_params(client):
    return client.latest_params()


@pytest.fixture(scope='module')
def twin(tmp_path_factory):
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    log_dir = str(tmp_path_factory.mktemp('ros_nodes'))
    client = TwinProbe(DOMAIN_ID, 'gear_twin_test_client')
    try:
        with running('gear_twin.nodes.sim', SIM_ARGS, log_dir) as sim, \
                running('gear_twin.nodes.monitor', MONITOR_ARGS, log_dir) as monitor:
            wait_for(lambda: len(client.batches['state']) >= 3 or sim.poll() is not None,
                     STARTUP_S, 'the first /gear/state batches')
            assert sim.poll() is None, open(sim.log_path).read()
            yield client, {'sim': sim, 'monitor': monitor}
    finally:
        client.close()


def test_batches_have_the_documented_layout_and_continuous_time(twin):
    client, _ = twin
    t0 = time.monotonic()
    wait_for(lambda: len(client.since(client.batches['state'], t0)) >= 10, 10, '10 batches')
    msgs = client.since(client.batches['state'], t0)
    spp = latest_params(client)['samples_per_period']
    rows = []
    for msg in msgs:
        assert [d.label for d in msg.layout.dim][0] == 'sample'
        channels, r = common.read_batch(msg)
        assert channels == ['t', 'z1', 'z2', 'z3', 'z4', 'z5', 'z6', 'cycle', 'omega', 'backlash']
        assert msg.layout.dim[0].stride == r.size and msg.layout.dim[1].stride == len(channels)
        rows.append(r)
    rows = np.concatenate(rows)
    dc = np.diff(rows[:, 7])
    dt = np.diff(rows[:, 0])
    assert np.allclose(dc, 1.0 / spp, atol=1e-9), 'a sample is missing or repeated'
    assert np.all(dt > 0) and np.allclose(dt, dt[0], rtol=1e-6), 'time is not continuous'
    period_t = 2 * math.pi / latest_params(client)['params']['omega']
    assert dt[0] == pytest.approx(period_t / spp, rel=1e-9)
    for name, first in (('displacement', 'time_s,y_g1_m,y_g2_m,p_m,cycle'),
                        ('force', 'time_s,mesh_force_n,bearing_force_1_n,bearing_force_2_n,'
                                  'load_factor'),
                        ('poincare', 't,z1,z2,z3,z4,z5,z6,cycle,omega,backlash')):
        wait_for(lambda: client.batches[name], 10, f'/gear/{name}')
        channels, r = common.read_batch(client.batches[name][-1][1])
        assert ','.join(channels) == first
        assert np.all(np.isfinite(r))
    _, sec = common.read_batch(client.batches['poincare'][-1][1])
    assert np.allclose(sec[:, 7], np.round(sec[:, 7]))


def test_periodic_setting_gives_ok(twin):
    client, _ = twin
    t0 = time.monotonic()
    status = wait_for(lambda: [s for _, s in client.statuses(STATUS_NAME, t0)
                               if s.level == DiagnosticStatus.OK], 40, 'an OK regime status')[-1]
    assert status.message == 'periodic'
    assert values(status)['omega'] == '3'


def test_invalid_values_are_rejected_with_a_reason_and_the_stream_goes_on(twin):
    client, procs = twin
    for name, value, words in (('omega', float('nan'), 'omega'),
                               ('omega', -1.0, 'omega'),
                               ('backlash', float('inf'), 'backlash'),
                               ('omega', 'fast', 'type'),
                               ('stiffness_harmonics', [0.7, 0.0, 0.6, 0.0], 'amplitudes'),
                               ('samples_per_period', 7, 'divide')):
        result = client.set_parameter(name, value)
        assert not result.successful, (name, value)
        assert words in result.reason, (name, value, result.reason)
    t0 = time.monotonic()
    wait_for(lambda: len(client.since(client.batches['state'], t0)) >= 5, 10,
             'batches after the rejected changes')
    assert procs['sim'].poll() is None
    assert latest_params(client)['params']['omega'] == 3.0


def test_live_omega_change_switches_the_alert(twin):
    client, _ = twin
    epoch = latest_params(client)['epoch']
    t0 = time.monotonic()
    assert client.set_parameter('omega', 2.2).successful
    wait_for(lambda: latest_params(client)['epoch'] > epoch, 10, 'the new /gear/params')
    status = wait_for(lambda: [s for _, s in client.statuses(STATUS_NAME, t0)
                               if s.level == DiagnosticStatus.ERROR], 30, 'ERROR')[-1]
    assert status.message == 'chaotic'
    # The alert changes after HYSTERESIS chaotic windows of the new epoch (allow two windows
    # that read intermittent, as finite windows of chaos sometimes do).
    assert int(values(status)['windows_since_reset']) <= HYSTERESIS + 2, values(status)
    assert values(status)['omega'] == '2.2'
    # and back into a periodic regime (omega 3.0 leaves the chaotic transient in 200-400 periods)
    t1 = time.monotonic()
    assert client.set_parameter('omega', 3.0).successful
    status = wait_for(lambda: [s for _, s in client.statuses(STATUS_NAME, t1)
                               if s.level == DiagnosticStatus.OK], 40, 'OK again')[-1]
    assert status.message == 'periodic'


def test_viz_logs_the_live_streams_to_a_valid_rrd(twin, tmp_path):
    client, procs = twin
    assert procs['sim'].poll() is None
    rrd = tmp_path / 'live.rrd'
    with running('gear_twin.nodes.viz', ['-p', f'rrd:={rrd}'], str(tmp_path)) as proc:
        wait_for(lambda: rrd.exists() and rrd.stat().st_size > 20_000 or proc.poll() is not None,
                 60, 'the .rrd growing')
        assert proc.poll() is None, open(proc.log_path).read()
        assert stop(proc, signal.SIGINT) == 0
    rerun = os.path.join(os.path.dirname(sys.executable), 'rerun')
    if os.path.exists(rerun):
        verify = subprocess.run([rerun, 'rrd', 'verify', str(rrd)], capture_output=True,
                                text=True, timeout=120)
        assert verify.returncode == 0, verify.stdout + verify.stderr


def test_reset_service_starts_a_new_epoch(twin):
    client, _ = twin
    before = latest_params(client)
    reply = client.call(client.reset_client, Trigger.Request())
    assert reply.success
    wait_for(lambda: latest_params(client)['resets'] == before['resets'] + 1, 10, 'the reset')
    assert latest_params(client)['epoch'] > before['epoch']


def test_live_ramp_moves_omega_in_the_stream(twin):
    client, _ = twin
    t0 = time.monotonic()
    for name, value in (('ramp_start', 3.0), ('ramp_end', 2.9), ('ramp_duration', 1.0),
                        ('ramp_parameter', 'omega')):
        assert client.set_parameter(name, value).successful, name
    wait_for(lambda: latest_params(client)['params']['omega'] == 2.9
             and not latest_params(client)['ramp']['active'], 15, 'the end of the ramp')
    omegas = {round(float(w), 6) for m in client.since(client.batches['state'], t0)
              for w in common.read_batch(m)[1][:, 8]}
    assert {3.0, 2.9} <= omegas and len(omegas) > 3       # intermediate values were streamed
    assert latest_params(client)['ramp']['active'] is False      # the ramp ended by itself


def test_monitor_goes_stale_after_the_sim_stops(twin):
    client, procs = twin
    assert stop(procs['sim'], signal.SIGINT) == 0
    t0 = time.monotonic()
    status = wait_for(lambda: [s for _, s in client.statuses(STATUS_NAME, t0)
                               if s.level == DiagnosticStatus.STALE], 10, 'STALE')[-1]
    assert 'no data' in status.message


def test_monitor_exits_cleanly_on_sigterm(twin):
    _, procs = twin
    assert stop(procs['monitor'], signal.SIGTERM) == 0


@pytest.mark.parametrize('module, sig', [('gear_twin.nodes.sim', signal.SIGTERM),
                                         ('gear_twin.nodes.monitor', signal.SIGINT)])
def test_other_signal_exits_cleanly(twin, tmp_path, module, sig):
    client, procs = twin
    assert all(p.poll() is not None for p in procs.values())   # the earlier tests stopped them
    name = SIM_STATUS if module.endswith('sim') else STATUS_NAME
    t0 = time.monotonic()
    with running(module, [], str(tmp_path)) as proc:
        wait_for(lambda: client.statuses(name, t0) or proc.poll() is not None, STARTUP_S,
                 f'{module} running')
        assert proc.poll() is None, open(proc.log_path).read()
        assert stop(proc, sig) == 0, open(proc.log_path).read()


def test_divergence_is_reported_and_reset_and_the_node_lives_on(twin, tmp_path):
    """k11 = 900 at 16 steps per period makes RK4 unstable (h omega_b ~ 3.9 > 2.8)."""
    client, _ = twin
    t0 = time.monotonic()
    with running('gear_twin.nodes.sim', ['-p', 'steps_per_period:=16', '-p', 'k11:=900.0',
                                         '-p', 'k22:=900.0', '-p', 'time_scale:=0.05'],
                 str(tmp_path)) as proc:
        status = wait_for(lambda: [s for _, s in client.statuses(SIM_STATUS, t0)
                                   if s.level == DiagnosticStatus.ERROR], STARTUP_S,
                          'an ERROR status')[-1]
        assert 'diverged' in status.message, status.message
        assert int(values(status)['divergences']) >= 1
        t1 = time.monotonic()
        wait_for(lambda: client.statuses(SIM_STATUS, t1), 5, 'the node alive')
        assert proc.poll() is None
        assert stop(proc, signal.SIGINT) == 0


@pytest.mark.parametrize('args, word', [(['-p', 'omega:=-1.0'], 'omega'),
                                        (['-p', 'time_scale:=1'], 'time_scale')])
def test_a_bad_start_up_parameter_gives_one_line_and_exit_2(tmp_path, args, word):
    proc = subprocess.run([sys.executable, '-m', 'gear_twin.nodes.sim', '--ros-args', *args],
                          cwd=ROOT, env=node_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stderr and word in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_data_mode_monitor_reads_z5_alone(twin, tmp_path):
    """A monitor in data mode (z5 of /gear/displacement only) beside a periodic sim: OK."""
    client, _ = twin
    t0 = time.monotonic()
    with running('gear_twin.nodes.sim', SIM_ARGS, str(tmp_path)) as sim, \
            running('gear_twin.nodes.monitor', MONITOR_ARGS + ['-p', 'mode:=data'],
                    str(tmp_path)) as mon:
        status = wait_for(lambda: [s for _, s in client.statuses(STATUS_NAME, t0)
                                   if s.level == DiagnosticStatus.OK], 60, 'OK in data mode')[-1]
        assert values(status)['mode'] == 'data' and status.message == 'periodic'
        assert stop(mon, signal.SIGINT) == 0 and stop(sim, signal.SIGINT) == 0


def test_a_preset_sets_the_model_parameters(twin, tmp_path):
    client, _ = twin
    t0 = time.monotonic()
    with running('gear_twin.nodes.sim', ['-p', 'preset:=seed-forcing-scaled'],
                 str(tmp_path)) as proc:
        wait_for(lambda: [m for m in client.since(client.params, t0)
                          if '"seed-forcing-scaled"' in m.data], STARTUP_S, 'its /gear/params')
        info = latest_params(client)
        assert info['preset'] == 'seed-forcing-scaled'
        assert info['params']['f_at'] == pytest.approx(0.05 * 0.65)
        assert info['params']['k33'] == 5.33
        assert stop(proc, signal.SIGINT) == 0

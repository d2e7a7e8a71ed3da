"""
End to end with real processes: gear_sim and gear_monitor as subprocesses, a test client node.

The nodes are started as the README documents them, ``gear-twin sim --ros-args ...`` (the venv's
console script). The pair runs fast (time_scale 0.05: ~250 forcing periods per wall second) with
short windows (40 periods, hop 10) so that every alert arrives within seconds. Tests run in file
order on one pair of processes; the last ones stop them. Discovery is waited for, never slept
through.
"""

import contextlib
import itertools
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from gear_twin.core import streams  # noqa: E402

from gear_twin.nodes import common  # noqa: E402
from gear_twin.nodes.monitor import STATUS_NAME  # noqa: E402
from gear_twin.nodes.sim import STATUS_NAME as SIM_STATUS  # noqa: E402
from gear_twin.testing.probe import (  # noqa: E402
    killed_on_exit, TIMEOUT_SLACK, TwinProbe, wait_for, wait_until)
from gear_twin.testing.rrd import assert_valid_rrd  # noqa: E402

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GEAR_TWIN = os.path.join(os.path.dirname(sys.executable), 'gear-twin')
DOMAIN_ID = 1 + os.getpid() % 100
SIM_ARGS = ['-p', 'time_scale:=0.05', '-p', 'omega:=3.0', '-p', 'samples_per_period:=16',
            '-p', 'publish_rate:=50.0']
WINDOW, HOP, HYSTERESIS = 40, 10, 2
SETTLING, SETTLING_PERIODS = 2, 1000
MONITOR_ARGS = ['-p', f'window_periods:={WINDOW}', '-p', f'hop_periods:={HOP}',
                '-p', f'hysteresis_windows:={HYSTERESIS}', '-p', 'stale_timeout:=1.5',
                '-p', f'settling_windows:={SETTLING}',
                '-p', f'settling_periods:={SETTLING_PERIODS}']
STARTUP_S = 120.0   # first start compiles the numba kernels when the cache is cold


def node_env():
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=ROOT + os.pathsep + env.get('PYTHONPATH', ''),
               NUMBA_CACHE_DIR=env.get('NUMBA_CACHE_DIR', os.path.join(ROOT, '.cache', 'numba')),
               ROS_LOG_DIR=env.get('ROS_LOG_DIR', os.path.join(ROOT, '.cache', 'ros_log')),
               PYTHONUNBUFFERED='1')
    return env


def default_signals():
    """In the child: SIGINT and SIGTERM at their defaults (a shell's ``&`` ignores SIGINT)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def start(node, args, log_dir, options=()):
    """Start ``gear-twin NODE [OPTIONS] --ros-args ARGS`` (README's form); log to a file."""
    log = open(os.path.join(log_dir, f'{node}_{len(os.listdir(log_dir))}.log'), 'w')
    proc = subprocess.Popen([GEAR_TWIN, node, *options, '--ros-args', *args], cwd=ROOT,
                            env=node_env(), stdout=log, stderr=subprocess.STDOUT,
                            preexec_fn=default_signals)
    proc.log_path = log.name
    return proc


def log_of(proc):
    with open(proc.log_path) as f:
        return f.read()


@contextlib.contextmanager
def running(node, args, log_dir, options=()):
    """Start a node for the ``with`` body; kill it at the end if the body did not stop it."""
    with killed_on_exit(start(node, args, log_dir, options)) as proc:
        yield proc


def stop(proc, sig, timeout=20.0):
    """Send ``sig``; return the exit code (kills and fails on a hang)."""
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f'{proc.args[1]} did not exit within {timeout} s of {sig!r}')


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
        with running('sim', SIM_ARGS, log_dir) as sim, \
                running('monitor', MONITOR_ARGS, log_dir) as monitor:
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


def test_warm_start_and_the_joint_state_topic(twin):
    """The stream starts after warmup_periods (1000); gear/joint_states carries the sample."""
    client, _ = twin
    info = latest_params(client)
    assert info['epoch'] == 0 and info['since_cycle'] == 1000.0      # warmup_periods default
    _, first = common.read_batch(client.batches['state'][0][1])
    assert first[0, streams.STATE['cycle']] >= 1000.0
    from sensor_msgs.msg import JointState
    got = []
    sub = client.node.create_subscription(JointState, streams.JOINT_STATE_TOPIC, got.append, 10)
    try:
        wait_for(lambda: len(got) >= 3, 20, 'gear/joint_states')
    finally:
        client.node.destroy_subscription(sub)
    msg = got[-1]
    assert list(msg.name) == ['y_g1', 'y_g2', 'p'] and len(msg.velocity) == 3
    b_c = info['b_c_m']
    # p (m) is z5 b_c: within the few backlash widths the orbit spans
    assert all(math.isfinite(x) for x in list(msg.position) + list(msg.velocity))
    assert abs(msg.position[2]) < 10 * b_c and msg.header.stamp.sec > 0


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
                               ('samples_per_period', 7, 'divide'),
                               ('samples_per_period', 512, 'divide'),
                               # in range, but the static equilibrium is infinite
                               ('k11', 5e-324, 'static equilibrium'),
                               ('k22', 5e-324, 'static equilibrium'),
                               ('initial_state', [2e6, 0.0, 0.0, 0.0, 1.0, 0.0],
                                'divergence limit'),
                               ('initial_state', [0.0, 0.0, 1.0], '6 numbers'),
                               ('initial_state', [0.0, float('nan'), 0.0, 0.0, 1.0, 0.0],
                                'finite'),
                               ('ramp_parameter', 'k33', 'ramp_parameter'),
                               ('time_scale', 1, 'type'),
                               ('no_such_parameter', 1.0, 'undeclared'),
                               ('', 1.0, 'empty parameter name')):
        result = client.set_parameter(name, value)
        assert not result.successful, (name, value)
        assert words in result.reason, (name, value, result.reason)
    # a ramp end outside the ramped parameter's own range (backlash: [0, 10])
    results = client.set_parameters(client.sim, {'ramp_end': 15.0, 'ramp_parameter': 'backlash'})
    assert not results[-1].successful and 'range of backlash' in results[-1].reason, results
    t0 = time.monotonic()
    wait_for(lambda: len(client.since(client.batches['state'], t0)) >= 5, 10,
             'batches after the rejected changes')
    assert procs['sim'].poll() is None
    assert latest_params(client)['params']['omega'] == 3.0


def _assert_settles_first(statuses):
    """After a parameter change: the epoch's statuses open with WARN 'settling ...' only."""
    settling = list(itertools.takewhile(
        lambda s: s.message.startswith('settling after parameter change'), statuses))
    assert settling and all(s.level == DiagnosticStatus.WARN for s in settling), \
        [s.message for s in statuses]


def _epoch_statuses(client, t0, epoch):
    return [s for _, s in client.statuses(STATUS_NAME, t0)
            if streams.RegimeStatus.from_message(s).epoch == epoch]


def _wait_settled(client, t0, epoch, timeout):
    """
    Wait until ``epoch``'s plant reads periodic since ``t0``; fail naming the last statuses.

    Settled: the latest status OK 'periodic' and the last HYSTERESIS windows of the epoch on
    gear/regime read periodic: the status is the monitor's alert, the windows the plant's own
    readings (those of a chaotic transient can alternate between chaotic and intermittent).
    """
    def settled():
        latest = _epoch_statuses(client, t0, epoch)
        windows = [w for w in map(streams.RegimeStatus.from_message,
                                  client.since(client.regimes, t0))
                   if w.epoch == epoch][-HYSTERESIS:]
        return latest and latest[-1].level == DiagnosticStatus.OK \
            and latest[-1].message == 'periodic' and len(windows) == HYSTERESIS \
            and all(w.window_regime == 'periodic' for w in windows)
    try:
        wait_until(settled, TIMEOUT_SLACK * timeout, 'the plant settled (OK, periodic)')
    except TimeoutError as exc:
        seen = [(s.level, s.message, values(s).get('epoch'))
                for _, s in client.statuses(STATUS_NAME, t0)][-8:]
        pytest.fail(f'{exc}: epoch {epoch}, the last statuses (level, message, epoch): {seen}, '
                    f'/gear/params epoch {latest_params(client)["epoch"]}')


def test_live_omega_change_switches_the_alert(twin):
    client, _ = twin
    epoch = latest_params(client)['epoch']
    # a change the monitor sees as one: it runs on the current parameters first (a monitor
    # that joins after the change cannot tell the change's transient from the start-up's)
    wait_for(lambda: _epoch_statuses(client, 0.0, epoch), 60, 'the monitor on the running epoch')
    t0 = time.monotonic()
    assert client.set_parameter('omega', 2.2).successful
    wait_for(lambda: latest_params(client)['epoch'] > epoch, 10, 'the new /gear/params')
    epoch = latest_params(client)['epoch']
    status = wait_for(lambda: [s for s in _epoch_statuses(client, t0, epoch)
                               if s.level == DiagnosticStatus.ERROR], 30, 'ERROR')[0]
    assert status.message == 'chaotic'
    # Until SETTLING_PERIODS periods of the new parameters are analysed, the status says the
    # plant is settling after the change (never the old OK periodic, not yet the ERROR).
    _assert_settles_first(_epoch_statuses(client, t0, epoch))
    assert int(values(status)['windows_since_reset']) >= (SETTLING_PERIODS - WINDOW) // HOP
    assert values(status)['omega'] == '2.2'
    # and back into a periodic regime (omega 3.0 has only periodic attractors): the first
    # SETTLING_PERIODS are 'settling after parameter change', never an ERROR. A chaotic
    # transient can outlast them (1 000-20 000 periods in this model; the change is timed by
    # the wall clock, so each run takes another trajectory): it is then reported as what it
    # is until the orbit settles.
    t1 = time.monotonic()
    assert client.set_parameter('omega', 3.0).successful
    wait_for(lambda: latest_params(client)['epoch'] > epoch, 10, 'the new /gear/params')
    epoch = latest_params(client)['epoch']
    status = wait_for(lambda: [s for s in _epoch_statuses(client, t1, epoch)
                               if s.level == DiagnosticStatus.OK], 40, 'OK again')[0]
    assert status.message == 'periodic'
    _assert_settles_first(_epoch_statuses(client, t1, epoch))


def test_viz_logs_the_live_streams_to_a_valid_rrd(twin, tmp_path):
    client, procs = twin
    assert procs['sim'].poll() is None
    rrd = tmp_path / 'live.rrd'
    with running('viz', ['-p', f'rrd:={rrd}'], str(tmp_path)) as proc:
        wait_for(lambda: rrd.exists() and rrd.stat().st_size > 20_000 or proc.poll() is not None,
                 60, 'the .rrd growing')
        assert proc.poll() is None, open(proc.log_path).read()
        assert stop(proc, signal.SIGINT) == 0
    assert_valid_rrd(rrd)


def _free_port():
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def _listening(port):
    """Return the local addresses (IPv4 dotted, IPv6 hex) that listen on TCP ``port``."""
    found = []
    for table in ('/proc/net/tcp', '/proc/net/tcp6'):
        with open(table) as f:
            for line in f.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                addr, hex_port = local.split(':')
                if state == '0A' and int(hex_port, 16) == port:     # 0A: LISTEN
                    found.append(socket.inet_ntoa(bytes.fromhex(addr)[::-1])
                                 if len(addr) == 8 else addr)
    return found


@pytest.mark.parametrize('how', [signal.SIGINT, signal.SIGKILL])
def test_served_viewer_listens_on_localhost_only_and_stops_with_the_node(tmp_path, how):
    web, grpc = _free_port(), _free_port()
    args = ['-p', f'web_port:={web}', '-p', f'grpc_port:={grpc}']
    with running('viz', args, str(tmp_path)) as proc:
        wait_for(lambda: 'web viewer on' in open(proc.log_path).read() or proc.poll() is not None,
                 60, 'the served viewer')
        assert proc.poll() is None, open(proc.log_path).read()
        assert _listening(grpc) == ['127.0.0.1'] and _listening(web) == ['127.0.0.1']
        if how == signal.SIGINT:
            assert stop(proc, signal.SIGINT) == 0
        else:
            proc.kill()
            proc.wait()
        wait_for(lambda: not _listening(grpc) and not _listening(web), 20,
                 'the viewer child gone with the node')


def test_served_viewer_on_a_port_in_use_exits_2_with_one_line(tmp_path):
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        args = ['-p', f'web_port:={_free_port()}', '-p', f'grpc_port:={busy.getsockname()[1]}']
        with running('viz', args, str(tmp_path)) as proc:
            assert proc.wait(60) == 2
        log = open(proc.log_path).read()
        assert 'cannot start: cannot serve the Rerun viewer' in log and 'Traceback' not in log, log


@pytest.mark.parametrize('node', ['sim', 'monitor'])
@pytest.mark.parametrize('delay', [0.3, 0.8, 1.5])
def test_sigint_while_the_node_still_imports_exits_0_without_traceback(tmp_path, node, delay):
    """A quick Ctrl-C (and launch's forwarded second SIGINT) during the imports or the build."""
    proc = start(node, [], str(tmp_path))
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.02)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    assert proc.wait(120) == 0, log_of(proc)
    assert 'Traceback' not in log_of(proc) and 'KeyboardInterrupt' not in log_of(proc)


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

    def streamed():
        return {round(float(w), 6) for m in client.since(client.batches['state'], t0)
                for w in common.read_batch(m)[1][:, streams.STATE['omega']]}
    # /gear/params can arrive before the last batch of the ramp: it is another topic
    wait_for(lambda: 2.9 in streamed(), 5, 'a /gear/state batch at the ramp end')
    omegas = streamed()
    assert 3.0 in omegas and len(omegas) > 3          # intermediate values were streamed
    assert latest_params(client)['ramp']['active'] is False      # the ramp ended by itself


def test_parameter_dump_round_trips_through_a_params_file(twin, tmp_path):
    """ros2 param dump's calls (ListParameters, GetParameters of all names), then --params-file."""
    client, _ = twin
    dumps = {node: client.dump_parameters(node) for node in ('/gear_sim', '/gear_monitor')}
    for node, dump in dumps.items():
        unset = [n for n, v in dump.items() if v.type == ParameterType.PARAMETER_NOT_SET]
        assert not unset and len(dump) > 5, (node, unset)
    assert dumps['/gear_sim']['initial_state'].type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert dumps['/gear_sim']['hardware_id'].string_value == 'gear_twin'
    # The same parameters, through a file, for a copy in another namespace (no cross-talk).
    params = {n: rclpy.parameter.parameter_value_to_python(v)
              for n, v in dumps['/gear_sim'].items()}
    params_file = tmp_path / 'gear_sim.yaml'
    params_file.write_text(yaml.safe_dump({'/copy/gear_sim': {'ros__parameters': params}}))
    copy = TwinProbe(DOMAIN_ID, 'gear_twin_copy_probe', namespace='/copy')
    try:
        with running('sim', ['-r', '__ns:=/copy', '--params-file', str(params_file)],
                     str(tmp_path)) as proc:
            wait_for(lambda: copy.latest_params() or proc.poll() is not None, STARTUP_S,
                     'the copy running')
            assert proc.poll() is None, log_of(proc)
            again = copy.dump_parameters('/copy/gear_sim')
            assert {n: rclpy.parameter.parameter_value_to_python(v)
                    for n, v in again.items()} == params
            assert stop(proc, signal.SIGINT) == 0
    finally:
        copy.close()


def test_every_message_fault_is_skipped_and_the_monitor_stays_up(twin):
    """Malformed /gear/params and /gear/state from another node: logged, skipped, no crash."""
    client, procs = twin
    # The faults only test the monitor once it holds the sim's parameters (before, it ignores
    # state batches): discovery between sim and monitor can lag the probe's by seconds.
    wait_for(lambda: [s for _, s in client.statuses(STATUS_NAME)
                      if any(kv.key == 'omega' for kv in s.values)], 30,
             "the monitor to hold the sim's parameters")
    # The plant must have settled first. The earlier tests' live changes (the ramp to omega 2.9,
    # wall-clock timed, so a new trajectory each run) can leave it on a chaotic transient or a
    # coexisting chaotic attractor, so it restarts from the static equilibrium at omega 3.0.
    # The reset lands at a wall-clock-timed forcing phase: from there the chaotic transient lasts
    # 200-1300 periods (every 64th phase tried offline, all end on the period-1 orbit). Only the
    # reset's own epoch counts: a status the monitor sent before the reset reached it is not the
    # settled plant.
    resets = latest_params(client)['resets']
    assert client.set_parameter('omega', 3.0).successful
    t_reset = time.monotonic()
    assert client.call(client.reset_client, Trigger.Request()).success
    wait_for(lambda: latest_params(client)['resets'] > resets, 10, 'the reset in /gear/params')
    epoch = latest_params(client)['epoch']
    _wait_settled(client, t_reset, epoch, 60)
    pub_params = client.node.create_publisher(String, streams.PARAMS_TOPIC, common.LATCHED_QOS)
    pub_state = client.node.create_publisher(Float64MultiArray, streams.STATE_TOPIC,
                                             common.BATCH_QOS)
    # (a second publisher on gear/state is an ERROR of its own while it lives: created after
    # the plant settled)
    wait_for(lambda: pub_params.get_subscription_count() and pub_state.get_subscription_count(),
             10, 'the monitor to see the fault publishers')
    # Each fault waits for its line in the monitor's log before the next goes out: acked means
    # delivered to the monitor's reader, whose keep-last queue a busy monitor may still overwrite.
    # (null makes the same line as [1, 2], which the log's rate limit suppresses.)

    def sent(pub, message, words=None):
        before = log_of(procs['monitor']).count(words) if words else 0
        pub.publish(message)
        if words is None:
            assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
            return None
        return wait_for(lambda: (lambda text: text.count(words) > before and text)(
            log_of(procs['monitor'])), 10, f'a new {words!r} line in the monitor log')

    good = latest_params(client)
    for fault, words in ((dict(good, samples_per_period=0), 'samples_per_period must be an'),
                         (dict(good, samples_per_period=7), 'does not divide'),
                         (dict(good, steps_per_period='256'), 'steps_per_period must be'),
                         (dict(good, params={'omega': -1.0}), 'omega must be in'),
                         (dict(good, epoch=1.5), 'epoch must be an integer'),
                         ([1, 2], 'not a JSON object'), (None, None)):
        sent(pub_params, String(data=json.dumps(fault)), words)
    sent(pub_params, String(data='{not json'), 'not JSON')
    t0 = time.monotonic()
    _, rows = common.read_batch(client.batches['state'][-1][1])
    nan_rows = rows.copy()
    nan_rows[0, streams.STATE['z5']] = float('nan')
    sent(pub_state, common.batch_message(streams.STATE, nan_rows), 'non-finite')  # one NaN sample
    sent(pub_state, common.batch_message(('t', 'z1'), rows[:, :2]), 'lacks channel')
    broken = common.batch_message(streams.STATE, rows)
    broken.data = broken.data[:-3]                                        # data / layout mismatch
    sent(pub_state, broken, 'message holds')
    odd = rows.copy()
    odd[:, streams.STATE['omega']] = -3.0
    log = sent(pub_state, common.batch_message(streams.STATE, odd), 'rejected by the model')
    t_last = time.monotonic()                     # the last fault's reset is in the log
    client.node.destroy_publisher(pub_state)
    client.node.destroy_publisher(pub_params)
    assert 'Traceback' not in log
    assert procs['monitor'].poll() is None
    # The plant is periodic: the faults reset the window, they did not make a chaotic alert
    # (the fault publisher is a second publisher on gear/state while it lives: said as such).
    # Until windows after the last reset confirm it, the status says the alert is unconfirmed;
    # an OK status after the last fault (not one between two faults) needs a window since.
    status = wait_for(lambda: [s for _, s in client.statuses(STATUS_NAME, t_last)
                               if s.level == DiagnosticStatus.OK], 30, 'OK after the faults')[-1]
    assert status.message in ('periodic', 'periodic in the last window, unconfirmed since the '
                              'window reset (periodic before it)'), status.message
    after = client.statuses(STATUS_NAME, t0)
    assert not [s for _, s in after
                if s.level == DiagnosticStatus.ERROR and 'publishers on' not in s.message], (
        [(round(t - t0, 2), s.level, s.message, values(s)) for t, s in after],
        [line for line in log_of(procs['monitor']).splitlines()[-40:]])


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


READY = {'sim': 'gear_sim: omega', 'monitor': 'gear_monitor: twin mode',
         'record': 'recording to', 'viz': 'logging to'}


@pytest.mark.parametrize('node, first, second, delay', [
    ('sim', signal.SIGINT, signal.SIGINT, 0.0), ('sim', signal.SIGTERM, signal.SIGINT, 0.02),
    ('monitor', signal.SIGINT, signal.SIGINT, 0.005),
    ('record', signal.SIGINT, signal.SIGINT, 0.0),
    ('record', signal.SIGINT, signal.SIGTERM, 0.05), ('viz', signal.SIGINT, signal.SIGINT, 0.01)])
def test_a_repeated_signal_exits_cleanly(tmp_path, node, first, second, delay):
    """Ctrl-C under ros2 launch: the terminal's SIGINT and launch's forwarded one, close by."""
    options = {'record': ['--output', str(tmp_path / 'x.mcap')]}.get(node, [])
    args = ['-p', f'rrd:={tmp_path / "x.rrd"}'] if node == 'viz' else []
    with running(node, ['-r', '__ns:=/signals', *args], str(tmp_path), options) as proc:
        wait_for(lambda: READY[node] in log_of(proc) or proc.poll() is not None, STARTUP_S,
                 f'{node} running')
        assert proc.poll() is None, log_of(proc)
        proc.send_signal(first)
        time.sleep(delay)
        proc.send_signal(second)
        assert stop(proc, signal.SIGINT) == 0, log_of(proc)
        assert 'Traceback' not in log_of(proc), log_of(proc)


def test_divergence_is_reported_and_reset_and_the_node_lives_on(twin, tmp_path):
    """Mesh damping couplings zeta13 = 1, zeta23 = -1 make the motion grow (Re lambda ~ +1.35)."""
    client, _ = twin
    t0 = time.monotonic()
    with running('sim', ['-p', 'steps_per_period:=16', '-p', 'zeta13:=1.0', '-p', 'zeta23:=-1.0',
                         '-p', 'time_scale:=0.05', '-p', 'warmup_periods:=0',
                         '-p', 'samples_per_period:=16'],
                 str(tmp_path)) as proc:
        wait_for(lambda: [s for _, s in client.statuses(SIM_STATUS, t0)
                          if s.level == DiagnosticStatus.ERROR] or proc.poll() is not None,
                 STARTUP_S, 'an ERROR status')
        assert proc.poll() is None, log_of(proc)
        status = [s for _, s in client.statuses(SIM_STATUS, t0)
                  if s.level == DiagnosticStatus.ERROR][-1]
        assert 'diverged' in status.message, status.message
        assert int(values(status)['divergences']) >= 1
        t1 = time.monotonic()
        wait_for(lambda: client.statuses(SIM_STATUS, t1), 5, 'the node alive')
        assert proc.poll() is None
        assert stop(proc, signal.SIGINT) == 0


def test_a_divergence_loop_does_not_keep_the_old_ok(twin, tmp_path):
    """A periodic twin in /div, then growing mesh couplings live: it diverges at every chunk."""
    client, _ = twin
    probe = TwinProbe(DOMAIN_ID, 'gear_twin_div_probe', namespace='/div')
    name = 'div/gear_monitor: regime'
    try:
        with running('sim', ['-r', '__ns:=/div', '-p', 'steps_per_period:=16',
                             '-p', 'samples_per_period:=16', *SIM_ARGS[:4]],
                     str(tmp_path)) as sim, \
                running('monitor', ['-r', '__ns:=/div', *MONITOR_ARGS], str(tmp_path)) as mon:
            wait_for(lambda: [s for _, s in probe.statuses(name)
                              if s.level == DiagnosticStatus.OK] or sim.poll() is not None
                     or mon.poll() is not None, STARTUP_S, 'OK in /div')
            assert sim.poll() is None and mon.poll() is None, log_of(sim) + log_of(mon)
            assert all(r.successful for r in probe.set_parameters(
                '/div/gear_sim', {'zeta13': 1.0, 'zeta23': -1.0}))
            t1 = time.monotonic()
            wait_for(lambda: [s for _, s in probe.statuses('div/gear_sim: simulation', t1)
                              if 'diverged' in s.message], 10, 'the divergence')
            t2 = time.monotonic()
            status = wait_for(lambda: [s for _, s in probe.statuses(name, t2)
                                       if s.level == DiagnosticStatus.STALE], 10, 'STALE')[-1]
            assert 'no window since the window reset' in status.message, status.message
            time.sleep(2.0)     # the 1 Hz statuses of the loop: none goes back to the old OK
            assert not [s for _, s in probe.statuses(name, t2 + 0.5)
                        if s.level == DiagnosticStatus.OK]
            assert stop(mon, signal.SIGINT) == 0 and stop(sim, signal.SIGINT) == 0
    finally:
        probe.close()


@pytest.mark.parametrize('node, args, word', [
    ('sim', ['-p', 'omega:=-1.0'], 'omega'),
    ('sim', ['-p', 'time_scale:=1'], 'time_scale'),
    ('sim', ['-p', 'samples_per_period:=512'], 'divide'),
    ('sim', ['-p', 'initial_state:=[2.0e6, 0.0, 0.0, 0.0, 1.0, 0.0]'], 'divergence limit'),
    ('sim', ['-p', 'ramp_parameter:=backlash', '-p', 'ramp_end:=15.0'], 'range of backlash'),
    ('sim', ['-p', 'stiffness_harmonics:=[0.5, 0.0, 0.6, 0.0]'], 'amplitudes'),
    ('monitor', ['-p', 'mode:=sensor'], 'mode'),
    ('monitor', ['-p', 'window_periods:=1'], 'window_periods'),
    ('sim', ['-p', ':=1.0'], 'parameter override rule'),
    ('monitor', ['--no-such-ros-argument'], 'unknown ROS arguments')])
def test_a_bad_start_up_parameter_gives_one_line_and_exit_2(tmp_path, node, args, word):
    proc = subprocess.run([GEAR_TWIN, node, '--ros-args', *args], cwd=ROOT, env=node_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stderr and word in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


@pytest.mark.parametrize('node', ['sim', 'monitor', 'record', 'viz', 'play', 'fleet'])
def test_help_is_answered_by_each_entry_point(node):
    proc = subprocess.run([GEAR_TWIN, node, '--help'], cwd=ROOT, env=node_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f'usage: gear-twin {node}'), proc.stdout
    assert ('--output' in proc.stdout) == (node in ('record', 'fleet'))


def test_an_unknown_option_gives_one_line_and_exit_2():
    proc = subprocess.run([GEAR_TWIN, 'sim', '--omega', '2.5'], cwd=ROOT, env=node_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and 'unrecognized arguments: --omega 2.5' in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_data_mode_monitor_reads_z5_alone(twin, tmp_path):
    """A monitor in data mode (z5 of /gear/displacement only) beside a periodic sim: OK."""
    client, _ = twin
    t0 = time.monotonic()
    with running('sim', SIM_ARGS, str(tmp_path)) as sim, \
            running('monitor', MONITOR_ARGS + ['-p', 'mode:=data'],
                    str(tmp_path)) as mon:
        status = wait_for(lambda: [s for _, s in client.statuses(STATUS_NAME, t0)
                                   if s.level == DiagnosticStatus.OK
                                   and values(s)['mode'] == 'data'], 60, 'OK in data mode')[-1]
        assert status.message == 'periodic'
        assert stop(mon, signal.SIGINT) == 0 and stop(sim, signal.SIGINT) == 0


def test_a_preset_sets_the_model_parameters(twin, tmp_path):
    client, _ = twin
    t0 = time.monotonic()
    with running('sim', ['-p', 'preset:=seed-forcing-scaled'],
                 str(tmp_path)) as proc:
        wait_for(lambda: [m for m in client.since(client.params, t0)
                          if '"seed-forcing-scaled"' in m.data], STARTUP_S, 'its /gear/params')
        info = latest_params(client)
        assert info['preset'] == 'seed-forcing-scaled'
        assert info['params']['f_at'] == pytest.approx(0.05 * 0.65)
        assert info['params']['k33'] == 5.33
        assert stop(proc, signal.SIGINT) == 0

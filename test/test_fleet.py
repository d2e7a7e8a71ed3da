"""
The fleet: its composition, the monitor's /gear/params check, ``gear-twin fleet`` as a process.

The composition is ``nodes.fleet.compose`` (what fleet.launch.py and ``gear-twin fleet`` start),
one ``nodes.fleet.twin`` (what twin.launch.py starts) per namespace;
the process test runs two twins in two namespaces, one monitor each, one recorder: no
cross-talk, distinct status names.
"""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from gear_twin.nodes import fleet
from gear_twin.nodes.fleet import compose, NodeSpec, omegas_for, twin, yaml_value

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GEAR_TWIN = os.path.join(os.path.dirname(sys.executable), 'gear-twin')
DOMAIN_ID = 151 + os.getpid() % 50
STARTUP_S = 120.0


def test_compose_names_namespaces_and_parameters():
    specs = compose(3, sim_parameters={'time_scale': 0.05}, monitor_parameters={'hop_periods': 8})
    assert [s.fully_qualified_name for s in specs] == [
        '/gear_1/gear_sim', '/gear_1/gear_monitor', '/gear_2/gear_sim', '/gear_2/gear_monitor',
        '/gear_3/gear_sim', '/gear_3/gear_monitor', '/gear_recorder']
    sims = [s for s in specs if s.executable == 'sim']
    assert [s.parameters['omega'] for s in sims] == [2.3, 2.65, 3.0]      # the default spread
    assert all(s.parameters['time_scale'] == 0.05 for s in sims)
    assert [s.parameters['hardware_id'] for s in specs if s.executable == 'monitor'] == [
        'gear_1', 'gear_2', 'gear_3']
    assert all(s.parameters['hop_periods'] == 8 for s in specs if s.executable == 'monitor')
    assert specs[-1].parameters == {}           # the recorder's default: every namespace
    command = sims[1].command('python')
    assert command[:3] == ['python', '-m', 'gear_twin.nodes.sim']
    assert command[3:] == ['--ros-args', '-r', '__node:=gear_sim', '-r', '__ns:=/gear_2',
                           '-p', 'time_scale:=0.05', '-p', 'omega:=2.65',
                           '-p', 'hardware_id:=gear_2']
    assert compose(2, omegas=[2.5], record=False)[2].parameters['omega'] == 2.5
    recorder = compose(1, record_arguments=('--output', 'x.mcap'))[-1]
    assert recorder.command('python')[3:5] == ['--output', 'x.mcap']


def test_twin_names_namespace_and_parameters():
    """What twin.launch.py starts: its arguments arrive as text, the doubles leave as floats."""
    sim, monitor = twin()
    assert (sim.executable, monitor.executable) == ('sim', 'monitor')
    assert [s.fully_qualified_name for s in (sim, monitor)] == ['/gear_sim', '/gear_monitor']
    assert sim.parameters == monitor.parameters == {}      # all from the parameter file
    for namespace in ('', '/'):
        assert [s.namespace for s in twin(namespace)] == ['/', '/']
    for namespace in ('left', '/left', '/left/'):
        assert [s.fully_qualified_name for s in twin(namespace)] == [
            '/left/gear_sim', '/left/gear_monitor']
    # time_scale:=1 from the command line: a double, or rcl refuses it for gear_sim
    for given in ('1', 1, '1.0'):
        got = twin(sim_parameters={'time_scale': given})[0].parameters['time_scale']
        assert got == 1.0 and type(got) is float
    # no omega / backlash argument: no override (the parameter file's value stays)
    sim, monitor = twin('left', {'time_scale': '0.004'})
    assert sim.parameters == {'time_scale': 0.004} and monitor.parameters == {}
    given = {'time_scale': '1', 'omega': '2.7', 'backlash': '0.5'}
    sim, monitor = twin('left', given)
    assert list(sim.parameters.items()) == [('time_scale', 1.0), ('omega', 2.7), ('backlash', 0.5)]
    assert all(type(v) is float for v in sim.parameters.values())
    assert monitor.parameters == {} and given['omega'] == '2.7'          # the input untouched
    assert sim.command('python')[3:] == ['--ros-args', '-r', '__node:=gear_sim', '-r',
                                         '__ns:=/left', '-p', 'time_scale:=1.0', '-p',
                                         'omega:=2.7', '-p', 'backlash:=0.5']
    assert twin(sim_parameters={'samples_per_period': 4, 'preset': 'seed'})[0].parameters == {
        'samples_per_period': 4, 'preset': 'seed'}                       # not doubles: as given
    sim, monitor = twin('/x', {'omega': 2.5}, {'hop_periods': 8}, hardware_id='x')
    assert sim.parameters == {'omega': 2.5, 'hardware_id': 'x'}
    assert monitor.parameters == {'hop_periods': 8, 'hardware_id': 'x'}
    assert twin()[0].command('python')[3:] == ['--ros-args', '-r', '__node:=gear_sim']  # root


@pytest.mark.parametrize('sim_parameters, words', [
    ({'omega': '-1'}, r'omega must be in \[0.01, 20\], got -1'),
    ({'omega': 25.0}, r'omega must be in \[0.01, 20\]'),
    ({'backlash': '-0.5'}, r'backlash must be in \[0, 10\], got -0.5'),
    ({'omega': 'fast'}, "omega must be a number, got 'fast'"),
    ({'omega': True}, 'omega must be a number'),
    ({'time_scale': 'nan'}, 'time_scale must be finite'),
    ({'time_scale': ''}, 'time_scale must be a number'),
    ({'k11': 'inf'}, 'k11 must be finite')])
def test_twin_rejects_what_the_sim_would(sim_parameters, words):
    with pytest.raises(ValueError, match=words):
        twin('left', sim_parameters)


def test_compose_is_one_twin_per_namespace(monkeypatch):
    """``compose`` builds each twin with ``twin``; its specs are what they were before it did."""
    sim = {'time_scale': 0.05}
    before = [
        NodeSpec('sim', 'gear_sim', '/gear_1', {'time_scale': 0.05, 'omega': 2.4,
                                                'hardware_id': 'gear_1'}),
        NodeSpec('monitor', 'gear_monitor', '/gear_1', {'hop_periods': 8,
                                                        'hardware_id': 'gear_1'}),
        NodeSpec('sim', 'gear_sim', '/gear_2', {'time_scale': 0.05, 'omega': 2.9,
                                                'hardware_id': 'gear_2'}),
        NodeSpec('monitor', 'gear_monitor', '/gear_2', {'hop_periods': 8,
                                                        'hardware_id': 'gear_2'}),
        NodeSpec('record', 'gear_recorder', '/', {}, ('--output', 'x.mcap'))]
    specs = compose(2, [2.4, 2.9], None, sim, {'hop_periods': 8},
                    record_arguments=('--output', 'x.mcap'))
    assert specs == before
    assert [list(s.parameters) for s in specs] == [list(s.parameters) for s in before]
    assert sim == {'time_scale': 0.05}                                   # the input untouched
    calls = []

    def spy(*args, **kwargs):
        calls.append((args, kwargs))
        return [NodeSpec('sim', 'spy', '/spy')]
    monkeypatch.setattr(fleet, 'twin', spy)
    assert [s.name for s in compose(2, [2.4, 2.9], None, sim, {'hop_periods': 8},
                                    record=False)] == ['spy', 'spy']
    assert calls == [(('/gear_1', {'time_scale': 0.05, 'omega': 2.4}, {'hop_periods': 8}),
                      {'hardware_id': 'gear_1'}),
                     (('/gear_2', {'time_scale': 0.05, 'omega': 2.9}, {'hop_periods': 8}),
                      {'hardware_id': 'gear_2'})]


@pytest.mark.parametrize('kwargs, words', [({'count': 0}, 'count'),
                                           ({'count': 2, 'omegas': [2.3, 2.4, 2.5]}, 'one omega'),
                                           ({'count': 2, 'omega_range': (2.0, 30.0)}, 'omega')])
def test_compose_rejects_what_cannot_run(kwargs, words):
    with pytest.raises(ValueError, match=words):
        omegas_for(**kwargs)


def test_yaml_values_keep_their_type():
    # rcl reads 1e-05 as a string: a float literal needs its dot
    assert [yaml_value(v) for v in (3, 0.05, 1e-05, 2e6, False, [0.0, 1.5])] == [
        '3', '0.05', '1.0e-05', '2000000.0', 'false', '[0.0, 1.5]']


def test_the_recorder_selects_every_namespace():
    pytest.importorskip('rclpy')
    from gear_twin.nodes.record import default_selection
    assert all(map(default_selection, ('/gear/state', '/gear_1/gear/state', '/a/b/gear/regime',
                                       '/diagnostics')))
    assert not any(map(default_selection, ('/rosout', '/gearbox/state', '/parameter_events')))


def test_the_monitor_checks_every_params_message():
    pytest.importorskip('rclpy')
    from gear_twin.core.presets import preset
    from gear_twin.core.streams import parse_params
    good = {'params': preset('seed').as_dict(), 'steps_per_period': 256,
            'samples_per_period': 32, 'epoch': 1, 'since_cycle': 0.0, 'omega_n_rad_s': 11950.0,
            'b_c_m': 1e-5}
    assert parse_params(json.dumps(good), 'data')['model'] == preset('seed')
    for change, mode, words in (({'samples_per_period': 0}, 'twin', 'samples_per_period'),
                                ({'samples_per_period': 7}, 'twin', 'does not divide'),
                                ({'samples_per_period': 2}, 'data', 'divisible by 4'),
                                ({'steps_per_period': True}, 'twin', 'steps_per_period'),
                                ({'b_c_m': 0.0}, 'data', 'b_c_m'),
                                ({'since_cycle': float('nan')}, 'twin', 'since_cycle'),
                                ({'params': {'k11': -1.0}}, 'twin', 'k11'),
                                ({'params': 3}, 'twin', 'mapping'),
                                ({'epoch': '1'}, 'twin', 'epoch')):
        with pytest.raises(ValueError, match=words):
            parse_params(json.dumps(dict(good, **change)), mode)
    for text, words in (('[]', 'JSON object'), ('{', 'not JSON'), ('{}', 'params')):
        with pytest.raises(ValueError, match=words):
            parse_params(text)


@pytest.mark.ros
def test_gear_twin_fleet_runs_two_twins_apart_and_stops_them_all(tmp_path):
    """``gear-twin fleet --count 2 ...`` as README writes it; SIGINT stops every process."""
    pytest.importorskip('rclpy')
    from diagnostic_msgs.msg import DiagnosticStatus
    from gear_twin.io.bag import read_log
    from gear_twin.nodes import common
    from gear_twin.testing.probe import stop, TwinProbe, wait_until

    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    out = tmp_path / 'fleet.mcap'
    log = open(tmp_path / 'fleet.log', 'w')
    probes = {ns: TwinProbe(DOMAIN_ID, 'gear_twin_fleet_probe', namespace=ns)
              for ns in ('/gear_1', '/gear_2')}
    omegas = {'/gear_1': 3.0, '/gear_2': 2.7}
    proc = subprocess.Popen([GEAR_TWIN, 'fleet', '--count', '2', '--omegas', '3.0', '2.7',
                             '--time-scale', '0.05', '--samples-per-period', '16', '--output',
                             str(out)], cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        for ns, probe in probes.items():
            wait_until(lambda: len(probe.batches['state']) >= 5 or proc.poll() is not None,
                       STARTUP_S, f'{ns}/gear/state')
            assert proc.poll() is None, (tmp_path / 'fleet.log').read_text()
        for ns, probe in probes.items():
            name = ns.strip('/')
            status = wait_until(lambda: [
                s for _, s in probe.statuses(f'{name}/gear_monitor: regime')
                if s.level == DiagnosticStatus.OK], 60, f'{ns} OK')[-1]
            values = {kv.key: kv.value for kv in status.values}
            assert status.hardware_id == name and float(values['omega']) == omegas[ns]
            sim_status = wait_until(lambda: probe.statuses(f'{name}/gear_sim: simulation'), 10,
                                    f'{ns} sim status')[-1][1]
            assert sim_status.hardware_id == name
            # no cross-talk: every sample and every announcement of this namespace is its own
            rows = np.concatenate([common.read_batch(m)[1] for _, m in probe.batches['state']])
            assert np.all(rows[:, 8] == omegas[ns])
            assert probe.latest_params()['params']['omega'] == omegas[ns]
            assert [r.name for _, r in probe.regimes] == [f'{name}/gear_monitor: regime'] * len(
                probe.regimes)
        node = probes['/gear_1'].node
        for topic in ('/gear_1/gear/regime', '/gear_2/gear/regime'):
            wait_until(lambda: 'gear_recorder' in [
                e.node_name for e in node.get_subscriptions_info_by_topic(topic)], 30,
                f'the recorder subscribing {topic}')
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60) == 0, (tmp_path / 'fleet.log').read_text()
    finally:
        stop(proc)
        log.close()
        for probe in probes.values():
            probe.close()
    text = (tmp_path / 'fleet.log').read_text()
    assert 'Traceback' not in text and 'not continuous' not in text, text
    got, report = read_log(out)
    topics = {m.topic for m in got}
    assert {'/gear_1/gear/state', '/gear_2/gear/state', '/gear_1/gear/regime',
            '/gear_2/gear/params', '/diagnostics'} <= topics, topics
    # the recorder's own account: every twin's stream checked, nothing lost
    from gear_twin.io.bag.losses import recorder_counts
    counts = recorder_counts(out)
    assert counts['total']['lost'] == 0 and counts['total']['received'] > 0, counts
    assert counts['topics']['/gear_2/gear/state']['written'] == sum(
        m.topic == '/gear_2/gear/state' for m in got)


@pytest.mark.ros
def test_gear_twin_fleet_stops_everything_when_a_sim_exits(tmp_path):
    """A sim that cannot start (time_scale out of range) ends the fleet, as the launch does."""
    pytest.importorskip('rclpy')
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    proc = subprocess.run([GEAR_TWIN, 'fleet', '--count', '1', '--time-scale', '100',
                           '--no-record'], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=STARTUP_S)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert '/gear_1/gear_sim exited (2): stopping the fleet' in out and 'time_scale' in out
    assert 'Traceback' not in out, out


def _children(pid):
    """Return the pids of a process's children (/proc)."""
    kids = []
    for task in os.listdir(f'/proc/{pid}/task'):
        with open(f'/proc/{pid}/task/{task}/children') as f:
            kids += [int(k) for k in f.read().split()]
    return kids


def _alive(pid):
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except FileNotFoundError:
        return False


@pytest.mark.ros
def test_a_killed_fleet_takes_its_nodes_with_it(tmp_path):
    """SIGKILL of `gear-twin fleet`: its nodes (own sessions) get SIGTERM from the kernel."""
    import time
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    proc = subprocess.Popen([GEAR_TWIN, 'fleet', '--count', '1', '--no-record'], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert 'processes:' in proc.stdout.readline()
        kids = _children(proc.pid)
        assert len(kids) == 2 and all(_alive(k) for k in kids)
        time.sleep(3.0)                       # the nodes well into their start
    finally:
        proc.kill()
        proc.wait()
    deadline = time.monotonic() + 60
    while any(_alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(k) for k in kids)

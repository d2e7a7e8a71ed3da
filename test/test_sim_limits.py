"""
gear_sim's start-up and live checks.

What ``ros2 param dump`` writes starts a sim again, and a forcing frequency too low for the RK4
step is refused with its reason, at start-up and live.

The step bound is checked against the stepper itself: just above it the seed model runs, just
below it diverges. The sims run as the README documents them (``gear-twin sim --ros-args``).
"""

import contextlib
import math
import os
import signal
import subprocess
import sys

import pytest
import yaml

rclpy = pytest.importorskip('rclpy')

from rcl_interfaces.msg import ParameterType  # noqa: E402

from gear_twin.core import step_stability  # noqa: E402
from gear_twin.core.presets import preset  # noqa: E402
from gear_twin.core.stepper import GearStepper, static_equilibrium  # noqa: E402
from gear_twin.testing.probe import killed_on_exit, TwinProbe, wait_for  # noqa: E402

pytestmark = pytest.mark.ros

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GEAR_TWIN = os.path.join(os.path.dirname(sys.executable), 'gear-twin')
DOMAIN_ID = 120 + os.getpid() % 30
FAST = ['-p', 'time_scale:=0.05', '-p', 'warmup_periods:=10', '-p', 'samples_per_period:=16']
STARTUP_S = 120.0   # a cold numba cache compiles the kernels first


def env():
    out = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    out.setdefault('NUMBA_CACHE_DIR', os.path.join(ROOT, '.cache', 'numba'))
    return out


@contextlib.contextmanager
def running_sim(args, log_path):
    """Run ``gear-twin sim --ros-args ARGS`` for the ``with`` body (killed if still running)."""
    with open(log_path, 'w') as log:
        proc = subprocess.Popen([GEAR_TWIN, 'sim', '--ros-args', *args], cwd=ROOT, env=env(),
                                stdout=log, stderr=subprocess.STDOUT,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        with killed_on_exit(proc):
            yield proc


def python_values(dump):
    return {n: rclpy.parameter.parameter_value_to_python(v) for n, v in dump.items()}


@pytest.mark.parametrize('steps', [16, 64])
def test_the_rk4_step_bound_separates_running_from_diverging(steps):
    """The seed model integrates at 1.02 x the lowest omega and diverges at 0.98 x."""
    base = preset('seed')
    low = step_stability.min_omega(base, steps)
    assert 0 < low < base.omega
    for factor, diverges in ((1.02, False), (0.98, True)):
        model = base.with_changes(omega=low * factor)
        stepper = GearStepper(model, steps, static_equilibrium(model) + 0.01)
        stepper.advance(steps * 400)
        assert bool(stepper.diverged()[0]) == diverges, (steps, factor, low)


def test_the_step_check_names_omega_and_the_lowest_value():
    with pytest.raises(ValueError) as info:
        step_stability.check_step(preset('seed').with_changes(omega=0.01), 64)
    text = str(info.value)
    assert '\n' not in text and 'omega' in text and 'steps_per_period' in text, text
    low = step_stability.min_omega(preset('seed'), 64)
    assert f'{math.ceil(low * 1e4) / 1e4:g}' in text, text
    step_stability.check_step(preset('seed'), 64)


def test_omega_below_the_step_bound_cannot_start():
    proc = subprocess.run([GEAR_TWIN, 'sim', '--ros-args', '-p', 'omega:=0.01', '-p',
                           'steps_per_period:=64'], cwd=ROOT, env=env(), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'omega' in lines[0] and 'steps_per_period' in lines[0], \
        proc.stderr
    assert 'Traceback' not in proc.stderr


def test_empty_harmonics_start_live_limits_and_the_dump_round_trip(tmp_path):
    probe = TwinProbe(DOMAIN_ID, 'gear_twin_limits_probe')
    copy = TwinProbe(DOMAIN_ID, 'gear_twin_limits_copy', namespace='/copy')
    try:
        with running_sim([*FAST, '-p', 'stiffness_harmonics:=[]'],
                         tmp_path / 'sim.log') as proc:
            wait_for(lambda: probe.latest_params() or proc.poll() is not None, STARTUP_S,
                     'the sim running')
            assert proc.poll() is None, (tmp_path / 'sim.log').read_text()
            assert probe.latest_params()['params']['stiffness_harmonics'] == []
            dump = probe.dump_parameters('/gear_sim')
            assert dump['stiffness_harmonics'].type == ParameterType.PARAMETER_DOUBLE_ARRAY
            # Live: a forcing frequency the step cannot follow, directly or as a ramp's end.
            result = probe.set_parameter('omega', 0.01)
            assert not result.successful and 'steps_per_period' in result.reason, result
            ramp_end, start_ramp = probe.set_parameters('/gear_sim', {'ramp_end': 0.01,
                                                                      'ramp_parameter': 'omega'})
            assert ramp_end.successful     # no ramp yet: only a ramp's ends must run
            assert not start_ramp.successful and 'steps_per_period' in start_ramp.reason, \
                start_ramp
            assert probe.set_parameter('ramp_end', 2.9).successful
            assert probe.set_parameter('omega', 2.9).successful
            dump = probe.dump_parameters('/gear_sim')
            params = python_values(dump)
            params_file = tmp_path / 'gear_sim.yaml'
            params_file.write_text(yaml.safe_dump({'/copy/gear_sim':
                                                   {'ros__parameters': params}}))
            with running_sim(['-r', '__ns:=/copy', '--params-file', str(params_file)],
                             tmp_path / 'copy.log') as again:
                wait_for(lambda: copy.latest_params() or again.poll() is not None, STARTUP_S,
                         'the copy running')
                assert again.poll() is None, (tmp_path / 'copy.log').read_text()
                assert python_values(copy.dump_parameters('/copy/gear_sim')) == params
                again.send_signal(signal.SIGINT)
                assert again.wait(20) == 0
            proc.send_signal(signal.SIGINT)
            assert proc.wait(20) == 0
        for log in ('sim.log', 'copy.log'):
            assert 'Traceback' not in (tmp_path / log).read_text()
    finally:
        copy.close()
        probe.close()

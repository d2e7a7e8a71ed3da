"""The state observer and the operating-point follower against the independent asset emulator."""

from dataclasses import replace
import math

import numpy as np
import pytest

from gear_twin.asset.emulator import AssetEmulator, Profile
from gear_twin.core import geometry
from gear_twin.core.asset_observer import LoadMeter
from gear_twin.core.observer import B_INDEX, ERROR, GearObserver, ObserverConfig, OK, WARN
from gear_twin.core.operating_point import OperatingPointFollower
from gear_twin.core.params import Z5
from gear_twin.core.presets import preset
from gear_twin.core.stepper import GearStepper
from gear_twin.offline.tracking import track

TE = ('transmission_error_m',)


@pytest.mark.parametrize('omega, warmup', [(2.3, 300), (2.52, 300), (3.0, 1000)])
def test_transmission_error_alone_tracks_the_asset_with_the_backlash_off(omega, warmup):
    """
    z5 to its own uncertainty and the backlash learned, from a prior 5 % high.

    At omega 3.0 the asset is on its period-1 orbit (1000 periods after its start), whose
    contact reaches only z5 = 1.107: a filter whose own trajectory stays out of contact below
    its prior b = 1.05 never learns b (its variance stays the prior's).
    """
    asset = preset('seed').with_changes(omega=omega)
    twin = asset.with_changes(backlash=1.05 * asset.backlash)
    run = track(asset, twin, TE, periods=150, warmup_periods=warmup)
    # A consistent filter's mean squared error is its mean variance: the bound of 3 standard
    # deviations leaves room for the errors' correlation over a 50-period window.
    assert run.z5_rms(100) <= 3.0 * run.z5_std(100)
    assert run.z5_rms(100) <= 0.03
    b_sd = math.sqrt(run.run.cov_diag[-1, B_INDEX])
    assert b_sd <= ObserverConfig.settle_backlash_std * run.backlash[-1]
    assert abs(run.run.estimate[-1, B_INDEX] - run.backlash[-1]) <= 4.0 * b_sd
    assert not [r for r in run.run.reason if r.startswith('model mismatch')]


def test_the_published_trajectory_of_a_periodic_asset_reads_its_period():
    """
    The monitor's windows on the observer node's gear/state at omega 3.0 read period 1.

    The asset on its period-1 orbit, the transmission error at 30 dB, the prior backlash 5 %
    high: once the filter has settled (from period 100 on) every window of the monitor's
    defaults on the published trajectory reads period-1, as the asset's own state does; a
    re-seed of that trajectory from the estimate is a jump the period test reads.
    """
    from gear_twin.core.asset_observer import AssetObserver
    from gear_twin.core.window import TIME_COLUMN, WindowTracker
    from gear_twin.offline.tracking import observer_windows
    asset = preset('seed').with_changes(omega=3.0)
    scales = geometry.seed_scales()
    emu = AssetEmulator(asset, snr_db=30.0, warmup_periods=1000)
    ao = AssetObserver(asset.with_changes(backlash=1.05 * asset.backlash), TE,
                       [emu.noise_std[2]])
    data = emu.run(400 * 2 * math.pi / (3.0 * scales.omega_n_rad_s))
    events = observer_windows(ao, data, WindowTracker(64, 16, 2))
    t_settled = scales.nondimensional_time(data.time_s[0]) + 100 * 2 * math.pi / 3.0
    late = [e for e in events if e.rows[0, TIME_COLUMN] >= t_settled]
    assert len(late) >= 2
    assert [(e.result.regime, e.result.period) for e in late] == [('periodic', 1)] * len(late)


def _asset_samples(periods=40, omega=2.3):
    """Return (twin params, observer config, cycles, model-unit TE samples, true z5)."""
    params = preset('seed').with_changes(omega=omega)
    scales = geometry.seed_scales()
    emu = AssetEmulator(params, snr_db=30.0, warmup_periods=300)
    data = emu.run(periods * 2 * math.pi / (omega * scales.omega_n_rad_s))
    te = data.channels[:, 2] / scales.b_c_m
    config = ObserverConfig(channels=TE, noise_std=(emu.noise_std[2] / scales.b_c_m,),
                            saturation=(5.0,))
    return params, config, data.phase / (2 * math.pi), te, data.state[:, Z5]


def test_bad_input_is_rejected_or_restarts_with_a_reason_never_raises():
    params, config, cycles, te, _ = _asset_samples()
    obs = GearObserver(params, config)
    for c, y in zip(cycles[:200], te[:200]):
        obs.update(c, [y], params.omega)
    last = cycles[199]
    cases = [
        ((last + 0.05, [math.nan], params.omega), ERROR, 'no usable channel'),
        ((last + 0.10, [9.0], params.omega), ERROR, 'saturated'),
        ((last + 0.02, [te[200]], params.omega), ERROR, 'not after the last'),
        ((last + 0.15, [te[201]], 0.0), ERROR, 'speed zero'),
        ((last + 0.15, [te[201]], -2.3), ERROR, 'speed zero'),
        ((last + 0.15, [te[201]], 25.0), ERROR, "outside the model's range [0.01, 20]"),
        ((math.nan, [te[201]], params.omega), ERROR, 'phase not finite'),
        ((1e17, [te[201]], params.omega), ERROR, "beyond the filter's range"),
        ((-1e17, [te[201]], params.omega), ERROR, "beyond the filter's range"),
        ((last + 0.15, [1.0, 2.0], params.omega), ERROR, '2 channels'),
        ((last + 0.15, 'x', params.omega), ERROR, 'not numbers'),
        ((last + 10.0, [te[201]], params.omega), ERROR, 'gap of'),
        ((last - 10.0, [te[201]], params.omega), ERROR, 'time went back'),
    ]
    for args, level, words in cases:
        u = obs.update(*args)
        assert u.level == level and words in u.reason, (args, u.level, u.reason)
        assert np.all(np.isfinite(u.estimate))
    assert obs.restarts == 2
    assert 'went back' in obs.restart_reason


@pytest.mark.parametrize('method', ['ekf', 'ukf'])
@pytest.mark.parametrize('index, value, words', [
    (Z5, math.inf, 'diverged: estimate not finite'),
    (B_INDEX, 12.0, 'diverged: backlash')])
def test_a_diverged_estimate_restarts_with_its_reason(method, index, value, words):
    params, config, cycles, te, _ = _asset_samples(10)
    obs = GearObserver(params, replace(config, method=method))
    obs.update(cycles[0], [te[0]], params.omega)
    obs.x[index] = value
    u = obs.update(cycles[1], [te[1]], params.omega)
    assert u.restarted and u.level == ERROR and u.reason.startswith(words), u.reason
    if index == B_INDEX:                    # a b out of the model's range restarts from the prior
        assert obs.x[B_INDEX] == params.backlash
    assert np.all(np.isfinite(obs.estimate))
    u = obs.update(cycles[2], [te[2]], params.omega)
    assert u.level == OK


def _stream_with_bad_samples(periods=30):
    """Return (params, config, cycles, Y (n, 1), omegas): TE samples with bad ones mixed in."""
    params, config, cycles, te, _ = _asset_samples(periods)
    cycles, Y, omegas = cycles.copy(), te[:, None].copy(), np.full(cycles.size, params.omega)
    Y[150, 0] = math.nan                        # a channel missing
    Y[160, 0] = 9.0                             # saturated (config's full scale 5)
    cycles[170] = cycles[169]                   # not after the last
    omegas[180] = 25.0                          # out of the model's range
    cycles[190:] += 10.0                        # a gap: a restart
    return params, config, cycles, Y, omegas


def _python_path(obs):
    """Make ``obs`` take every sample on its per-sample Python path."""
    obs._take_run = lambda *args: (0, (np.empty(0), np.empty((0, 6)),
                                       np.empty(0, dtype=np.int64)))
    return obs


@pytest.mark.parametrize('method, estimate_backlash', [('ukf', True), ('ukf', False),
                                                       ('ekf', True)])
def test_a_compiled_run_of_samples_is_the_python_path_bit_for_bit(method, estimate_backlash):
    """
    A run of samples in one compiled call gives every number and word of the Python path.

    ``update_many`` (``integrate.filter_run``), in one batch or in batches of 7, through
    rejected samples, a missing and a saturated channel and a restart.
    """
    params, config, cycles, Y, omegas = _stream_with_bad_samples()
    config = replace(config, method=method, estimate_backlash=estimate_backlash)
    reference = _python_path(GearObserver(params, config)).update_many(cycles, Y, omegas)
    assert reference.restarted.sum() == 1
    assert sum(r.startswith('rejected') for r in reference.reason) == 2
    whole = GearObserver(params, config).update_many(cycles, Y, omegas)
    pieces = GearObserver(params, config)
    parts = [pieces.update_many(cycles[i:i + 7], Y[i:i + 7], omegas[i:i + 7])
             for i in range(0, cycles.size, 7)]
    for run in (whole, parts):
        runs = run if isinstance(run, list) else [run]
        for name in ('cycle', 'estimate', 'cov_diag', 'innovation', 'nis', 'nis_sum',
                     'nis_dof', 'p_value', 'restarted'):
            got = np.concatenate([getattr(r, name) for r in runs])
            np.testing.assert_array_equal(got, getattr(reference, name), err_msg=name)
        assert sum((r.level for r in runs), []) == reference.level
        assert sum((r.reason for r in runs), []) == reference.reason
        for name in ('grid_cycles', 'grid_states'):
            got = np.concatenate([getattr(r, name) for r in runs])
            np.testing.assert_array_equal(got, getattr(reference, name), err_msg=name)
    one = GearObserver(params, config)
    u = [one.update(c, y, w) for c, y, w in zip(cycles, Y, omegas)]
    np.testing.assert_array_equal([v.estimate for v in u], reference.estimate)
    assert [v.reason for v in u] == reference.reason


def test_the_published_rows_do_not_depend_on_how_the_samples_are_batched():
    """
    The observer's rows are the same, bit for bit, in batches of 64 and of 5.

    ``AssetObserver.vibration`` (the operating point the same for both) through a restart at
    a gap; a batch before any operating point is rejected with its reason.
    """
    from gear_twin.core.asset_observer import AssetObserver
    asset = preset('seed').with_changes(omega=2.52)
    scales = geometry.seed_scales()
    emu = AssetEmulator(asset, snr_db=30.0, warmup_periods=300)
    data = emu.run(30 * 2 * math.pi / (2.52 * scales.omega_n_rad_s))
    keep = np.ones(data.time_s.size, dtype=bool)
    keep[200:260] = False                       # 3.75 periods lost: a gap, the filter restarts
    names = ['time_s'] + list(geometry.MEASURED_CHANNELS)
    table = np.column_stack([data.time_s, data.channels])[keep]
    shaft = np.column_stack([data.time_s, data.shaft_angle_rad, data.shaft_speed_rad_s,
                             data.load_torque_n_m])[keep]
    out = {}
    for batch in (64, 5):
        ao = AssetObserver(asset.with_changes(backlash=1.05 * asset.backlash), TE,
                           [emu.noise_std[2]])
        res = ao.vibration(names, table[:5])    # before any operating point: rejected
        assert res.rejected == 5 and res.level == ERROR and 'no operating point' in res.reason
        pulses = list(data.tach_s)[::-1]
        for i in range(shaft.shape[0]):         # the same operating point for every batch
            while pulses and pulses[-1] <= shaft[i, 0]:
                ao.tach(float(pulses.pop()))
            ao.joint_state(*(float(v) for v in shaft[i]))
        got = []
        for start in range(5, table.shape[0], batch):
            res = ao.vibration(names, table[start:start + batch])
            got.append((res.state_rows, res.observer_rows, res.restarts))
        out[batch] = (np.concatenate([g[0] for g in got]), np.concatenate([g[1] for g in got]),
                      sum(g[2] for g in got), ao.epoch, ao.reseeds)
    assert out[64][2] == 1                      # the gap restarted the filter once
    np.testing.assert_array_equal(out[64][0], out[5][0])
    np.testing.assert_array_equal(out[64][1], out[5][1])
    assert out[64][2:] == out[5][2:]


@pytest.mark.parametrize('method', ['ukf', 'ekf'])
def test_hostile_batches_and_shaft_states_never_raise_or_warn(method):
    """
    Hostile vibration batches and shaft states give a level and a reason, never a warning.

    NaN, inf, 1e300 and denormal values in any column, times going back and jumping, joint
    states with NaN, zero, negative and huge speeds between the batches.
    """
    import warnings
    from gear_twin.core.asset_observer import AssetObserver
    rng = np.random.default_rng(1)
    names = ['time_s'] + list(geometry.MEASURED_CHANNELS)
    params = preset('seed')
    bad = [math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -1.0, 1e17, 5e-324]
    scales = geometry.seed_scales()
    dt = 1.0 / (16 * scales.mesh_frequency_hz(params.omega))
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        for trial in range(40):
            channels = list(rng.choice(geometry.MEASURED_CHANNELS, rng.integers(1, 4),
                                       replace=False))
            ao = AssetObserver(params, channels, [1e-3] * len(channels), method=method,
                               saturation=(1e-5,) * len(channels) if trial % 3 == 0 else None)
            speed = float(geometry.shaft_speed_from_omega(params.omega, ao.design, ao.scales))
            ao.joint_state(0.0, 0.0, speed, 1.0)
            ao.tach(0.0)
            t = 0.0
            for _ in range(6):
                n = int(rng.integers(1, 40))
                times = t + dt * np.arange(n) * rng.choice([1, 1, 1, -1, 30])
                rows = np.column_stack([times, rng.normal(0.0, 1e-6, (n, 3))])
                for k in rng.integers(0, 4 * n, 5):
                    rows[k // 4, k % 4] = rng.choice(bad)
                if math.isfinite(times[-1]):
                    t = times[-1] + dt
                res = ao.vibration(names, rows)
                assert res.level in (OK, WARN, ERROR) and (res.level == OK or res.reason)
                assert res.observer_rows.shape[1] == 23 and res.state_rows.shape[1] == 10
                rows_out = res.observer_rows.shape[0]      # every sample a row or rejected
                assert rows_out <= n and rows_out + res.rejected >= n
                if rng.random() < 0.3:
                    ao.joint_state(t, float(rng.choice([0.0, math.nan, 1e300, -5.0])),
                                   float(rng.choice([speed, 0.0, -speed, math.nan, 1e9])), None)


def test_the_regular_grid_holds_every_grid_point_once_in_order():
    params, config, cycles, te, _ = _asset_samples(10)
    obs = GearObserver(params, config)
    grid = []
    for c, y in zip(cycles, te):
        grid.extend(obs.update(c, [y], params.omega).grid_cycles)
    step = 1.0 / config.samples_per_period
    assert np.allclose(np.diff(grid), step)
    assert grid[-1] <= cycles[-1] + 0.5 / config.steps_per_period


def test_the_prediction_jacobian_is_the_product_of_the_step_maps_inside_one_branch():
    """In the dead zone the model is affine: the EKF lanes' Jacobian is the maps' product."""
    params = preset('seed').with_changes(omega=2.3)
    obs = GearObserver(params, ObserverConfig(channels=TE, noise_std=(0.01,), method='ekf'))
    z = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])                # free flight: |z5| < b
    obs.x[:6] = z
    obs.step_index, obs.P = 0, np.eye(7)
    obs._omega = params.omega
    obs._predict(params.omega, 8)
    F = obs.P[:6, :6] - obs._process_noise(8 * 2 * math.pi / (2.3 * 128))[:6, :6]
    stepper = GearStepper(params, 128)
    M = np.eye(6)
    for k in range(8):
        M = stepper.maps[0, 1, k, :36].reshape(6, 6) @ M        # branch index 1: the dead zone
    np.testing.assert_allclose(F, M @ M.T, atol=1e-6)


def test_the_unscented_steps_are_the_kalman_filter_on_a_linear_model():
    """
    The unscented transform is exact for a linear map (Julier and Uhlmann 2004).

    The compiled prediction's moments of linearly mapped sigma points are A C A^T + Q, and the
    correction with the transmission error at a grid phase (z5 + epsilon cos(phase): linear in
    x) is the Kalman filter's update with H = e5.
    """
    from gear_twin.core.integrate import ukf
    params = preset('seed').with_changes(omega=2.3)
    obs = GearObserver(params, ObserverConfig(channels=TE, noise_std=(0.01,), method='ukf'))
    rng = np.random.default_rng(5)
    G = rng.normal(0.0, 0.05, (7, 7))
    x0, C0 = np.array([0.1, -0.2, 0.05, 0.3, 0.8, -0.4, 1.0]), G @ G.T + 1e-4 * np.eye(7)
    obs.x[:], obs.P[:, :] = x0, C0
    X = obs._sigma_points()
    A = np.eye(7) + rng.normal(0.0, 0.1, (7, 7))
    A[6] = np.eye(7)[6]                          # b is a lane's parameter: the steps keep it
    Q = 1e-3 * np.eye(7)
    x, C = np.empty(7), np.empty((7, 7))
    ukf.ukf_moments(np.ascontiguousarray((A @ X)[:6]), X[6].copy(), obs._wm, obs._wc, Q, x, C)
    np.testing.assert_allclose(x, A @ x0, rtol=0, atol=1e-13)
    np.testing.assert_allclose(C, A @ C0 @ A.T + Q, rtol=0, atol=1e-13)

    y, noise_var, nu = np.array([0.9]), np.array([1e-4]), np.empty(1)
    x1, C1 = x0.copy(), C0.copy()
    nis = ukf.ukf_correct(X, obs._wm, obs._wc, obs._packed, obs._tab, obs._harm, params.omega,
                          0, 0.0, y, np.array([2], dtype=np.int64), noise_var, x1, C1, nu)
    S = C0[4, 4] + noise_var[0]
    innovation = y[0] - x0[4] - params.epsilon          # cos(phase) = 1 at grid step 0
    K = C0[:, 4] / S
    np.testing.assert_allclose(nu, [innovation], rtol=0, atol=1e-14)
    np.testing.assert_allclose(x1, x0 + K * innovation, rtol=0, atol=1e-13)
    np.testing.assert_allclose(C1, C0 - np.outer(K, K) * S, rtol=0, atol=1e-13)
    assert nis == pytest.approx(innovation ** 2 / S, rel=1e-12)


@pytest.mark.parametrize('offset_steps', [0.0, 0.4, -0.5])
def test_the_compiled_measurement_is_the_measurement_model(offset_steps):
    """
    ``integrate.ekf.measurement`` against ``observer.measure`` (``geometry.measured_channels``).

    Columns in all three mesh branches, with bearing clearances, at a grid phase plus an offset
    (one Euler step from the grid phase, as both define it). Tolerance: rounding of values of
    order 1 to 100 (the accelerations), whose phase the two evaluate differently (angle addition
    from the grid phase against cos and sin of the full phase).
    """
    from gear_twin.core.integrate import ekf
    from gear_twin.core.integrate.forcing import forcing_table, harmonics_table
    from gear_twin.core.observer import measure, model_rhs
    params = preset('seed').with_changes(omega=2.52, bearing_clearances=True)
    N, kp = 128, 37
    rng = np.random.default_rng(3)
    X = np.vstack([rng.normal(0.0, 1.5, (6, 12)), rng.uniform(0.5, 1.5, (1, 12))])
    phase = 2 * math.pi * kp / N
    dt = offset_steps * 2 * math.pi / (params.omega * N)
    Z = X[:6] + dt * model_rhs(params, X[:6], X[6], phase)
    want = measure(params, geometry.MEASURED_CHANNELS, Z, X[6], phase + dt * params.omega)
    got = ekf.measurement(X, params.packed(), forcing_table(params, N),
                          harmonics_table([params], N)[0], params.omega, kp, offset_steps,
                          np.arange(3, dtype=np.int64))
    assert {int(np.sign(z5 - b)) if abs(z5) > b else 0 for z5, b in zip(Z[4], X[6])} == \
        {-1, 0, 1}
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_config_errors_name_the_setting():
    with pytest.raises(ValueError, match='channels'):
        ObserverConfig(channels=('accel',), noise_std=(1.0,))
    with pytest.raises(ValueError, match='noise_std'):
        ObserverConfig(channels=TE, noise_std=(0.0,))
    with pytest.raises(ValueError, match='samples_per_period'):
        ObserverConfig(channels=TE, noise_std=(1.0,), samples_per_period=12)
    with pytest.raises(ValueError, match='method'):
        ObserverConfig(channels=TE, noise_std=(1.0,), method='pf')


def test_the_follower_tracks_a_speed_ramp_and_locks_the_phase_to_the_shaft():
    params = preset('seed').with_changes(omega=2.6)
    scales = geometry.seed_scales()
    period_s = 2 * math.pi / (2.6 * scales.omega_n_rad_s)
    emu = AssetEmulator(params, profile=Profile.ramp(2.6, 2.4, 400 * period_s), warmup_periods=0,
                        sample_rate_hz=20000.0)
    data = emu.run(450 * period_s)
    follower = OperatingPointFollower()
    omega, phase = [], []
    for i in range(0, data.time_s.size, 10):       # joint states at a tenth of the rate
        t = float(data.time_s[i])
        assert follower.add_joint_state(t, data.shaft_angle_rad[i], data.shaft_speed_rad_s[i],
                                        data.load_torque_n_m[i]) == ''
        for j in range(i, min(i + 10, data.time_s.size)):   # read between the updates
            omega.append(follower.omega(float(data.time_s[j])))
            phase.append(follower.phase(float(data.time_s[j])))
    omega, phase = np.array(omega), np.array(phase)
    n = omega.size
    assert np.max(np.abs(omega[20:] / data.omega[:n][20:] - 1)) < 1e-3
    assert np.max(np.abs(phase[20:] - data.phase[:n][20:])) < 2 * math.pi * 1e-3
    assert follower.f_m == pytest.approx(params.f_m, rel=1e-6)


def test_the_follower_rejects_bad_measurements_with_reasons():
    f = OperatingPointFollower()
    assert 'positive speed' in f.add_joint_state(0.0, 0.0, None)
    assert 'not positive' in f.add_joint_state(0.0, 0.0, 0.0)
    assert 'before a speed' in f.add_tach(0.0)
    assert f.add_joint_state(0.001, 0.6, 600.0) == ''
    assert 'went back' in f.add_joint_state(0.0, 0.0, 600.0)
    assert 'not a finite' in f.add_joint_state(math.nan, 0.0, 600.0)
    assert 'not a number' in f.add_joint_state(0.002, 'x', 600.0)
    assert 'not positive' in f.add_joint_state(0.002, 1.2, -1.0)
    assert f.omega(0.002) > 0
    f.add_joint_state(5.0, 3000.0, 600.0)                  # after a gap: restarted
    assert f.restarts == 1 and f.shaft(5.0)[0] == pytest.approx(3000.0)


def test_the_mismatch_test_waits_for_the_backlash_to_converge_by_its_own_covariance():
    """Before b's standard deviation is within settle_backlash_std of b the test does not run."""
    params, config, cycles, te, _ = _asset_samples(40)
    twin = params.with_changes(backlash=1.05 * params.backlash)
    never = GearObserver(twin, replace(config, settle_backlash_std=1e-9))
    gated = GearObserver(twin, config)
    first = None
    for c, y in zip(cycles, te):
        u = never.update(c, [y], params.omega)
        assert u.reason == 'converging' and u.p_value == 1.0
        g = gated.update(c, [y], params.omega)
        if first is None and g.reason != 'converging':
            first = g
    assert first is not None, 'the gated test never started in 40 periods'
    assert first.cycle - cycles[0] >= config.settle_periods - 1.0 / config.steps_per_period
    b, b_var = first.estimate[B_INDEX], first.cov_diag[B_INDEX]
    assert math.sqrt(b_var) <= config.settle_backlash_std * b


def test_the_follower_keeps_omega_within_a_thousandth_on_the_demo_ramp():
    """
    The demo's ramp, omega 3.0 -> 2.3 over 60 s of wall time at time scale 0.004 (0.24 s).

    Joint states at gear_asset's 50 wall Hz are one per 80 us of asset time (every 4th sample
    at 51.2 kS/s); omega is read at every sample's stamp from the follower as it stands then.
    0.1 %: the operating-point goal.
    """
    ramp_s = 60.0 * 0.004
    emu = AssetEmulator(preset('seed').with_changes(omega=3.0),
                        profile=Profile.ramp(3.0, 2.3, ramp_s, at_s=0.01), warmup_periods=0)
    data = emu.run(ramp_s + 0.02)
    follower = OperatingPointFollower()
    omega = np.empty(data.time_s.size)
    for i, t in enumerate(data.time_s):
        if i % 4 == 0:
            follower.add_joint_state(float(t), data.shaft_angle_rad[i],
                                     data.shaft_speed_rad_s[i], data.load_torque_n_m[i])
        omega[i] = follower.omega(float(t))
    rows = data.time_s >= 0.005
    assert np.max(np.abs(omega[rows] / data.omega[rows] - 1)) <= 1e-3
    assert data.omega[-1] == pytest.approx(2.3)


def test_the_load_meter_counts_processing_against_the_wall_time_of_the_data():
    meter = LoadMeter(time_scale=0.5)
    assert math.isnan(meter.take())
    for end in (1.0, 2.0, 3.0):            # three batches, two seconds of asset time between
        meter.add(0.1, end)
    assert meter.take() == pytest.approx(0.3 / (2.0 / 0.5))
    meter.add(0.2, 3.0)                    # no new data: no span
    assert math.isnan(meter.take())
    meter.add(0.5, 3.25)
    assert meter.take() == pytest.approx(0.5 / 0.5)
    with pytest.raises(ValueError, match='time_scale'):
        LoadMeter(0.0)

"""The asset emulator: against the twin's kernel, its noise, profiles, drift and determinism."""

import math

import numpy as np
import pytest

from gear_twin.asset.emulator import AssetEmulator, Profile, rest_state
from gear_twin.asset.model import solve
from gear_twin.core import geometry
from gear_twin.core.params import Z5
from gear_twin.core.presets import preset
from gear_twin.core.stepper import GearStepper, static_equilibrium

SPP = 16
"""Vibration samples per forcing period in these tests."""


def _rate(p, spp=SPP):
    """Return the sample rate (Hz) that puts ``spp`` samples in one forcing period of ``p``."""
    return spp * geometry.seed_scales(geometry.seed_design(), p.k33).mesh_frequency_hz(p.omega)


def _periods_s(p, n):
    return n * 2 * math.pi / (p.omega * geometry.seed_scales(k33=p.k33).omega_n_rad_s)


@pytest.fixture(scope='module')
def settled():
    """Return the seed at omega 3.0 (period-1) after the emulator's own warm-up: 20 periods."""
    p = preset().with_changes(omega=3.0)
    asset = AssetEmulator(p, sample_rate_hz=_rate(p), warmup_periods=600)
    return p, asset, asset.run(_periods_s(p, 20))


def test_the_asset_and_the_twins_kernel_agree_at_a_periodic_point(settled):
    """
    Two independent integrations from one state: 20 section samples at the kernel's accuracy.

    The bar is the kernel's own against DOP853 at 64 steps per period (1e-5 of the z5 range,
    ``test_integrator``). After 600 periods the bearing modes' transient (decaying at zeta11 per
    unit t) is still 1e-5 of the range, so the orbit is period-1 to 1e-4 only: both integrations
    follow the same transient.
    """
    p, _, run = settled
    section = run.state[::SPP]
    scale = np.ptp(run.state[:, Z5])
    assert np.max(np.abs(section[1:] - section[0])) < 1e-4 * scale      # on a period-1 orbit
    kernel = GearStepper(p, 64, state=run.state[0])
    rec = kernel.advance_periods(20, record_every=64).records[:, :, 0]
    assert np.max(np.abs(rec[:-1] - section[1:])) < 1e-5 * scale
    # The measured transmission error of both: the same definition, single-sourced.
    te_kernel = geometry.measured_channels(rec[:-1], np.zeros_like(rec[:-1]),
                                           np.zeros(len(rec) - 1), p.epsilon,
                                           geometry.seed_scales(k33=p.k33))[:, 2]
    assert np.allclose(te_kernel, run.clean[SPP::SPP, 2], rtol=0, atol=1e-5 * scale * 10e-6)


def test_the_measured_channels_are_the_states_derivatives_scaled(settled):
    """Bearing accelerations are dz2/dt, dz4/dt (from the states' own differences) x b_c w_n^2."""
    p, asset, run = settled
    s = asset.scales
    h = 2 * math.pi / (p.omega * SPP)
    # Central differences of z2, z4 over one sample: O(h^2) ~ 1e-2 of the signal at 16 samples.
    accel = (run.state[2:, [1, 3]] - run.state[:-2, [1, 3]]) / (2 * h)
    measured = s.nondimensional_acceleration(run.clean[1:-1, :2])
    assert np.max(np.abs(accel - measured)) < 0.05 * np.ptp(measured, axis=0).max()
    assert np.allclose(run.clean[:, 2], (run.state[:, Z5] + p.epsilon * np.cos(run.phase))
                       * s.b_c_m, rtol=1e-12)


def test_a_state_at_rest_is_the_kernels_static_equilibrium():
    for clearances in (False, True):
        p = preset().with_changes(bearing_clearances=clearances)
        assert np.allclose(rest_state(p), static_equilibrium(p), rtol=1e-12, atol=1e-15)


def test_solve_follows_the_kernel_off_the_attractor():
    """From a perturbed start (impacts on both flanks), two periods: the kernel's bar at 256."""
    p = preset().with_changes(omega=2.3)
    z0 = static_equilibrium(p) + np.array([0.05, 0.0, -0.05, 0.0, -1.5, 0.5])
    T = 2 * math.pi / p.omega
    ref = solve(p, z0, np.linspace(0, 2 * T, 3000))
    kernel = GearStepper(p, 256, state=z0)
    rec = kernel.advance_periods(2, record_every=256).records[:, :, 0]
    assert np.max(np.abs(rec - solve(p, z0, [T, 2 * T]))) < 2e-8 * np.ptp(ref[:, Z5])


@pytest.mark.parametrize('snr_db', [30.0, 20.0])
def test_the_noise_has_the_chosen_snr(settled, snr_db):
    """
    The noise's RMS is the channel's RMS about its mean over 10^(-snr/20).

    Tolerances: the sample standard deviation of n Gaussian samples has a relative standard
    error 1/sqrt(2 n); 5 of them. The clean RMS over 20 periods of a periodic orbit is that of
    the reference periods to the sampling's phase (well under 1e-3).
    """
    p, _, settled_run = settled
    asset = AssetEmulator(p, sample_rate_hz=_rate(p), snr_db=snr_db, warmup_periods=0, seed=3,
                          initial_state=settled_run.state[0])
    run = asset.run(_periods_s(p, 20))
    noise = run.channels - run.clean
    n = noise.shape[0]
    assert np.allclose(run.clean.std(axis=0), asset.channel_rms, rtol=1e-3)
    assert np.allclose(noise.std(axis=0), asset.noise_std, rtol=5 / math.sqrt(2 * n))
    measured = 20 * np.log10(run.clean.std(axis=0) / noise.std(axis=0))
    assert np.allclose(measured, snr_db, atol=20 * np.log10(1 + 5 / math.sqrt(2 * n)) + 0.01)
    assert abs(np.corrcoef(noise[:, 0], noise[:, 1])[0, 1]) < 5 / math.sqrt(n)


def test_noise_on_the_named_channels_only(settled):
    p, _, _ = settled
    asset = AssetEmulator(p, sample_rate_hz=_rate(p), snr_db={'transmission_error_m': 10.0},
                          warmup_periods=10)
    run = asset.run(_periods_s(p, 2))
    assert np.array_equal(run.channels[:, :2], run.clean[:, :2])
    assert np.all(run.channels[:, 2] != run.clean[:, 2])


def test_a_seed_fixes_every_number_and_calls_do_not_cut_the_trajectory():
    p = preset().with_changes(omega=2.52)                      # chaotic: any difference grows
    kwargs = dict(sample_rate_hz=_rate(p), snr_db=25.0, warmup_periods=20,
                  profile=Profile.ramp(2.52, 2.5, _periods_s(p, 20)))
    one = AssetEmulator(p, seed=7, **kwargs).run(_periods_s(p, 40))
    cut = AssetEmulator(p, seed=7, **kwargs)
    parts = [cut.run(_periods_s(p, 13)), cut.run(_periods_s(p, 0.5)), cut.run(_periods_s(p, 26.5))]
    for name in ('time_s', 'channels', 'state', 'phase', 'tach_s'):
        joined = np.concatenate([getattr(r, name) for r in parts])
        assert np.array_equal(getattr(one, name), joined), name
    other = AssetEmulator(p, seed=8, **kwargs).run(_periods_s(p, 40))
    assert np.array_equal(other.clean, one.clean)
    assert not np.array_equal(other.channels, one.channels)


def test_the_section_states_are_the_runs_own_trajectory_at_the_forcing_phases():
    """
    ``section_points``: the state at phases 2 pi j / 16, without changing a sample.

    At constant speed a second emulator sampled at 16 per forcing period samples those phases
    (up to the rounding of k / rate); on a ramp the samples are bit-identical with and without
    the sections, and runs cut into calls give the sections of one call.
    """
    p = preset().with_changes(omega=2.52)                      # chaotic: any difference grows
    on_phases = AssetEmulator(p, sample_rate_hz=_rate(p, 16), warmup_periods=20)
    truth = on_phases.run(_periods_s(p, 40))
    other_rate = AssetEmulator(p, sample_rate_hz=_rate(p, 7), warmup_periods=20)
    run = other_rate.run(_periods_s(p, 40), section_points=16)
    assert run.section_state.shape == truth.state.shape
    scale = np.ptp(truth.state, axis=0)
    assert np.all(np.abs(run.section_state - truth.state) <= 1e-9 * scale)
    assert np.allclose(run.section_t_s, truth.time_s, rtol=0, atol=1e-12)
    kwargs = dict(sample_rate_hz=_rate(p), snr_db=25.0, warmup_periods=20,
                  profile=Profile.ramp(2.52, 2.5, _periods_s(p, 20)))
    plain = AssetEmulator(p, seed=7, **kwargs).run(_periods_s(p, 40))
    one = AssetEmulator(p, seed=7, **kwargs).run(_periods_s(p, 40), section_points=4)
    for name in ('time_s', 'channels', 'state', 'phase', 'tach_s'):
        assert np.array_equal(getattr(plain, name), getattr(one, name)), name
    assert plain.section_state.shape == (0, 6)
    cut = AssetEmulator(p, seed=7, **kwargs)
    parts = [cut.run(_periods_s(p, d), section_points=4) for d in (13, 0.5, 26.5)]
    for name in ('section_t_s', 'section_state'):
        assert np.array_equal(getattr(one, name),
                              np.concatenate([getattr(r, name) for r in parts])), name
    assert one.section_t_s.size in (159, 160, 161)     # 40 periods of 4, ends to rounding
    assert np.all(np.diff(one.section_t_s) > 0)


def test_a_speed_ramp_drives_the_phase_as_the_integral_of_omega():
    p = preset().with_changes(omega=3.0)
    design, scales = geometry.seed_design(), geometry.seed_scales(k33=p.k33)
    ramp_s = _periods_s(p, 60)
    asset = AssetEmulator(p, sample_rate_hz=_rate(p, 32), warmup_periods=20,
                          profile=Profile.ramp(3.0, 2.7, ramp_s, at_s=_periods_s(p, 10)))
    run = asset.run(_periods_s(p, 80))
    assert np.allclose(run.omega, asset.speed(run.time_s), rtol=1e-12)
    assert run.omega[0] == 3.0 and run.omega[-1] == 2.7
    # Trapezoid rule on the (piecewise linear) omega: exact but for the knots' cells.
    steps = np.diff(run.t) * 0.5 * (run.omega[1:] + run.omega[:-1])
    assert np.allclose(np.diff(run.phase), steps, rtol=1e-6)
    assert np.allclose(geometry.omega_from_shaft_speed(run.shaft_speed_rad_s, design, scales),
                       run.omega, rtol=1e-12)
    assert np.allclose(geometry.forcing_phase_from_shaft_angle(run.shaft_angle_rad, design),
                       run.phase, rtol=1e-12)
    # A tachometer pulse at every revolution of the shaft: the angle there is 2 pi k.
    angle = np.interp(run.tach_s, run.time_s, run.shaft_angle_rad)
    revs = angle / (2 * math.pi)
    assert np.allclose(revs, np.arange(len(revs)), atol=1e-3)
    assert len(revs) == math.floor(run.shaft_angle_rad[-1] / (2 * math.pi)) + 1


def test_speed_steps_keep_the_phase_continuous():
    p = preset().with_changes(omega=3.0)
    every = _periods_s(p, 15)
    asset = AssetEmulator(p, sample_rate_hz=_rate(p), warmup_periods=20,
                          profile=Profile.steps([3.0, 2.8, 3.1], every))
    run = asset.run(3 * every)
    assert set(np.round(run.omega, 12)) == {3.0, 2.8, 3.1}
    dphase = np.diff(run.phase)
    dt = np.diff(run.t)
    assert np.all(dphase > 0) and np.all(dphase <= 3.1 * dt * (1 + 1e-12))
    assert np.all(dphase >= 2.8 * dt * (1 - 1e-12))
    assert np.all(np.isfinite(run.state))


def test_the_hidden_backlash_drift_acts_as_the_backlash(settled):
    """
    A slow drift of b by 5 % moves the in-contact orbit by the drift along z5, nothing else.

    While the back flanks never meet (z5 > -b throughout), f_h(z5) = max(z5 - b, 0) and the
    model (linear bearings) depends on z5 - b only, so
    the period-1 orbit at b + db is that at b shifted by db in z5: after the drift (100 periods)
    and a hold (150 periods: the lag the drift left decays at the bearing modes' rate, zeta11
    per unit t, to exp(-3.1) of itself), the section point is the settled one plus db.
    """
    p, _, settled_run = settled
    drift_s, hold_s = _periods_s(p, 100), _periods_s(p, 150)
    asset = AssetEmulator(p, sample_rate_hz=_rate(p), warmup_periods=0,
                          initial_state=settled_run.state[0],
                          backlash_drift=Profile.ramp(1.0, 1.05, drift_s))
    run = asset.run(drift_s + hold_s)
    assert np.allclose(run.backlash, asset.backlash(run.time_s), rtol=1e-12)
    assert run.backlash[0] == 1.0 and run.backlash[-1] == 1.05
    assert np.all(run.state[:, Z5] > -run.backlash)          # drive flank (or none) only
    shifted = settled_run.state[0] + 0.05 * np.eye(6)[Z5]
    scale = np.ptp(settled_run.state[:, Z5])
    assert np.max(np.abs(run.state[-SPP] - shifted)) < 1e-4 * scale
    # The measured transmission error's mean moves with it: the drift is visible, b is not.
    te_shift = asset.scales.nondimensional_displacement(run.clean[-SPP:, 2].mean()
                                                        - settled_run.clean[:SPP, 2].mean())
    assert te_shift == pytest.approx(0.05, abs=1e-4 * scale)


def test_a_load_profile_sets_f_m_through_the_base_radius():
    p = preset().with_changes(omega=3.0)
    design, scales = geometry.seed_design(), geometry.seed_scales(k33=p.k33)
    torque = float(geometry.torque_from_mean_force(p.f_m, design, scales))
    asset = AssetEmulator(p, sample_rate_hz=_rate(p), warmup_periods=0,
                          initial_state=rest_state(p),
                          load_torque=Profile.ramp(torque, 2 * torque, _periods_s(p, 5)))
    run = asset.run(_periods_s(p, 6))
    assert np.allclose(run.load_torque_n_m, asset.load(run.time_s))
    assert np.allclose(run.f_m, geometry.mean_force_from_torque(run.load_torque_n_m, design,
                                                                scales), rtol=1e-12)
    assert run.f_m[0] == pytest.approx(p.f_m, rel=1e-12)
    assert run.f_m[-1] == pytest.approx(2 * p.f_m, rel=1e-12)


def test_the_conversions_agree_with_the_physical_constants():
    """Shaft speed and torque against ``physical_constants`` (rpm from the mesh frequency)."""
    p = preset().with_changes(omega=2.3)
    design = geometry.seed_design()
    scales = geometry.seed_scales(design, p.k33)
    phys = geometry.physical_constants(p, design, scales)
    speed = geometry.shaft_speed_from_omega(p.omega, design, scales)
    assert speed * 60 / (2 * math.pi) == pytest.approx(phys['pinion_speed_rpm'], rel=1e-12)
    assert geometry.omega_from_shaft_speed(speed, design, scales) == pytest.approx(p.omega)
    torque = geometry.torque_from_mean_force(p.f_m, design, scales)
    assert torque == pytest.approx(phys['mean_force_n'] * design.base_radius_1_m, rel=1e-12)
    assert geometry.mean_force_from_torque(torque, design, scales) == pytest.approx(p.f_m)
    a = scales.acceleration_m_s2(0.3)
    assert scales.nondimensional_acceleration(a) == pytest.approx(0.3)
    assert scales.nondimensional_time(scales.time_s(5.0)) == pytest.approx(5.0)
    assert scales.nondimensional_displacement(scales.displacement_m(0.7)) == pytest.approx(0.7)


@pytest.mark.parametrize('kwargs, message', [
    (dict(sample_rate_hz=0.0), 'sample_rate_hz'),
    (dict(sample_rate_hz=float('nan')), 'sample_rate_hz'),
    (dict(snr_db=float('inf')), 'snr_db'),
    (dict(snr_db={'accel': 20.0}), 'no channel accel'),
    (dict(profile=Profile.ramp(3.0, 0.0, 1.0)), 'omega must be in'),
    (dict(profile=Profile.constant(-1.0)), 'omega must be in'),
    (dict(backlash_drift=Profile.constant(-0.1)), 'backlash must be in'),
    (dict(initial_state=[0.0] * 5), 'initial_state'),
    (dict(warmup_periods=-1), 'warmup_periods'),
])
def test_bad_settings_are_refused_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        AssetEmulator(preset(), **{'warmup_periods': 0, **kwargs})


@pytest.mark.parametrize('times, values', [((1.0, 0.5), (1, 2)), ((0.0,), (math.nan,)),
                                           ((), ()), ((-1.0,), (1.0,))])
def test_bad_profiles_are_refused(times, values):
    with pytest.raises(ValueError, match='profile'):
        Profile(times, values)


def test_run_refuses_a_bad_duration_or_section_count():
    asset = AssetEmulator(preset(), warmup_periods=0)
    for bad in (-1.0, math.nan, 'x'):
        with pytest.raises(ValueError, match='duration_s'):
            asset.run(bad)
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match='section_points'):
            asset.run(1e-3, section_points=bad)

"""The regime read from measured channels alone, on the asset emulator and on synthetic input."""

import math

import numpy as np
import pytest

from gear_twin.asset.emulator import AssetEmulator, Profile
from gear_twin.core import geometry
from gear_twin.core import measured_regime as mr
from gear_twin.core import order_tracking as ot
from gear_twin.core.presets import preset

RATE_HZ = 102400.0
TEETH = geometry.seed_design().teeth_1
WINDOW = 200
"""Mesh cycles per window in these tests."""
TE, ACCEL_1 = 2, 0


def _period_s(p):
    return 2 * math.pi / (p.omega * geometry.seed_scales(k33=p.k33).omega_n_rad_s)


def _run(omega, periods, warmup, **kwargs):
    p = preset().with_changes(omega=omega)
    asset = AssetEmulator(p, sample_rate_hz=RATE_HZ, warmup_periods=warmup, **kwargs)
    return p, asset, asset.run(periods * _period_s(p))


def _reads(run, x, windows):
    phase = ot.mesh_phase_from_tach(run.time_s, run.tach_s, TEETH)
    ok = np.isfinite(phase)
    t, ph, x = run.time_s[ok], phase[ok], x[ok]
    return [mr.classify_window(t[i], x[i], ph[i], seed=k)
            for k, i in enumerate(mr.window_chunks(ph, WINDOW)[:windows])]


def test_the_tachometer_phase_is_the_forcing_phase_on_a_ramp_and_counts_a_missing_pulse():
    """
    A cubic spline through the pulses is exact for a phase quadratic in time (a linear ramp).

    Tolerance: rounding of phases of 1e4 rad (1e-12 relative) and of the emulator's pulse times
    (located to 1e-12 of the phase); the missing pulse changes nothing but the spline's knots.
    """
    p = preset().with_changes(omega=3.0)
    asset = AssetEmulator(p, sample_rate_hz=RATE_HZ, warmup_periods=5,
                          profile=Profile.ramp(3.0, 2.6, 400 * _period_s(p)))
    run = asset.run(400 * _period_s(p))
    phase = ot.mesh_phase_from_tach(run.time_s, run.tach_s, TEETH)
    inside = np.isfinite(phase)
    assert inside.sum() > 0.9 * phase.size
    assert np.allclose(phase[inside], run.phase[inside], rtol=0, atol=1e-6)
    dropped = np.delete(run.tach_s, 3)
    again = ot.mesh_phase_from_tach(run.time_s, dropped, TEETH)
    assert np.allclose(again[inside], run.phase[inside], rtol=0, atol=1e-3)
    assert np.allclose(ot.mesh_phase_from_angle(run.shaft_angle_rad % (2 * np.pi), TEETH),
                       run.phase, rtol=1e-12)
    speed_phase = ot.mesh_phase_from_speed(run.time_s, run.shaft_speed_rad_s, TEETH)
    assert np.allclose(speed_phase, run.phase, rtol=1e-6)


@pytest.mark.parametrize('pulses, message', [
    ([0.0, 1.0, 2.0], 'at least 4'),
    ([0.0, 1.0, 2.0, 1.5, 3.0], 'not increasing'),
    ([0.0, 1.0, 2.0, 3.0, 4.5, 5.5, 6.5], 'interval'),
])
def test_bad_tachometer_pulses_are_refused_with_a_reason(pulses, message):
    with pytest.raises(ValueError, match=message):
        ot.mesh_phase_from_tach(np.linspace(0, 6, 50), pulses, TEETH)


def test_bad_windows_are_undecided_with_a_reason_never_a_crash():
    t = np.arange(4000) / RATE_HZ
    phase = 2 * np.pi * 5000.0 * t
    x = np.sin(phase)
    cases = {'constant': (t, np.ones_like(t), phase),
             'non-finite': (t, np.where(t > t[100], np.nan, x), phase),
             'not increasing': (t, x, phase[::-1]),
             'cycles': (t[:500], x[:500], phase[:500])}
    for why, args in cases.items():
        r = mr.classify_window(*args)
        assert r.label == 'undecided' and why in r.reason, (why, r)


def test_a_snapshot_without_points_is_refused():
    t = np.arange(4000) / RATE_HZ
    phase = 2 * np.pi * 5000.0 * t
    with pytest.raises(ValueError, match='snapshot_points'):
        mr.classify_window(t, np.sin(phase), phase, snapshot_points=0)


def test_noise_alone_reads_noise():
    """
    White noise with a mesh phase: 'noise', never chaotic.

    A window is not 'noise' only when the signal F-test or the whiteness test rejects at alpha
    (each with probability alpha): over 20 windows, 3 or more such has probability below 1 %
    (binomial, rate 2 alpha).
    """
    t = np.arange(200 * 20) / RATE_HZ
    phase = 2 * np.pi * (RATE_HZ / 20.3) * t
    labels = [mr.classify_window(t, np.random.default_rng(s).standard_normal(t.size), phase,
                                 seed=s).label for s in range(20)]
    assert 'chaotic' not in labels
    assert labels.count('noise') >= 18


@pytest.fixture(scope='module')
def period_two():
    return _run(2.692, 3 * WINDOW + 100, 1500, snr_db=40.0, seed=4)


@pytest.mark.parametrize('snr_db', [40.0, 20.0])
@pytest.mark.parametrize('channel', [TE, ACCEL_1])
def test_a_periodic_asset_reads_its_period_and_never_chaotic(period_two, snr_db, channel):
    """
    Period-2 (omega 2.692) at 40 and 20 dB: each window reads period-2, none chaotic.

    The 20 dB noise is the 40 dB draw times 10 (the emulator's rule at 20 dB). The truth: the
    state's z5 at the first sample after each phase 2 pi k repeats after two cycles within
    what one sample interval (1/17 of a cycle) lets z5 travel, 5 % of its range.
    """
    _, _, run = period_two
    section = run.state[np.searchsorted(run.phase, 2 * np.pi * np.arange(1, 200)), 4]
    assert np.max(np.abs(section[2:] - section[:-2])) < 0.05 * np.ptp(section)
    noise = (run.channels - run.clean)[:, channel] * 10 ** ((40.0 - snr_db) / 20)
    reads = _reads(run, run.clean[:, channel] + noise, 3)
    assert [r.name for r in reads] == ['period-2'] * 3


def test_a_chaotic_asset_reads_chaotic_at_40_db():
    """
    Omega 2.52 (chaos): deterministic and divergent at p < 0.01, never a regular label.

    The transmission error, every window (its agreement with the truth at 40 dB: 97.8 % of 90
    windows, bench_measured.py). The bearing acceleration reads 95.6-96.7 % there: a window may
    miss the significance (undecided), but none may read periodic or noise, and one of two is
    chaotic.
    """
    _, _, run = _run(2.52, 2 * WINDOW + 100, 1000, snr_db=40.0, seed=5)
    te, accel = _reads(run, run.channels[:, TE], 2), _reads(run, run.channels[:, ACCEL_1], 2)
    assert all(r.label == 'chaotic' for r in te), [r.name for r in te]
    assert all(r.label in ('chaotic', 'undecided') for r in accel), [r.name for r in accel]
    chaotic = [r for r in te + accel if r.label == 'chaotic']
    assert len(chaotic) >= 3, [r.name for r in te + accel]
    assert all(r.p_det < mr.ALPHA and r.p_div < mr.ALPHA and r.lle_per_cycle > 0
               for r in chaotic)


def test_the_waveform_fit_is_the_least_squares_one():
    """The period-n residual equals numpy's lstsq residual, on long classes and short ones."""
    rng = np.random.default_rng(5)
    theta = rng.uniform(0.0, 2 * np.pi, 3000)
    cycle = np.arange(3000) // 20
    x = np.cos(3 * theta) + np.sign(np.sin(theta)) + 0.1 * rng.standard_normal(3000)
    for n, size in ((3, 3000), (1, 80)):                # 80 < 2 x 49 terms: the SVD's path
        res = mr.fold_residual(theta[:size], cycle[:size], x[:size], n)
        for r in range(n):
            m = cycle[:size] % n == r
            B = mr._basis(theta[:size][m], mr.HARMONICS)
            ref = x[:size][m] - B @ np.linalg.lstsq(B, x[:size][m], rcond=None)[0]
            assert np.allclose(res[m], ref, rtol=0, atol=1e-12)


def _synthetic(harmonics, alternating, samples_per_cycle=17.0 + 1.0 / math.pi, cycles=200):
    """
    Return (theta, cycle, clean x) of a phase-locked waveform with harmonics falling as k^-2.

    ``harmonics`` terms 1..harmonics with random phases; ``alternating`` the amplitude of a
    second such waveform whose sign flips every cycle (period 2). The samples per cycle are
    irrational, so the cycles sample the phase at drifting positions, as a fixed-rate DAQ does.
    """
    phase = 2 * np.pi * np.arange(int(cycles * samples_per_cycle)) / samples_per_cycle
    cycle = np.floor(phase / (2 * np.pi)).astype(np.intp)
    theta = phase - 2 * np.pi * cycle
    k = np.arange(1, harmonics + 1)
    phi, psi = np.random.default_rng(0).uniform(0, 2 * np.pi, (2, k.size))
    wave = (k ** -2.0 * np.cos(theta[:, None] * k + phi)).sum(axis=1)
    alt = (k ** -2.0 * np.cos(theta[:, None] * k + psi)).sum(axis=1)
    return theta, cycle, wave + alternating * np.where(cycle % 2, 1.0, -1.0) * alt


def test_the_period_test_takes_the_terms_a_slowly_falling_waveform_needs():
    """
    Period 2 with 80 harmonics falling as k^-2, at 40 dB: the period-2 p-value is uniform.

    Under the null (a period-2 waveform plus white noise) with every resolved term in the fit,
    p is about uniform: over 20 noise draws its mean within 0.2 of 1/2 (3.4 standard
    deviations of the mean, 0.29 / sqrt(20)) and at most 2 below alpha (binomial, rate 0.01:
    P(>= 3) < 0.001). With the first 24 terms only, the terms left out decide it (measured on
    this sampling: 0.87-1.00 in the 20 draws; they alias to sign flips in sample time). Period
    1 is rejected in every draw (the alternation is 5 % of the waveform, 26 dB above the
    noise), and the window reads period-2.
    """
    theta, cycle, clean = _synthetic(80, 0.05)
    sigma = clean.std() * 10 ** (-40 / 20)
    p2, p1, terms = [], [], []
    for s in range(20):
        x = clean + sigma * np.random.default_rng(s).standard_normal(clean.size)
        residual, h = mr.period_residual(theta, cycle, x, 2)
        p2.append(mr.whiteness_p(residual))
        terms.append(h)
        p1.append(mr.whiteness_p(mr.period_residual(theta, cycle, x, 1)[0]))
    assert abs(np.mean(p2) - 0.5) < 0.2, p2
    assert sum(p < mr.ALPHA for p in p2) <= 2, p2
    assert min(terms) > mr.HARMONICS, terms
    assert max(p1) < mr.ALPHA, p1
    phase = theta + 2 * np.pi * cycle
    r = mr.classify_window(phase / (2 * np.pi * 5000.0), x, phase)
    assert r.name == 'period-2' and r.period_harmonics[2] > mr.HARMONICS, r


def test_the_period_test_keeps_its_first_terms_when_more_are_noise():
    """
    A period-1 waveform of 5 harmonics at 40 dB: the period test stays at its 24 terms.

    The first block beyond them is significant at alpha by chance only (probability 0.01 per
    draw): over 20 draws 3 or more such has probability below 0.001.
    """
    theta, cycle, clean = _synthetic(5, 0.0)
    sigma = clean.std() * 10 ** (-40 / 20)
    terms = [mr.period_residual(theta, cycle,
                                clean + sigma * np.random.default_rng(s).standard_normal(
                                    clean.size), 1)[1] for s in range(20)]
    assert sum(h > mr.HARMONICS for h in terms) <= 2, terms


def test_the_period_test_stops_at_the_terms_the_sampled_phases_resolve():
    """
    18.3 samples per cycle repeat after 10 cycles: each class of period 2 samples 92 phases.

    A fit of 2 h + 1 terms needs h <= 45 there; the terms grow in blocks of 8 from 24 to the
    last block that fits (40) and the fit is still the least-squares one of its terms.
    """
    theta, cycle, clean = _synthetic(80, 0.05, samples_per_cycle=18.3)
    x = clean + clean.std() * 1e-2 * np.random.default_rng(0).standard_normal(clean.size)
    residual, h = mr.period_residual(theta, cycle, x, 2)
    assert h == 40
    np.testing.assert_allclose(residual, mr.fold_residual(theta, cycle, x, 2, h), atol=1e-10)


def test_a_sampling_locked_to_the_shaft_reads_its_period():
    """
    A DAQ clocked by the shaft encoder, 16 samples per cycle at the same phases in every cycle.

    16 phases resolve 7 harmonics, fewer than the first 24 terms: the terms cannot grow (the
    period test's count stays at its first), the fit is the minimum-norm least-squares one, and
    a period-2 waveform at 40 dB still reads period-2.
    """
    theta, cycle, clean = _synthetic(5, 0.05, samples_per_cycle=16.0, cycles=400)
    x = clean + clean.std() * 1e-2 * np.random.default_rng(0).standard_normal(clean.size)
    phase = theta + 2 * np.pi * cycle
    r = mr.classify_window(phase / (2 * np.pi * 5000.0), x, phase)
    assert r.name == 'period-2', r
    assert r.period_harmonics == {1: mr.HARMONICS, 2: mr.HARMONICS}


def test_the_section_tests_read_the_longest_fast_fft_length_of_the_points():
    """
    398 cycle snapshots (398 = 2 x 199) are read as their first 396 (2^2 3^2 11), every statistic.

    The points: a noisy logistic map's snapshots (deterministic, divergent), so the exponent
    and the p-values are finite and depend on every row.
    """
    assert [mr.fft_rows(n) for n in (398, 397, 400, 101, 1)] == [396, 396, 400, 100, 1]
    rng = np.random.default_rng(3)
    x = np.empty(398 * 4)
    x[0] = 0.3
    for i in range(1, x.size):
        x[i] = 3.9 * x[i - 1] * (1.0 - x[i - 1])
    s = (x + 1e-3 * rng.standard_normal(x.size)).reshape(398, 4)
    whole = mr.section_tests(s, surrogates=19, seed=1)
    cut = mr.section_tests(s[:396], surrogates=19, seed=1)
    assert math.isfinite(whole['lle_per_cycle'])
    np.testing.assert_equal(whole, cut)


def test_the_determinism_p_value_is_uniform_on_a_linear_stochastic_process():
    """
    AR(1) series (a linear Gaussian process, the IAAFT null): p_det about uniform.

    With 40 series and 39 surrogates each, p takes the values k / 40; under the null its mean
    is about 1/2 (standard deviation of the mean 0.29 / sqrt(40) = 0.046: 3 of them) and the
    fraction at or below 0.1 is 0.1 (binomial standard deviation 0.047: 3 of them). The
    divergence test is conservative on such series (most have no scaling region: p = 1).
    """
    ps, pdiv = [], []
    for s in range(40):
        rng = np.random.default_rng(100 + s)
        e = rng.standard_normal(400)
        x = np.empty(400)
        x[0] = e[0]
        for i in range(1, 400):
            x[i] = 0.6 * x[i - 1] + e[i]
        out = mr.section_tests(x, surrogates=39, seed=s)
        ps.append(out['p_det'])
        pdiv.append(out['p_div'])
    ps = np.array(ps)
    assert abs(ps.mean() - 0.5) < 3 * 0.046
    assert abs(np.mean(ps <= 0.1) - 0.1) < 3 * 0.047
    assert np.mean(np.array(pdiv) <= 0.1) <= 0.1 + 3 * 0.047

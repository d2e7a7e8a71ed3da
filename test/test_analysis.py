"""Period detection, spectrum, the 0-1 test and the classifier's rule on known signals."""

import numpy as np
import pytest

from scipy import signal

from gear_twin.core.analysis import _shift_square_sums, _translations, detect_period, \
    laminar_mask, run_lengths, spectrum, zero_one_test
from gear_twin.core.regime import Indicators, classify


def _logistic(r, n, x=0.3, transient=1000):
    out = np.empty(n)
    for i in range(transient + n):
        x = r * x * (1 - x)
        if i >= transient:
            out[i - transient] = x
    return out


@pytest.mark.parametrize('n', [1, 2, 3, 4, 7, 16, 32])
def test_detect_period_of_synthetic_sections(n):
    rng = np.random.default_rng(n)
    cycle = rng.uniform(-1, 1, (n, 2))
    section = np.tile(cycle, (200 // n + 2, 1))[:200] + 1e-6 * rng.standard_normal((200, 2))
    assert detect_period(section, scale=2.0) == n


def test_detect_period_rejects_chaos_and_too_long_periods():
    assert detect_period(_logistic(4.0, 200), scale=1.0) is None
    cycle = np.random.default_rng(0).uniform(size=40)
    assert detect_period(np.tile(cycle, 5), scale=1.0, max_period=32) is None
    assert detect_period(np.tile(cycle, 5), scale=1.0, max_period=40) == 40


def test_logistic_map_periods_from_the_known_bifurcations():
    # r = 3.2 period 2, 3.5 period 4, 3.83 the period-3 window.
    assert detect_period(_logistic(3.2, 200), 1.0) == 2
    assert detect_period(_logistic(3.5, 200), 1.0) == 4
    assert detect_period(_logistic(3.83, 200), 1.0) == 3


def test_spectrum_shows_the_subharmonic_of_period_doubling():
    spp, periods = 64, 128
    t = np.arange(spp * periods) / spp * 2 * np.pi            # omega t
    x = np.cos(t) + 0.3 * np.cos(0.5 * t + 0.2) + 0.1 * np.cos(2 * t)
    freq, amp = spectrum(x, spp)
    lines, _ = signal.find_peaks(amp, height=1e-2 * amp.max())
    peaks = {float(freq[i]): float(amp[i]) for i in lines}
    assert set(np.round(list(peaks), 6)) == {0.5, 1.0, 2.0}
    assert peaks[1.0] == pytest.approx(1.0, rel=1e-3)
    assert peaks[0.5] == pytest.approx(0.3, rel=1e-3)


@pytest.mark.parametrize('where', [0, 7, 19])
@pytest.mark.parametrize('bad', [np.nan, np.inf])
def test_a_non_finite_sample_has_no_period(where, bad):
    x = np.tile([0.0, 1.0], 10)
    assert detect_period(x, 1.0) == 2
    x[where] = bad
    assert detect_period(x, 1.0) is None
    assert detect_period(np.stack([x, x], axis=1), 1.0) is None


def test_zero_one_test_separates_chaos_from_regular_motion():
    assert zero_one_test(_logistic(3.97, 2000)) > 0.9
    assert abs(zero_one_test(_logistic(3.5, 2000))) < 0.1
    quasi = np.cos(2 * np.pi * 0.5 * (np.sqrt(5) - 1) * np.arange(2000))
    assert abs(zero_one_test(quasi)) < 0.2


@pytest.mark.parametrize('N', [20, 97, 1000])
def test_zero_one_mean_square_displacement_equals_the_direct_sums(N):
    rng = np.random.default_rng(N)
    phi = rng.standard_normal(N)
    c = rng.uniform(np.pi / 5, 4 * np.pi / 5, 3)
    j = np.arange(1, N + 1)
    z = np.cumsum(phi * np.exp(1j * np.outer(c, j)), axis=1)
    n_cut = max(N // 10, 3)
    direct = np.array([[np.sum(np.abs(row[n:] - row[:-n]) ** 2) for n in range(1, n_cut + 1)]
                       for row in z])
    fast = _shift_square_sums(*_translations(phi, np.cos(np.outer(c, j)),
                                             np.sin(np.outer(c, j)), N + n_cut), n_cut)
    np.testing.assert_allclose(fast, direct, rtol=1e-10)


def test_laminar_runs_of_an_intermittent_signal():
    # Pomeau-Manneville type-I intermittency just below the logistic map's period-3 window.
    x = _logistic(3.8282, 3000)
    mask = laminar_mask(np.stack([x, np.roll(x, 1)], axis=1)[1:], 1.0, rtol=1e-2, max_period=3)
    runs = run_lengths(mask)
    assert 0.2 < mask.mean() < 0.98 and runs.max() > 20


def _ind(**kw):
    base = dict(period=None, lle=0.0, lle2=-0.01, zero_one=float('nan'), laminar_fraction=0.0,
                mean_laminar_run=0.0)
    base.update(kw)
    return Indicators(**base)


def test_classifier_rule():
    assert classify(_ind(period=4, lle=-0.01)).regime == 'periodic'
    assert classify(_ind(period=4, lle=-0.01)).period == 4
    assert classify(_ind(lle=0.1, zero_one=0.95)).regime == 'chaotic'
    assert classify(_ind(lle=0.02, laminar_fraction=0.6, mean_laminar_run=12)).regime == \
        'intermittent'
    torus = dict(lle_stderr=1e-4, lle2_stderr=1e-4, line_fraction=0.99, rotation=0.382)
    assert classify(_ind(lle=0.0005, lle2=-0.01, zero_one=0.05, **torus)).regime == \
        'quasi-periodic'
    weak = classify(_ind(lle=-0.01))
    assert weak.regime == 'periodic' and weak.period is None and weak.confidence < 0.5
    assert classify(_ind(lle=float('nan'))).confidence == 0.0
    assert classify(_ind(lle=0.1, zero_one=0.95)).confidence > \
        classify(_ind(lle=0.1, zero_one=0.1)).confidence


def test_settle_test_on_synthetic_sections():
    """Periodic: settled; a geometric approach to a cycle: not yet; stationary chaos: settled."""
    from gear_twin.core.analysis import settle_test
    rng = np.random.default_rng(0)
    cycle = rng.uniform(-1, 1, (3, 2))
    periodic = np.tile(cycle, (400, 1))[:1000]
    assert settle_test(periodic, 2.0, 100, 1000) == (True, 'period 3')
    approach = periodic + 0.5 * np.exp(-0.003 * np.arange(1000))[:, None] * \
        rng.standard_normal((1000, 2))
    ok, why = settle_test(approach, 2.0, 100, 1000)
    assert not ok and why.startswith('converging')
    chaos = np.stack([_logistic(4.0, 1000), _logistic(4.0, 1000, x=0.7)], axis=1)
    assert settle_test(chaos, 1.0, 100, 1000)[0]
    assert not settle_test(chaos[:500], 1.0, 100, 1000)[0]          # watched too briefly
    drift = chaos + np.linspace(0, 1, 1000)[:, None]
    ok, why = settle_test(drift, 1.0, 100, 1000)
    assert not ok and why.startswith('drifting')


def test_zero_rule_reads_the_uncertainty_between_the_floquet_marks():
    """
    Chaos: lambda_1 beyond 3 standard errors, clipped to [0.1 zeta11, zeta11] = [0.001, 0.01].

    A well-resolved 0.002 is positive; a 0.05 +- 0.03 (a short chaotic record) is positive;
    without a standard error the fixed 0.003 band applies; a periodic orbit's -0.01 is never
    zero. A torus needs more than an exponent inside that band: the uncapped band resolved from
    the bearing decay, K regular and a discrete section spectrum (else undecided, period None).
    """
    shown = dict(zero_one=0.02, line_fraction=0.99, rotation=0.382)
    assert classify(_ind(lle=0.002, lle_stderr=1e-5, lle2_stderr=1e-5)).regime == 'chaotic'
    assert classify(_ind(lle=0.0005, lle_stderr=1e-4, lle2_stderr=1e-5, **shown)).regime == \
        'quasi-periodic'
    assert classify(_ind(lle=0.05, lle_stderr=0.03, lle2_stderr=1e-4)).regime == 'chaotic'
    assert classify(_ind(lle=0.004)).regime == 'chaotic'
    slow = classify(_ind(lle=-0.01, lle2=-0.0101, lle_stderr=1e-5, lle2_stderr=1e-5))
    assert slow.regime == 'periodic' and slow.period is None
    torus_like = _ind(lle=0.0, lle2=-0.0005, lle_stderr=1e-5, lle2_stderr=1e-5, **shown)
    assert classify(torus_like).regime != 'quasi-periodic'   # two zero exponents: not a torus
    assert _ind(lle_stderr=1.0).zero_bands()[0] == pytest.approx(0.01)


@pytest.mark.parametrize('missing', [
    dict(lle=-0.0071, lle_stderr=0.0076),           # uncertainty reaching the bearing decay
    dict(lle_stderr=float('nan')),                  # no standard error
    dict(zero_one=0.9),                             # the 0-1 test says chaos
    dict(zero_one=float('nan')),                    # no 0-1 test (short record)
    dict(line_fraction=0.5),                        # broadband section spectrum
])
def test_a_torus_needs_positive_evidence(missing):
    """An exponent near zero alone is undecided (periodic, period None, confidence 0.3)."""
    shown = dict(lle=0.0005, lle2=-0.01, lle_stderr=1e-4, lle2_stderr=1e-4, zero_one=0.02,
                 line_fraction=0.99, rotation=0.382)
    assert classify(_ind(**shown)).regime == 'quasi-periodic'
    shown.update(missing)
    reg = classify(_ind(**shown))
    assert (reg.regime, reg.period, reg.confidence) == ('periodic', None, 0.3)
    assert 'torus not shown' in reg.reason


def test_line_fraction_tells_a_torus_section_from_chaos():
    """A quasi-periodic section (two incommensurate frequencies) is discrete, chaos broadband."""
    from gear_twin.core.analysis import line_fraction
    j = np.arange(2000)
    rho = 0.5 * (np.sqrt(5) - 1)
    torus = np.cos(2 * np.pi * rho * j) + 0.3 * np.cos(4 * np.pi * rho * j + 1.0)
    frac, freq = line_fraction(torus)
    assert frac > 0.95 and freq == pytest.approx(1 - rho, abs=2e-3)
    chaos = _logistic(4.0, 2000)
    assert line_fraction(chaos)[0] < 0.5
    assert np.isnan(line_fraction(torus[:40])[0])


def test_rosenstein_on_the_henon_map():
    """
    Read lambda_1 of the Henon map from its x series alone (published 0.419).

    The estimator reads low on short fits (0.34-0.375 here for embeddings 2-4): the bar is 20 %.
    """
    from gear_twin.core.lyapunov import rosenstein_lle
    x, y, xs = 0.1, 0.1, []
    for i in range(2100):
        x, y = 1 - 1.4 * x * x + y, 0.3 * x
        if i >= 100:
            xs.append(x)
    lle = rosenstein_lle(np.array(xs), 1.0, emb_dim=2, lag=1, min_tsep=10, fit_len=3)
    assert lle == pytest.approx(0.419, rel=0.2)

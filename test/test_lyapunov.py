"""Lyapunov exponents against published values of classic systems, and the gear's two estimates."""

from dataclasses import replace

import numba as nb
import numpy as np
import pytest
from reference_lyapunov import flow_spectrum, map_spectrum, wolf_lle
import reference_model

from gear_twin.core.lyapunov import block_exponents
from gear_twin.core.presets import preset
from gear_twin.core.study import CONVERGED, StudySettings, analyse_points


@nb.njit
def lorenz(t, x, p):
    s, r, b = p[0], p[1], p[2]
    return np.array([s * (x[1] - x[0]), x[0] * (r - x[2]) - x[1], x[0] * x[1] - b * x[2]])


@nb.njit
def lorenz_jac(t, x, p):
    s, r, b = p[0], p[1], p[2]
    return np.array([[-s, s, 0.0], [r - x[2], -1.0, -x[0]], [x[1], x[0], -b]])


@nb.njit
def henon(x, p):
    return np.array([1.0 - p[0] * x[0] ** 2 + x[1], p[1] * x[0]])


@nb.njit
def henon_jac(x, p):
    return np.array([[-2.0 * p[0] * x[0], 1.0], [p[1], 0.0]])


def test_lorenz_largest_exponent():
    """Lorenz (10, 28, 8/3): lambda_1 = 0.9056 (Sprott, Chaos and Time-Series Analysis, 2003)."""
    exps, _ = flow_spectrum(lorenz, lorenz_jac, [1.0, 1.0, 20.0], [10.0, 28.0, 8.0 / 3.0],
                            dt=0.005, n_steps=400_000, n_exponents=3, n_transient=4000,
                            renorm_every=10)
    assert exps[0] == pytest.approx(0.9056, rel=0.02)
    assert abs(exps[1]) < 0.02                 # the flow direction
    assert exps.sum() == pytest.approx(-(10 + 1 + 8 / 3), rel=0.01)  # trace of the Jacobian


def test_henon_largest_exponent():
    """Henon (1.4, 0.3): lambda_1 = 0.419 per iteration (Sprott 2003), sum = ln 0.3."""
    exps, _ = map_spectrum(henon, henon_jac, [0.1, 0.1], [1.4, 0.3], n_iter=200_000,
                           n_exponents=2)
    assert exps[0] == pytest.approx(0.419, rel=0.02)
    assert exps.sum() == pytest.approx(np.log(0.3), rel=1e-6)


@pytest.mark.parametrize('omega', [2.22, 3.0])
def test_gear_tangent_and_two_trajectory_estimates_agree(omega):
    """
    Agree to 1e-3 from the same start over 1000 periods (no tangent transient for either).

    The two differ by O(1/T): their vectors start in different directions and the tangent
    system measures growth in the energy norm, Wolf's pair in the Euclidean one (measured
    6.3e-4 at omega 2.22, 2.5e-4 at 3.0).
    """
    p = preset().with_changes(omega=omega)
    warm = analyse_points([p], StudySettings(transient_periods=600, record_periods=20))[0]
    (res,) = analyse_points([p], StudySettings(transient_periods=0, record_periods=1000,
                                               tangent_transient_periods=0),
                            state=warm.final_state)
    wolf = wolf_lle(p, warm.final_state, 1000)
    assert abs(res.lle - wolf) < 1e-3


def _henon_growths(n, x=(0.1, 0.1), transient=1000):
    """Return the per-iteration log growth of one tangent vector of the Henon map (1.4, 0.3)."""
    x0, x1 = x
    v = np.array([1.0, 0.0])
    out = np.empty(n)
    for i in range(transient + n):
        v = np.array([-2.8 * x0 * v[0] + v[1], 0.3 * v[0]])
        x0, x1 = 1.0 - 1.4 * x0 * x0 + x1, 0.3 * x0
        norm = np.hypot(v[0], v[1])
        v /= norm
        if i >= transient:
            out[i - transient] = np.log(norm)
    return out


def test_block_standard_error_is_calibrated_on_the_henon_map():
    """
    The standard error says how far a finite-time exponent lies from the true one.

    40 independent 5000-iteration runs of the Henon map, each with its block standard error
    (blocks of 100): their errors against lambda_1 = 0.41922 (Sprott 2003) divided by their
    own standard errors must scatter with a spread near 1 (measured 0.90), and the exponent of
    all 200 000 iterations lies within 3 of its standard errors (measured 0.4209 +- 0.0008).
    """
    g = _henon_growths(200_000)
    whole = block_exponents(g, 1.0, 100)
    assert abs(whole.exponents[0] - 0.41922) < 3 * whole.stderr[0]
    assert whole.stderr[0] < 0.005
    z = []
    for seg in g.reshape(40, 5000):
        est = block_exponents(seg, 1.0, 100)
        z.append((est.exponents[0] - 0.41922) / est.stderr[0])
    assert 0.6 < np.std(z) < 1.6, np.std(z)
    assert block_exponents(g[:300], 1.0, 100).n_blocks == 3
    assert np.isnan(block_exponents(g[:300], 1.0, 100).stderr[0])   # too few blocks


@pytest.mark.parametrize('omega', [2.74, 3.0])
def test_default_exponent_matches_the_floquet_exponent_of_a_periodic_orbit(omega):
    """
    lambda_1 with the default settings against the Floquet exponent (DOP853 monodromy matrix).

    The bar is 3 %; measured 0.2 % (-0.01002 against -0.0100). Without the tangent
    transient and with the Euclidean norm the same 200 periods read -0.0093 .. -0.0117.
    """
    p = preset().with_changes(omega=omega)
    (res,) = analyse_points([p])
    assert (res.regime, res.period, res.settled) == ('periodic', 1, True)
    floquet = reference_model.floquet_exponents(p, res.final_state)[0][0]
    assert res.lle == pytest.approx(floquet, rel=0.03)
    assert res.lle_stderr < 0.03 * abs(floquet)
    assert floquet == pytest.approx(-p.zeta11, rel=0.05)   # the bearing modes


def test_converged_settings_reach_the_long_run_exponent_at_a_chaotic_point():
    """
    At omega 2.52 CONVERGED lands within 3 % of a 100 000-period run, inside 3 sigma.

    Measured: 0.1345 +- 0.0016 (20 000 periods) against 0.1329 +- 0.0007 (100 000 periods);
    the default 200-period record read 0.100 +- 0.008 (its standard error says it is short).
    """
    p = preset().with_changes(omega=2.52)
    (conv,) = analyse_points([p], CONVERGED)
    (long,) = analyse_points([p], replace(CONVERGED, max_record_periods=100_000,
                                          lle_rel_stderr=1e-9))
    assert long.exponent_periods == 100_000 and conv.exponent_periods <= 50_000
    assert conv.regime == 'chaotic'
    assert conv.lle == pytest.approx(long.lle, rel=0.03)
    assert abs(conv.lle - long.lle) < 3 * np.hypot(conv.lle_stderr, long.lle_stderr)


def test_windowed_error_of_a_correlated_series():
    """
    The windowed standard error follows an AR(1) series' known error of the mean.

    x_t = 0.9 x_{t-1} + e_t: the mean of n samples has the standard error
    sigma_e / (1 - 0.9) / sqrt(n). 20-sample batch means (about one correlation time) read it
    low; the windowed estimate (Sokal's window from the data) reads it within 15 % on average
    over seeded series.
    """
    from gear_twin.core.lyapunov import windowed_exponents
    n, phi = 20_000, 0.9
    exact = 1.0 / (1 - phi) / np.sqrt(n)
    windowed, blocks = [], []
    for seed in range(12):
        e = np.random.default_rng(seed).standard_normal(n)
        x = np.empty(n)
        x[0] = e[0] / np.sqrt(1 - phi ** 2)
        for t in range(1, n):
            x[t] = phi * x[t - 1] + e[t]
        windowed.append(windowed_exponents(x, 1.0).stderr[0])
        blocks.append(block_exponents(x, 1.0, 20).stderr[0])
    assert np.mean(windowed) == pytest.approx(exact, rel=0.15)
    assert np.mean(blocks) < 0.85 * exact
    assert np.isnan(windowed_exponents(x[:10], 1.0).stderr[0])
    assert windowed_exponents(np.ones(500), 1.0).stderr[0] == 0.0

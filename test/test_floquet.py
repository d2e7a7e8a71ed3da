"""Floquet multipliers of the twin's periodic orbits and the early warning built on them."""

import math

import numpy as np
import pytest

from gear_twin.core.floquet import FLIP, floquet, stability_reading
from gear_twin.core.presets import preset
from gear_twin.core.stepper import GearStepper
from reference_model import floquet_exponents

STEPS = 256
FLIP_BRACKET = (2.727, 2.731)
"""Period-1 on the seed's branch just above its flip, flipped just below (DOP853 reference)."""


def settled(omega, periods=3000):
    p = preset().with_changes(omega=omega)
    s = GearStepper(p, STEPS)
    s.advance_periods(periods)
    return p, s.state


@pytest.mark.parametrize('omega', FLIP_BRACKET + (3.0,))
def test_multipliers_match_the_monodromy_of_an_independent_dop853_integration(omega):
    """
    Compare the exponents ln|mu| / T and the orbit with DOP853's, kinks located.

    The reference takes central differences of its own Poincare map, Newton on its own fixed
    point.
    """
    p, z = settled(omega)
    result = floquet(p, z, 1, STEPS)
    assert result.converged
    reference, orbit = floquet_exponents(p, result.orbit)
    mine = np.sort(np.log(np.abs(result.multipliers)) * omega / (2 * math.pi))[::-1]
    np.testing.assert_allclose(mine, reference, atol=2e-5)
    np.testing.assert_allclose(result.orbit, orbit, atol=1e-6)


def test_the_branch_flips_inside_the_reference_bracket():
    """Stable just above the bracket's top, a multiplier beyond -1 at its bottom."""
    above, below = (floquet(*settled(omega), 1, STEPS) for omega in reversed(FLIP_BRACKET))
    assert above.margin > 0 and below.margin < 0
    assert below.kind == FLIP and below.dominant.real < -1


def continuation(omegas):
    """Yield (omega, FloquetResult) along the period-1 branch, each start the last orbit."""
    p, z = settled(omegas[0])
    for omega in omegas:
        result = floquet(p.with_changes(omega=float(omega)), z, 1, STEPS)
        assert result.converged, omega
        z = result.orbit
        yield float(omega), result


def test_a_ramp_towards_the_flip_warns_while_the_orbit_is_still_stable():
    """
    Walk down the period-1 branch in steps of 1e-4.

    The first warning comes while every multiplier is inside the unit circle, and names the
    period doubling.
    """
    p = preset()
    warned = flipped = None
    for omega, result in continuation(np.arange(2.80, 2.725, -1e-4)):
        reading = stability_reading(p.with_changes(omega=omega), STEPS, 'periodic', 1,
                                    result.orbit)
        if warned is None and reading.level == 'warn':
            warned = omega
            assert result.margin > 0 and reading.message.startswith(f'approaching {FLIP}')
            mu = complex(reading.values['multiplier'])
            assert mu.real < 0 and abs(mu.imag) < 1e-9 * abs(mu)
        if result.margin < 0:
            flipped = omega
            break
    assert warned is not None and flipped is not None
    assert FLIP_BRACKET[0] <= flipped <= FLIP_BRACKET[1]
    assert warned - flipped > 1e-3, (warned, flipped)


def test_a_ramp_that_stays_periodic_raises_no_warning():
    p = preset()
    for omega, result in continuation(np.linspace(3.1, 2.8, 301)):
        reading = stability_reading(p.with_changes(omega=omega), STEPS, 'periodic', 1,
                                    result.orbit)
        assert reading.level == 'ok', (omega, reading)


def test_no_orbit_to_look_at_is_said_not_guessed():
    p, z = settled(3.0)
    assert stability_reading(p, STEPS, 'chaotic', None, z).level == 'stale'
    far = stability_reading(p, STEPS, 'periodic', 1, np.full(6, np.nan))
    assert far.level == 'stale' and 'finite' in far.message
    with pytest.raises(ValueError, match='period'):
        floquet(p, z, 0, STEPS)

"""
Each calibration hypothesis changes the model's right-hand side as documented.

The right-hand side here is a small numpy transcription of the equations in ``params``'s module
docstring (seed-model.md), independent of the compiled kernel; each hypothesis is checked
against the formula it documents, written out from the printed parameters.
"""

import numpy as np
import pytest

from gear_twin.core import calibration
from gear_twin.core.observables import dead_zone
from gear_twin.core.presets import preset
from gear_twin.core.published import BACKLASH_STUDY, FREQUENCY_STUDY, STUDIES

CAND = calibration.Candidate('as-printed', 5.0, 1.7, 0.1)
STATE = np.array([0.03, -0.01, 0.6, 0.02, 0.9, 0.1])
TIMES = np.linspace(0.0, 3.0, 7)


def rhs(p, z, t):
    """dz/dt of the 3-DOF model (``params`` docstring), z (6,), t nondimensional time."""
    z1, z2, z3, z4, z5, z6 = z
    w = p.omega
    g = p.stiffness_variation(w * t)
    b1, b2 = (p.clearance_1, p.clearance_2) if p.bearing_clearances else (0.0, 0.0)
    fh = g * dead_zone(z5, p.backlash)
    forcing = p.f_m + w ** 2 * (p.f_at * np.sin(w * t) + p.epsilon * np.cos(w * t))
    return np.array([
        z2,
        -2 * p.zeta11 * z2 - 2 * p.zeta13 * z6 - p.k11 * dead_zone(z1, b1) - p.k13 * fh + p.f_b1,
        z4,
        -2 * p.zeta22 * z4 + 2 * p.zeta23 * z6 - p.k22 * dead_zone(z3, b2) + p.k23 * fh + p.f_b2,
        z6,
        -2 * p.zeta33 * z6 - 2 * (p.zeta13 * z2 - p.zeta23 * z4) - p.k33 * fh + forcing])


def _printed(study, value):
    return calibration.study_point(CAND.params(preset()), study, value, 'as-printed')


def _lane(name, study, value, cand=CAND):
    return calibration.study_point(cand.params(preset()), study, value, name)


POINTS = [(FREQUENCY_STUDY, 2.3), (FREQUENCY_STUDY, 2.9), (BACKLASH_STUDY, 0.063)]


@pytest.mark.parametrize('study,value', POINTS)
def test_fat_whole_drops_the_transmission_error_term(study, value):
    p, q = _printed(study, value), _lane('fat-whole', study, value)
    w = p.omega
    for t in TIMES:
        expected = rhs(p, STATE, t)
        expected[5] -= w ** 2 * p.epsilon * np.cos(w * t)
        assert np.allclose(rhs(q, STATE, t), expected, rtol=0, atol=1e-12)
    assert q.epsilon == 0.0 and p.epsilon != 0.0


@pytest.mark.parametrize('study,value', POINTS)
def test_fat_no_omega2_drops_the_factor_on_f_at_only(study, value):
    p, q = _printed(study, value), _lane('fat-no-omega2', study, value)
    w = p.omega
    for t in TIMES:
        expected = rhs(p, STATE, t)
        expected[5] += (1.0 - w ** 2) * p.f_at * np.sin(w * t)
        assert np.allclose(rhs(q, STATE, t), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize('study,value', POINTS)
def test_forcing_scale_multiplies_f_at_and_epsilon(study, value):
    scaled = calibration.Candidate('forcing-scale', 5.0, 1.7, 0.1, 3.0)
    p, q = _printed(study, value), _lane('forcing-scale', study, value, scaled)
    w = p.omega
    for t in TIMES:
        expected = rhs(p, STATE, t)
        expected[5] += 2.0 * w ** 2 * (p.f_at * np.sin(w * t) + p.epsilon * np.cos(w * t))
        assert np.allclose(rhs(q, STATE, t), expected, rtol=0, atol=1e-12)


def test_bearing_clearances_only_in_the_frequency_study():
    c = calibration.CLEARANCE
    p, q = _printed(FREQUENCY_STUDY, 2.5), _lane('bearing-clearances', FREQUENCY_STUDY, 2.5)
    assert q.bearing_clearances and (q.clearance_1, q.clearance_2) == (c, c)
    for z1, z3 in ((0.3 * c, -0.5 * c), (1.4 * c, -2.0 * c)):
        z = STATE.copy()
        z[0], z[2] = z1, z3
        expected = rhs(p, z, 0.4)
        # Linear restoring force k x replaced by the dead zone k f(x): the difference is k clip.
        expected[1] += p.k11 * np.clip(z1, -c, c)
        expected[3] += p.k22 * np.clip(z3, -c, c)
        assert np.allclose(rhs(q, z, 0.4), expected, rtol=0, atol=1e-12)
    assert _lane('bearing-clearances', BACKLASH_STUDY, 0.07) == _printed(BACKLASH_STUDY, 0.07)


def test_bc_equals_b_rescales_the_backlash_study_only():
    for value in (0.06, 0.063, 0.075):
        q = _lane('bc-equals-b', BACKLASH_STUDY, value)
        b = value / calibration.BACKLASH_REFERENCE
        assert q.backlash == pytest.approx(b) and 1.0 <= q.backlash <= 1.25 + 1e-12
        p = _printed(BACKLASH_STUDY, value)
        for z5 in (0.9 * b, 1.1 * b, -1.2 * b):
            z = STATE.copy()
            z[4] = z5
            expected = rhs(p, z, 0.7)
            mesh = q.stiffness_variation(q.omega * 0.7) * (dead_zone(z5, b)
                                                           - dead_zone(z5, value))
            expected[1] -= p.k13 * mesh
            expected[3] += p.k23 * mesh
            expected[5] -= p.k33 * mesh
            assert np.allclose(rhs(q, z, 0.7), expected, rtol=0, atol=1e-12)
    assert _lane('bc-equals-b', FREQUENCY_STUDY, 2.6) == _printed(FREQUENCY_STUDY, 2.6)


def test_shared_bc_puts_the_frequency_study_at_the_backlash_studys_scale():
    q = _lane('shared-bc', FREQUENCY_STUDY, 2.6)
    assert q.backlash == pytest.approx(calibration.BACKLASH_REFERENCE)
    z = STATE.copy()
    z[4] = 0.5 * (calibration.BACKLASH_REFERENCE + 1.0)     # in contact only for the new b
    assert rhs(_printed(FREQUENCY_STUDY, 2.6), z, 0.2)[5] > rhs(q, z, 0.2)[5]
    assert _lane('shared-bc', BACKLASH_STUDY, 0.07) == _printed(BACKLASH_STUDY, 0.07)


@pytest.mark.parametrize('name,changed', [
    ('as-printed', {}), ('forcing-scale', {}),
    ('fat-whole', {'frequency': {'epsilon'}, 'backlash': {'epsilon'}}),
    ('fat-no-omega2', {'frequency': {'f_at'}, 'backlash': {'f_at'}}),
    ('bearing-clearances', {'frequency': {'bearing_clearances', 'clearance_1', 'clearance_2'}}),
    ('bc-equals-b', {'backlash': {'backlash'}}),
    ('shared-bc', {'frequency': {'backlash'}}),
])
def test_each_hypothesis_changes_only_its_documented_fields(name, changed):
    base = CAND.params(preset().with_changes(clearance_1=0.2, clearance_2=0.2))
    printed, lanes = calibration.lanes(base, 'as-printed'), calibration.lanes(base, name)
    assert len(lanes) == len(printed)
    owners = [s.name for s in STUDIES for _ in calibration.grid(s)] + \
        [s.name for s in STUDIES for _ in s.samples]
    for study, p, q in zip(owners, printed, lanes):
        a, b = p.as_dict(), q.as_dict()
        assert {k for k in a if a[k] != b[k]} == changed.get(study, set())
    assert set(calibration.HYPOTHESES) >= {name}


def test_hypothesis_names():
    assert calibration.HYPOTHESES[:2] == ('as-printed', 'forcing-scale')
    assert all(calibration.hypothesis(h).summary for h in calibration.HYPOTHESES)
    with pytest.raises(ValueError, match='unknown hypothesis'):
        calibration.hypothesis('printed-upside-down')
    with pytest.raises(ValueError, match='unknown hypothesis'):
        calibration.search_space('printed-upside-down')


def test_composite_applies_both_transformations_in_order():
    name = 'fat-whole+shared-bc'
    assert name in calibration.HYPOTHESES
    q = _lane(name, FREQUENCY_STUDY, 2.4)
    assert q.epsilon == 0.0 and q.backlash == pytest.approx(calibration.BACKLASH_REFERENCE)
    assert _lane(name, BACKLASH_STUDY, 0.07) == _lane('fat-whole', BACKLASH_STUDY, 0.07)
    assert 'then' in calibration.hypothesis(name).summary
    with pytest.raises(ValueError, match='unknown hypothesis'):
        calibration.hypothesis('fat-whole+nonsense')


def test_label_runs():
    runs = calibration.label_runs([1.0, 2.0, 3.0, 4.0], ['a', 'a', 'b', 'a'])
    assert runs == [(1.0, 2.0, 'a'), (3.0, 3.0, 'b'), (4.0, 4.0, 'a')]
    assert calibration.label_runs([], []) == []

"""Dead zone, parameters, geometry and the linearised model against an eigenvalue computation."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from gear_twin.core import geometry
from gear_twin.core.integrate.layout import MAX_MAP_STEPS
from gear_twin.core.integrate.rhs import branch, dead_zone
from gear_twin.core.params import GearParams
from gear_twin.core.presets import preset
from gear_twin.core.stepper import GearStepper, static_equilibrium


@pytest.mark.parametrize('x, b, expected', [(2.0, 1.0, 1.0), (0.5, 1.0, 0.0), (-1.0, 1.0, 0.0),
                                            (-3.0, 1.0, -2.0), (0.3, 0.0, 0.3)])
def test_dead_zone(x, b, expected):
    assert dead_zone(x, b) == expected


@pytest.mark.parametrize('x, b', [(2.0, 1.0), (0.5, 1.0), (-0.5, 1.0), (-3.0, 1.0), (0.3, 0.0),
                                  (-0.3, 0.0)])
def test_a_branch_slope_is_the_dead_zone_derivative(x, b):
    """A step integrates slope |branch| (``rhs._slopes``): df/dx of the dead zone off its kinks."""
    dx = 1e-6
    assert abs(branch(x, b)) == pytest.approx((dead_zone(x + dx, b) - dead_zone(x - dx, b))
                                              / (2 * dx))


@pytest.mark.parametrize('change', [{'omega': 0.0}, {'omega': -1.0}, {'backlash': -0.1},
                                    {'omega': float('nan')}, {'k33': float('inf')},
                                    {'omega': 'fast'},
                                    {'stiffness_harmonics': ((0.7, 0), (0.4, 1))},
                                    {'bearing_clearances': 1.0}])
def test_invalid_parameters_are_rejected_with_the_name(change):
    with pytest.raises(ValueError) as err:
        preset().with_changes(**change)
    assert next(iter(change)) in str(err.value)


def test_unknown_parameter_and_preset():
    with pytest.raises(ValueError, match='unknown parameter'):
        preset().with_changes(speed=3)
    with pytest.raises(ValueError, match='unknown preset'):
        preset('nope')


def test_seed_geometry_values():
    d = geometry.seed_design()
    # 43 teeth, m = 3.2 mm -> pitch radius 68.8 mm; steel disc of 52 mm face width.
    assert d.pitch_radius_1_m == pytest.approx(0.0688)
    assert d.mass_1_kg == pytest.approx(7850 * math.pi * 0.0688 ** 2 * 0.052)
    assert 1.6 < d.contact_ratio < 1.8
    # ISO 6336 single-tooth stiffness of standard gears is about 14 N/(mm um).
    assert 13 < d.single_tooth_stiffness_n_mm_um < 15
    scales = geometry.seed_scales(d)
    assert 1e3 < scales.mesh_frequency_hz(2.3) < 2e4  # the mesh frequency is in the kHz range


def test_physical_round_trip():
    p = preset()
    d = geometry.seed_design()
    s = geometry.seed_scales(d, p.k33)
    phys = geometry.physical_constants(p, d, s)
    back = geometry.nondimensional_constants(
        d, s, phys['mesh_stiffness_n_m'],
        (phys['bearing_stiffness_1_n_m'], phys['bearing_stiffness_2_n_m']),
        phys['mesh_damping_n_s_m'],
        (phys['bearing_damping_1_n_s_m'], phys['bearing_damping_2_n_s_m']),
        phys['mean_force_n'], phys['backlash_m'])
    for key, value in back.items():
        assert value == pytest.approx(getattr(p, key), rel=1e-12), key
    assert phys['mesh_stiffness_n_m'] == pytest.approx(d.mesh_stiffness_n_m)
    assert s.omega_from_mesh_frequency_hz(phys['mesh_frequency_hz']) == pytest.approx(p.omega)
    assert s.time_s(s.omega_n_rad_s) == pytest.approx(1.0)
    assert s.velocity_m_s(1.0) == pytest.approx(s.displacement_m(1.0) * s.omega_n_rad_s)


def _unforced(p):
    return p.with_changes(f_at=0.0, epsilon=0.0, stiffness_harmonics=())


def test_static_equilibrium_is_at_rest():
    p = _unforced(preset())
    s = GearStepper(p, 128)
    s.advance_periods(20)
    assert np.allclose(s.state, static_equilibrium(p), atol=1e-12)


def test_linearised_free_response_matches_matrix_exponential_and_eigenfrequencies():
    """In contact the model is linear: x(t) = expm(A t) x(0) about the equilibrium."""
    p = _unforced(preset()).with_changes(backlash=0.0, f_m=0.0, f_b1=0.0, f_b2=0.0)
    K, C = p.linear_stiffness_matrix()
    A = np.zeros((6, 6))
    pos, vel = [0, 2, 4], [1, 3, 5]
    for r in range(3):
        A[pos[r], vel[r]] = 1.0
        for c in range(3):
            A[vel[r], pos[c]] = -K[r, c]
            A[vel[r], vel[c]] = -C[r, c]
    x0 = np.array([0.01, 0.0, -0.02, 0.0, 0.03, 0.0])
    s = GearStepper(p, 512, state=x0)
    res = s.advance_periods(10, record_every=8)
    times = res.record_steps * s.h[0]
    expected = np.stack([expm(A * t) @ x0 for t in times[::50]])
    assert np.allclose(res.records[::50, :, 0], expected, atol=1e-9)
    # The dominant spectral line of z5 sits at the mesh mode's eigenfrequency.
    long = GearStepper(p, 64, state=x0).advance_periods(400, record_every=1)
    z5 = long.records[:, 4, 0]
    dt = 2 * np.pi / p.omega / 64
    freq = np.fft.rfftfreq(z5.size, dt) * 2 * np.pi
    peak = freq[np.argmax(np.abs(np.fft.rfft(z5 * np.hanning(z5.size))))]
    eig = np.abs(np.linalg.eigvals(A).imag)
    assert np.min(np.abs(eig - peak)) < 2 * (freq[1] - freq[0])
    assert abs(peak - math.sqrt(p.k33)) < 0.05


def test_in_contact_linearisation_of_the_seed_is_stable():
    p = preset()
    K, C = p.linear_stiffness_matrix()
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-K, -C]])
    assert np.max(np.linalg.eigvals(A).real) < 0


def test_parameters_change_between_chunks_without_losing_phase():
    s = GearStepper(preset(), 64)
    s.advance(100)
    s.set_params(preset().with_changes(omega=2.6))
    assert s.phase_index == 100 % 64
    s.advance(28)
    assert s.phase_index == 0
    assert s.time == pytest.approx(100 * 2 * np.pi / (2.3 * 64) + 28 * 2 * np.pi / (2.6 * 64))


def test_advance_by_time_takes_the_nearest_whole_number_of_steps():
    s = GearStepper(preset(), 64)
    h = s.h[0]
    s.advance_time(10.4 * h)
    assert s.step_index == 10 and s.time == pytest.approx(10 * h)


def test_reset_and_bad_state():
    s = GearStepper(preset(), 64)
    s.advance_periods(3)
    s.reset()
    assert s.time == 0.0 and s.step_index == 0
    with pytest.raises(ValueError):
        s.reset(np.array([np.nan] * 6))
    with pytest.raises(ValueError):
        GearStepper(GearParams(), steps_per_period=10.5)


def test_tangent_integration_leaves_the_trajectory_bit_identical():
    """The state path of the tangent kernel is the plain one: sweeps, sim and monitor agree."""
    p = preset().with_changes(omega=2.22)  # chaotic: any rounding difference would grow
    plain, tangent = GearStepper(p), GearStepper(p)
    tangent.enable_tangent()
    plain.advance_periods(300)
    tangent.advance_periods(300)
    assert np.array_equal(plain.state, tangent.state)


def test_steps_per_period_above_the_step_map_limit_use_the_stage_path_at_any_width():
    """Above MAX_MAP_STEPS no maps are built; a lane still matches itself in a batch."""
    n = 2 * MAX_MAP_STEPS
    alone = GearStepper(preset().with_changes(omega=3.0), n)
    batch = GearStepper([preset().with_changes(omega=w) for w in (3.0, 2.5, 2.7, 2.9)], n)
    assert alone.maps.shape[1] == 0 and batch.maps.shape[1] == 0
    alone.advance_periods(20)
    batch.advance_periods(20)
    assert np.array_equal(alone.Z[:, 0], batch.Z[:, 0])

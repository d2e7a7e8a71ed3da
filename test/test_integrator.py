"""The RK4 stepper with located kinks: DOP853 with event location, step halving, determinism."""

import importlib
import math
import pkgutil

import numba
import numpy as np
import pytest
import reference_model
from scipy.optimize import brentq

from gear_twin.core import integrate, stepper as stepper_module
from gear_twin.core.integrate.jit import SOURCE_DIGEST
from gear_twin.core.integrate.layout import MAP_MESH, TANGENT_BLOCK
from gear_twin.core.presets import preset
from gear_twin.core.stepper import GearStepper, static_equilibrium


def _settled(p, periods=1500):
    warm = GearStepper(p, 256)
    warm.advance_periods(periods)
    return warm.state


def _errors(p, z0, steps, periods=10):
    """Max error over ``periods`` section samples against DOP853, relative to the z5 range."""
    T = 2 * np.pi / p.omega
    times = np.arange(1, periods + 1) * T
    ref = reference_model.solve(p, z0, times)
    scale = np.ptp(reference_model.solve(p, z0, np.linspace(0, times[-1], 3000))[:, 4])
    out = []
    for n in steps:
        s = GearStepper(p, n, state=z0)
        rec = s.advance_periods(periods, record_every=n).records[:, :, 0]
        out.append(np.max(np.abs(rec - ref)) / scale)
    return out


@pytest.mark.parametrize('omega, clearances', [(2.8, False), (3.0, False), (3.0, True)])
def test_located_kinks_match_dop853_on_the_attractor(omega, clearances):
    """
    Follow DOP853 (rtol 1e-12, every kink located by scipy's event finder) for 10 periods.

    The bars on the settled period-1 orbits with b = 1: 1e-5 of the z5 range at 64 steps
    per period, 2e-8 at 256 (measured 3.7e-6 .. 4.8e-6 and 1.3e-8 .. 2.0e-8).
    """
    p = preset().with_changes(omega=omega, bearing_clearances=clearances)
    e64, e256 = _errors(p, _settled(p), (64, 256))
    assert e64 < 1e-5 and e256 < 2e-8, (e64, e256)


def test_located_kinks_match_dop853_off_the_attractor():
    """From a strongly perturbed start (impacts on both flanks), two periods: the same bars."""
    p = preset().with_changes(omega=2.3)
    z0 = static_equilibrium(p) + np.array([0.05, 0.0, -0.05, 0.0, -1.5, 0.5])
    assert np.max(np.abs(reference_model.solve(p, z0, [0.1])[0] - z0)) > 0  # a real run
    e64, e256 = _errors(p, z0, (64, 256), periods=2)
    assert e64 < 1e-5 and e256 < 2e-8, (e64, e256)     # measured 1.0e-6, 4.1e-9


def test_step_halving_converges_at_fourth_order_across_the_kinks():
    """
    Halving the step divides the error by about 2^4 on the settled period-1 orbit at omega 3.0.

    b = 1: z5 leaves and re-enters contact twice per period. Without event location the ratios
    were 2.3-2.6 (first order at the kinks); with it, measured 11.1, 14.5, 15.2, 15.6 for
    16 .. 512 steps.
    """
    p = preset().with_changes(omega=3.0)
    z0 = _settled(p)
    finals = []
    for n in (32, 64, 128, 256, 512):
        s = GearStepper(p, n, state=z0)
        s.advance_periods(10)
        finals.append(s.state)
    diffs = [np.max(np.abs(a - b)) for a, b in zip(finals, finals[1:])]
    ratios = [d0 / d1 for d0, d1 in zip(diffs, diffs[1:])]
    assert all(13.0 < r < 19.0 for r in ratios), ratios


def _period_doubling_omega(poincare_map, z, lo=2.725, hi=2.73, eps=1e-6):
    """Return omega where a Floquet multiplier of the period-1 orbit crosses -1 (brentq)."""
    state = {'z': np.asarray(z, dtype=float)}

    def multiplier_plus_one(omega):
        p = preset().with_changes(omega=omega)
        z = state['z']
        for _ in range(8):             # Newton on P(z) = z with a central-difference Jacobian
            Z = np.concatenate([z[:, None], z[:, None] + eps * np.eye(6),
                                z[:, None] - eps * np.eye(6)], axis=1)
            out = poincare_map(p, Z)
            J = (out[:, 1:7] - out[:, 7:13]) / (2 * eps)
            dz = np.linalg.solve(J - np.eye(6), z - out[:, 0])
            z = z + dz
            if np.max(np.abs(dz)) < 1e-12:
                break
        state['z'] = z
        ev = np.linalg.eigvals(J)
        return ev[np.abs(ev.imag) < 1e-9].real.min() + 1.0

    return brentq(multiplier_plus_one, lo, hi, xtol=1e-8)


def test_period_doubling_point_matches_dop853():
    """
    The period-1 orbit's Floquet multiplier -1 near omega 2.7276, at 64 steps and with DOP853.

    Measured: DOP853 2.7275462; 64 steps 2.7275441, 256 steps 2.7275464 (without event location
    256 steps put it about 1e-3 away). The bar is 1e-4.
    """
    T = 2 * np.pi

    def stepper_map(p, Z):
        s = GearStepper([p] * Z.shape[1], 64, state=Z)
        s.advance_periods(1)
        return s.Z.copy()

    def dop853_map(p, Z):
        return np.stack([reference_model.solve(p, Z[:, j], [T / p.omega])[0]
                         for j in range(Z.shape[1])], axis=1)

    z0 = _settled(preset().with_changes(omega=2.74), 3000)
    ours = _period_doubling_omega(stepper_map, z0)
    ref = _period_doubling_omega(dop853_map, z0)
    assert abs(ours - ref) < 1e-4, (ours, ref)
    assert 2.72 < ref < 2.735


def _run(omegas, steps=64, periods=300, serial_below=None, threads=None, chunks=None,
         serial=False):
    """Return lane 0's records, log growths and tangent vectors; optional kernel settings."""
    old_serial, old_threads = stepper_module.SERIAL_BELOW, numba.get_num_threads()
    try:
        if serial_below is not None:
            stepper_module.SERIAL_BELOW = serial_below
        if threads is not None:
            numba.set_num_threads(threads)
        s = GearStepper([preset().with_changes(omega=w) for w in omegas], steps, serial=serial)
        s.enable_tangent()
        total = periods * steps
        sizes = chunks or [total]
        recs, growth = [], []
        done = 0
        while done < total:
            n = min(sizes[len(recs) % len(sizes)], total - done)
            res = s.advance(n, record_every=steps // 8)
            recs.append(res.records[:, :, 0])
            growth.append(res.log_growth[:, :, 0])
            done += n
        return np.concatenate(recs), np.concatenate(growth), s.Q[:, :, 0].copy()
    finally:
        stepper_module.SERIAL_BELOW = old_serial
        numba.set_num_threads(old_threads)


def test_a_lane_is_bit_identical_at_any_width_thread_count_and_chunking():
    """
    Run omega 2.7 alone, in batches, on 1 and 2 threads, in the sim node's uneven chunks.

    omega 2.7 has a long chaotic transient, where any rounding difference grows: alone, in 4 and
    901 lanes, serial and parallel, on 1 and 2 threads, and advanced in the sim node's uneven
    chunks: the trajectory and the tangent growths are bit-identical.
    """
    wide = np.concatenate([[2.7], np.linspace(2.2, 3.1, 900)])
    alone = _run([2.7])
    others = {'parallel alone': _run([2.7], serial_below=1),
              '4 lanes': _run([2.7, 2.723, 2.52, 3.0]),
              '4 lanes serial': _run([2.7, 2.723, 2.52, 3.0], serial_below=100),
              '4 lanes, serial=True': _run([2.7, 2.723, 2.52, 3.0], serial=True),
              '901 lanes, 1 thread': _run(wide, threads=1, periods=150),
              '901 lanes, 2 threads': _run(wide, threads=min(2, numba.config.NUMBA_NUM_THREADS),
                                           periods=150),
              'sim chunks': _run([2.7], chunks=[37, 1000, 5, 123])}
    assert np.ptp(alone[0][:, 4]) > 0.5          # a large chaotic excursion, not a fixed point
    for name, (rec, growth, q) in others.items():
        n = rec.shape[0]
        assert np.array_equal(rec, alone[0][:n]), name
        assert np.array_equal(growth, alone[1][:growth.shape[0]]), name
        if n == alone[0].shape[0]:
            assert np.array_equal(q, alone[2]), name


@pytest.mark.parametrize('use_step_maps', [True, False])
def test_an_operating_point_set_in_place_is_set_params_bit_for_bit(use_step_maps):
    """
    set_operating_point(omega, b) equals set_params with each lane's with_changes, bit for bit.

    Three lanes with their own backlash at omega 2.7 (a chaotic transient, where any rounding
    difference grows), tangent vectors on; the lanes' parameters read back are those GearParams.
    """
    base = preset()
    b = np.array([0.9, 1.0, 1.1])
    wanted = [base.with_changes(omega=2.7, backlash=float(x)) for x in b]
    runs = []
    for how in ('set_params', 'in place'):
        s = GearStepper([base] * 3, 64, use_step_maps=use_step_maps)
        s.enable_tangent()
        s.advance(100)
        if how == 'set_params':
            s.set_params(wanted)
        else:
            s.set_operating_point(2.7, b)
        res = s.advance(300 * 64, record_every=8)
        runs.append((res.records, res.log_growth, s.Q.copy(), s.t.copy(), s.lane_params))
    (rec, growth, q, t, lanes), (rec_i, growth_i, q_i, t_i, lanes_i) = runs
    assert np.ptp(rec[:, 4, 0]) > 0.5
    for a, c in ((rec, rec_i), (growth, growth_i), (q, q_i), (t, t_i)):
        assert np.array_equal(a, c)
    assert lanes_i == wanted


@pytest.mark.parametrize('omega, backlash, words', [
    (0.0, 1.0, 'omega must be in'), (math.nan, 1.0, 'omega must be in'),
    (2.5, [1.0, 11.0], 'backlash must be in'), (2.5, [1.0, math.nan], 'backlash must be in')])
def test_an_operating_point_outside_the_models_ranges_is_refused(omega, backlash, words):
    s = GearStepper([preset()] * 2, 64, use_step_maps=False)
    before = (s.P.copy(), s.h.copy())
    with pytest.raises(ValueError, match=words):
        s.set_operating_point(omega, backlash)
    assert np.array_equal(s.P, before[0]) and np.array_equal(s.h, before[1])
    assert s.lane_params == [preset()] * 2


def test_tangent_block_maps_are_the_products_of_their_step_maps():
    """Each block map's tangent part is M_(k0+B-1) ... M_k0 of its branch (numpy's product)."""
    s = GearStepper(preset().with_changes(omega=2.52), 64)
    s.enable_tangent()
    s.advance(1)                                # a tangent advance fills the block maps in
    B, n = TANGENT_BLOCK, 64
    maps = s.maps[0]
    assert maps.shape[1] == n + n // B
    for branch in range(3):
        for j in range(n // B):
            steps = [maps[branch, k, :36].reshape(6, 6) for k in range(j * B, (j + 1) * B)]
            mesh = [maps[branch, k, MAP_MESH:].reshape(2, 2)
                    for k in range(j * B, (j + 1) * B)]
            block = maps[branch, n + j]
            np.testing.assert_allclose(block[:36].reshape(6, 6),
                                       np.linalg.multi_dot(steps[::-1]), rtol=1e-13, atol=1e-15)
            np.testing.assert_allclose(block[MAP_MESH:].reshape(2, 2),
                                       np.linalg.multi_dot(mesh[::-1]), rtol=1e-13, atol=1e-15)


def test_restarted_tangent_vectors_forget_an_open_block():
    """
    A block left open by a call (37 steps: not a multiple of the block) is dropped on a restart.

    Restarting the tangent vectors there, or switching them on there for the first time, gives
    bit-identical growths from then on; so does moving to another step index with ``reseed``.
    """
    p = preset().with_changes(omega=3.0)
    restarted = GearStepper(p, 64)
    restarted.enable_tangent()
    restarted.advance(37)
    restarted.reset_tangent([0])
    fresh = GearStepper(p, 64)
    fresh.advance(37)
    fresh.enable_tangent()
    a, b = restarted.advance(64 * 5).log_growth, fresh.advance(64 * 5).log_growth
    assert np.array_equal(a, b) and np.array_equal(restarted.Q, fresh.Q)
    for s in (restarted, fresh):
        s.advance(13)                           # open a block again, then jump
        s.reseed(s.state, 64 * 10)
    assert np.array_equal(restarted.advance(64 * 3).log_growth, fresh.advance(64 * 3).log_growth)


def test_every_cached_kernel_is_keyed_on_all_the_integrate_sources():
    """
    Each cached kernel carries SOURCE_DIGEST: numba checks a function against its own file only.

    Otherwise an entry point (``batch.advance``) would keep its old compiled code after a change
    in the functions it inlines from the package's other files (``integrate.jit``).
    """
    cached = []
    for info in pkgutil.iter_modules(integrate.__path__):
        module = importlib.import_module(f'{integrate.__name__}.{info.name}')
        for name, obj in vars(module).items():
            if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.__module__ == \
                    module.__name__ and obj._cache.__class__.__name__ != 'NullCache':
                cached.append(name)
                assert obj._cache._cache_file._source_stamp[1] == SOURCE_DIGEST, name
    assert {'advance', 'advance_serial', 'step_maps', 'block_maps', '_kink_step'} <= set(cached)

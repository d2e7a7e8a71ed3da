"""
The one stepping interface of gear_twin: a phase-locked RK4 stepper over one or many lanes.

The sim node, the sweeps, the monitor's shadow model and the offline replay all drive this class.
Time is nondimensional (t = omega_n tau); every lane advances by the same number of steps, an
integer ``steps_per_period`` of them per forcing period, so that Poincare samples fall exactly on
the forcing phase. Parameters may change between calls (no recompilation): the forcing phase
stays continuous because it is carried by the global step index, not by t.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Iterable, Optional, Sequence, Union

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .integrate.batch import advance as advance_parallel, advance_serial
from .integrate.forcing import forcing_table, harmonics_table
from .integrate.layout import BLOCK_STEPS, MAX_MAP_STEPS, N_BLOCK_STATE, N_MAP, N_TANGENT
from .integrate.maps import block_maps, block_maps_serial, step_maps, step_maps_serial
from .params import check_range, GearParams, N_PARAMS, P_B, P_OMEGA, Z5, Z6

DEFAULT_STEPS_PER_PERIOD = 64
"""With the kinks located, 64 steps per period follow DOP853 (rtol 1e-12) to 5e-6 of the z5 range
on the seed's settled period-1 orbits and put the period-doubling point near omega 2.7276 within
2e-6 of DOP853's; the period test's tolerance is 1e-3 of the range (``test_integrator``). Each
halving costs 2x for a 16x smaller error (128: 3e-7, 256: 2e-8)."""
SERIAL_BELOW = 4
"""Batches with fewer lanes run on the calling thread (``integrate.batch.advance_serial``); the
results are bit-identical to the parallel kernel's (``integrate`` package docstring): this sets
speed only."""
PARALLEL_CHUNK = 4
"""Lanes per work item of the parallel kernel, handed to the threads as they become free. Lanes
cost different times within one call (a located kink costs several steps; the seed's orbits
have 0.2-2 per period), and neighbouring lanes of a sweep are alike, so with numba's default
(each thread one contiguous block) one thread would idle for part of a sweep. Scheduling changes
no result (lanes are independent)."""
DIVERGENCE_LIMIT = 1e6
"""|z_i| above this (or a non-finite value) counts as numerical divergence."""


def static_equilibrium(params: GearParams) -> NDArray[np.float64]:
    """
    At rest, teeth in contact under the mean load: the project's default initial state.

    k33 (z5 - b) = f_m; the bearings carry f_bi minus/plus the static mesh force.
    """
    mesh = params.f_m / params.k33 if params.k33 > 0 else 0.0
    z5 = params.backlash + mesh
    loads = (params.f_b1 - params.k13 * mesh, params.f_b2 + params.k23 * mesh)
    stiff = (params.k11, params.k22)
    clear = (params.clearance_1, params.clearance_2) if params.bearing_clearances else (0, 0)
    pos = [0.0 if k == 0 else load / k + np.sign(load) * c for load, k, c in
           zip(loads, stiff, clear)]
    return np.array([pos[0], 0.0, pos[1], 0.0, z5, 0.0])


@lru_cache(maxsize=None)
def _unused_outputs(n_lanes: int) -> tuple[NDArray[np.float64], ...]:
    """
    Return the kernel's arguments for outputs a call does not want, for L = ``n_lanes`` lanes.

    (records (0, 6, L), log growths (0, 0, L), peaks (0, L), peak counts (L,), z5 range (0, L),
    reseeds (0, 6, L)): empty, so the kernel writes none of them, made once per L (an
    ``advance`` of a few steps spends as long allocating them as stepping).
    """
    L = n_lanes
    return (np.empty((0, 6, L)), np.empty((0, 0, L)), np.empty((0, L)), np.zeros(L, np.int64),
            np.empty((0, L)), np.empty((0, 6, L)))


def recorded_steps(k0: int, n_steps: int, record_every: int) -> NDArray[np.int64]:
    """
    Return the global steps k of k0 .. k0 + n_steps - 1 after which a call records the state.

    Those with (k + 1) % record_every == 0 (``integrate.batch.advance``'s ``rec_every``), in
    order; none for record_every 0.
    """
    if not record_every:
        return np.zeros(0, dtype=np.int64)
    first = (-(k0 + 1)) % record_every
    return np.arange(k0 + first, k0 + n_steps, record_every, dtype=np.int64)


@dataclass
class AdvanceResult:
    """What one ``advance`` call produced (arrays are per lane, last axis L)."""

    records: np.ndarray       # (n_rec, 6, L) states after every record_every-th step
    record_steps: np.ndarray  # (n_rec,) global step index after which each record was taken
    log_growth: np.ndarray    # (n_renorm, m, L) log norm growth of each tangent vector


class GearStepper:
    """
    RK4 stepper for L lanes of the nondimensional gear model.

    ``params``: one GearParams, or a sequence of them (one per lane). ``state``: (6,) or (6, L);
    defaults to ``static_equilibrium``. ``use_step_maps``: build the step maps
    (``integrate.maps``) for every parameter set; off, every step is the stage evaluation (for
    a stepper whose parameters change every few steps, where a build, 3 N RK4 steps per lane,
    costs more than it saves; the states round differently, 2e-14 after 200 periods).
    ``serial``: run on the calling thread whatever the number of lanes (for a stepper called
    for a few steps thousands of times a second, where waking numba's threads costs more than
    the steps; bit-identical either way). Fewer than SERIAL_BELOW lanes always run serially.
    """

    def __init__(self, params: Union[GearParams, Sequence[GearParams]],
                 steps_per_period: int = DEFAULT_STEPS_PER_PERIOD,
                 state: Optional[ArrayLike] = None, use_step_maps: bool = True,
                 serial: bool = False) -> None:
        if int(steps_per_period) != steps_per_period or steps_per_period < 4:
            raise ValueError(f'steps_per_period must be an integer >= 4, got {steps_per_period!r}')
        self.steps_per_period = int(steps_per_period)
        self.use_step_maps = bool(use_step_maps)
        self.serial = bool(serial)
        self._set_lanes(params)
        self._tab_harmonics = None
        self._refresh()
        self.Q = np.zeros((0, 6, self.n_lanes))
        self.tangent_block = np.zeros((N_BLOCK_STATE, self.n_lanes))
        self.peak_memory = np.full((2, self.n_lanes), np.nan)
        self.reset(state)

    # -- configuration -------------------------------------------------------------------
    def _set_lanes(self, params):
        lanes = [params] if not isinstance(params, (list, tuple)) else list(params)
        if not lanes:
            raise ValueError('at least one lane is needed')
        if hasattr(self, '_lane_params') and len(lanes) != self.n_lanes:
            raise ValueError(f'expected {self.n_lanes} parameter sets, got {len(lanes)}')
        self.lane_params = lanes
        self.n_lanes = len(lanes)

    @property
    def lane_params(self) -> list[GearParams]:
        """Return each lane's parameters, a list of L GearParams."""
        if self._operating_point is not None:     # made on demand after set_operating_point
            omega, backlash = self._operating_point
            backlash = np.broadcast_to(backlash, (self.n_lanes,))
            self._lane_params = [p.with_changes(omega=omega, backlash=float(b))
                                 for p, b in zip(self._lane_params, backlash)]
            self._operating_point = None
        return self._lane_params

    @lane_params.setter
    def lane_params(self, lanes: list[GearParams]) -> None:
        self._lane_params, self._operating_point = list(lanes), None

    @property
    def _on_calling_thread(self) -> bool:
        return self.serial or self.n_lanes < SERIAL_BELOW

    def _refresh(self):
        self.P = np.ascontiguousarray(np.stack([p.packed() for p in self.lane_params], axis=1))
        assert self.P.shape == (N_PARAMS, self.n_lanes)
        omegas = np.array([p.omega for p in self.lane_params])
        self.h = 2.0 * np.pi / (omegas * self.steps_per_period)
        harmonics = [p.stiffness_harmonics for p in self.lane_params]
        if harmonics != self._tab_harmonics:
            tables = {}
            for p in self.lane_params:
                if p.stiffness_harmonics not in tables:
                    tables[p.stiffness_harmonics] = forcing_table(p, self.steps_per_period)
            self.tabs = np.ascontiguousarray(np.stack([tables[h] for h in harmonics]))
            self._tab_harmonics = harmonics
            self.harms = np.ascontiguousarray(harmonics_table(self.lane_params,
                                                              self.steps_per_period))
        self._refresh_maps()

    def _refresh_maps(self):
        """Compute the lanes' step maps (``integrate.maps.step_maps``) for their parameters."""
        self.map_index = np.arange(self.n_lanes, dtype=np.int64)
        self._close_blocks()                    # an open tangent block used the old maps
        self._block_maps_ready = False          # filled in by the first tangent ``advance``
        if self.steps_per_period > MAX_MAP_STEPS or not self.use_step_maps:  # stages only
            self.maps = np.empty((self.n_lanes, 0, 0, N_MAP))
            return
        maps = step_maps_serial if self._on_calling_thread else step_maps
        self.maps = maps(self.P, self.h, self.tabs)

    def _close_blocks(self, lanes=slice(None)):
        """
        Forget the tangent blocks left open (``integrate.batch.advance``'s ``block``) of ``lanes``.

        Q is always up to date, so nothing is lost: the next call starts new blocks. Needed
        whenever Q, the step maps or the step index change other than by ``advance``.
        """
        if hasattr(self, 'tangent_block'):
            self.tangent_block[BLOCK_STEPS, lanes] = 0.0

    @property
    def params(self) -> GearParams:
        """Return the parameters of lane 0 (the only lane of a single-trajectory stepper)."""
        return self.lane_params[0]

    def set_params(self, params: Union[GearParams, Sequence[GearParams]]) -> None:
        """Change parameters; takes effect at the next ``advance``. State and phase are kept."""
        self._set_lanes(params)
        self._refresh()

    def set_operating_point(self, omega: float, backlash: ArrayLike) -> None:
        """
        Set every lane's omega to ``omega`` and lane i's backlash to ``backlash[i]``, in place.

        ``backlash``: (L,) or one value. The numbers are those of ``set_params`` with each lane's
        parameters ``with_changes(omega=omega, backlash=...)``, bit for bit, without making the
        GearParams (they are made when ``lane_params`` is read) or the forcing tables (which
        depend on the phase only): for a stepper that follows an operating point changing at
        every few steps, such as the state observer's filter lanes. The step maps are rebuilt
        as by ``set_params``. ValueError outside GearParams' ranges of omega and backlash.
        """
        backlash = np.array(backlash, dtype=float)
        if backlash.shape not in ((), (self.n_lanes,)):
            raise ValueError(f'backlash must be one value or {self.n_lanes}, got shape '
                             f'{backlash.shape}')
        check_range('omega', float(omega))
        for extreme in (backlash.min(), backlash.max()):               # NaN fails as well
            check_range('backlash', float(extreme))
        self._operating_point = (float(omega), backlash)
        self.P[P_OMEGA] = omega
        self.P[P_B] = backlash
        self.h[:] = 2.0 * np.pi / (omega * self.steps_per_period)
        if self.maps.shape[1]:
            self._refresh_maps()
        else:                                   # no maps to rebuild: the stage evaluation
            self._close_blocks()

    # -- state ---------------------------------------------------------------------------
    def reset(self, state: Optional[ArrayLike] = None, step_index: int = 0) -> None:
        """Re-initialise the state (default: static equilibrium), time and phase."""
        if state is None:
            state = np.stack([static_equilibrium(p) for p in self.lane_params], axis=1)
        state = np.asarray(state, dtype=float)
        if state.shape == (6,):
            state = np.repeat(state[:, None], self.n_lanes, axis=1)
        if state.shape != (6, self.n_lanes):
            raise ValueError(f'state must have shape (6,) or (6, {self.n_lanes}), '
                             f'got {state.shape}')
        if not np.all(np.isfinite(state)):
            raise ValueError('state must be finite')
        self.Z = np.ascontiguousarray(state.copy())
        self._close_blocks()
        self.step_index = int(step_index)
        self.t = np.zeros(self.n_lanes)
        self.peak_memory[:] = np.nan
        if self.Q.shape[0]:
            self.enable_tangent()

    def reseed(self, state: ArrayLike, step_index: int) -> None:
        """
        Set the state (6,) or (6, L) at global step ``step_index``; tangent vectors are kept.

        Time becomes step_index * h (exact for a constant omega).
        """
        state = np.asarray(state, dtype=float)
        self.Z[:] = state[:, None] if state.ndim == 1 else state
        self.step_index = int(step_index)
        self.t = self.step_index * self.h
        self.peak_memory[:] = np.nan
        self._close_blocks()

    @property
    def state(self) -> NDArray[np.float64]:
        """Return the current state: (6,) for a single lane, else (6, L). A copy."""
        return self.Z[:, 0].copy() if self.n_lanes == 1 else self.Z.copy()

    @property
    def time(self) -> Union[float, NDArray[np.float64]]:
        """Return the current nondimensional time: a float for a single lane, else (L,)."""
        return float(self.t[0]) if self.n_lanes == 1 else self.t.copy()

    @property
    def phase_index(self) -> int:
        """Step index within the current forcing period (0 = on the Poincare section)."""
        return self.step_index % self.steps_per_period

    def diverged(self) -> NDArray[np.bool_]:
        """(L,) bool: a non-finite state or |z| > DIVERGENCE_LIMIT."""
        return ~np.all(np.isfinite(self.Z) & (np.abs(self.Z) < DIVERGENCE_LIMIT), axis=0)

    def enable_tangent(self, seed: int = 12345) -> None:
        """
        Start tangent (variational) integration: N_TANGENT vectors per lane.

        Two random orthonormal vectors of the full 6-D system (lambda_1, lambda_2) and one of the
        mesh block (z5, z6) alone (lambda_mesh).
        """
        self.Q = np.repeat(self._initial_tangent(seed)[:, :, None], self.n_lanes, axis=2)
        self._close_blocks()

    @staticmethod
    def _initial_tangent(seed):
        """Return the (N_TANGENT, 6) initial tangent vectors: the same for every lane."""
        q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((6, 2)))
        Q = np.zeros((N_TANGENT, 6))
        Q[:2] = q.T
        Q[2, Z5:Z6 + 1] = np.sqrt(0.5)             # the mesh block's vector: (z5, z6)
        return Q

    def reset_tangent(self, lanes: ArrayLike, seed: int = 12345) -> None:
        """
        Restart the tangent vectors of ``lanes`` (indices) from ``enable_tangent``'s vectors.

        A lane's tangent results then depend on its own history from that step on only, whatever
        the other lanes do (tangent integration is switched on for all lanes if it was off).
        """
        if not self.Q.shape[0]:
            self.enable_tangent(seed)
        lanes = np.asarray(lanes, dtype=int)
        self.Q[:, :, lanes] = self._initial_tangent(seed)[:, :, None]
        self._close_blocks(lanes)

    def subset(self, lanes: Iterable[int]) -> GearStepper:
        """
        Return a new stepper with only ``lanes`` (indices), each exactly where it is here.

        State, tangent vectors, peak memory, time and step index are carried over; a lane's
        further results are bit-identical to what it would have computed here.
        """
        lanes = [int(i) for i in lanes]
        new = GearStepper.__new__(GearStepper)
        new.steps_per_period, new.use_step_maps = self.steps_per_period, self.use_step_maps
        new.serial = self.serial
        new.lane_params, new.n_lanes = [self.lane_params[i] for i in lanes], len(lanes)
        new._tab_harmonics = [self._tab_harmonics[i] for i in lanes]
        new.P = np.ascontiguousarray(self.P[:, lanes])      # the lanes' own packed parameters
        new.h = self.h[lanes].copy()                         # and tables: no recomputation
        new.tabs = np.ascontiguousarray(self.tabs[lanes])
        new.harms = np.ascontiguousarray(self.harms[lanes])
        new.maps, new.map_index = self.maps, self.map_index[lanes]   # shared, not copied
        new._block_maps_ready = self._block_maps_ready
        new.Z = np.ascontiguousarray(self.Z[:, lanes])
        new.Q = np.ascontiguousarray(self.Q[:, :, lanes])
        new.tangent_block = np.ascontiguousarray(self.tangent_block[:, lanes])
        new.peak_memory = np.ascontiguousarray(self.peak_memory[:, lanes])
        new.step_index, new.t = self.step_index, self.t[lanes].copy()
        return new

    def join(self, other: GearStepper) -> GearStepper:
        """
        Return a new stepper with this stepper's lanes followed by ``other``'s.

        Both must be at the same step index; lanes keep their state exactly. Tangent vectors are
        carried where present; lanes that had none get zero vectors (restart them with
        ``reset_tangent``).
        """
        if other.step_index != self.step_index or other.steps_per_period != self.steps_per_period \
                or other.use_step_maps != self.use_step_maps:
            raise ValueError('join needs steppers at the same step index and steps per period, '
                             'both with step maps or both without')
        new = self.subset(range(self.n_lanes))
        new.lane_params = self.lane_params + other.lane_params
        new.n_lanes = len(new.lane_params)
        if self.harms.shape[2] == other.harms.shape[2]:     # the same table layout: join them
            new._tab_harmonics = self._tab_harmonics + other._tab_harmonics
            new.P = np.ascontiguousarray(np.concatenate([self.P, other.P], axis=1))
            new.h = np.concatenate([self.h, other.h])
            new.tabs = np.ascontiguousarray(np.concatenate([self.tabs, other.tabs]))
            new.harms = np.ascontiguousarray(np.concatenate([self.harms, other.harms]))
            if other.maps is self.maps:                     # subsets of one stepper
                new.map_index = np.concatenate([self.map_index, other.map_index])
                new._block_maps_ready = self._block_maps_ready or other._block_maps_ready
            else:
                new.maps = np.concatenate([self.maps, other.maps])
                new._block_maps_ready = self._block_maps_ready and other._block_maps_ready
                new.map_index = np.concatenate([self.map_index,
                                                other.map_index + self.maps.shape[0]])
        else:
            new._tab_harmonics = None
            new._refresh()
        new.Z = np.ascontiguousarray(np.concatenate([self.Z, other.Z], axis=1))
        m = max(self.Q.shape[0], other.Q.shape[0])
        qs = [q if q.shape[0] == m else np.zeros((m, 6, q.shape[2])) for q in (self.Q, other.Q)]
        new.Q = np.ascontiguousarray(np.concatenate(qs, axis=2))
        new.tangent_block = np.ascontiguousarray(np.concatenate(
            [s.tangent_block if s.Q.shape[0] == m else np.zeros_like(s.tangent_block)
             for s in (self, other)], axis=1))
        new.peak_memory = np.ascontiguousarray(np.concatenate([self.peak_memory,
                                                               other.peak_memory], axis=1))
        new.t = np.concatenate([self.t, other.t])
        return new

    def disable_tangent(self) -> None:
        """Stop integrating the tangent vectors."""
        self.Q = np.zeros((0, 6, self.n_lanes))
        self._close_blocks()

    # -- stepping ------------------------------------------------------------------------
    def advance(self, n_steps: int, record_every: int = 0, renorm_every: Optional[int] = None,
                peaks: Optional[tuple[NDArray[np.float64], NDArray[np.int64]]] = None,
                z5_range: Optional[NDArray[np.float64]] = None,
                reseed: Optional[ArrayLike] = None) -> AdvanceResult:
        """
        Advance all lanes by ``n_steps`` RK4 steps.

        record_every: keep the state after every step k with (k + 1) % record_every == 0
        (0: no records; ``steps_per_period`` gives the Poincare section at phase 0).
        renorm_every: tangent renormalisation interval in steps (default one forcing period).
        peaks: optional (capacity, L) array and (L,) int64 counter, a pair, for z5 maxima.
        z5_range: optional (2, L) running min/max of z5.
        reseed: optional (n, 6) or (n, 6, L) states that replace the state at the start of each
        of the first n forcing periods of this call (which must start on a period boundary);
        tangent vectors carry on. With record_every = steps_per_period the records are then the
        one-period predictions from each reseeded state.
        """
        n_steps = int(n_steps)
        if n_steps < 0:
            raise ValueError('n_steps must be >= 0')
        k0 = self.step_index
        renorm_every = int(renorm_every or self.steps_per_period)
        L = self.n_lanes
        no_rec, no_growth, no_peaks, no_count, no_range, no_reseed = _unused_outputs(L)
        rec_steps = recorded_steps(k0, n_steps, record_every)
        rec = np.empty((rec_steps.size, 6, L)) if rec_steps.size else no_rec
        m = self.Q.shape[0]
        n_renorm = ((k0 + n_steps) // renorm_every - k0 // renorm_every) if m else 0
        log_growth = np.empty((n_renorm, m, L)) if m else no_growth
        peak_values, peak_count = peaks if peaks is not None else (no_peaks, no_count)
        rng = z5_range if z5_range is not None else no_range
        if reseed is None:
            reseed = no_reseed
        else:
            if k0 % self.steps_per_period:
                raise ValueError('reseeding needs the call to start on a forcing period')
            reseed = np.asarray(reseed, dtype=float)
            if reseed.ndim == 2:
                reseed = np.repeat(reseed[:, :, None], L, axis=2)
            reseed = np.ascontiguousarray(reseed)
        serial = self._on_calling_thread
        if m and not self._block_maps_ready:
            fill = block_maps_serial if serial else block_maps
            fill(self.maps, self.steps_per_period)
            self._block_maps_ready = True
        args = ((self.Z, self.Q, self.tangent_block, self.peak_memory),              # state
                (self.P, self.h, self.tabs, self.harms, self.maps, self.map_index),     # model
                (k0, n_steps, renorm_every, max(int(record_every), 1), reseed),      # schedule
                (log_growth, rec, peak_values, peak_count, rng))                      # outputs
        if serial:
            advance_serial(*args)
        else:
            with numba.parallel_chunksize(PARALLEL_CHUNK):
                advance_parallel(*args)
        self.step_index += n_steps
        self.t += n_steps * self.h
        return AdvanceResult(rec, rec_steps + 1, log_growth)

    def shadow(self, section: ArrayLike,
               first_cycle: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """
        Follow a received trajectory through its section samples in one compiled call.

        ``section`` (n, 6) or (n, 6, L): states received on the Poincare section at the forcing
        cycles ``first_cycle`` .. ``first_cycle`` + n - 1. The state is re-seeded with each
        sample and integrated one forcing period; the tangent vectors are carried across the
        samples (switched on first if they are off) and renormalised at each period's end.
        Returns (predicted, log_growth): the one-period predictions of the next samples,
        (n, 6) or (n, 6, L), and the log norm growths (n, N_TANGENT) or (n, N_TANGENT, L).
        """
        section = np.asarray(section, dtype=float)
        if not self.Q.shape[0]:
            self.enable_tangent()
        N = self.steps_per_period
        self.reseed(section[0], int(first_cycle) * N)
        res = self.advance(section.shape[0] * N, record_every=N, renorm_every=N, reseed=section)
        if section.ndim == 2:
            return res.records[:, :, 0], res.log_growth[:, :, 0]
        return res.records, res.log_growth

    def advance_periods(self, n_periods: int, **kwargs: Any) -> AdvanceResult:
        """Advance by whole forcing periods (from the current phase)."""
        return self.advance(int(n_periods) * self.steps_per_period, **kwargs)

    def advance_time(self, dt: float, **kwargs: Any) -> AdvanceResult:
        """Advance by the whole number of steps closest to a nondimensional duration ``dt``."""
        return self.advance(self.steps_for_time(dt), **kwargs)

    def steps_for_time(self, dt: float) -> int:
        """Return the whole number of lane-0 steps closest to a nondimensional duration ``dt``."""
        return int(round(dt / self.h[0]))

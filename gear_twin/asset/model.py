"""
The asset's own integration of the seed equations: scipy's DOP853 with every kink located.

Independent of the twin's kernel (``core.integrate``, ``core.stepper``): the right-hand side is
written from seed-model.md (``params`` module docstring) with the forcing evaluated from the
forcing phase by trig, and integrated by scipy's DOP853 (8th order, adaptive, dense output of
order 7). A step never straddles a kink of the right-hand side: after every step the dead-zone
boundaries (z5 = +-b, and z1 = +-b_1, z3 = +-b_2 with the bearing clearances on) are checked on
the step's ends, a crossing is located on the dense output (``scipy.optimize.brentq``) and the
solver restarts just past it; the knots of the operating-point profiles (``Segment``) bound the
steps the same way.

Over one ``Segment`` (nondimensional time t in [t0, t1]) the operating point is linear in t::

    omega(t) = omega0 + domega (t - t0)
    phase(t) = phase0 + omega0 (t - t0) + domega (t - t0)^2 / 2    (the integral of omega)
    b(t)     = b0 + db (t - t0),       f_m(t) = f_m0 + df_m (t - t0)

and the model is that of ``core.params`` with omega t replaced by the phase::

    g(t) = 1 + sum_r a_r cos(r phase + phi_r)
    F(t) = omega(t)^2 (f_at sin(phase) + epsilon cos(phase))

(quasi-static: the term of d omega / dt in e'' is left out, as in the twin; on a ramp of 0.7 in
omega over 1000 periods it is 1e-4 of the omega^2 term).

The right-hand side is compiled by numba (``derivative``); scipy's Python stepping costs the
rest (measured on the seed at omega 2.3, rtol 1e-12: 3.8 ms per forcing period, 6.5 ms with a
plain-Python right-hand side). It reads its own parameter vector (``model_vector``), not the
twin's packed one.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, Optional

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import DOP853
from scipy.optimize import brentq

from ..core.params import GearParams

# The model vector read by ``derivative`` (``model_vector``).
(M_ZETA11, M_ZETA22, M_ZETA13, M_ZETA23, M_ZETA33, M_K11, M_K22, M_K13, M_K23, M_K33,
 M_FB1, M_FB2, M_FAT, M_EPS, M_B1, M_B2) = range(16)
N_MODEL = 16

# The segment vector (``Segment.vector``).
S_T0, S_OMEGA, S_DOMEGA, S_PHASE, S_B, S_DB, S_FM, S_DFM = range(8)
N_SEGMENT = 8

RTOL = 1e-10
"""Relative tolerance of DOP853 (the seed's orbits: see ``test_asset.py`` for the agreement)."""
ATOL = 1e-12
"""Absolute tolerance of DOP853, in b_c (and b_c per unit t)."""
MAX_STEP_PER_PERIOD = 1.0 / 8.0
"""Longest step, in forcing periods: a crossing and return within one step would go unseen."""


def model_vector(params: GearParams) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """
    Return (model vector (N_MODEL,), stiffness harmonics (R, 2): amplitude, phase rad).

    The clearances are 0 (linear bearings, f(x) = x) unless ``params.bearing_clearances``.
    omega, backlash and f_m are not in it: they come from the ``Segment``.
    """
    m = np.zeros(N_MODEL)
    m[M_ZETA11], m[M_ZETA22], m[M_ZETA13] = params.zeta11, params.zeta22, params.zeta13
    m[M_ZETA23], m[M_ZETA33] = params.zeta23, params.zeta33
    m[M_K11], m[M_K22], m[M_K13] = params.k11, params.k22, params.k13
    m[M_K23], m[M_K33] = params.k23, params.k33
    m[M_FB1], m[M_FB2], m[M_FAT], m[M_EPS] = params.f_b1, params.f_b2, params.f_at, \
        params.epsilon
    if params.bearing_clearances:
        m[M_B1], m[M_B2] = params.clearance_1, params.clearance_2
    harmonics = np.array(params.stiffness_harmonics, dtype=float).reshape(-1, 2)
    return m, harmonics


@dataclass(frozen=True)
class Segment:
    """
    The operating point over nondimensional times [t0, t1], linear in t (module docstring).

    ``omega0``, ``domega`` (per unit t), ``phase0`` (rad, the forcing phase at t0), ``b0``,
    ``db`` (b_c per unit t), ``f_m0``, ``df_m`` (per unit t): all nondimensional.
    """

    t0: float
    t1: float
    omega0: float
    domega: float
    phase0: float
    b0: float
    db: float
    f_m0: float
    df_m: float

    def vector(self) -> NDArray[np.float64]:
        """Return the (N_SEGMENT,) vector that ``derivative`` reads."""
        v = np.empty(N_SEGMENT)
        v[S_T0], v[S_OMEGA], v[S_DOMEGA], v[S_PHASE] = self.t0, self.omega0, self.domega, \
            self.phase0
        v[S_B], v[S_DB], v[S_FM], v[S_DFM] = self.b0, self.db, self.f_m0, self.df_m
        return v

    def omega(self, t: ArrayLike) -> NDArray[np.float64]:
        """Return omega at nondimensional times ``t`` (same shape)."""
        return self.omega0 + self.domega * (np.asarray(t, dtype=float) - self.t0)

    def phase(self, t: ArrayLike) -> NDArray[np.float64]:
        """Return the unwrapped forcing angle (rad) at nondimensional times ``t``."""
        dt = np.asarray(t, dtype=float) - self.t0
        return self.phase0 + self.omega0 * dt + 0.5 * self.domega * dt * dt

    def backlash(self, t: ArrayLike) -> NDArray[np.float64]:
        """Return b / b_c at nondimensional times ``t``."""
        return self.b0 + self.db * (np.asarray(t, dtype=float) - self.t0)

    def f_m(self, t: ArrayLike) -> NDArray[np.float64]:
        """Return the nondimensional mean force f_m at nondimensional times ``t``."""
        return self.f_m0 + self.df_m * (np.asarray(t, dtype=float) - self.t0)

    def phase_times(self, phase: ArrayLike) -> NDArray[np.float64]:
        """Return the times in [t0, t1] at which the phase takes the values ``phase`` (rad)."""
        target = np.asarray(phase, dtype=float) - self.phase0
        if self.domega == 0.0:
            return self.t0 + target / self.omega0
        # omega0 dt + domega dt^2 / 2 = target, the root with dt >= 0 (omega > 0 throughout).
        disc = np.sqrt(np.maximum(self.omega0 ** 2 + 2.0 * self.domega * target, 0.0))
        return self.t0 + 2.0 * target / (self.omega0 + disc)


@nb.njit(cache=True)
def _dead(x, b):
    """Dead zone of half width b >= 0: x - b above b, x + b below -b, 0 between."""
    return max(x - b, 0.0) + min(x + b, 0.0)


@nb.njit(cache=True)
def derivative(t, z, m, harmonics, seg):
    """
    Return dz/dt (6,) of the seed equations at nondimensional time ``t`` and state ``z`` (6,).

    ``m``: the model vector (``model_vector``); ``harmonics``: (R, 2); ``seg``: the segment
    vector (``Segment.vector``) holding omega, the phase, b and f_m.
    """
    dt = t - seg[S_T0]
    w = seg[S_OMEGA] + seg[S_DOMEGA] * dt
    phase = seg[S_PHASE] + seg[S_OMEGA] * dt + 0.5 * seg[S_DOMEGA] * dt * dt
    b = seg[S_B] + seg[S_DB] * dt
    f_m = seg[S_FM] + seg[S_DFM] * dt
    g = 1.0
    for r in range(harmonics.shape[0]):
        g += harmonics[r, 0] * math.cos((r + 1) * phase + harmonics[r, 1])
    z1, z2, z3, z4, z5, z6 = z[0], z[1], z[2], z[3], z[4], z[5]
    fb1 = _dead(z1, m[M_B1])
    fb2 = _dead(z3, m[M_B2])
    fh = _dead(z5, b)
    forcing = w * w * (m[M_FAT] * math.sin(phase) + m[M_EPS] * math.cos(phase))
    out = np.empty(6)
    out[0] = z2
    out[1] = (-2.0 * m[M_ZETA11] * z2 - 2.0 * m[M_ZETA13] * z6 - m[M_K11] * fb1
              - m[M_K13] * g * fh + m[M_FB1])
    out[2] = z4
    out[3] = (-2.0 * m[M_ZETA22] * z4 + 2.0 * m[M_ZETA23] * z6 - m[M_K22] * fb2
              + m[M_K23] * g * fh + m[M_FB2])
    out[4] = z6
    out[5] = (-2.0 * m[M_ZETA33] * z6 - 2.0 * (m[M_ZETA13] * z2 - m[M_ZETA23] * z4)
              - m[M_K33] * g * fh + f_m + forcing)
    return out


@nb.njit(cache=True)
def derivatives(t, z, m, harmonics, seg):
    """Return dz/dt (n, 6) at times ``t`` (n,) and states ``z`` (n, 6) (``derivative``)."""
    out = np.empty_like(z)
    for i in range(t.shape[0]):
        out[i] = derivative(t[i], z[i], m, harmonics, seg)
    return out


@nb.njit(cache=True)
def _kinks(t, z, m, seg):
    """Return the boundary functions (6,), zero at the kinks: z5 -+ b, z1 -+ b1, z3 -+ b2."""
    b = seg[S_B] + seg[S_DB] * (t - seg[S_T0])
    out = np.empty(6)
    out[0], out[1] = z[4] - b, z[4] + b
    out[2], out[3] = z[0] - m[M_B1], z[0] + m[M_B1]
    out[4], out[5] = z[2] - m[M_B2], z[2] + m[M_B2]
    return out


class KinkedFlow:
    """
    DOP853 over one trajectory of the seed equations, with every kink located (module docstring).

    ``advance_to(t)`` integrates up to ``t`` (one step may reach beyond it; the solver goes on
    from there on the next call, so the trajectory does not depend on how a run is cut into
    calls); ``state_at(times)`` reads the dense output of the steps since the last call. The
    segment in force is set by ``start_segment`` (its ``t1`` bounds the steps).

    Parameters
    ----------
    params : GearParams
        The constant parameters (omega, backlash and f_m come from the segments).
    rtol, atol : float
        DOP853's tolerances (``RTOL``, ``ATOL``).

    """

    def __init__(self, params: GearParams, rtol: float = RTOL, atol: float = ATOL) -> None:
        self.m, self.harmonics = model_vector(params)
        self.kink_count = 0
        self.rtol, self.atol = rtol, atol
        self._active = np.array([True, True] + [self.m[M_B1] > 0] * 2 + [self.m[M_B2] > 0] * 2)
        self._pieces = []         # (t_start, t_end, dense output) of the steps not yet read
        self.keep_from = -math.inf
        """Steps ending before this time keep no dense output (``state_at`` cannot read them):
        a warm-up's, which no sample reads (its dense output is a fifth of a step's cost)."""
        self._solver = None

    def start(self, segment: Segment, t: float, z: ArrayLike) -> None:
        """Start (or restart) the solver at time ``t``, state ``z`` (6,), in ``segment``."""
        self.segment = segment
        self._seg = segment.vector()
        m, harmonics, seg = self.m, self.harmonics, self._seg

        def fun(time, y):
            return derivative(time, y, m, harmonics, seg)
        self._fun = fun
        end = segment.omega(segment.t1) if math.isfinite(segment.t1) else segment.omega0
        max_step = MAX_STEP_PER_PERIOD * 2.0 * math.pi / max(segment.omega0, float(end))
        self._solver = DOP853(fun, t, np.array(z, dtype=float), segment.t1, rtol=self.rtol,
                              atol=self.atol, max_step=max_step)
        self._kink_values = _kinks(t, self._solver.y, m, seg)

    @property
    def t(self) -> float:
        """Return the solver's time (the end of its last step), nondimensional."""
        return self._solver.t

    @property
    def y(self) -> NDArray[np.float64]:
        """Return the state (6,) at ``t``."""
        return self._solver.y

    def step(self) -> None:
        """Take one step, ending at the first kink it crosses, if any."""
        s = self._solver
        t_old = s.t
        message = s.step()
        if s.status == 'failed':
            raise RuntimeError(f'DOP853 failed at t = {t_old:.9g}: {message}')
        values = _kinks(s.t, s.y, self.m, self._seg)
        crossed = self._active & (np.sign(values) != np.sign(self._kink_values)) \
            & (values != 0.0)
        keep = s.t >= self.keep_from
        if not crossed.any():
            if keep:
                self._pieces.append((t_old, s.t, s.dense_output()))
            self._kink_values = values
            return
        dense = s.dense_output()
        t_kink = s.t
        for i in np.flatnonzero(crossed):
            def h(time, i=i):
                return _kinks(time, dense(time), self.m, self._seg)[i]
            if np.sign(h(t_old)) == np.sign(values[i]):
                continue           # started on the boundary (just restarted there)
            xtol = 4 * np.spacing(max(abs(s.t), 1.0))
            t_kink = min(t_kink, brentq(h, t_old, s.t, xtol=xtol, rtol=1e-15))
        if keep:
            self._pieces.append((t_old, t_kink, dense))
        # Restart just past the kink: the step's polynomial carried that far is off by about
        # (64 ulp)^2 times the jump of the right-hand side's slope.
        past = min(t_kink + 64 * np.spacing(max(abs(t_kink), 1.0)), self.segment.t1)
        self.kink_count += 1
        self.start(self.segment, past, dense(past))

    def advance_to(self, t_end: float) -> None:
        """Take steps until the solver's time reaches ``t_end`` (at most the segment's end)."""
        t_end = min(t_end, self.segment.t1)
        while self._solver.t < t_end and self._solver.status == 'running':
            self.step()

    def state_at(self, times: ArrayLike) -> NDArray[np.float64]:
        """
        Return the states (n, 6) at ``times`` (n,), increasing, within the steps taken.

        The steps ending before ``times[0]`` are forgotten.
        """
        times = np.asarray(times, dtype=float)
        out = np.empty((times.size, 6))
        pieces = self._pieces
        while pieces and pieces[0][1] < (times[0] if times.size else math.inf):
            pieces.pop(0)
        j = 0
        for i, time in enumerate(times):
            while j < len(pieces) - 1 and pieces[j][1] < time:
                j += 1
            if not pieces or time > pieces[j][1] or time < pieces[j][0]:
                if abs(time - self.t) <= 1e-12 * max(1.0, abs(time)):
                    out[i] = self.y
                    continue
                raise ValueError(f'time {time:.12g} outside the integrated steps')
            out[i] = pieces[j][2](time)
        return out

    def forget_before(self, t: float) -> None:
        """Drop the steps that end before time ``t``."""
        while self._pieces and self._pieces[0][1] < t:
            self._pieces.pop(0)

    def derivatives(self, times: ArrayLike, states: ArrayLike) -> NDArray[np.float64]:
        """Return dz/dt (n, 6) at ``times`` (n,), ``states`` (n, 6) in the current segment."""
        return derivatives(np.ascontiguousarray(times, dtype=float),
                           np.ascontiguousarray(states, dtype=float), self.m, self.harmonics,
                           self._seg)


def rhs_function(params: GearParams, omega: Optional[float] = None) -> Callable:
    """
    Return ``f(t, z) -> dz/dt`` (6,) at constant operating point (``params``' omega, b, f_m).

    For scipy's ``solve_ivp`` and the tests; the forcing phase is omega t.
    """
    w = params.omega if omega is None else omega
    seg = Segment(0.0, math.inf, w, 0.0, 0.0, params.backlash, 0.0, params.f_m, 0.0).vector()
    m, harmonics = model_vector(params)

    def f(t, z):
        return derivative(float(t), np.asarray(z, dtype=float), m, harmonics, seg)
    return f


def solve(params: GearParams, z0: ArrayLike, t_eval: ArrayLike, rtol: float = 1e-12,
          atol: float = 1e-13) -> NDArray[np.float64]:
    """
    Return the states (len(t_eval), 6) from ``z0`` at t = 0 at constant operating point.

    ``t_eval``: increasing nondimensional times >= 0; the forcing phase is omega t.
    DOP853 with every kink located (``KinkedFlow``).
    """
    t_eval = np.asarray(t_eval, dtype=float)
    flow = KinkedFlow(params, rtol, atol)
    flow.start(Segment(0.0, math.inf, params.omega, 0.0, 0.0, params.backlash, 0.0,
                       params.f_m, 0.0), 0.0, z0)
    out = np.empty((t_eval.size, 6))
    for i, time in enumerate(t_eval):
        flow.advance_to(time)
        out[i] = flow.state_at([time])[0]
    return out

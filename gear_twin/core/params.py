"""
Nondimensional parameters of the 3-DOF spur-gear model: the leaf of the core (imports numpy only).

The named presets are in ``presets``.

All values here are nondimensional (see ``seed-model.md``): lengths are in units of the
characteristic length ``b_c``, time ``t = omega_n * tau``. The state is
``z = (z1, z2, z3, z4, z5, z6) = (y_g1, y_g1', y_g2, y_g2', p, p') / b_c``.

Model equations (``f`` the dead zone, ``g(t)`` the mesh-stiffness variation)::

    z2' = -2 zeta11 z2 - 2 zeta13 z6 - k11 f_b1(z1) - k13 g(t) f_h(z5) + f_b1
    z4' = -2 zeta22 z4 + 2 zeta23 z6 - k22 f_b2(z3) + k23 g(t) f_h(z5) + f_b2
    z6' = -2 zeta33 z6 - 2 (zeta13 z2 - zeta23 z4) - k33 g(t) f_h(z5) + f_m + F(t)

    g(t) = 1 + sum_r a_r cos(r omega t + phi_r)    (``stiffness_harmonics``: ((a_1, phi_1), ...))
    F(t) = omega^2 (f_at sin(omega t) + epsilon cos(omega t))

``f_at omega^2 sin`` is the published load fluctuation F_aT; ``epsilon omega^2 cos`` is the static
transmission error e(t) = epsilon cos(omega t) folded into the forcing through p = y1 - y2 - e
(the ``-e''`` term; the source does not say how e enters, this is the project's choice).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
import math
from typing import Any, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

# Indices into the packed parameter vector consumed by the compiled kernels.
(P_ZETA11, P_ZETA22, P_ZETA13, P_ZETA23, P_ZETA33,
 P_K11, P_K22, P_K13, P_K23, P_K33,
 P_FM, P_FB1, P_FB2, P_FAT, P_EPS,
 P_B, P_B1, P_B2, P_OMEGA) = range(19)
N_PARAMS = 19

STATE_NAMES = ('z1', 'z2', 'z3', 'z4', 'z5', 'z6')
"""z1 = y_g1/b_c, z2 = z1', z3 = y_g2/b_c, z4 = z3', z5 = p/b_c, z6 = z5'."""
Z1, Z2, Z3, Z4, Z5, Z6 = range(6)
"""Indices of the state components (``STATE_NAMES``) in a state vector."""

MAX_HARMONICS = 16

STUDY_PARAMETERS = ('omega', 'backlash')
"""The parameters the source's study varies: swept by ``study``, ramped live by the sim and
carried per sample on /gear/state (``streams.STATE``)."""

FIELD_INFO = {
    'omega': ('forcing (mesh) frequency / omega_n, nondimensional', (0.01, 20.0)),
    'backlash': ('half backlash b / b_c', (0.0, 10.0)),
    'clearance_1': ('half radial bearing clearance of gear 1, b_1 / b_c', (0.0, 10.0)),
    'clearance_2': ('half radial bearing clearance of gear 2, b_2 / b_c', (0.0, 10.0)),
    'bearing_clearances': ('true: bearing restoring forces with dead zones b_1, b_2; '
                           'false: linear bearings', None),
    'zeta11': ('damping ratio of bearing 1', (0.0, 1.0)),
    'zeta22': ('damping ratio of bearing 2', (0.0, 1.0)),
    'zeta13': ('mesh damping coupling into gear 1', (-1.0, 1.0)),
    'zeta23': ('mesh damping coupling into gear 2', (-1.0, 1.0)),
    'zeta33': ('mesh damping ratio', (0.0, 1.0)),
    'k11': ('bearing stiffness of gear 1 (per m_1 omega_n^2)', (0.0, 1000.0)),
    'k22': ('bearing stiffness of gear 2 (per m_2 omega_n^2)', (0.0, 1000.0)),
    'k13': ('mesh stiffness seen by gear 1 (k33 m_c / m_1)', (0.0, 1000.0)),
    'k23': ('mesh stiffness seen by gear 2 (k33 m_c / m_2)', (0.0, 1000.0)),
    'k33': ('mean mesh stiffness (per m_c omega_n^2); also sets omega_n from the geometry',
            (0.01, 1000.0)),
    'f_m': ('mean transmitted force f_m (per m_c b_c omega_n^2)', (-100.0, 100.0)),
    'f_b1': ('static bearing force on gear 1', (-100.0, 100.0)),
    'f_b2': ('static bearing force on gear 2', (-100.0, 100.0)),
    'f_at': ('load fluctuation amplitude: F(t) includes f_at omega^2 sin(omega t)',
             (-100.0, 100.0)),
    'epsilon': ('static transmission error amplitude e(t) = epsilon cos(omega t), / b_c',
                (-100.0, 100.0)),
    'stiffness_harmonics': ('mesh stiffness variation g(t) = 1 + sum a_r cos(r omega t + phi_r) '
                            'as a flat list [a_1, phi_1, a_2, phi_2, ...] (phases in rad)', None),
}
"""GearParams field -> (description, inclusive (low, high) range or None). The one source of the
fields' meaning and valid ranges: GearParams validates against it, the sim declares its ROS
parameters from it. All nondimensional (lengths in b_c, t = omega_n tau)."""


def check_range(name: str, value: float) -> None:
    """Raise ValueError unless ``value`` lies in field ``name``'s range (FIELD_INFO); NaN fails."""
    low, high = FIELD_INFO[name][1]
    if not low <= value <= high:
        raise ValueError(f'{name} must be in [{low:g}, {high:g}], got {value!r}')


@dataclass(frozen=True)
class GearParams:
    """
    Nondimensional constants of the model (names follow seed-model.md).

    The field defaults are generic placeholders; ``preset('seed')`` holds the study's constants.
    ``backlash`` is the half backlash b, ``clearance_1``/``clearance_2`` the half radial bearing
    clearances b_1, b_2 (all in units of b_c). With ``bearing_clearances`` False the bearing
    restoring forces are linear (f_bi(x) = x), as in the source's backlash study.
    """

    omega: float = 2.3
    backlash: float = 1.0
    clearance_1: float = 0.0
    clearance_2: float = 0.0
    bearing_clearances: bool = False
    zeta11: float = 0.01
    zeta22: float = 0.01
    zeta13: float = 0.012
    zeta23: float = 0.012
    zeta33: float = 0.05
    k11: float = 8.0
    k22: float = 8.0
    k13: float = 1.0
    k23: float = 1.0
    k33: float = 4.0
    f_m: float = 0.01
    f_b1: float = 0.1
    f_b2: float = 0.2
    f_at: float = 0.05
    epsilon: float = 0.1
    stiffness_harmonics: tuple = field(default=((0.2, 0.0),))

    def __post_init__(self) -> None:
        """Validate every field; raise ValueError naming the offending one."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == 'stiffness_harmonics':
                continue
            if f.name == 'bearing_clearances':
                if not isinstance(value, (bool, np.bool_)):
                    raise ValueError(f'bearing_clearances must be a bool, got {value!r}')
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating,
                                                                 np.integer)):
                raise ValueError(f'{f.name} must be a number, got {value!r}')
            if not math.isfinite(value):
                raise ValueError(f'{f.name} must be finite, got {value!r}')
            check_range(f.name, value)
        harmonics = tuple(tuple(float(x) for x in pair) for pair in self.stiffness_harmonics)
        if len(harmonics) > MAX_HARMONICS or any(len(pair) != 2 for pair in harmonics):
            raise ValueError('stiffness_harmonics must be at most '
                             f'{MAX_HARMONICS} (amplitude, phase) pairs')
        if not all(math.isfinite(x) for pair in harmonics for x in pair):
            raise ValueError('stiffness_harmonics must be finite')
        if sum(abs(a) for a, _ in harmonics) >= 1.0:
            raise ValueError('stiffness_harmonics: sum of |amplitudes| must be < 1 '
                             '(the mesh stiffness must stay positive)')
        object.__setattr__(self, 'stiffness_harmonics', harmonics)

    def with_changes(self, **changes: Any) -> GearParams:
        """Return a validated copy with ``changes`` applied (unknown names raise ValueError)."""
        known = {f.name for f in fields(self)}
        unknown = set(changes) - known
        if unknown:
            raise ValueError(f'unknown parameter(s): {", ".join(sorted(unknown))}')
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        """Plain-dict view (harmonics as lists) for JSON and ROS parameters."""
        d = asdict(self)
        d['stiffness_harmonics'] = [list(p) for p in self.stiffness_harmonics]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> GearParams:
        """
        Rebuild GearParams from its ``as_dict`` form (as carried in /gear/params).

        Unknown or missing names and invalid values raise ValueError naming the field(s): an
        announcement must hold every field, the defaults here are no plant's values.
        """
        if not isinstance(d, dict):
            raise ValueError(f'parameters must be a mapping, got {type(d).__name__}')
        names = [f.name for f in fields(cls)]
        unknown = set(d) - set(names)
        if unknown:
            raise ValueError(f'unknown parameter(s): {", ".join(sorted(map(str, unknown)))}')
        d = dict(d)
        if 'stiffness_harmonics' in d:
            try:
                d['stiffness_harmonics'] = tuple(tuple(p) for p in d['stiffness_harmonics'])
            except TypeError:
                raise ValueError('stiffness_harmonics must be a list of (amplitude, phase) '
                                 'pairs') from None
        params = cls(**d)                   # the values given, checked first
        missing = [name for name in names if name not in d]
        if missing:
            raise ValueError(f'missing parameter(s): {", ".join(missing)}')
        return params

    def packed(self) -> NDArray[np.float64]:
        """Return the parameter vector (length N_PARAMS) read by the compiled kernels."""
        p = np.zeros(N_PARAMS)
        p[P_ZETA11], p[P_ZETA22] = self.zeta11, self.zeta22
        p[P_ZETA13], p[P_ZETA23], p[P_ZETA33] = self.zeta13, self.zeta23, self.zeta33
        p[P_K11], p[P_K22] = self.k11, self.k22
        p[P_K13], p[P_K23], p[P_K33] = self.k13, self.k23, self.k33
        p[P_FM], p[P_FB1], p[P_FB2] = self.f_m, self.f_b1, self.f_b2
        p[P_FAT], p[P_EPS] = self.f_at, self.epsilon
        # Linear bearings are the dead zone of width 0: f(x) = x exactly.
        p[P_B] = self.backlash
        p[P_B1] = self.clearance_1 if self.bearing_clearances else 0.0
        p[P_B2] = self.clearance_2 if self.bearing_clearances else 0.0
        p[P_OMEGA] = self.omega
        return p

    def stiffness_variation(self, phase: ArrayLike) -> NDArray[np.float64]:
        """Return g = 1 + sum_r a_r cos(r phase + phi_r), phase = omega t (rad), same shape."""
        phase = np.asarray(phase, dtype=float)
        g = np.ones_like(phase)
        for r, (a, phi) in enumerate(self.stiffness_harmonics, start=1):
            g += a * np.cos(r * phase + phi)
        return g

    def linear_stiffness_matrix(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return (K, C), each (3, 3): the in-contact z'' = -C z' - K z (+ forcing), z1, z3, z5."""
        K = np.array([[self.k11, 0.0, self.k13],
                      [0.0, self.k22, -self.k23],
                      [0.0, 0.0, self.k33]])
        C = 2.0 * np.array([[self.zeta11, 0.0, self.zeta13],
                            [0.0, self.zeta22, -self.zeta23],
                            [self.zeta13, -self.zeta23, self.zeta33]])
        return K, C


assert set(FIELD_INFO) == {f.name for f in fields(GearParams)}


def check_state(state: ArrayLike, limit: float, what: str = 'state') -> NDArray[np.float64]:
    """
    Return ``state`` as a (6,) float array of z1..z6; ValueError unless it is usable.

    Usable: six finite numbers, each of magnitude below ``limit`` (the stepper's
    ``DIVERGENCE_LIMIT``: a state beyond it counts as diverged at once). ``what`` names the
    state in the message (``'initial_state'``, ``'the static equilibrium'``).
    """
    try:
        z = np.asarray(state, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f'{what} must be 6 numbers (z1..z6), got {state!r}') from None
    if z.shape != (len(STATE_NAMES),):
        raise ValueError(f'{what} must be 6 numbers (z1..z6), got {z.size}')
    if not np.all(np.isfinite(z)):
        raise ValueError(f'{what} must be finite, got {z.tolist()}')
    if np.any(np.abs(z) >= limit):
        raise ValueError(f'{what} must stay below {limit:g} in magnitude (the divergence '
                         f'limit), got {z.tolist()}')
    return z

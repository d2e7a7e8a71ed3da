"""
Nondimensional parameters of the 3-DOF spur-gear model, and the named presets.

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

from dataclasses import asdict, dataclass, field, fields, replace
import math

import numpy as np

# Indices into the packed parameter vector consumed by the compiled kernels.
(P_ZETA11, P_ZETA22, P_ZETA13, P_ZETA23, P_ZETA33,
 P_K11, P_K22, P_K13, P_K23, P_K33,
 P_FM, P_FB1, P_FB2, P_FAT, P_EPS,
 P_B, P_B1, P_B2, P_OMEGA) = range(19)
N_PARAMS = 19

STATE_NAMES = ('z1', 'z2', 'z3', 'z4', 'z5', 'z6')
"""z1 = y_g1/b_c, z2 = z1', z3 = y_g2/b_c, z4 = z3', z5 = p/b_c, z6 = z5'."""

MAX_HARMONICS = 16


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

    def __post_init__(self):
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
        if self.omega <= 0:
            raise ValueError(f'omega must be > 0, got {self.omega!r}')
        for name in ('backlash', 'clearance_1', 'clearance_2', 'zeta11', 'zeta22', 'zeta33',
                     'k11', 'k22', 'k13', 'k23', 'k33'):
            if getattr(self, name) < 0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)!r}')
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

    def with_changes(self, **changes):
        """Return a validated copy with ``changes`` applied (unknown names raise ValueError)."""
        known = {f.name for f in fields(self)}
        unknown = set(changes) - known
        if unknown:
            raise ValueError(f'unknown parameter(s): {", ".join(sorted(unknown))}')
        return replace(self, **changes)

    def as_dict(self):
        """Plain-dict view (harmonics as lists) for JSON and ROS parameters."""
        d = asdict(self)
        d['stiffness_harmonics'] = [list(p) for p in self.stiffness_harmonics]
        return d

    def packed(self):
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

    def stiffness_variation(self, phase):
        """g(phase) = 1 + sum_r a_r cos(r phase + phi_r); phase = omega t in radians."""
        phase = np.asarray(phase, dtype=float)
        g = np.ones_like(phase)
        for r, (a, phi) in enumerate(self.stiffness_harmonics, start=1):
            g += a * np.cos(r * phase + phi)
        return g

    def linear_stiffness_matrix(self):
        """In-contact linearisation: z'' = -C z' - K z (+ forcing), for q = (z1, z3, z5)."""
        K = np.array([[self.k11, 0.0, self.k13],
                      [0.0, self.k22, -self.k23],
                      [0.0, 0.0, self.k33]])
        C = 2.0 * np.array([[self.zeta11, 0.0, self.zeta13],
                            [0.0, self.zeta22, -self.zeta23],
                            [self.zeta13, -self.zeta23, self.zeta33]])
        return K, C


SEED_K33 = 5.026


def _seed():
    """
    Build the published constants plus the project's choices for what the source omits.

    Published (seed-model.md): zeta11 = zeta22 = 0.01, zeta13 = zeta23 = 0.012, zeta33 = 0.05,
    f_m = 0.01, f_b1 = 0.1, f_b2 = 0.2, F_aT = 0.05 omega^2 sin(omega t), epsilon = 0.1, b = 1.0
    (frequency study), bearing clearances off.

    Chosen by the project (the source gives none of them), calibrated by ``gear-twin calibrate``
    (README, "Reproduction": the best candidate of the 'as-printed' hypothesis, re-scored with
    1000 + 200 periods; score 0.33 of 1, against 0.22 for the first, uncalibrated choice
    k33 = 4, k11 = k22 = 8, kappa = 0.2):

    - k33 = 5.026: omega_n = sqrt(k_mesh / m_c) / sqrt(k33), i.e. the in-contact mesh natural
      frequency is sqrt(k33) = 2.24 omega_n, inside the published omega band. With k33 = 1 the
      published forcing leaves the response far below b = 1 (period-1 everywhere).
    - k13 = k33 m_c / m_1 and k23 = k33 m_c / m_2 from the geometry (``geometry.seed_design``):
      the mesh force divided by each gear's mass.
    - k11 = k22 = 1.652 k33 = 8.303: bearings stiffer than the mesh; k11 <= 1.05 k33 makes the
      in-contact linearisation self-excite (spurious chaos; such candidates are rejected).
    - one stiffness harmonic, relative amplitude 0.028 at phase 0 (the calibration preferred a
      nearly constant mesh stiffness).
    - bearing clearances b_1 = b_2 = 0.5 when switched on (half the backlash); off by default.
    """
    from .geometry import seed_design
    design = seed_design()
    k33 = SEED_K33
    k11 = 1.652 * k33
    return GearParams(
        omega=2.3, backlash=1.0, clearance_1=0.5, clearance_2=0.5, bearing_clearances=False,
        k33=k33, k13=k33 * design.equivalent_mass_kg / design.mass_1_kg,
        k23=k33 * design.equivalent_mass_kg / design.mass_2_kg, k11=k11, k22=k11,
        stiffness_harmonics=((0.028, 0.0),))


def _seed_forcing_scaled():
    """
    Build the best candidate of the calibration's 'forcing-scale' hypothesis (README).

    k33 = 5.33, k11 = k22 = 2.748 k33, kappa = 0.255 and the published f_at and epsilon scaled by
    0.65: the hypothesis that the source's forcing is nondimensionalised differently from the
    printed equations. Score 0.42 of 1 (the 'seed' preset: 0.33).
    """
    from .calibration import Candidate
    return Candidate('forcing-scale', 5.33, 2.748, 0.255, 0.65).params(_seed())


_PRESET_FACTORIES = {'seed': _seed, 'seed-forcing-scaled': _seed_forcing_scaled}
PRESET_NAMES = tuple(_PRESET_FACTORIES)


def preset(name='seed'):
    """Return the named preset; ValueError for an unknown name."""
    try:
        return _PRESET_FACTORIES[name]()
    except KeyError:
        raise ValueError(f'unknown preset {name!r} (known: {", ".join(PRESET_NAMES)})') from None

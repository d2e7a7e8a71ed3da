"""
Physical description of the spur-gear pair and the mapping to and from nondimensional units.

SI units throughout (m, kg, N, s). Gears are modelled as solid steel discs of pitch diameter and
face width (no web, no bore): the source prints no masses, so this is the project's choice.
Mean mesh stiffness follows ISO 6336-1:2019 method B (single-tooth stiffness c', mesh stiffness
c_gamma_alpha = c' (0.75 eps_alpha + 0.25)) for standard spur gears (x = 0, solid blanks).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING, Optional, Sequence, Union

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import ArrayLike, NDArray

    from .params import GearParams

    Value = Union[float, NDArray[np.float64]]
    """A scalar or an array of values (the unit conversions are elementwise)."""


@dataclass(frozen=True)
class GearPairDesign:
    """Geometry and material of the pair (driving gear = gear 1)."""

    teeth_1: int = 43
    teeth_2: int = 39
    module_m: float = 3.2e-3
    pressure_angle_deg: float = 20.0
    face_width_m: float = 52e-3
    density_kg_m3: float = 7850.0

    @property
    def pitch_radius_1_m(self) -> float:
        """Pitch radius of gear 1, m."""
        return 0.5 * self.module_m * self.teeth_1

    @property
    def pitch_radius_2_m(self) -> float:
        """Pitch radius of gear 2, m."""
        return 0.5 * self.module_m * self.teeth_2

    @property
    def base_radius_1_m(self) -> float:
        """Base-circle radius of gear 1, m."""
        return self.pitch_radius_1_m * math.cos(math.radians(self.pressure_angle_deg))

    @property
    def base_radius_2_m(self) -> float:
        """Base-circle radius of gear 2, m."""
        return self.pitch_radius_2_m * math.cos(math.radians(self.pressure_angle_deg))

    @property
    def mass_1_kg(self) -> float:
        """Mass of gear 1 (solid disc), kg."""
        return self.density_kg_m3 * math.pi * self.pitch_radius_1_m ** 2 * self.face_width_m

    @property
    def mass_2_kg(self) -> float:
        """Mass of gear 2 (solid disc), kg."""
        return self.density_kg_m3 * math.pi * self.pitch_radius_2_m ** 2 * self.face_width_m

    @property
    def inertia_1_kg_m2(self) -> float:
        """Polar moment of inertia of gear 1 (solid disc), kg m^2."""
        return 0.5 * self.mass_1_kg * self.pitch_radius_1_m ** 2

    @property
    def inertia_2_kg_m2(self) -> float:
        """Polar moment of inertia of gear 2 (solid disc), kg m^2."""
        return 0.5 * self.mass_2_kg * self.pitch_radius_2_m ** 2

    @property
    def equivalent_mass_kg(self) -> float:
        """m_c = I1 I2 / (I1 rb2^2 + I2 rb1^2): the pair's mass along the line of action."""
        i1, i2 = self.inertia_1_kg_m2, self.inertia_2_kg_m2
        return i1 * i2 / (i1 * self.base_radius_2_m ** 2 + i2 * self.base_radius_1_m ** 2)

    @property
    def contact_ratio(self) -> float:
        """Transverse contact ratio eps_alpha for standard addendum h_a = m."""
        alpha = math.radians(self.pressure_angle_deg)
        ra1 = self.pitch_radius_1_m + self.module_m
        ra2 = self.pitch_radius_2_m + self.module_m
        path = (math.sqrt(ra1 ** 2 - self.base_radius_1_m ** 2)
                + math.sqrt(ra2 ** 2 - self.base_radius_2_m ** 2)
                - (self.pitch_radius_1_m + self.pitch_radius_2_m) * math.sin(alpha))
        return path / (math.pi * self.module_m * math.cos(alpha))

    @property
    def single_tooth_stiffness_n_mm_um(self) -> float:
        """
        ISO 6336-1 c' = c'_th C_M C_R C_B cos(beta), N/(mm um); x = 0, C_M = 0.8, C_R = C_B = 1.

        c'_th = 1 / q', q' = C1 + C2 / z1 + C3 / z2 for unshifted teeth (C1 = 0.04723,
        C2 = 0.15551, C3 = 0.25791).
        """
        q = 0.04723 + 0.15551 / self.teeth_1 + 0.25791 / self.teeth_2
        return 0.8 / q

    @property
    def mesh_stiffness_n_m(self) -> float:
        """Mean mesh stiffness k_hm = c_gamma_alpha * b, N/m."""
        c_gamma = self.single_tooth_stiffness_n_mm_um * (0.75 * self.contact_ratio + 0.25)
        return c_gamma * (self.face_width_m * 1e3) * 1e6


def seed_design() -> GearPairDesign:
    """Return the source's pair: 43/39 teeth, module 3.2 mm, 20 deg, face width 52 mm, steel."""
    return GearPairDesign()


@dataclass(frozen=True)
class Scales:
    """
    omega_n (rad/s) and b_c (m) with the mass m_c (kg) that make the model nondimensional.

    t = omega_n tau; z = y / b_c; a nondimensional stiffness k = K / (m omega_n^2), a damping
    ratio zeta = C / (2 m omega_n), a force f = F / (m_c b_c omega_n^2).
    """

    omega_n_rad_s: float
    b_c_m: float
    m_c_kg: float

    def time_s(self, t: Value) -> Value:
        """Return physical time tau = t / omega_n (s) of nondimensional time t."""
        return t / self.omega_n_rad_s

    def displacement_m(self, z: Value) -> Value:
        """Return the displacement z b_c (m) of a nondimensional one."""
        return z * self.b_c_m

    def velocity_m_s(self, dz: Value) -> Value:
        """Return the velocity dz b_c omega_n (m/s) of a nondimensional dz/dt."""
        return dz * self.b_c_m * self.omega_n_rad_s

    def force_n(self, f: Value) -> Value:
        """Return the force f m_c b_c omega_n^2 (N) of a nondimensional one."""
        return f * self.m_c_kg * self.b_c_m * self.omega_n_rad_s ** 2

    def mesh_frequency_hz(self, omega: Value) -> Value:
        """Return the mesh frequency omega omega_n / (2 pi) (Hz) of nondimensional omega."""
        return omega * self.omega_n_rad_s / (2.0 * math.pi)

    def omega_from_mesh_frequency_hz(self, f_hz: Value) -> Value:
        """Return nondimensional omega of a mesh frequency ``f_hz`` (Hz)."""
        return 2.0 * math.pi * f_hz / self.omega_n_rad_s

    def nondimensional_time(self, time_s: Value) -> Value:
        """Return nondimensional t = omega_n tau of physical time ``time_s`` (s)."""
        return time_s * self.omega_n_rad_s

    def nondimensional_displacement(self, y_m: Value) -> Value:
        """Return z = y / b_c of a displacement ``y_m`` (m)."""
        return y_m / self.b_c_m

    def acceleration_m_s2(self, ddz: Value) -> Value:
        """Return the acceleration ddz b_c omega_n^2 (m/s^2) of a nondimensional d^2z/dt^2."""
        return ddz * self.b_c_m * self.omega_n_rad_s ** 2

    def nondimensional_acceleration(self, a_m_s2: Value) -> Value:
        """Return d^2z/dt^2 = a / (b_c omega_n^2) of an acceleration ``a_m_s2`` (m/s^2)."""
        return a_m_s2 / (self.b_c_m * self.omega_n_rad_s ** 2)

    def nondimensional_force(self, force_n: Value) -> Value:
        """Return f = F / (m_c b_c omega_n^2) of a force ``force_n`` (N)."""
        return force_n / (self.m_c_kg * self.b_c_m * self.omega_n_rad_s ** 2)

    def stiffness_n_m(self, k: Value, mass_kg: float) -> Value:
        """Return the stiffness k m omega_n^2 (N/m) of k relative to the mass ``mass_kg``."""
        return k * mass_kg * self.omega_n_rad_s ** 2

    def damping_n_s_m(self, zeta: Value, mass_kg: float) -> Value:
        """Return the damping 2 zeta m omega_n (N s/m) of the ratio zeta of ``mass_kg``."""
        return 2.0 * zeta * mass_kg * self.omega_n_rad_s


SEED_K33 = 5.026
"""k33 of the seed preset (calibrated, README "Reproduction"); with the seed design it sets
omega_n = sqrt(k_hm / (k33 m_c))."""
B_C_SEED_M = 10e-6
"""
b_c = 10 um: the project's choice (the source gives none); epsilon = 0.1 is then a 1 um
transmission error and b = 1 a 10 um half backlash, both usual for a precision-ground pair."""


def seed_scales(design: Optional[GearPairDesign] = None, k33: Optional[float] = None,
                b_c_m: float = B_C_SEED_M) -> Scales:
    """Return the scales for k33 (default: the seed's): omega_n = sqrt(k_hm / (k33 m_c))."""
    k33 = SEED_K33 if k33 is None else k33
    design = design or seed_design()
    m_c = design.equivalent_mass_kg
    return Scales(math.sqrt(design.mesh_stiffness_n_m / (k33 * m_c)), b_c_m, m_c)


def physical_constants(params: GearParams, design: Optional[GearPairDesign] = None,
                       scales: Optional[Scales] = None) -> dict[str, float]:
    """
    Express the nondimensional ``params`` in SI units for ``design`` and ``scales``.

    Bearing stiffness and damping are recovered from their ratios (k11, zeta11 relative to gear 1's
    mass, k22, zeta22 to gear 2's), mesh stiffness and damping from k33, zeta33 with m_c.
    """
    design = design or seed_design()
    scales = scales or seed_scales(design, params.k33)
    m1, m2, mc = design.mass_1_kg, design.mass_2_kg, scales.m_c_kg
    return {
        'omega_n_rad_s': scales.omega_n_rad_s,
        'b_c_m': scales.b_c_m,
        'mesh_frequency_hz': scales.mesh_frequency_hz(params.omega),
        'pinion_speed_rpm': 60.0 * scales.mesh_frequency_hz(params.omega) / design.teeth_1,
        'mesh_stiffness_n_m': scales.stiffness_n_m(params.k33, mc),
        'mesh_damping_n_s_m': scales.damping_n_s_m(params.zeta33, mc),
        'bearing_stiffness_1_n_m': scales.stiffness_n_m(params.k11, m1),
        'bearing_stiffness_2_n_m': scales.stiffness_n_m(params.k22, m2),
        'bearing_damping_1_n_s_m': scales.damping_n_s_m(params.zeta11, m1),
        'bearing_damping_2_n_s_m': scales.damping_n_s_m(params.zeta22, m2),
        'mean_force_n': scales.force_n(params.f_m),
        'backlash_m': scales.displacement_m(params.backlash),
        'transmission_error_m': scales.displacement_m(params.epsilon),
    }


def nondimensional_constants(design: GearPairDesign, scales: Scales, mesh_stiffness_n_m: float,
                             bearing_stiffness_n_m: Sequence[float], mesh_damping_n_s_m: float,
                             bearing_damping_n_s_m: Sequence[float], mean_force_n: float,
                             backlash_m: float) -> dict[str, float]:
    """Inverse mapping: SI values to the model's k, zeta, f_m and b (bearings: (gear1, gear2))."""
    m1, m2, mc = design.mass_1_kg, design.mass_2_kg, scales.m_c_kg
    w2 = scales.omega_n_rad_s ** 2
    k33 = mesh_stiffness_n_m / (mc * w2)
    return {
        'k33': k33,
        'k13': mesh_stiffness_n_m / (m1 * w2),
        'k23': mesh_stiffness_n_m / (m2 * w2),
        'k11': bearing_stiffness_n_m[0] / (m1 * w2),
        'k22': bearing_stiffness_n_m[1] / (m2 * w2),
        'zeta33': mesh_damping_n_s_m / (2.0 * mc * scales.omega_n_rad_s),
        'zeta11': bearing_damping_n_s_m[0] / (2.0 * m1 * scales.omega_n_rad_s),
        'zeta22': bearing_damping_n_s_m[1] / (2.0 * m2 * scales.omega_n_rad_s),
        'f_m': mean_force_n / (mc * scales.b_c_m * w2),
        'backlash': backlash_m / scales.b_c_m,
    }


# -- The driving shaft and the measured channels of an asset (``streams`` asset interface) --------

def omega_from_shaft_speed(shaft_speed_rad_s: Value, design: GearPairDesign,
                           scales: Scales) -> Value:
    """
    Return nondimensional omega of the driving shaft's speed ``shaft_speed_rad_s`` (rad/s).

    omega = teeth_1 Omega / omega_n: the mesh frequency (rad/s) is the driving gear's tooth
    count times its shaft speed, and omega is the mesh frequency over omega_n.
    """
    return design.teeth_1 * shaft_speed_rad_s / scales.omega_n_rad_s


def shaft_speed_from_omega(omega: Value, design: GearPairDesign, scales: Scales) -> Value:
    """Return the driving shaft's speed Omega = omega omega_n / teeth_1 (rad/s) of ``omega``."""
    return omega * scales.omega_n_rad_s / design.teeth_1


def forcing_phase_from_shaft_angle(shaft_angle_rad: Value, design: GearPairDesign) -> Value:
    """
    Return the forcing (mesh) phase teeth_1 theta (rad) of the driving shaft's angle (rad).

    One revolution of the driving shaft is teeth_1 mesh periods; the phase is 0 where the
    shaft angle is 0 (the asset's convention: the tachometer's mark, ``streams.ASSET_TACH_TOPIC``,
    sits where a mesh period starts). With a varying speed the phase is the integral of omega
    over nondimensional time, not omega t.
    """
    return design.teeth_1 * shaft_angle_rad


def shaft_angle_from_forcing_phase(phase: Value, design: GearPairDesign) -> Value:
    """Return the driving shaft's angle phase / teeth_1 (rad) of a forcing phase (rad)."""
    return phase / design.teeth_1


def mean_force_from_torque(torque_n_m: Value, design: GearPairDesign, scales: Scales) -> Value:
    """
    Return nondimensional f_m of the load torque ``torque_n_m`` on the driving shaft (N m).

    The mesh force along the line of action is F = T / r_b1 (the driving gear's base radius,
    m); f_m = F / (m_c b_c omega_n^2).
    """
    return scales.nondimensional_force(torque_n_m / design.base_radius_1_m)


def torque_from_mean_force(f_m: Value, design: GearPairDesign, scales: Scales) -> Value:
    """Return the driving shaft's torque T = f_m m_c b_c omega_n^2 r_b1 (N m) of ``f_m``."""
    return scales.force_n(f_m) * design.base_radius_1_m


MEASURED_CHANNELS = ('bearing_accel_1_m_s2', 'bearing_accel_2_m_s2', 'transmission_error_m')
"""The asset's measured vibration channels, in the column order of ``measured_channels``:

- ``bearing_accel_1_m_s2``, ``bearing_accel_2_m_s2``: the accelerations of gear 1 and gear 2 on
  their bearings along the model's transverse direction (the line of action), y_gi'' =
  b_c omega_n^2 d^2 z_i / dt^2 with z_i = z1, z3, i.e. dz2/dt and dz4/dt scaled (m/s^2);
- ``transmission_error_m``: the transmission error from two shaft encoders along the line of
  action, r_b1 theta_1 - r_b2 theta_2 less its rigid-body part, = p + e(t) = b_c (z5 + epsilon
  cos(phase)) (m): the encoders see the mesh deflection p and the static transmission error e
  (the tooth profile) together.
"""


def measured_channels(z: ArrayLike, dz: ArrayLike, phase: ArrayLike, epsilon: float,
                      scales: Scales) -> NDArray[np.float64]:
    """
    Return the noise-free measured channels (n, 3) of states ``z`` (physical units).

    The one definition of what an asset measures (``MEASURED_CHANNELS`` gives the columns and
    their meaning), for the asset emulator and for a state observer's prediction alike.

    Parameters
    ----------
    z : array_like, shape (n, 6)
        Nondimensional states z1..z6.
    dz : array_like, shape (n, 6)
        Their time derivatives dz/dt (nondimensional, per unit t = omega_n tau) from the model's
        right-hand side at (z, phase): the caller's model supplies them (the emulator its own,
        a twin its kernel); only dz[:, 1] and dz[:, 3] (the gears' accelerations) are read.
    phase : array_like, shape (n,)
        The forcing phase (rad; omega t at constant speed) of each state.
    epsilon : float
        The static transmission error amplitude (``GearParams.epsilon``, in b_c).
    scales : Scales
        omega_n and b_c.

    Returns
    -------
    ndarray, shape (n, 3)
        Bearing acceleration of gear 1 and gear 2 (m/s^2), transmission error (m).

    """
    import numpy as np
    z = np.asarray(z, dtype=float).reshape(-1, 6)
    dz = np.asarray(dz, dtype=float).reshape(-1, 6)
    phase = np.asarray(phase, dtype=float).reshape(-1)
    out = np.empty((z.shape[0], len(MEASURED_CHANNELS)))
    out[:, 0] = scales.acceleration_m_s2(dz[:, 1])
    out[:, 1] = scales.acceleration_m_s2(dz[:, 3])
    out[:, 2] = scales.displacement_m(z[:, 4] + epsilon * np.cos(phase))
    return out

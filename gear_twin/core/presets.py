"""
Named parameter sets: the source's published constants plus the project's calibrated choices.

Builds on ``params`` (GearParams) and ``geometry`` (the seed design's mass ratios); nothing in
the core below this module knows a preset. ``calibrated`` maps the calibration's coordinates
(k33, bearing ratio, stiffness harmonic, forcing scale) to GearParams; ``calibration.Candidate``
calls it.
"""

from __future__ import annotations

from .geometry import SEED_K33, seed_design
from .params import GearParams


def calibrated(base: GearParams, k33: float, bearing_ratio: float, kappa: float,
               forcing_scale: float = 1.0) -> GearParams:
    """
    Return ``base`` with the calibration's coordinates applied.

    Parameters
    ----------
    base : GearParams
        The other parameters (f_at and epsilon are scaled from its values).
    k33 : float
        The nondimensional mesh stiffness; k13 = k33 m_c / m_1 and k23 = k33 m_c / m_2 follow
        from the seed geometry (the mesh force over each gear's mass).
    bearing_ratio : float
        k11 = k22 = ``bearing_ratio`` k33.
    kappa : float
        Relative amplitude of one stiffness harmonic at phase 0 (none for kappa = 0).
    forcing_scale : float, optional
        Factor on f_at and epsilon.

    Returns
    -------
    GearParams
        ``base`` with k33, k13, k23, k11, k22, the stiffness harmonics, f_at and epsilon set.

    """
    design = seed_design()
    k11 = bearing_ratio * k33
    return base.with_changes(
        k33=k33, k13=k33 * design.equivalent_mass_kg / design.mass_1_kg,
        k23=k33 * design.equivalent_mass_kg / design.mass_2_kg, k11=k11, k22=k11,
        stiffness_harmonics=((kappa, 0.0),) if kappa else (),
        f_at=base.f_at * forcing_scale, epsilon=base.epsilon * forcing_scale)


def _published():
    """Return the published constants (seed-model.md), GearParams' placeholders for the rest."""
    return GearParams(omega=2.3, backlash=1.0, clearance_1=0.5, clearance_2=0.5,
                      bearing_clearances=False, zeta11=0.01, zeta22=0.01, zeta13=0.012,
                      zeta23=0.012, zeta33=0.05, f_m=0.01, f_b1=0.1, f_b2=0.2, f_at=0.05,
                      epsilon=0.1)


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

    - k33 = 5.026 (``geometry.SEED_K33``): omega_n = sqrt(k_mesh / m_c) / sqrt(k33), i.e. the
      in-contact mesh natural frequency is sqrt(k33) = 2.24 omega_n, inside the published omega
      band. With k33 = 1 the published forcing leaves the response far below b = 1.
    - k13 = k33 m_c / m_1 and k23 = k33 m_c / m_2 from the geometry (``geometry.seed_design``).
    - k11 = k22 = 1.652 k33 = 8.303: bearings stiffer than the mesh; k11 <= 1.05 k33 makes the
      in-contact linearisation self-excite (spurious chaos; such candidates are rejected).
    - one stiffness harmonic, relative amplitude 0.028 at phase 0 (the calibration preferred a
      nearly constant mesh stiffness).
    - bearing clearances b_1 = b_2 = 0.5 when switched on (half the backlash); off by default.
    """
    return calibrated(_published(), SEED_K33, 1.652, 0.028)


def _seed_forcing_scaled():
    """
    Build the best candidate of the calibration's 'forcing-scale' hypothesis (README).

    k33 = 5.33, k11 = k22 = 2.748 k33, kappa = 0.255 and the published f_at and epsilon scaled by
    0.65: the hypothesis that the source's forcing is nondimensionalised differently from the
    printed equations. Score 0.42 of 1 (the 'seed' preset: 0.33).
    """
    return calibrated(_published(), 5.33, 2.748, 0.255, 0.65)


_PRESET_FACTORIES = {'seed': _seed, 'seed-forcing-scaled': _seed_forcing_scaled}
PRESET_NAMES = tuple(_PRESET_FACTORIES)


def preset(name: str = 'seed') -> GearParams:
    """Return the named preset; ValueError for an unknown name."""
    try:
        return _PRESET_FACTORIES[name]()
    except (KeyError, TypeError):
        raise ValueError(f'unknown preset {name!r} (known: {", ".join(PRESET_NAMES)})') from None

"""
Observables of a batch of states: dynamic mesh force, bearing forces and the load factor.

Nondimensional unless a name carries a unit (``forces_n`` returns newtons).
"""

from dataclasses import dataclass

import numpy as np


def dead_zone(x, b):
    """f(x) = x - b for x > b, 0 for |x| <= b, x + b for x < -b (numpy version of the kernel's)."""
    return x - np.clip(x, -b, b)


@dataclass
class Forces:
    """Forces of a batch in the model's units (see ``forces``); arrays of shape (n,)."""

    mesh: np.ndarray          # k33 g(t) f_h(z5) + 2 zeta33 z6, in units of m_c b_c omega_n^2
    bearing_1: np.ndarray     # k11 f_b1(z1) + 2 zeta11 z2, in units of m_1 b_c omega_n^2
    bearing_2: np.ndarray     # k22 f_b2(z3) + 2 zeta22 z4, in units of m_2 b_c omega_n^2
    load_factor: np.ndarray   # mesh / f_m (dynamic load factor; NaN when f_m = 0)


def forces(params, states, cycles):
    """
    Dynamic mesh force, bearing forces and the dynamic load factor of states (n, 6).

    ``cycles`` (n,) gives the forcing phase 2 pi cycle of each sample (for g(t)). Conventions:
    the mesh force is the elastic plus the mesh-damping force along the line of action, the
    bearing forces are the restoring plus damping forces of each gear's bearing, as they appear in
    the equations of motion (``params`` module docstring).
    """
    z = np.asarray(states, dtype=float)
    g = params.stiffness_variation(2.0 * np.pi * np.asarray(cycles, dtype=float))
    mesh = params.k33 * g * dead_zone(z[:, 4], params.backlash) + 2.0 * params.zeta33 * z[:, 5]
    if params.bearing_clearances:
        fb1, fb2 = dead_zone(z[:, 0], params.clearance_1), dead_zone(z[:, 2], params.clearance_2)
    else:
        fb1, fb2 = z[:, 0], z[:, 2]
    b1 = params.k11 * fb1 + 2.0 * params.zeta11 * z[:, 1]
    b2 = params.k22 * fb2 + 2.0 * params.zeta22 * z[:, 3]
    load = mesh / params.f_m if params.f_m != 0 else np.full_like(mesh, np.nan)
    return Forces(mesh, b1, b2, load)


def forces_n(params, states, cycles, scales, design):
    """
    Return ``forces`` in SI units as (n, 4).

    Columns: mesh force, bearing force 1, bearing force 2 (N), dynamic load factor (-).
    ``scales``: geometry.Scales; ``design``: geometry.GearPairDesign.
    """
    f = forces(params, states, cycles)
    per_mc = scales.force_n(1.0)
    return np.stack([f.mesh * per_mc,
                     f.bearing_1 * per_mc * design.mass_1_kg / scales.m_c_kg,
                     f.bearing_2 * per_mc * design.mass_2_kg / scales.m_c_kg,
                     f.load_factor], axis=1)

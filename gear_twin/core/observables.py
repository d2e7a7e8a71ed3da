"""
Observables of a batch of states: dynamic mesh force, bearing forces and the load factor.

Nondimensional unless a name carries a unit (``forces_n`` returns newtons).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from .geometry import GearPairDesign, Scales
    from .params import GearParams


def dead_zone(x: ArrayLike, b: ArrayLike) -> Union[float, NDArray[np.float64]]:
    """
    Return f(x) = x - b for x > b, 0 for |x| <= b, x + b for x < -b, elementwise.

    The numpy version of the kernel's dead zone; ``x`` and the half gap ``b`` in the same unit
    (b_c in the model), the result in that unit and of ``x``'s shape; ``b`` a number or an
    array broadcasting against ``x`` (one gap per column).
    """
    return x - np.clip(x, -b, b)


@dataclass
class Forces:
    """Forces of a batch in the model's units (see ``forces``); arrays of shape (n,)."""

    mesh: NDArray[np.float64]          # k33 g(t) f_h(z5) + 2 zeta33 z6, in m_c b_c omega_n^2
    bearing_1: NDArray[np.float64]     # k11 f_b1(z1) + 2 zeta11 z2, in m_1 b_c omega_n^2
    bearing_2: NDArray[np.float64]     # k22 f_b2(z3) + 2 zeta22 z4, in m_2 b_c omega_n^2
    load_factor: NDArray[np.float64]   # mesh / f_m (dynamic load factor; NaN when f_m = 0)


def forces(params: GearParams, states: ArrayLike, cycles: ArrayLike) -> Forces:
    """
    Return the dynamic mesh force, bearing forces and the dynamic load factor of states.

    Conventions: the mesh force is the elastic plus the mesh-damping force along the line of
    action, the bearing forces are the restoring plus damping forces of each gear's bearing, as
    they appear in the equations of motion (``params`` module docstring).

    Parameters
    ----------
    params : GearParams
        The model's nondimensional parameters.
    states : array_like, shape (n, 6)
        States z1..z6 (displacements in b_c, velocities per unit of nondimensional time).
    cycles : array_like, shape (n,)
        The forcing phase of each sample in forcing periods (phase 2 pi cycle, for g(t)).

    Returns
    -------
    Forces
        Arrays of shape (n,), nondimensional (see ``Forces``).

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


def forces_n(params: GearParams, states: ArrayLike, cycles: ArrayLike, scales: Scales,
             design: GearPairDesign) -> NDArray[np.float64]:
    """
    Return ``forces`` in SI units.

    Parameters
    ----------
    params, states, cycles
        As in ``forces``: states shape (n, 6), cycles shape (n,).
    scales : geometry.Scales
        omega_n, b_c and m_c of the nondimensionalisation.
    design : geometry.GearPairDesign
        The pair (the gears' masses).

    Returns
    -------
    ndarray, shape (n, 4)
        Columns: mesh force, bearing force 1, bearing force 2 (N), dynamic load factor (-).

    """
    f = forces(params, states, cycles)
    per_mc = scales.force_n(1.0)
    return np.stack([f.mesh * per_mc,
                     f.bearing_1 * per_mc * design.mass_1_kg / scales.m_c_kg,
                     f.bearing_2 * per_mc * design.mass_2_kg / scales.m_c_kg,
                     f.load_factor], axis=1)

"""
The forcing at the step phases: tables built once per parameter set, and the forcing between them.

The forcing is phase-locked: with N steps per forcing period the step is h = 2 pi / (omega N) and
the forcing at the RK4 stage times (the start, middle and end of a step) is read from a table of
2N half-step phases, so the phase after k steps is exactly 2 pi k / N. Inside a step (a located
kink, ``kinks``) it is evaluated by angle addition from the step's start, without trigonometric
calls.
"""

from typing import Sequence

import numba as nb
import numpy as np
from numpy.typing import NDArray

from .layout import TAB_COS, TAB_G, TAB_SIN
from ..params import GearParams


def forcing_table(params: GearParams, steps_per_period: int) -> NDArray[np.float64]:
    """
    Return the forcing table at the half-step phases 2 pi j / (2N), j = 0 .. 2N - 1.

    Returns
    -------
    ndarray, shape (2N, 3)
        Columns TAB_G, TAB_COS, TAB_SIN: the stiffness variation g, cos and sin of the phase.

    """
    phase = np.pi * np.arange(2 * steps_per_period) / steps_per_period
    return np.ascontiguousarray(np.stack(
        [params.stiffness_variation(phase), np.cos(phase), np.sin(phase)], axis=1))


def harmonics_table(lane_params: Sequence[GearParams],
                    steps_per_period: int) -> NDArray[np.float64]:
    """
    Return each lane's stiffness harmonics at the step phases phi_k = 2 pi k / N.

    Returns
    -------
    ndarray, shape (L, N, H, 3)
        a_r, cos(r phi_k + phi_r), sin(r phi_k + phi_r) for harmonic r = 1 .. H (zero-padded to
        the most harmonics of any lane). With them ``_forcing`` evaluates the forcing between
        table phases.

    """
    width = max(1, max(len(p.stiffness_harmonics) for p in lane_params))
    phase = 2.0 * np.pi * np.arange(steps_per_period) / steps_per_period
    tables = {}                                 # one table per distinct set of harmonics
    for p in lane_params:
        if p.stiffness_harmonics not in tables:
            table = np.zeros((steps_per_period, width, 3))
            for r, (a, phi) in enumerate(p.stiffness_harmonics):
                table[:, r, 0] = a
                table[:, r, 1] = np.cos((r + 1) * phase + phi)
                table[:, r, 2] = np.sin((r + 1) * phase + phi)
            tables[p.stiffness_harmonics] = table
    return np.stack([tables[p.stiffness_harmonics] for p in lane_params])


@nb.njit(inline='always')
def _stage_forcing(tab, kp):
    """Return (g, cos, sin) at the start, middle and end of step kp (the forcing table)."""
    i0 = 2 * kp
    i2 = i0 + 2 if i0 + 2 < tab.shape[0] else 0
    return ((tab[i0, TAB_G], tab[i0, TAB_COS], tab[i0, TAB_SIN]),
            (tab[i0 + 1, TAB_G], tab[i0 + 1, TAB_COS], tab[i0 + 1, TAB_SIN]),
            (tab[i2, TAB_G], tab[i2, TAB_COS], tab[i2, TAB_SIN]))


@nb.njit(inline='always')
def _cos_sin_small(x):
    """Return (cos x, sin x) for |x| <= pi / 2 by their Taylor series (error < 2e-17)."""
    x2 = x * x
    c, s = 1.0, 1.0
    for n in range(11, 0, -1):                  # Horner: terms up to x^22 and x^23
        c = 1.0 - x2 / ((2 * n - 1) * (2 * n)) * c
        s = 1.0 - x2 / ((2 * n) * (2 * n + 1)) * s
    return c, x * s


@nb.njit(inline='always')
def _forcing(harm_k, c_k, s_k, delta):
    """
    Return (g, cos, sin) at the phase phi_k + delta, 0 <= delta <= 2 pi / N (N >= 4).

    harm_k: ``harmonics_table`` at step k, (H, 3); c_k, s_k: cos and sin of phi_k (the forcing
    table). Angle addition with cos / sin of delta from ``_cos_sin_small``.
    """
    cd, sd = _cos_sin_small(delta)
    g = 1.0
    cr, sr = cd, sd                             # cos(r delta), sin(r delta), r = 1, 2, ...
    for r in range(harm_k.shape[0]):
        g += harm_k[r, 0] * (harm_k[r, 1] * cr - harm_k[r, 2] * sr)
        cr, sr = cr * cd - sr * sd, sr * cd + cr * sd
    return g, c_k * cd - s_k * sd, s_k * cd + c_k * sd

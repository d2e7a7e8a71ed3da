"""
The state observer's steps shared by both filters, compiled: process noise, health, NIS sums.

The estimate is x = (z1 .. z6, b) (7,) with covariance C (7, 7), nondimensional
(``core.observer``). Compiled because the filters' run of samples (``filter_run``) calls them
at every sample; the observer's Python path calls the same functions, so a sample rounds alike
on either path.

Reference: the process noise of white acceleration noise, Y. Bar-Shalom, X. R. Li,
T. Kirubarajan, Estimation with Applications to Tracking and Navigation (2001), 6.2.2.
"""

import numpy as np

from .jit import cached_njit


@cached_njit()
def process_noise(dt, q, q_backlash, Q):
    """
    Fill Q (7, 7) with the process noise over dt (nondimensional time).

    White acceleration noise of spectral density q on each degree of freedom (z1, z2), (z3, z4),
    (z5, z6): q dt^3 / 3, q dt^2 / 2, q dt; the backlash a random walk of density
    ``q_backlash``: q_backlash dt (0 where b is not estimated).
    """
    Q[:, :] = 0.0
    for i in (0, 2, 4):
        Q[i, i] = q * (dt * dt * dt) / 3.0
        Q[i, i + 1] = q * (dt * dt) / 2.0
        Q[i + 1, i] = Q[i, i + 1]
        Q[i + 1, i + 1] = q * dt
    Q[6, 6] = q_backlash * dt


@cached_njit()
def unhealthy(x, C, divergence_limit, estimate_backlash, backlash_max, eps):
    """
    Return 0 if the estimate is usable, else the code of why not.

    1 not finite, 2 beyond ``divergence_limit``, 3 the backlash not positive, 4 the backlash
    within ``eps`` of ``backlash_max`` (the model's range), 5 a negative variance
    (``core.observer.UNHEALTHY`` words them).
    """
    for i in range(7):
        if not np.isfinite(x[i]):
            return 1
        for j in range(7):
            if not np.isfinite(C[i, j]):
                return 1
    for i in range(7):
        if abs(x[i]) >= divergence_limit:
            return 2
    if estimate_backlash and not x[6] > 0.0:
        return 3
    if estimate_backlash and x[6] + eps > backlash_max:
        return 4
    for i in range(7):
        if C[i, i] < 0.0:
            return 5
    return 0


@cached_njit()
def nis_windows(history, history_dof, count, nis, dof, append, settled, window, keep,
                sums, dofs, lengths):
    """
    Compute the mismatch test's windowed NIS sums, sample after sample; history in place.

    history (capacity,), history_dof (capacity,) int64: the NIS values since the filter
    settled (or the last one before), the first count[0] of them in use (capacity > 2 keep).
    Per sample i: nis[i] with its degrees of freedom dof[i] is appended where append[i] (the
    oldest dropped down to ``keep`` once more than 2 keep are held); then sums[i], dofs[i] and
    lengths[i] are the sum of the last window[i] values (Neumaier's compensated sum), of their
    degrees of freedom, and the history's length; where not settled[i] only the last value is
    kept. count[0] is updated.
    """
    c = count[0]
    for i in range(nis.shape[0]):
        if append[i]:
            history[c] = nis[i]
            history_dof[c] = dof[i]
            c += 1
            if c > 2 * keep:
                history[:keep] = history[c - keep:c].copy()
                history_dof[:keep] = history_dof[c - keep:c].copy()
                c = keep
        s, comp, d = 0.0, 0.0, 0
        for k in range(max(0, c - window[i]), c):
            v = history[k]
            t = s + v
            if abs(s) >= abs(v):
                comp += (s - t) + v
            else:
                comp += (v - t) + s
            s = t
            d += history_dof[k]
        sums[i], dofs[i], lengths[i] = s + comp, d, c
        if not settled[i] and c > 1:
            history[0], history_dof[0] = history[c - 1], history_dof[c - 1]
            c = 1
    count[0] = c

"""
The state observer's extended Kalman filter steps, compiled: prediction covariance, correction.

The estimate is x = (z1 .. z6, b) (7,) with covariance C (7, 7), nondimensional
(``core.observer``). A prediction propagates EKF_LANES lanes together: the mean and one lane per
component of x displaced by ``eps`` (each state component, and b in the last lane), as the
lanes of the observer's ``GearStepper`` (the twin's own phase-locked RK4 step with located
kinks, ``batch.advance_serial``), without step maps (``core.observer``). The
state-transition matrix F is the forward difference over the lanes (``ekf_covariance``), so
across a dead-zone crossing it holds the jump of the linearisation (the saltation matrix) that
a product of branch maps misses; C becomes F C F^T + Q. A correction linearises the
measurement the same way (``measurement``) and makes the Joseph-form update (``ekf_correct``).

References: A. H. Jazwinski, Stochastic Processes and Filtering Theory (1970), ch. 8 (the
extended Kalman filter); R. S. Bucy, P. D. Joseph, Filtering for Stochastic Processes (1968)
(the Joseph form); the process noise of white acceleration noise: Y. Bar-Shalom, X. R. Li,
T. Kirubarajan, Estimation with Applications to Tracking and Navigation (2001), 6.2.2.
"""

import numba as nb
import numpy as np

from .forcing import _forcing
from .jit import cached_njit
from .layout import TAB_COS, TAB_G, TAB_SIN
from .rhs import _lane_params, _modes, _rhs, _slopes
from ..params import P_B, P_EPS, P_OMEGA

EKF_LANES = 8
"""Lanes of a prediction: the mean, z1 .. z6 displaced, b displaced."""
ACCELERATION_1, ACCELERATION_2, TRANSMISSION_ERROR = 0, 1, 2
"""Channel codes of ``measurement``: dz2/dt, dz4/dt (the gears' bearing accelerations) and
z5 + epsilon cos(phase), the order of ``geometry.MEASURED_CHANNELS``."""


@cached_njit()
def ekf_covariance(Z, x, C, eps, Q):
    """
    Finish a prediction: x (7,) and C (7, 7) in place from the propagated lanes Z (6, EKF_LANES).

    Z: the lanes after the prediction's steps (``GearStepper.Z``), started from x (lane 0)
    and from x with component j displaced by ``eps`` (lane j + 1; j = 6 is b, carried in the
    lane's parameters). F is their forward difference; C becomes F C F^T + Q, Q (7, 7) the
    process noise over the prediction (``GearObserver._process_noise``).
    """
    F = np.eye(7)
    for j in range(7):
        for d in range(6):
            F[d, j] = (Z[d, j + 1] - Z[d, 0]) / eps
    x[:6] = Z[:, 0]
    C[:, :] = F @ C @ F.T + Q
    C[:, :] = 0.5 * (C + C.T)


@nb.njit(inline='always')
def _channel(pr, z, g, c, s, code):
    """Return one measured channel of state z (6-tuple) at stiffness g and cos / sin (c, s)."""
    if code == TRANSMISSION_ERROR:
        return z[4] + pr[P_EPS] * c
    dz = _rhs(pr, z, g, c, s, _slopes(pr, _modes(pr, z)))
    return dz[1] if code == ACCELERATION_1 else dz[3]


@cached_njit()
def measurement(X, base, tab, harm, omega, kp, offset_steps, channels):
    """
    Return the channels (m, K) of columns X (7, K) at step phase kp plus ``offset_steps`` steps.

    Each column z1 .. z6, b is first carried from the grid phase 2 pi kp / N by one Euler step
    over the offset (|offset_steps| <= 1/2), then measured there: the accelerations from the
    model's right-hand side, the transmission error z5 + epsilon cos(phase). base: packed
    parameters (omega and b replaced), tab (2N, 3) and harm (N, H, 3) the forcing and harmonics
    tables, channels (m,) int64 codes (ACCELERATION_1, ...).
    """
    N = tab.shape[0] // 2
    P = np.empty((base.shape[0], 1))
    P[:, 0] = base
    P[P_OMEGA, 0] = omega
    i0 = 2 * kp
    g0, c0, s0 = tab[i0, TAB_G], tab[i0, TAB_COS], tab[i0, TAB_SIN]
    delta = offset_steps * 2.0 * np.pi / N
    g1, c1, s1 = _forcing(harm[kp], c0, s0, delta)
    dt = offset_steps * 2.0 * np.pi / (omega * N)
    out = np.empty((channels.shape[0], X.shape[1]))
    for col in range(X.shape[1]):
        P[P_B, 0] = X[6, col]
        pr = _lane_params(P, 0)
        z = (X[0, col], X[1, col], X[2, col], X[3, col], X[4, col], X[5, col])
        if dt != 0.0:
            dz = _rhs(pr, z, g0, c0, s0, _slopes(pr, _modes(pr, z)))
            z = (z[0] + dt * dz[0], z[1] + dt * dz[1], z[2] + dt * dz[2], z[3] + dt * dz[3],
                 z[4] + dt * dz[4], z[5] + dt * dz[5])
        for i in range(channels.shape[0]):
            out[i, col] = _channel(pr, z, g1, c1, s1, channels[i])
    return out


@cached_njit()
def ekf_correct(x, C, base, tab, harm, omega, kp, offset_steps, y, channels, noise_var, eps,
                innovation):
    """
    Update x (7,) and C (7, 7) in place with the measured channels y (m,); return the NIS.

    channels (m,) int64 codes of y, noise_var (m,) their noise variances (the noise is
    independent between channels); kp, offset_steps: where the sample lies (``measurement``).
    ``innovation`` (m,), out: y minus the predicted channels. The measurement Jacobian H is the
    forward difference over x's components displaced by ``eps``; the update is the Joseph form
    C = (I - K H) C (I - K H)^T + K R K^T. Returns NaN (x and C unchanged) where S = H C H^T + R
    is not finite.
    """
    m = y.shape[0]
    X = np.empty((7, EKF_LANES))
    for col in range(EKF_LANES):
        X[:, col] = x
    for j in range(7):
        X[j, j + 1] += eps
    Hy = measurement(X, base, tab, harm, omega, kp, offset_steps, channels)
    H = np.empty((m, 7))
    for i in range(m):
        innovation[i] = y[i] - Hy[i, 0]
        for j in range(7):
            H[i, j] = (Hy[i, j + 1] - Hy[i, 0]) / eps
    S = H @ C @ H.T
    for i in range(m):
        S[i, i] += noise_var[i]
    if not np.all(np.isfinite(S)):
        return np.nan
    PHt = C @ H.T
    S_inv_nu = np.linalg.solve(S, innovation.copy())
    K = np.linalg.solve(S, PHt.T).T
    A = np.eye(7) - K @ H
    KR = K.copy()
    for i in range(m):
        KR[:, i] *= noise_var[i]
    C[:, :] = A @ C @ A.T + KR @ K.T
    C[:, :] = 0.5 * (C + C.T)
    x += K @ innovation
    return innovation @ S_inv_nu

"""
The state observer's unscented Kalman filter steps, compiled: predicted moments, correction.

The estimate is x = (z1 .. z6, b) (7,) with covariance C (7, 7), nondimensional
(``core.observer``). A prediction propagates the 2 n + 1 sigma points (scaled, with weights
``wm`` for the mean and ``wc`` for the covariance) as the lanes of the observer's
``GearStepper``, b carried in each lane's parameters; ``ukf_moments`` turns the propagated
lanes into the predicted mean and covariance. A correction measures the sigma points with the
extended filter's measurement model (``ekf.measurement``: the same channels, the same Euler
step over the sample's offset from the grid phase) and updates x and C (``ukf_correct``).
Compiled because numpy's per-call overhead on these 7 x 15 arrays, not their arithmetic, was
most of the observer's cost per sample (``filter_run`` takes a run of samples with them in
one call).

References: S. J. Julier, J. K. Uhlmann, Proc. IEEE 92 (2004) 401-422 (the unscented
transform); E. A. Wan, R. van der Merwe, Proc. IEEE AS-SPCC (2000) 153-158 (the unscented
Kalman filter, the scaled sigma points and their weights).
"""

import math

import numpy as np

from .ekf import measurement
from .jit import cached_njit


@cached_njit()
def _cholesky(C, R):
    """
    Fill R (n, n) with the lower Cholesky factor of C; return whether C has one.

    False (R partial) where C is not positive definite (a pivot not > 0, or not finite).
    """
    n = C.shape[0]
    R[:, :] = 0.0
    for j in range(n):
        s = C[j, j]
        for k in range(j):
            s -= R[j, k] * R[j, k]
        if not s > 0.0:
            return False
        R[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            t = C[i, j]
            for k in range(j):
                t -= R[i, k] * R[j, k]
            R[i, j] = t / R[j, j]
    return True


@cached_njit()
def sigma_points(x, C, scale, backlash_max, X):
    """
    Fill X (7, 15) with the scaled sigma points of x (7,) and C (7, 7).

    X_0 = x, X_{1+j} = x + scale R_j, X_{8+j} = x - scale R_j with R the lower Cholesky factor
    of C (where C is not positive definite, its eigenvectors times the roots of the
    eigenvalues clipped at 0); each point's b clipped to [1e-9, backlash_max] (NaN stays NaN).
    """
    R = np.empty((7, 7))
    if not _cholesky(C, R):
        w, v = np.linalg.eigh(C)
        for i in range(7):
            for j in range(7):
                R[i, j] = v[i, j] * math.sqrt(max(w[j], 0.0))
    for i in range(7):
        X[i, 0] = x[i]
        for j in range(7):
            X[i, 1 + j] = x[i] + scale * R[i, j]
            X[i, 8 + j] = x[i] - scale * R[i, j]
    for k in range(15):
        if X[6, k] < 1e-9:
            X[6, k] = 1e-9
        elif X[6, k] > backlash_max:
            X[6, k] = backlash_max


@cached_njit()
def ukf_moments(Z, b, wm, wc, Q, x, C):
    """
    Finish a prediction: x (7,) and C (7, 7) in place from the propagated sigma points.

    Z (6, L): the lanes after the prediction's steps (``GearStepper.Z``); b (L,): each sigma
    point's backlash (a parameter of its lane, unchanged by the steps); wm, wc (L,): the
    weights of the mean and of the covariance; Q (7, 7): the process noise over the
    prediction (symmetric; its lower triangle is read). x becomes sum_k wm_k X_k, C becomes
    sum_k wc_k (X_k - x)(X_k - x)^T + Q.
    """
    L = Z.shape[1]
    X = np.empty((7, L))
    X[:6] = Z
    X[6] = b
    for i in range(7):
        s = 0.0
        for k in range(L):
            s += wm[k] * X[i, k]
        x[i] = s
    D = np.empty((7, L))
    for i in range(7):
        for k in range(L):
            D[i, k] = X[i, k] - x[i]
    for i in range(7):
        for j in range(i + 1):
            s = 0.0
            for k in range(L):
                s += wc[k] * D[i, k] * D[j, k]
            C[i, j] = s + Q[i, j]
            C[j, i] = C[i, j]


@cached_njit()
def ukf_correct(X, wm, wc, base, tab, harm, omega, kp, offset_steps, y, channels, noise_var,
                x, C, innovation):
    """
    Update x (7,) and C (7, 7) in place with the measured channels y (m,); return the NIS.

    X (7, L): the sigma points of x and C (``sigma_points``), wm, wc (L,) their
    weights; base, tab, harm, omega, kp, offset_steps, channels: as ``ekf.measurement``;
    noise_var (m,): the channels' noise variances (independent between channels).
    ``innovation`` (m,), out: y minus the predicted channels. With Y the measured sigma points
    and y_hat = sum_k wm_k Y_k: S = sum_k wc_k (Y_k - y_hat)(Y_k - y_hat)^T + R, the cross
    covariance P_xy = sum_k wc_k (X_k - x)(Y_k - y_hat)^T, K = P_xy S^-1, x += K (y - y_hat),
    C -= K S K^T (= K P_xy^T), through the Cholesky factor of S. Returns NaN (x and C
    unchanged) where S is not finite or not positive definite.
    """
    m, L = y.shape[0], X.shape[1]
    Y = measurement(X, base, tab, harm, omega, kp, offset_steps, channels)
    y_hat = np.empty(m)
    for i in range(m):
        s = 0.0
        for k in range(L):
            s += wm[k] * Y[i, k]
        y_hat[i] = s
        innovation[i] = y[i] - s
    dY = np.empty((m, L))
    for i in range(m):
        for k in range(L):
            dY[i, k] = Y[i, k] - y_hat[i]
    S = np.empty((m, m))
    for i in range(m):
        for j in range(i + 1):
            s = 0.0
            for k in range(L):
                s += wc[k] * dY[i, k] * dY[j, k]
            S[i, j] = s
            S[j, i] = s
        S[i, i] += noise_var[i]
    R = np.empty((m, m))
    if not (np.all(np.isfinite(S)) and _cholesky(S, R)):
        return np.nan
    Pxy = np.empty((7, m))
    for a in range(7):
        for i in range(m):
            s = 0.0
            for k in range(L):
                s += wc[k] * (X[a, k] - x[a]) * dY[i, k]
            Pxy[a, i] = s
    K = np.empty((7, m))                    # K^T = S^-1 P_xy^T, row by row of K
    for a in range(7):
        _cholesky_solve(R, Pxy[a], K[a])
    w = np.empty(m)
    _cholesky_solve(R, innovation, w)       # S^-1 nu
    nis = 0.0
    for i in range(m):
        nis += innovation[i] * w[i]
    for a in range(7):
        s = 0.0
        for i in range(m):
            s += K[a, i] * innovation[i]
        x[a] += s
    for a in range(7):
        for b in range(a + 1):
            s = 0.0
            for i in range(m):
                s += K[a, i] * Pxy[b, i] + K[b, i] * Pxy[a, i]
            C[a, b] -= 0.5 * s
            C[b, a] = C[a, b]
    return nis


@cached_njit()
def _cholesky_solve(R, v, out):
    """Fill out with S^-1 v, R the lower Cholesky factor of S (``_cholesky``)."""
    n = R.shape[0]
    for i in range(n):                      # R u = v
        s = v[i]
        for k in range(i):
            s -= R[i, k] * out[k]
        out[i] = s / R[i, i]
    for i in range(n - 1, -1, -1):          # R^T out = u
        s = out[i]
        for k in range(i + 1, n):
            s -= R[k, i] * out[k]
        out[i] = s / R[i, i]

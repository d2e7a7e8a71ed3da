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
most of the observer's cost per sample; ``ukf_run`` takes a run of samples in one call (the
sigma points, the lanes' steps, the moments and the correction of each), so the Python around
them is paid per batch, not per sample.

References: S. J. Julier, J. K. Uhlmann, Proc. IEEE 92 (2004) 401-422 (the unscented
transform); E. A. Wan, R. van der Merwe, Proc. IEEE AS-SPCC (2000) 153-158 (the unscented
Kalman filter, the scaled sigma points and their weights).
"""

import math

import numpy as np

from .batch import _advance_plain
from .ekf import measurement
from .filtering import process_noise, unhealthy
from .jit import cached_njit
from ..params import P_B, P_OMEGA

FAST_DONE, FAST_SAMPLE, FAST_ESTIMATE = 0, 1, 2
"""Why ``ukf_run`` stopped: every sample taken; at a sample it does not take (not after the
last one, a gap, an operating point or a channel to check: the observer's Python path takes
it); at a sample whose estimate went wrong (the state as before that sample, for the Python
path to take again and restart with its reason)."""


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


@cached_njit()
def ukf_run(filt, lanes, limits, samples, out):
    """
    Take a run of samples with the unscented filter; return (samples taken, ``FAST_*`` why).

    Each sample as ``core.observer.GearObserver`` takes it on its Python path, the same
    calls in the same order (bit-identical): the sigma points (``sigma_points``), the lanes
    set to the sample's omega and each point's b, re-seeded and advanced to the step nearest
    the sample's phase (``batch._advance_plain``, the steps of ``batch._advance_lane``), the
    moments (``ukf_moments``), the
    correction (``ukf_correct``). The run stops before a sample that needs the Python path:
    one not after the last, past a gap, with an operating point out of range, a channel not
    finite or saturated (``FAST_SAMPLE``), or whose estimate goes wrong (``FAST_ESTIMATE``;
    the state is then as before it).

    filt: (x (7,), C (7, 7), step (1,) int64, high_nis (1,) int64, last_cycle (1,), wm, wc
    (15,), scale, q, q_backlash, estimate_backlash, prior_backlash, noise_var (m,), codes (m,)
    int64, base (N_PARAMS,), tab, harm, n_per, record_every): the filter, in/out where it
    changes (step the estimate's step index, high_nis the samples in a row above
    ``divergence_nis``); base, tab, harm the model's packed parameters and tables.
    lanes: (Z, P, h, tabs, harms, maps, map_index) of the observer's lanes (``GearStepper``,
    15 lanes, no tangent vectors, no maps), in/out.
    limits: (omega_low, omega_high, backlash_low, backlash_high, max_steps (a phase's largest
    steps from 0), max_gap, saturation (m,), divergence_limit, eps, divergence_nis,
    divergence_samples).
    samples: (cycles (n,), targets (n,) int64 the step nearest each phase, Y (n, m), omegas
    (n,)). out: (estimate (n, 7), variance (n, 7), innovation (n, m), nis (n,), steps (n,)
    int64 the estimate's step after each sample, records (capacity, 6) and record_steps
    (capacity,) int64 the mean's states on the grid (every ``record_every`` steps), counts
    (n,) int64 the records of each sample, saved_x (7,), saved_C (7, 7), done (3,) int64):
    done holds the samples and records taken and the step before the sample in progress, with
    saved_x and saved_C its state, for the caller to go back to if a call raises.
    """
    x, C, step, high, last, wm, wc, scale, q, qb, estimate_b, prior_b, noise_var, codes, \
        base, tab, harm, n_per, rec_every = filt
    Z, P, h, tabs, harms, maps, map_index = lanes
    omega_lo, omega_hi, b_lo, b_hi, max_steps, max_gap, saturation, div_limit, eps, div_nis, \
        div_samples = limits
    cycles, targets, Y, omegas = samples
    est, var, inn, nis_out, steps_out, rec_out, rec_steps, counts, saved_x, saved_C, done \
        = out
    L = Z.shape[1]
    m = Y.shape[1]
    X = np.empty((7, L))
    b = np.empty(L)
    Qn = np.empty((7, 7))
    innovation = np.empty(m)
    no_rec = np.empty((0, 6))
    n_rec_total = 0
    done[0], done[1] = 0, 0
    for i in range(cycles.shape[0]):
        cycle, omega = cycles[i], omegas[i]
        if not (np.isfinite(omega) and omega > 0.0 and omega_lo <= omega <= omega_hi):
            return i, FAST_SAMPLE
        if not (np.isfinite(cycle) and abs(cycle) * n_per < max_steps and cycle > last[0]
                and cycle - last[0] <= max_gap):
            return i, FAST_SAMPLE
        for c in range(m):
            if not (np.isfinite(Y[i, c]) and abs(Y[i, c]) < saturation[c]):
                return i, FAST_SAMPLE
        k0 = step[0]
        done[2] = k0
        saved_x[:] = x
        saved_C[:, :] = C
        n_steps = max(0, targets[i] - k0)
        dt = n_steps * 2.0 * math.pi / (omega * n_per)
        sigma_points(x, C, scale, b_hi, X)
        for k in range(L):
            if not b_lo <= X[6, k] <= b_hi:
                return i, FAST_ESTIMATE
        P[P_OMEGA, :] = omega
        P[P_B, :] = X[6]
        h[:] = 2.0 * np.pi / (omega * n_per)
        Z[:, :] = X[:6]
        n_rec = (k0 + n_steps) // rec_every - k0 // rec_every
        rec = rec_out[n_rec_total:n_rec_total + n_rec]      # the mean's (lane 0) records
        for lane in range(L):
            _advance_plain(Z, P, h, tabs, harms, maps, map_index, k0, n_steps, rec_every,
                           rec if lane == 0 else no_rec, lane)
        process_noise(dt, q, qb, Qn)
        b[:] = X[6]
        ukf_moments(Z, b, wm, wc, Qn, x, C)
        step[0] = k0 + n_steps
        if unhealthy(x, C, div_limit, estimate_b, b_hi, eps):
            x[:] = saved_x
            C[:, :] = saved_C
            step[0] = k0
            return i, FAST_ESTIMATE
        sigma_points(x, C, scale, b_hi, X)
        nis = ukf_correct(X, wm, wc, base, tab, harm, omega, step[0] % n_per,
                          cycle * n_per - step[0], Y[i], codes, noise_var, x, C, innovation)
        if np.isfinite(nis) and not estimate_b:
            x[6] = prior_b
        bad = not np.isfinite(nis) or unhealthy(x, C, div_limit, estimate_b, b_hi, eps) != 0
        if not bad and nis > div_nis and high[0] + 1 >= div_samples:
            bad = True
        if bad:
            x[:] = saved_x
            C[:, :] = saved_C
            step[0] = k0
            return i, FAST_ESTIMATE
        high[0] = high[0] + 1 if nis > div_nis else 0
        last[0] = cycle
        est[i] = x
        for d in range(7):
            var[i, d] = C[d, d]
        inn[i] = innovation
        nis_out[i] = nis
        steps_out[i] = step[0]
        first = (k0 // rec_every + 1) * rec_every
        for r in range(n_rec):
            rec_steps[n_rec_total + r] = first + r * rec_every
        n_rec_total += n_rec
        counts[i] = n_rec
        done[0], done[1] = i + 1, n_rec_total
    return cycles.shape[0], FAST_DONE

"""
The state observer's run of samples, compiled: either filter over many samples in one call.

The estimate is x = (z1 .. z6, b) (7,) with covariance C (7, 7), nondimensional
(``core.observer``). ``filter_run`` takes the samples of a vibration batch one after the other
exactly as ``core.observer.GearObserver`` takes them on its Python path, the same calls in the
same order (bit-identical), so the Python around them is paid per batch, not per sample:
the unscented filter's sigma points (``ukf``) or the extended filter's displaced lanes
(``ekf``), the lanes set to the sample's omega and each lane's b, re-seeded and advanced to
the step nearest the sample's phase (``batch._advance_plain``, the steps of
``batch.advance_serial``), the moments or the forward-difference covariance, the health
check (``filtering.unhealthy``), the correction.
"""

import math

import numpy as np

from .batch import _advance_plain
from .ekf import ekf_correct, ekf_covariance
from .filtering import process_noise, unhealthy
from .jit import cached_njit
from .ukf import sigma_points, ukf_correct, ukf_moments
from ..params import P_B, P_OMEGA


@cached_njit()
def filter_run(filt, lanes, limits, samples, out):
    """
    Take a run of samples from the first; done[0] counts those taken.

    The run stops before a sample that needs the Python path: one not after the last, past a
    gap, 2^53 steps or more from phase 0, with an operating point out of range, a channel
    not finite or saturated, or whose estimate goes wrong (the state is then as before it,
    for the Python path to take the sample again and restart with its reason).

    filt: (x (7,), C (7, 7), step (1,) int64, high_nis (1,) int64, last_cycle (1,),
    unscented, wm, wc (L,), scale, q, q_backlash, estimate_backlash, prior_backlash,
    noise_var (m,), codes (m,) int64, base (N_PARAMS,), tab, harm, n_per, record_every): the
    filter, in/out where it changes (step the estimate's step index, high_nis the samples in
    a row above ``divergence_nis``); unscented: the unscented filter with its weights and
    scale (``ukf``), else the extended one (``ekf``: wm, wc, scale unused); base, tab, harm
    the model's packed parameters and tables.
    lanes: (Z, P, h, tabs, harms, maps, map_index) of the observer's lanes (``GearStepper``:
    15 lanes for the unscented filter, ``ekf.EKF_LANES`` for the extended one; no tangent
    vectors, no maps), in/out.
    limits: (omega_low, omega_high, backlash_low, backlash_high, max_steps (a phase's largest
    steps from 0), max_gap, saturation (m,), divergence_limit, eps (the extended filter's
    displacement and the health check's margin), divergence_nis, divergence_samples).
    samples: (cycles (n,), targets (n,) int64 the step nearest each phase, Y (n, m), omegas
    (n,)). out: (estimate (n, 7), variance (n, 7), innovation (n, m), nis (n,), steps (n,)
    int64 the estimate's step after each sample, records (capacity, 6) and record_steps
    (capacity,) int64 the mean's states on the grid (every ``record_every`` steps), counts
    (n,) int64 the records of each sample, saved_x (7,), saved_C (7, 7), done (3,) int64):
    done holds the samples and records taken and the step before the sample in progress, with
    saved_x and saved_C its state, for the caller to go back to if the call raises.
    """
    x, C, step, high, last, unscented, wm, wc, scale, q, qb, estimate_b, prior_b, noise_var, \
        codes, base, tab, harm, n_per, rec_every = filt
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
            return
        if not (np.isfinite(cycle) and abs(cycle) * n_per < max_steps and cycle > last[0]
                and cycle - last[0] <= max_gap):
            return
        for c in range(m):
            if not (np.isfinite(Y[i, c]) and abs(Y[i, c]) < saturation[c]):
                return
        k0 = step[0]
        done[2] = k0
        saved_x[:] = x
        saved_C[:, :] = C
        n_steps = max(0, targets[i] - k0)
        dt = n_steps * 2.0 * math.pi / (omega * n_per)
        if unscented:
            sigma_points(x, C, scale, b_hi, X)
            Z[:, :] = X[:6]
            b[:] = X[6]
        else:                       # the mean, z1 .. z6 displaced (lanes 1-6), b (lane 7)
            for k in range(L):
                Z[:, k] = x[:6]
                b[k] = x[6]
            for j in range(6):
                Z[j, j + 1] += eps
            b[7] += eps
        for k in range(L):
            if not b_lo <= b[k] <= b_hi:
                return
        P[P_OMEGA, :] = omega
        P[P_B, :] = b
        h[:] = 2.0 * np.pi / (omega * n_per)
        n_rec = (k0 + n_steps) // rec_every - k0 // rec_every
        rec = rec_out[n_rec_total:n_rec_total + n_rec]      # the mean's (lane 0) records
        for lane in range(L):
            _advance_plain(Z, P, h, tabs, harms, maps, map_index, k0, n_steps, rec_every,
                           rec if lane == 0 else no_rec, lane)
        process_noise(dt, q, qb, Qn)
        if unscented:
            ukf_moments(Z, b, wm, wc, Qn, x, C)
        else:
            ekf_covariance(Z, x, C, eps, Qn)
        step[0] = k0 + n_steps
        if unhealthy(x, C, div_limit, estimate_b, b_hi, eps):
            x[:] = saved_x
            C[:, :] = saved_C
            step[0] = k0
            return
        kp, offset = step[0] % n_per, cycle * n_per - step[0]
        if unscented:
            sigma_points(x, C, scale, b_hi, X)
            nis = ukf_correct(X, wm, wc, base, tab, harm, omega, kp, offset, Y[i], codes,
                              noise_var, x, C, innovation)
        else:
            nis = ekf_correct(x, C, base, tab, harm, omega, kp, offset, Y[i], codes, noise_var,
                              eps, innovation)
        if np.isfinite(nis) and not estimate_b:
            x[6] = prior_b
        bad = not np.isfinite(nis) or unhealthy(x, C, div_limit, estimate_b, b_hi, eps) != 0
        if not bad and nis > div_nis and high[0] + 1 >= div_samples:
            bad = True
        if bad:
            x[:] = saved_x
            C[:, :] = saved_C
            step[0] = k0
            return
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

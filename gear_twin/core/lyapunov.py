"""
Lyapunov exponents for any system: flows (tangent equations + QR), maps, and Wolf's method.

Generic: a flow is given by numba-compiled ``rhs(t, x, p) -> dx`` and ``jac(t, x, p) -> J``, a map
by ``f(x, p) -> x_next`` and ``jac(x, p)``. Exponents are per unit of the system's own time (per
iteration for maps). The gear model has its own fast kernel (``kernels.advance`` with tangent
vectors) and uses ``two_trajectory_lle`` through the stepper for the Wolf estimate.
"""

import numba as nb
import numpy as np


@nb.njit(cache=True)
def _flow_spectrum(rhs, jac, x0, p, dt, n_transient, n_steps, renorm_every, n_exp, q0):
    x = x0.copy()
    q = q0.copy()
    t = 0.0
    sums = np.zeros(n_exp)
    for step in range(n_transient + n_steps):
        # RK4 on the augmented system (x, Q): Q' = J(x) Q.
        k1 = rhs(t, x, p)
        m1 = jac(t, x, p) @ q
        x2 = x + 0.5 * dt * k1
        q2 = q + 0.5 * dt * m1
        k2 = rhs(t + 0.5 * dt, x2, p)
        m2 = jac(t + 0.5 * dt, x2, p) @ q2
        x3 = x + 0.5 * dt * k2
        q3 = q + 0.5 * dt * m2
        k3 = rhs(t + 0.5 * dt, x3, p)
        m3 = jac(t + 0.5 * dt, x3, p) @ q3
        x4 = x + dt * k3
        q4 = q + dt * m3
        k4 = rhs(t + dt, x4, p)
        m4 = jac(t + dt, x4, p) @ q4
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        q = q + dt / 6.0 * (m1 + 2.0 * m2 + 2.0 * m3 + m4)
        t += dt
        if (step + 1) % renorm_every == 0:
            qq, r = np.linalg.qr(q)
            for i in range(n_exp):
                if step >= n_transient:
                    sums[i] += np.log(abs(r[i, i]))
                if r[i, i] < 0:
                    qq[:, i] = -qq[:, i]
            q = np.ascontiguousarray(qq)
    return sums / (n_steps * dt), x


def flow_spectrum(rhs, jac, x0, params, dt, n_steps, n_exponents=1, n_transient=0,
                  renorm_every=10, seed=0):
    """
    Return the top ``n_exponents`` Lyapunov exponents of x' = rhs(t, x, p) and the final state.

    Benettin's method: tangent equations integrated with RK4 (step ``dt``) beside the state, QR
    every ``renorm_every`` steps.
    """
    x0 = np.asarray(x0, dtype=float)
    q0, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((x0.size, n_exponents)))
    return _flow_spectrum(rhs, jac, x0, np.asarray(params, dtype=float), float(dt),
                          int(n_transient), int(n_steps), int(renorm_every), int(n_exponents),
                          np.ascontiguousarray(q0))


@nb.njit(cache=True)
def _map_spectrum(f, jac, x0, p, n_transient, n_iter, n_exp, q0):
    x = x0.copy()
    q = q0.copy()
    sums = np.zeros(n_exp)
    for it in range(n_transient + n_iter):
        q = jac(x, p) @ q
        x = f(x, p)
        qq, r = np.linalg.qr(q)
        for i in range(n_exp):
            if it >= n_transient:
                sums[i] += np.log(abs(r[i, i]))
        q = np.ascontiguousarray(qq)
    return sums / n_iter, x


def map_spectrum(f, jac, x0, params, n_iter, n_exponents=1, n_transient=100, seed=0):
    """Return the top Lyapunov exponents (per iteration) of the map x -> f(x, p)."""
    x0 = np.asarray(x0, dtype=float)
    q0, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((x0.size, n_exponents)))
    return _map_spectrum(f, jac, x0, np.asarray(params, dtype=float), int(n_transient),
                         int(n_iter), int(n_exponents), np.ascontiguousarray(q0))


def two_trajectory_lle(advance, x0, interval, n_renorm, d0=1e-8, seed=0):
    """
    Wolf's two-trajectory estimate of the largest exponent.

    ``advance(X)`` advances the pair X (dim, 2) by ``interval`` units of time in place (column 0
    the reference, column 1 the neighbour). After each interval the neighbour is pulled back to
    distance ``d0`` along the current separation. Returns (lle, per-interval log growths).
    """
    x0 = np.asarray(x0, dtype=float)
    direction = np.random.default_rng(seed).standard_normal(x0.size)
    X = np.stack([x0, x0 + d0 * direction / np.linalg.norm(direction)], axis=1)
    growth = np.empty(n_renorm)
    for i in range(n_renorm):
        advance(X)
        sep = X[:, 1] - X[:, 0]
        d = np.linalg.norm(sep)
        growth[i] = np.log(d / d0)
        X[:, 1] = X[:, 0] + sep * (d0 / d)
    return growth.mean() / interval, growth

"""
Reference Lyapunov estimators for the tests: Benettin for any flow or map, Wolf's pair.

Written for checking the gear's tangent exponents (``core.stepper`` / ``core.study``) against
methods that share none of their code paths: the known exponents of Lorenz and Henon validate
these estimators, and Wolf's two-trajectory estimate through the stepper validates the gear's
tangent kernel.
"""

import numba as nb
import numpy as np

from gear_twin.core.stepper import DEFAULT_STEPS_PER_PERIOD, GearStepper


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
    Return the top Lyapunov exponents of the flow x' = rhs(t, x, p) and the final state.

    Benettin's method (the tangent equations integrated with RK4 beside the state, QR
    re-orthonormalisation).

    Parameters: ``rhs``, ``jac`` numba-compiled functions of (t, x, p); ``x0`` the initial
    state; ``params`` the parameter vector p; ``dt`` the RK4 step; ``n_steps`` steps averaged
    over after ``n_transient`` steps whose growth is discarded (the tangent transient: the
    vectors first align with the leading directions); ``n_exponents`` how many; QR every
    ``renorm_every`` steps; ``seed`` for the random initial tangent vectors.

    Returns ``(exponents, x)``: (n_exponents,) per unit time, largest first, and the final state.

    Reference: G. Benettin, L. Galgani, A. Giorgilli, J.-M. Strelcyn, Meccanica 15 (1980) 9-30;
    ChaosTools.jl ``lyapunovspectrum``.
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
    """
    Return the top Lyapunov exponents (per iteration) of the map x -> f(x, p) and the last x.

    Parameters: ``f``, ``jac`` numba-compiled functions of (x, p); ``x0`` the initial point;
    ``params`` p; ``n_iter`` iterations averaged over after ``n_transient`` discarded ones
    (state and tangent transient); ``n_exponents`` how many; ``seed`` for the initial vectors.

    Returns ``(exponents, x)``: (n_exponents,) largest first, and the final point.

    Reference: Benettin et al. (1980); ChaosTools.jl ``lyapunovspectrum`` for discrete systems.
    """
    x0 = np.asarray(x0, dtype=float)
    q0, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((x0.size, n_exponents)))
    return _map_spectrum(f, jac, x0, np.asarray(params, dtype=float), int(n_transient),
                         int(n_iter), int(n_exponents), np.ascontiguousarray(q0))


def two_trajectory_lle(advance, x0, interval, n_renorm, d0=1e-8, seed=0):
    """
    Return Wolf's two-trajectory estimate of the largest exponent and the log growths.

    Parameters: ``advance(X)`` advances the pair X (dim, 2) by ``interval`` units of time in place
    (column 0 the reference, column 1 the neighbour); ``x0`` the reference's start (on the
    attractor); ``n_renorm`` intervals; ``d0`` the separation the neighbour is pulled back to
    along the current separation after each interval; ``seed`` for the first direction.

    Returns ``(lle, growth)``: lambda_1 per unit time and the (n_renorm,) log growths.

    Reference: A. Wolf, J. B. Swift, H. L. Swinney, J. A. Vastano, Physica D 16 (1985) 285-317;
    ChaosTools.jl ``lyapunov``.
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


def wolf_lle(params, state, n_periods, steps_per_period=DEFAULT_STEPS_PER_PERIOD, d0=1e-8,
             seed=0):
    """
    Largest exponent of the gear by two trajectories (Wolf), renormalised once per period.

    Uses the stepper's state path only, with the reference and the neighbour as two lanes.
    ``state``: the starting state (on the attractor, after a transient). Returns lambda_1 per unit
    of nondimensional time.
    """
    stepper = GearStepper([params, params], steps_per_period)

    def advance(X):
        stepper.reseed(X, stepper.step_index)
        stepper.advance_periods(1)
        X[:] = stepper.Z

    lle, _ = two_trajectory_lle(advance, state, 2.0 * np.pi / params.omega, n_periods, d0, seed)
    return lle

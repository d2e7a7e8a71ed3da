"""
Compiled (numba) integration of the gear model: phase-locked RK4 over a batch of lanes.

Everything is nondimensional. A batch holds L independent trajectories ("lanes") in
structure-of-arrays layout: the state is (6, L), the packed parameters (N_PARAMS, L)
(``params.packed``), the tangent vectors (0 or N_TANGENT, 6, L): two vectors of the full 6-D
system and one of the mesh block (z5, z6) alone. The forcing is phase-locked: with N steps per
forcing period the step is h = 2 pi / (omega N) and the phase after k steps is exactly
2 pi k / N (``forcing``). ``core.stepper`` is the interface; these modules are its kernels:

``layout``
    array layouts and sizes (step maps, tangent blocks, forcing table columns).
``forcing``
    the forcing tables at the step phases and the forcing between them.
``rhs``
    dead zones, branches, the right-hand side and the tangent equations (Jacobian products).
``rk4``
    one RK4 step of the state and of the tangent vectors.
``kinks``
    dead-zone crossings located inside a step, and the step split there.
``maps``
    step maps (a branch's RK4 step as an affine map) and tangent block maps.
``batch``
    the advance loop over a batch: one step, renormalisation, records, peaks.
``ekf``
    the state observer's extended Kalman filter steps (a prediction over lanes of ``batch``,
    a correction through the measurement model).
``ukf``
    its unscented Kalman filter steps (the sigma points, their moments, a correction through
    the same measurement model).
``filter_run``
    either filter over a run of samples in one call.
``filtering``
    the steps both filters share: process noise, the health check, the windowed NIS sums.
``display``
    the asset observer's published trajectory (the twin's own, re-seeded where it strays).
``jit``
    the numba decorator of the cached kernels (their cache keyed on all of these files).

Determinism: no fast-math flags at all (not even FMA contraction), so every floating-point
operation is the IEEE one written here whatever the compilation context, and a lane's result is
bit-identical in the serial and the parallel kernel, at any batch width and thread count (no
reduction crosses lanes).
"""

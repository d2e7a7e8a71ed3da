"""
The observer's goals against the asset emulator: one line per goal, met or not met.

The goals run the emulated asset (scipy DOP853 with located kinks, white sensor noise at 30 dB
SNR, its own sample rate of 51.2 kS/s) and the twin's observer on what a rig would publish, the
operating point from the shaft's angle, speed, torque and tachometer. The hidden backlash is 5 %
below the twin's prior at the start. Goals:

- ``z5_<channels>_omega_<w>``: RMS error of z5 over periods 200-250, relative to the asset's z5
  range (target <= 3 %), from both bearing accelerations or from the transmission error alone,
  on each of the sensor-noise seeds NOISE_SEEDS (met when every one meets it).
- ``backlash_<channels>_1000_omega_<w>``: |b - b_true| / b_true after 1000 periods (<= 2 %),
  on the same seeds, at the periodic point omega 3.0 (the asset 1000 periods after its start:
  on its period-1 orbit) and at the chaotic 2.3.
- ``backlash_drift_5000``: the largest |b - b_true| / b_true over the last 1000 of 5000 periods
  while the hidden backlash drifts by 5 % (transmission error; <= 2 %).
- ``mismatch_warn_omega_<w>``: periods to the first mismatch WARN with the asset's mesh
  stiffness (k33, k13, k23) 10 % above the twin's (<= 50), and none on the matched model
  (transmission error alone). With it, ``compare mismatch tests`` (the observer's windowed NIS
  chi-square, the same on the contact samples, a CUSUM of the NIS, the innovations' lag-1
  autocorrelation, on the same runs) and ``bound mismatch``: the log-likelihood ratio of the
  true (stiffer) model over the twin's on the same samples, what the best test between the two
  has to decide with, against the ln(1 / alpha) a decision at the test's alpha needs.
- ``matched_no_warn``: mismatch WARNs over every matched transmission-error run here (target:
  none in 10 minutes at time scale 1, 2.6e6 periods; this bench covers far fewer, so it prints
  not met unless that many were run).
- ``regime_omega_<w>``: windows (64 periods every 16, the monitor's ``WindowTracker``) whose
  regime on the observer's gear/state equals that on the asset's true state on the same phase
  grid (>= 95 %; a periodic window without a period is 'undecided'), at omega 2.3, 2.52, 2.57,
  3.0, 1000 periods after the asset's start, with the binomial error over disjoint windows;
  ``no_chaos_alert_20db_omega_3.0``: no chaos alert on the periodic asset at 20 dB.
- ``operating_point_ramp_3.0_2.3_60s``: the follower's omega against the asset's on the demo's
  ramp (60 s of wall time at time scale 0.004, joint states at 50 wall Hz), <= 0.1 %.
- ``cost_two_accel_16_per_period_time_scale_1``: the observer's CPU load at time scale 1 with
  two accelerometers at 16 samples per period (<= 25 % of one core).

Then ``compare`` lines: the default filter (``observer.DEFAULT_METHOD``, the unscented Kalman
filter) and the other one on the same runs (z5 RMS error, backlash error, mean NIS per channel,
ms per update). Run: ``./run python
bench/bench_asset.py`` (``--only`` a few sections).
"""

import argparse
import itertools
import math
import time

import numba
import numpy as np
from scipy import stats

from gear_twin.asset.emulator import AssetEmulator, Profile
from gear_twin.core import asset_observer as asset_observer_module, geometry, \
    stepper as stepper_module
from gear_twin.core.asset_observer import AssetObserver, to_model_units
from gear_twin.core.integrate import ekf as compiled_ekf, filter_run as compiled_run
from gear_twin.core.observer import B_INDEX, DEFAULT_METHOD, GearObserver, METHODS, ObserverConfig
from gear_twin.core.operating_point import OperatingPointFollower
from gear_twin.core.params import Z5
from gear_twin.core.presets import preset
from gear_twin.core.regime import decided
from gear_twin.core.stepper import GearStepper
from gear_twin.core.window import WindowTracker
from gear_twin.offline.tracking import observer_windows, track

ACCEL = ('bearing_accel_1_m_s2', 'bearing_accel_2_m_s2')
TE = ('transmission_error_m',)
PRIOR = 1.05
"""The twin's prior backlash over the asset's (5 % off)."""
PERIODS_10_MIN = 600.0 * geometry.seed_scales().mesh_frequency_hz(2.3)


def goal(name, measured, target, met):
    print(f'goal {name}: {measured} (target {target}): {"met" if met else "not met"}',
          flush=True)


def pair(omega):
    asset = preset('seed').with_changes(omega=omega)
    return asset, asset.with_changes(backlash=PRIOR * asset.backlash)


ALPHA = ObserverConfig().mismatch_alpha
NEEDED_LLR = math.log(1.0 / ALPHA)
"""A log-likelihood ratio a test must reach to alarm at the mismatch test's false-alarm
probability ALPHA per decision (Wald's bound e^-h on a sequential test's false alarm)."""
CONTACT_SIGMAS = 3.0
"""A sample counts as a contact sample where the estimated z5 is within this many standard
deviations (of z5 - b) of the backlash or beyond."""
CUSUM_INFLATION = 0.5
"""The CUSUM on the NIS tests the innovation variance against 1 + this (a 50 % larger one)."""
REGIME_OMEGAS = (2.3, 2.52, 2.57, 3.0)
REGIME_PERIODS = 1024
"""Forcing periods of each regime run: 59 windows of 64 periods every 16 (the first ends at
period 64 after the observer's start, the last at 992), 14 of them disjoint."""
BACKLASH_POINTS = ((3.0, 1000), (2.3, 300))
"""(omega, the asset's warm-up periods) of the backlash goals: the period-1 orbit at 3.0 with
the asset on it (the goal's periodic point), and the chaotic 2.3 of the other goals."""
NOISE_SEEDS = (0, 1, 2, 3)
"""The emulator's sensor-noise seeds of the z5 and backlash goals (every one must meet a goal:
one seed's backlash from the accelerations read 0.65 %, another's 56 %)."""
WINDOW_PERIODS, HOP_PERIODS = 64, 16
"""The monitor's default window and hop (forcing periods)."""
SETTLE_PERIODS = 20.0
"""The mismatch statistics are read from this period on (the filter's own settle_periods)."""
DEMO_TIME_SCALE = 0.004
"""The demo's asset time scale (``demo.ASSET_TIME_SCALE``, ``gear_asset``'s default)."""
JOINT_STATE_RATE_HZ = 50.0
"""``gear_asset``'s default joint_state_rate (wall Hz)."""


def stiffer(params, factor=1.1):
    """Return ``params`` with the mesh stiffness k33 (and its couplings k13, k23) x factor."""
    return params.with_changes(k33=factor * params.k33, k13=factor * params.k13,
                               k23=factor * params.k23)


def stream(asset, twin, periods, channels=TE, snr_db=30.0, seed=0, warmup=300):
    """
    Return (cycles, Y, omega, noise_std) of the emulated asset in the twin's units.

    As ``offline.tracking.track`` feeds the observer: the scales the twin's, the operating
    point from the follower on the shaft's angle, speed, torque and the tachometer.
    """
    design = geometry.seed_design()
    scales = geometry.seed_scales(design, twin.k33)
    emu = AssetEmulator(asset, design, scales, snr_db=snr_db, seed=seed, warmup_periods=warmup)
    data = emu.run(periods * 2 * math.pi / (asset.omega * scales.omega_n_rad_s))
    index = [geometry.MEASURED_CHANNELS.index(c) for c in channels]
    to_model = to_model_units(scales)[index]
    follower = OperatingPointFollower(design, scales)
    cycles, omega = np.empty(data.time_s.size), np.empty(data.time_s.size)
    pulses = list(data.tach_s)[::-1]
    for i, t in enumerate(data.time_s):
        while pulses and pulses[-1] <= t:
            follower.add_tach(float(pulses.pop()))
        follower.add_joint_state(float(t), data.shaft_angle_rad[i], data.shaft_speed_rad_s[i],
                                 data.load_torque_n_m[i])
        cycles[i], omega[i] = follower.cycle(float(t)), follower.omega(float(t))
    return cycles, data.channels[:, index] * to_model, omega, emu.noise_std[index] * to_model


def filter_loglik(model, cycles, Y, omega, noise):
    """Return (FilterRun, per-sample Gaussian log-likelihood of the innovations) of ``model``."""
    obs = GearObserver(model.with_changes(omega=float(omega[0])),
                       ObserverConfig(channels=TE, noise_std=tuple(noise)))
    run = obs.update_many(cycles, Y, omega)
    nu = run.innovation[:, 0]
    with np.errstate(divide='ignore', invalid='ignore'):
        S = nu ** 2 / run.nis
        ll = -0.5 * (run.nis + np.log(2 * math.pi * S))
    return run, np.nan_to_num(ll, nan=0.0, posinf=0.0, neginf=0.0)


def mismatch_statistics(run, c, until):
    """
    Return the compared tests' extreme statistics of a filter run over periods [settle, until).

    ``c`` (n,): each sample's period from the run's start. The tests: the windowed chi-square
    of the NIS (the observer's: smallest p), the same over the contact samples only, Page's
    CUSUM of the NIS against a variance larger by CUSUM_INFLATION (largest), the innovations'
    lag-1 autocorrelation as a z-score (largest |z|).
    """
    rows = (c >= SETTLE_PERIODS) & (c < until)
    nis, est, var = run.nis, run.estimate, run.cov_diag
    gap = CONTACT_SIGMAS * np.sqrt(var[:, Z5] + var[:, B_INDEX])
    contact = est[:, Z5] >= est[:, B_INDEX] - gap
    window = 10.0
    p_all, p_contact = 1.0, 1.0
    for i in np.flatnonzero(rows):
        w = (c > c[i] - window) & (c <= c[i]) & np.isfinite(nis)
        if c[i] - window >= SETTLE_PERIODS:
            p_all = min(p_all, stats.chi2.sf(nis[w].sum(), w.sum()))
            wc = w & contact
            if wc.any():
                p_contact = min(p_contact, stats.chi2.sf(nis[wc].sum(), wc.sum()))
    d = CUSUM_INFLATION
    g, g_max = 0.0, 0.0
    for x in nis[rows]:
        if math.isfinite(x):
            g = max(0.0, g + 0.5 * (x * d / (1 + d) - math.log(1 + d)))
            g_max = max(g_max, g)
    with np.errstate(divide='ignore', invalid='ignore'):
        e = run.innovation[rows, 0] / np.sqrt(run.innovation[rows, 0] ** 2 / nis[rows])
    e = e[np.isfinite(e)]
    z = float(np.mean(e[1:] * e[:-1]) * math.sqrt(e.size - 1)) if e.size > 2 else math.nan
    return dict(p_window=p_all, p_contact=p_contact, cusum=g_max, lag1_z=z,
                contact_per_period=float(contact[rows].sum() / max(until - SETTLE_PERIODS, 1)))


def first_mismatch(run, c):
    """Return the period of the first mismatch WARN of a FilterRun, or None."""
    for ci, reason in zip(c, run.reason):
        if reason.startswith('model mismatch'):
            return float(ci)
    return None


def mismatch_goals(periods=100):
    """
    Print the mismatch goal at omega 2.3 and 3.0, the tests compared and the likelihood bound.

    Each asset (10 % stiffer mesh, and matched) is filtered twice on the same samples: by the
    twin's model and by the 10 % stiffer one (both estimating b from the prior 5 % off). The
    sum of the log-likelihood ratio of the two is what the best test between the two models
    (Neyman-Pearson, knowing the alternative exactly) has to decide with; a test that does not
    know the alternative has less.
    """
    matched_warns, matched_periods = [], 0.0
    alpha_z = stats.norm.isf(ALPHA / 2)
    for omega in (2.3, 3.0):
        asset, twin = pair(omega)
        out = {}
        for name, truth in (('stiff', stiffer(asset)), ('matched', asset)):
            cycles, Y, om, noise = stream(truth, twin, periods)
            c = cycles - cycles[0]
            run, l_twin = filter_loglik(twin, cycles, Y, om, noise)
            _, l_stiff = filter_loglik(stiffer(twin), cycles, Y, om, noise)
            llr = np.cumsum(l_stiff - l_twin)
            out[name] = dict(run=run, c=c, warn=first_mismatch(run, c),
                             llr50=float(llr[np.searchsorted(c, 50.0) - 1]),
                             llr_end=float(llr[-1]),
                             stats=mismatch_statistics(run, c, 50.0 if name == 'stiff'
                                                       else periods))
        first, matched = out['stiff']['warn'], out['matched']['warn']
        matched_periods += periods
        if matched is not None:
            matched_warns.append(f'mismatch omega {omega} at period {matched:.1f}')
        goal(f'mismatch_warn_omega_{omega}',
             ('none in 100 periods' if first is None else f'first WARN at {first:.1f} periods')
             + (' (matched model: none)' if matched is None
                else f' (matched model: a WARN at {matched:.1f} periods too)'),
             '<= 50 periods, none matched',
             first is not None and first <= 50 and matched is None)
        st, ma = out['stiff']['stats'], out['matched']['stats']
        print(f'compare mismatch tests omega {omega} (stiff asset periods '
              f'{SETTLE_PERIODS:g}-50 / matched asset periods {SETTLE_PERIODS:g}-{periods}; '
              f'alarm at p < {ALPHA:g}, CUSUM > {NEEDED_LLR:.1f}, |z| > {alpha_z:.2f}): '
              f'NIS chi-square over 10 periods smallest p {st["p_window"]:.2g} / '
              f'{ma["p_window"]:.2g}; the same over the contact samples '
              f'({st["contact_per_period"]:.2f} / {ma["contact_per_period"]:.2f} per period) '
              f'{st["p_contact"]:.2g} / {ma["p_contact"]:.2g}; CUSUM of the NIS (variance x '
              f'{1 + CUSUM_INFLATION:g}) largest {st["cusum"]:.2f} / {ma["cusum"]:.2f}; '
              f'innovations lag-1 autocorrelation z {st["lag1_z"]:.2f} / {ma["lag1_z"]:.2f}',
              flush=True)
        print(f'bound mismatch omega {omega}: log-likelihood ratio of the 10 % stiffer model '
              f'over the twin\'s from the start, stiff asset '
              f'{out["stiff"]["llr50"]:.1f} at period 50, {out["stiff"]["llr_end"]:.1f} at '
              f'{periods}; matched asset {out["matched"]["llr50"]:.1f} / '
              f'{out["matched"]["llr_end"]:.1f}; a decision at alpha {ALPHA:g} needs '
              f'{NEEDED_LLR:.1f}', flush=True)
    return matched_warns, matched_periods


def regime_windows(omega, periods, snr_db=30.0, warmup=1000, batch=64):
    """
    Return [(end cycle, observer's WindowEvent, truth's WindowEvent)] and the AssetObserver.

    The observer node's work (``AssetObserver``) on the emulated asset's published samples in
    batches of ``batch``, its gear/state rows through the monitor's ``WindowTracker`` (64
    periods every 16, hysteresis 2, the monitor's defaults); the asset's true state on the same
    phase grid (the record's own ``section_state`` at the observer's samples per period: the
    trajectory the samples came from, not a second integration, which a chaotic asset leaves
    within a few dozen periods) through another, with the asset's true parameters. Windows are
    paired by their end cycle.
    """
    asset, twin = pair(omega)
    design = geometry.seed_design()
    scales = geometry.seed_scales(design, twin.k33)
    period_s = 2 * math.pi / (omega * scales.omega_n_rad_s)
    emu = AssetEmulator(asset, design, scales, snr_db=snr_db, warmup_periods=warmup)
    ao = AssetObserver(twin, TE, [emu.noise_std[2]], design, scales)
    spp = ao.config.samples_per_period
    data = emu.run(periods * period_s, section_points=spp)
    tracker = WindowTracker(WINDOW_PERIODS, HOP_PERIODS, 2)
    events = observer_windows(ao, data, tracker, batch)
    k = np.arange(data.section_t_s.size)
    rows = np.column_stack([scales.nondimensional_time(data.section_t_s), data.section_state,
                            k / spp, np.full(k.size, asset.omega),
                            np.full(k.size, asset.backlash)])
    true_tracker = WindowTracker(WINDOW_PERIODS, HOP_PERIODS, 2)
    true_tracker.set_params(asset, ao.config.steps_per_period, spp, epoch=0,
                            since_cycle=tracker.since_cycle)
    by_end = {round(e.rows[-1, 7]): e for e in true_tracker.add(rows)}
    pairs = [(round(e.rows[-1, 7]), e, by_end.get(round(e.rows[-1, 7]))) for e in events]
    return [p for p in pairs if p[2] is not None], ao


def counts(names):
    """Return 'name n, ...' of a list of names."""
    keys = sorted(set(names), key=str)
    return ', '.join(f'{k} {names.count(k)}' for k in keys)


def regime_goals():
    """Print the monitor's regime on the observer's gear/state against that on the asset's."""
    for omega in REGIME_OMEGAS:
        pairs, ao = regime_windows(omega, REGIME_PERIODS)
        n = len(pairs)
        observed = [decided(o.result.regime, o.result.period) for _, o, _ in pairs]
        true = [decided(t.result.regime, t.result.period) for _, _, t in pairs]
        equal = sum(a == b for a, b in zip(observed, true))
        period = sum(o.result.period == t.result.period for _, o, t in pairs)
        share = equal / n if n else 0.0
        disjoint = max(n * HOP_PERIODS // WINDOW_PERIODS, 1)
        se = math.sqrt(share * (1.0 - share) / disjoint)
        goal(f'regime_omega_{omega}',
             f'{equal}/{n} windows equal ({100 * share:.1f} +- {100 * se:.1f} %, the error '
             f'binomial over the {disjoint} disjoint windows; observer: {counts(observed)}; '
             f'asset: {counts(true)}; the period equal in {period}/{n}; {ao.reseeds} re-seeds '
             f'of the published trajectory in {REGIME_PERIODS} periods)', '>= 95 %',
             n > 0 and share >= 0.95)
    omega = 3.0
    pairs, ao = regime_windows(omega, REGIME_PERIODS, snr_db=20.0)
    chaos = sum(o.alert == 'chaotic' for _, o, _ in pairs)
    periodic = sum(t.result.regime == 'periodic' for _, _, t in pairs)
    goal(f'no_chaos_alert_20db_omega_{omega}',
         f'{chaos} chaos alerts in {len(pairs)} windows (observer regimes: '
         f'{counts([o.result.regime for _, o, _ in pairs])}; the asset periodic in '
         f'{periodic}/{len(pairs)})', '0 on a periodic asset',
         chaos == 0 and len(pairs) > 0 and periodic == len(pairs))


def ramp_goal():
    """
    Print the twin's omega against the asset's on the demo's ramp, 3.0 -> 2.3 over 60 wall s.

    At the demo's time scale the ramp lasts 60 x DEMO_TIME_SCALE s of asset time; the joint
    states come at JOINT_STATE_RATE_HZ of wall time, i.e. every 1 / (rate / time scale) s of
    asset time, each stamped with its sample's time. The twin's omega is read at every
    vibration sample's stamp from the follower as it stands then (the last joint state at or
    before it, extrapolated): the lag of the transport does not enter, because every message
    carries its stamp; what is left is the extrapolation over the time since the last joint
    state.
    """
    ramp_s = 60.0 * DEMO_TIME_SCALE
    lead_s = 0.1 * ramp_s
    asset = preset('seed').with_changes(omega=3.0)
    emu = AssetEmulator(asset, profile=Profile.ramp(3.0, 2.3, ramp_s, at_s=lead_s),
                        warmup_periods=0)
    data = emu.run(ramp_s + 2 * lead_s)
    every = max(1, round(emu.sample_rate_hz * DEMO_TIME_SCALE / JOINT_STATE_RATE_HZ))
    follower = OperatingPointFollower()
    pulses = list(data.tach_s)[::-1]
    omega = np.full(data.time_s.size, np.nan)
    for i, t in enumerate(data.time_s):
        while pulses and pulses[-1] <= t:
            follower.add_tach(float(pulses.pop()))
        if i % every == 0:
            follower.add_joint_state(float(t), data.shaft_angle_rad[i],
                                     data.shaft_speed_rad_s[i], data.load_torque_n_m[i])
        omega[i] = follower.omega(float(t))
    rows = data.time_s >= lead_s / 2
    err = float(np.max(np.abs(omega[rows] / data.omega[rows] - 1)))
    goal('operating_point_ramp_3.0_2.3_60s',
         f'{100 * err:.4f} % largest |omega_twin / omega_asset - 1| over the ramp (joint states '
         f'every {every} samples, {1e6 * every / emu.sample_rate_hz:.0f} us of asset time)',
         '<= 0.1 %', err <= 1e-3)


def observer_cpu_per_sample(periods=24, omega=2.3, split=False, **config_changes):
    """
    Return (CPU s per sample, samples per second at time scale 1, kernel s per sample).

    ``AssetObserver.vibration`` (the node's work per batch of 64) on two accelerometers at 16
    samples per forcing period, timed in CPU seconds of the process (``time.process_time``,
    all threads) after a first, untimed stretch of 8 periods (compilation); ``config_changes``
    go to the observer's ``ObserverConfig``. With ``split``, the compiled calls (the unscented
    filters' runs of samples ``filter_run``, the published trajectory's ``display_run``, and
    on the per-sample path the lanes' ``batch.advance_serial`` and ``integrate.ekf``: all
    single-threaded) are also timed by the wall clock around them (NaN without).
    """
    asset, twin = pair(omega)
    scales = geometry.seed_scales()
    rate = 16 * scales.mesh_frequency_hz(omega)
    emu = AssetEmulator(asset, snr_db=30.0, warmup_periods=300, sample_rate_hz=rate)
    data = emu.run((periods + 8) / scales.mesh_frequency_hz(omega))
    ao = AssetObserver(twin, ACCEL, list(emu.noise_std[:2]), **config_changes)
    names = ['time_s'] + list(geometry.MEASURED_CHANNELS)
    table = np.column_stack([data.time_s, data.channels])
    pulses = list(data.tach_s)[::-1]
    batch = 64
    in_kernels = [0.0]
    originals = {(module, name): getattr(module, name) for module, name in (
        (stepper_module, 'advance_serial'), (compiled_ekf, 'ekf_covariance'),
        (compiled_ekf, 'ekf_correct'), (compiled_run, 'filter_run'),
        (asset_observer_module, 'display_run'))}

    def clocked(kernel):
        def call(*args):
            t0 = time.perf_counter()
            try:
                return kernel(*args)
            finally:
                in_kernels[0] += time.perf_counter() - t0
        return call
    if split:
        for (module, name), kernel in originals.items():
            setattr(module, name, clocked(kernel))
    try:
        busy, timed, kernels = _feed(ao, data, names, table, pulses, batch, in_kernels)
    finally:
        for (module, name), kernel in originals.items():
            setattr(module, name, kernel)
    return busy / timed, rate, kernels / timed if split else math.nan


def _feed(ao, data, names, table, pulses, batch, in_kernels):
    """Feed the batches; return (CPU s, samples, kernel s) of those after the first 8 periods."""
    busy, timed, kernels = 0.0, 0, 0.0
    for start in range(0, data.time_s.size, batch):
        stop = min(start + batch, data.time_s.size)
        for i in range(start, stop, 16):
            while pulses and pulses[-1] <= data.time_s[i]:
                ao.tach(float(pulses.pop()))
            ao.joint_state(float(data.time_s[i]), data.shaft_angle_rad[i],
                           data.shaft_speed_rad_s[i], data.load_torque_n_m[i])
        t0, k0 = time.process_time(), in_kernels[0]
        ao.vibration(names, table[start:stop])
        if start >= 8 * 16:
            busy += time.process_time() - t0
            kernels += in_kernels[0] - k0
            timed += stop - start
    return busy, timed, kernels


def lane_steps_per_sample(steps_per_period, omega=2.3, periods=200):
    """
    Return the CPU s per sample of the unscented filter's lanes' steps alone.

    15 lanes of the twin at ``omega`` (``GearStepper`` without step maps, on the calling
    thread, as the filter's), 300 periods onto the attractor first, then ``periods`` periods in
    one call, timed by ``time.process_time``; per sample: steps_per_period / 16 steps of the 15
    lanes (16 samples per period).
    """
    lanes = GearStepper([pair(omega)[1]] * 15, steps_per_period, use_step_maps=False,
                        serial=True)
    lanes.advance(300 * steps_per_period)
    t0 = time.process_time()
    lanes.advance(periods * steps_per_period)
    return (time.process_time() - t0) / (periods * 16)


def cost_goal():
    """
    Print the observer's cost at time scale 1: two accelerometers at 16 samples per period.

    The load is the CPU time per sample x the samples per second at time scale 1 (16 x the
    mesh frequency at omega 2.3); with numba's default threads (as the node runs) and, for
    comparison, on one thread (the parallel regions of the stepper's kernels spin while they
    wait, which counts as CPU time).
    """
    threads = numba.get_num_threads()
    per_sample, rate, _ = observer_cpu_per_sample()
    load = per_sample * rate
    goal('cost_two_accel_16_per_period_time_scale_1',
         f'{100 * load:.0f} % of one core ({1e6 * per_sample:.1f} us of CPU per sample on '
         f'{threads} numba threads at {rate:.0f} samples/s, omega 2.3; {load / 0.25:.1f} x the '
         'target)', '<= 25 %', load <= 0.25)
    numba.set_num_threads(1)
    try:
        per_sample, rate, _ = observer_cpu_per_sample()
    finally:
        numba.set_num_threads(threads)
    print(f'compare cost on one numba thread: {1e6 * per_sample:.1f} us of CPU per sample, '
          f'{100 * per_sample * rate:.0f} % of one core at time scale 1 '
          f'({per_sample * rate / 0.25:.1f} x the target)', flush=True)
    per_sample, _, kernels = observer_cpu_per_sample(split=True)
    print(f'compare cost split ({DEFAULT_METHOD}): the compiled calls (the filter\'s runs of '
          f'samples, the published trajectory; their calls included) {1e6 * kernels:.1f} us of '
          f'the {1e6 * per_sample:.1f} us per sample; the rest is Python around them',
          flush=True)
    for steps in (32, 16):
        per_sample, rate, kernels = observer_cpu_per_sample(split=True, steps_per_period=steps)
        print(f'compare cost at {steps} steps per period (the default 128): '
              f'{1e6 * per_sample:.1f} us of CPU per sample, {100 * per_sample * rate:.0f} % of '
              f'one core ({1e6 * kernels:.1f} us in the compiled calls)', flush=True)
    budget = 0.25 / rate
    floors = {steps: lane_steps_per_sample(steps) for steps in (128, 16)}
    print(f'compare cost floor: the unscented filter\'s 15 lanes\' RK4 steps alone (one long '
          f'call, no per-call cost) {1e6 * floors[128]:.1f} us per sample at 128 steps per '
          f'period, {1e6 * floors[16]:.1f} us at 16; the goal\'s whole budget '
          f'{1e6 * budget:.1f} us per sample', flush=True)
    for steps in (128, 16):
        per_sample, rate, kernels = observer_cpu_per_sample(split=True, method='ekf',
                                                            steps_per_period=steps)
        print(f'compare cost of the extended filter at {steps} steps per period: '
              f'{1e6 * per_sample:.1f} us of CPU per sample, {100 * per_sample * rate:.0f} % of '
              f'one core ({1e6 * kernels:.1f} us in the compiled calls)', flush=True)


SECTIONS = ('tracking', 'mismatch', 'regime', 'ramp', 'cost', 'compare')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--only', nargs='+', choices=SECTIONS, default=SECTIONS,
                        help='run these sections only (default: all)')
    only = parser.parse_args(argv).only
    t_start = time.perf_counter()
    matched_periods, matched_warns = 0.0, []
    compare = {}
    if 'tracking' in only:
        matched_warns, matched_periods, compare = tracking_goals()
    if 'mismatch' in only:
        warns, periods = mismatch_goals()
        matched_warns += warns
        matched_periods += periods
    if 'tracking' in only or 'mismatch' in only:
        goal('matched_no_warn', f'{len(matched_warns)} WARN in {matched_periods:.0f} periods'
             + (f' ({"; ".join(matched_warns)})' if matched_warns else ''),
             f'0 in 10 min at time scale 1 ({PERIODS_10_MIN:.3g} periods)',
             not matched_warns and matched_periods >= PERIODS_10_MIN)
    if 'regime' in only:
        regime_goals()
    if 'ramp' in only:
        ramp_goal()
    if 'cost' in only:
        cost_goal()
    if 'compare' in only and compare:
        compare_filters(compare)
    print(f'bench_asset: {time.perf_counter() - t_start:.0f} s', flush=True)


def tracking_goals():
    """Print the z5 and backlash goals; return (matched runs' WARNs, periods, the runs)."""
    matched_periods, matched_warns = 0.0, []
    compare = {}
    for channels, label in ((ACCEL, 'accel'), (TE, 'te')):
        for omega in (3.0, 2.3, 2.52):
            asset, twin = pair(omega)
            rms, std = [], []
            for seed in NOISE_SEEDS:
                t0 = time.perf_counter()
                run = track(asset, twin, channels, 250, seed=seed)
                wall = time.perf_counter() - t0
                rms.append(run.z5_rms(200, 250))
                std.append(run.z5_std(200, 250))
                if label == 'te':
                    matched_periods += 250
                    if run.first_warn() is not None:
                        matched_warns.append(f'z5_te omega {omega} seed {seed} at period '
                                             f'{run.first_warn():.1f}')
                if seed == NOISE_SEEDS[0]:
                    compare[(label, omega)] = (run, wall)
            goal(f'z5_{label}_omega_{omega}', f'{_percents(rms)} on noise seeds '
                 f'{_seeds()} (own std {_percents(std)})', '<= 3 %', max(rms) <= 0.03)
    for (omega, warmup), (channels, label) in itertools.product(
            BACKLASH_POINTS, ((TE, 'te'), (ACCEL, 'accel'))):
        asset, twin = pair(omega)
        errs, sds = [], []
        name = f'backlash_{label}_1000_omega_{omega}'
        for seed in NOISE_SEEDS:
            run = track(asset, twin, channels, 1000, seed=seed, warmup_periods=warmup)
            errs.append(abs(run.run.estimate[-1, B_INDEX] / run.backlash[-1] - 1))
            sds.append(math.sqrt(run.run.cov_diag[-1, B_INDEX]) / run.backlash[-1])
            if label == 'te':
                matched_periods += 1000
                if run.first_warn() is not None:
                    matched_warns.append(f'{name} seed {seed} at period '
                                         f'{run.first_warn():.1f}')
        goal(name, f'{_percents(errs)} on noise seeds {_seeds()} (own std '
             f'{_percents(sds)})', '<= 2 %', max(errs) <= 0.02)
    asset, twin = pair(2.3)
    period_s = 2 * math.pi / (2.3 * geometry.seed_scales().omega_n_rad_s)
    drift = Profile.ramp(asset.backlash, 1.05 * asset.backlash, 5000 * period_s)
    run = track(asset, twin, TE, 5000, backlash_drift=drift)
    tail = (run.cycle - run.cycle[0]) >= 4000
    err = np.max(np.abs(run.run.estimate[tail, B_INDEX] / run.backlash[tail] - 1))
    goal('backlash_drift_5000', f'{100 * err:.2f} % (max over periods 4000-5000)', '<= 2 %',
         err <= 0.02)
    matched_periods += 5000
    if run.first_warn() is not None:
        matched_warns.append(f'backlash_drift_5000 at period {run.first_warn():.1f}')
    return matched_warns, matched_periods, compare


def _percents(values):
    """Return 'a / b / c %' of fractions."""
    return ' / '.join(f'{100 * v:.2f}' for v in values) + ' %'


def _seeds():
    """Return the noise seeds as 'a-b'."""
    return f'{NOISE_SEEDS[0]}-{NOISE_SEEDS[-1]}'


def compare_filters(compare):
    """Print the default filter against the other one (``METHODS``) on the same runs."""
    other, = (m for m in METHODS if m != DEFAULT_METHOD)
    for (label, omega), (run, wall) in sorted(compare.items()):
        asset, twin = pair(omega)
        t0 = time.perf_counter()
        alt = track(asset, twin, ACCEL if label == 'accel' else TE, 250, method=other)
        alt_wall = time.perf_counter() - t0
        for name, r, w in ((DEFAULT_METHOD, run, wall), (other, alt, alt_wall)):
            m = r.run.innovation.shape[1]
            b_err = abs(r.run.estimate[-1, B_INDEX] / r.backlash[-1] - 1)
            print(f'compare {name} {label} omega {omega}: z5 rms {100 * r.z5_rms(200, 250):.2f} '
                  f'%, backlash error {100 * b_err:.2f} %, mean NIS per channel '
                  f'{np.nanmean(r.run.nis) / m:.2f}, {1e3 * w / r.cycle.size:.2f} ms per '
                  'sample (emulator included)', flush=True)


if __name__ == '__main__':
    main()

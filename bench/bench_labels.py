"""
Regime labels against a long-run truth: the goals of the label procedure, one line each.

Run: ./run python bench/bench_labels.py            (reads the stored truth; a few minutes)
     ./run python bench/bench_labels.py --truth    (computes the truth first; ~4 min on 2 cores)

The truth (``label_truth.py``, stored in docs/results/label_truth/): every point of the default
901-point omega sweep continued 20 000 forcing periods from three starts (the static
equilibrium, the sweep's own start, and two seeded ``study.initial_conditions``), each chunk of
100 periods tested for a Poincare period; trajectories non-periodic at the end are followed
2000 periods more with the tangent system (lambda_1, 0-1 test). ``--truth`` also spot-checks a
sample of the end states with an independent integrator (test/reference_model.py: scipy's
DOP853 with located kinks, no code shared with the kernel) and stores that comparison.

Goals (the issue's):
- sweep: labels confidently wrong (confidence >= 0.7) against the truth of start 0, <= 1 % of
  the 901 points; undecided points are labelled 'undecided' (not counted wrong, counted);
- ics: ``point --omega 2.74 --ics 12`` finds period-1 10/12 and period-3 2/12 (or reports the
  others unsettled);
- stderr: the reported lambda_1 standard error (median over the runs) within 20 % of the spread
  of independent runs on the chaotic attractor (RUN_LENGTHS: 200 runs of 2000 periods and 200
  of 8000) at omega 2.3, 2.52, 2.57;
- reliability: per confidence bin (0.1 wide, bins with >= MIN_BIN labels), the observed
  accuracy within 0.1 of the bin's mean confidence.
"""

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import label_truth  # noqa: E402

from gear_twin.core.analysis import detect_period  # noqa: E402
from gear_twin.core.lyapunov import block_exponents  # noqa: E402
from gear_twin.core.presets import preset  # noqa: E402
from gear_twin.core.study import (CONVERGED, StudySettings, analyse_attractors,  # noqa: E402
                                  analyse_points, initial_conditions, sweep)

TRUTH = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'docs', 'results',
                     'label_truth', 'omega901_3starts_20000periods.npz')
CONFIDENT = 0.7
RUN_LENGTHS = ((2000, 200), (8000, 200))
"""(periods, starts) of the independent runs whose spread the standard errors are checked on.
200 starts: the spread of n runs is known to about 1 / sqrt(2 (n - 1)), 5 %, well inside the
goal's 20 % (48 starts, +- 10 % nominal, read 0.0020 and 0.0026 in two samples at omega 2.3)."""
SE_OMEGAS = (2.3, 2.52, 2.57)
MIN_BIN = 10
CHAOS_RUN_LLE = 0.05
"""An independent run counts as on the chaotic attractor above this lambda_1 (0.12-0.15 there)."""
CHAOS_LLE = 0.01
"""A trajectory non-periodic after the truth's 20 000 periods is chaotic above this lambda_1."""


def goal(name, measured, target, met):
    print(f'goal {name}: {measured} (target {target}): {"met" if met else "not met"}')


def truth_labels(truth):
    """Return per point of start 0: ('periodic', n) or ('chaotic', None) or ('other', None)."""
    last = truth['chunk_period'][-1, :, 0]
    lle = truth['lle'][:, 0]
    return [('periodic', int(n)) if n else
            ('chaotic', None) if lle[i] > CHAOS_LLE else ('other', None)
            for i, n in enumerate(last)]


def right(result, label):
    """Return True / False for a decided label against the truth, None for 'undecided'."""
    kind, period = label
    if result.regime == 'undecided':
        return None
    if result.regime == 'periodic':
        return kind == 'periodic' and result.period == period
    if result.regime in ('chaotic', 'intermittent'):
        return kind == 'chaotic'
    return kind == 'other'          # quasi-periodic


def spot_check(truth, n=8):
    """Follow n end states 200 periods with the reference integrator; return the comparison."""
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test'))
    import reference_model
    labels = truth_labels(truth)
    per = [i for i, (k, _) in enumerate(labels) if k == 'periodic']
    cha = [i for i, (k, _) in enumerate(labels) if k == 'chaotic']
    rng = np.random.default_rng(1)
    periods = sorted({labels[i][1] for i in per})[:n // 2]      # one point of each period
    picks = sorted([int(rng.choice([i for i in per if labels[i][1] == k])) for k in periods]
                   + rng.choice(cha, n - len(periods), replace=False).tolist())
    rows = []
    for i in picks:
        p = preset().with_changes(omega=float(truth['omega'][i]))
        T = 2 * np.pi / p.omega
        # 16 samples per period for the z5 extent (the period test's unit), every 16th the
        # section at phase 0.
        z = reference_model.solve(p, truth['final_state'][:, i, 0],
                                  T * np.arange(1, 200 * 16 + 1) / 16, rtol=1e-10, atol=1e-12)
        section = z[15::16, 4:6]
        found = detect_period(section, float(np.ptp(z[:, 4])))
        rows.append({'omega': float(p.omega), 'truth': labels[i][0], 'truth_period': labels[i][1],
                     'reference_period': found,
                     'reference_section_z5_spread': float(np.ptp(section[:, 0])),
                     'agree': (found == labels[i][1]) if labels[i][0] == 'periodic'
                     else found is None})
    return rows


def compute_truth():
    t0 = time.perf_counter()
    summary = label_truth.compute(TRUTH)
    truth = np.load(TRUTH)
    rows = spot_check(truth)
    summary['reference_spot_check'] = rows
    summary['seconds_with_spot_check'] = round(time.perf_counter() - t0, 1)
    with open(TRUTH.replace('.npz', '.json'), 'w') as f:
        json.dump(summary, f, indent=1)
    print(json.dumps(summary, indent=1))


def score_sweep(truth):
    values = truth['omega']
    # Warm-up: the default settings on every 90th point reach every compiled function the
    # timed sweep calls (a 20-period record left the 0-1 test's out, timing their first calls).
    sweep(preset(), 'omega', values[::90])
    t0 = time.perf_counter()
    res = sweep(preset(), 'omega', values)
    wall = time.perf_counter() - t0
    labels = truth_labels(truth)
    verdict = [right(r, lab) for r, lab in zip(res, labels)]
    conf = np.array([r.confidence for r in res])
    wrong = np.array([v is False for v in verdict])
    undecided = np.array([v is None for v in verdict])
    confident_wrong = wrong & (conf >= CONFIDENT)
    n = len(res)
    print(f'sweep: {n} points in {wall:.2f} s; regimes '
          f'{ {k: sum(r.regime == k for r in res) for k in sorted({r.regime for r in res})} }; '
          f'wrong {wrong.sum()} (confidently {confident_wrong.sum()}), undecided '
          f'{undecided.sum()} (max confidence '
          f'{conf[undecided].max() if undecided.any() else float("nan"):.2f})')
    for i in np.flatnonzero(wrong):
        print(f'  wrong: omega {values[i]:.3f}: {res[i].regime} {res[i].period} '
              f'conf {conf[i]:.2f} vs truth {labels[i]}: {res[i].reason[:120]}')
    goal('sweep confidently wrong', f'{confident_wrong.sum()}/{n} = '
         f'{confident_wrong.mean():.1%}', '<= 1 %', confident_wrong.mean() <= 0.01)
    goal('sweep undecided labelled as such', f'{undecided.sum()} undecided, max confidence '
         f'{conf[undecided].max() if undecided.any() else 0:.2f}', 'all < 0.7',
         not (conf[undecided] >= CONFIDENT).any())
    goal('sweep wall time', f'{wall:.2f} s', '<= 4 s on 2 threads', wall <= 4.0)
    return res, verdict, conf


def reliability(verdict, conf):
    decided = np.array([v is not None for v in verdict])
    ok = np.array([bool(v) for v in verdict])
    edges = np.linspace(0.0, 1.0, 11)
    print('reliability (decided labels; undecided make no claim):')
    print('  bin        labels  mean conf  accuracy')
    worst, met = 0.0, True
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = decided & (conf >= lo) & ((conf < hi) | ((hi == 1.0) & (conf <= hi)))
        if not sel.any():
            continue
        acc, mean = ok[sel].mean(), conf[sel].mean()
        flag = ''
        if sel.sum() >= MIN_BIN:
            worst = max(worst, abs(acc - mean))
            met &= abs(acc - mean) <= 0.1
        else:
            flag = f'  (< {MIN_BIN} labels: not scored)'
        print(f'  {lo:.1f}-{hi:.1f}  {sel.sum():7d}  {mean:9.2f}  {acc:8.2f}{flag}')
    goal('reliability', f'largest |accuracy - confidence| {worst:.2f}', '<= 0.1 per bin', met)


def score_ics():
    p = preset().with_changes(omega=2.74)
    settings = StudySettings(samples_per_period=64,
                             max_record_periods=CONVERGED.max_record_periods)
    (atts,) = analyse_attractors([p], 12, settings)
    found = {(a.regime, a.period): len(a.starts) for a in atts}
    text = ', '.join(f'{r} {n}: {k}/12' for (r, n), k in found.items())
    text += f', unsettled {len(atts.unsettled)}/12'
    p1, p3 = found.get(('periodic', 1), 0), found.get(('periodic', 3), 0)
    met = p3 == 2 and p1 + len(atts.unsettled) == 10 and len(found) == 2 - (p1 == 0)
    goal('ics 2.74', text, 'periodic 1: 10/12, periodic 3: 2/12 (or the rest unsettled)', met)


def score_stderr():
    worst, met = 0.0, True
    for periods, runs in RUN_LENGTHS:
        for w in SE_OMEGAS:
            p = preset().with_changes(omega=w)
            settings = StudySettings(record_periods=periods, continuation_periods=0)
            res = analyse_points([p] * runs, settings, state=initial_conditions(p, runs, seed=7))
            # The runs on the chaotic attractor (others land on coexisting attractors: period
            # 3, or a non-periodic one with lambda_1 ~ 0 at 2.52; or end a transient inside).
            res = [r for r in res if r.regime == 'chaotic' and r.lle > CHAOS_RUN_LLE]
            lle = np.array([r.lle for r in res])
            spread = lle.std(ddof=1)
            se = np.median([r.lle_stderr for r in res])
            T = 2 * np.pi / w
            old = np.median([block_exponents(r.local_lle * T, T, 20).stderr[0] for r in res])
            ratio = se / spread
            worst = max(worst, abs(ratio - 1))
            met &= abs(ratio - 1) <= 0.2
            print(f'  omega {w}: {len(res)} of {runs} runs chaotic, {periods} periods each, '
                  f'lambda_1 {lle.mean():.5f}, spread {spread:.3g} '
                  f'(+- {spread / np.sqrt(2 * (len(res) - 1)):.1g}); reported stderr {se:.3g} '
                  f'(ratio {ratio:.2f}); 20-period blocks {old:.3g} (ratio {old / spread:.2f})')
    goal('stderr vs independent runs', f'largest |stderr / spread - 1| {worst:.2f}', '<= 0.2',
         met)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--truth', action='store_true', help='compute the truth first')
    args = ap.parse_args()
    if args.truth:
        compute_truth()
    truth = np.load(TRUTH)
    t0 = time.perf_counter()
    _, verdict, conf = score_sweep(truth)
    reliability(verdict, conf)
    score_ics()
    score_stderr()
    print(f'bench_labels: {time.perf_counter() - t0:.0f} s')


if __name__ == '__main__':
    main()

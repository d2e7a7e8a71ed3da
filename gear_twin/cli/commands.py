"""
The offline subcommands of ``gear-twin``: the source's study, calibration, replay and repair.

Subcommands: the study (point, sweep, map), calibration, reproduction, re-analysis (replay)
and repair (reindex) of recordings; the ROS executables are listed for ``--help`` and run by
``gear_twin.cli.main`` before this module is imported.

Parse and dispatch only: the work is done by ``gear_twin.offline`` (study outputs, campaigns,
re-analysis) and ``gear_twin.io``. Bad arguments give one line on stderr and exit status 2,
never a traceback.
"""

import argparse
import json
import math
import os
import sys

from ..core import streams
from ..core.calibration import HYPOTHESES, SPACES
from ..core.presets import PRESET_NAMES, preset
from ..core.stepper import DEFAULT_STEPS_PER_PERIOD
from ..core.study import (CONVERGED, SWEEP_MODES, StudySettings, analyse_attractors,
                          analyse_points, sweep, sweep_values)
from ..nodes.runtime import EXECUTABLES


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f'{self.prog}: error: {message}\n')


def _finite(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'must be finite: {text!r}')
    return value


def _add_study_options(p):
    p.add_argument('--preset', default='seed',
                   help=f'parameter preset ({", ".join(PRESET_NAMES)})')
    p.add_argument('--transient', type=int, default=StudySettings().transient_periods,
                   help='the most forcing periods settling may take (unsettled after that)')
    p.add_argument('--periods', type=int, default=200, help='forcing periods recorded')
    p.add_argument('--max-periods', type=int, default=None,
                   help='exponents keep accumulating until lambda_1 has a 1%% standard error '
                        'or this many periods (point default: '
                        f'{CONVERGED.max_record_periods}; sweep default: --periods)')
    p.add_argument('--steps-per-period', type=int, default=DEFAULT_STEPS_PER_PERIOD,
                   help='RK4 steps per period')
    p.add_argument('--bearing-clearances', action='store_true',
                   help='switch the bearing clearance dead zones on')
    p.add_argument('--out', default=None, help='output directory for data and figures')
    p.add_argument('--json', action='store_true', help='print a machine-readable summary')


def _add_distributed_options(p, default_local):
    p.add_argument('--scheduler', default=None, metavar='ADDRESS',
                   help='dask scheduler address (default: a LocalCluster'
                        + ('' if default_local else ' with --workers') + ')')
    p.add_argument('--workers', type=int, default=None,
                   help='LocalCluster worker processes (default: one per CPU)')


def _point_parser(sub):
    pt = sub.add_parser('point', help='analyse one (omega, backlash) point: regime, LLE, figure')
    pt.add_argument('--omega', type=_finite, default=None, help='nondimensional mesh frequency')
    pt.add_argument('--backlash', type=_finite, default=None,
                    help='half backlash b (units of b_c)')
    pt.add_argument('--ics', type=int, default=1, metavar='N',
                    help='initial conditions (seeded): report every attractor found')
    _add_study_options(pt)


def _sweep_parser(sub):
    sw = sub.add_parser('sweep', help='bifurcation diagram and LLE spectrum over a parameter')
    sw.add_argument('parameter', choices=('omega', 'backlash'))
    sw.add_argument('start', type=_finite)
    sw.add_argument('stop', type=_finite)
    sw.add_argument('--points', type=int, default=901)
    sw.add_argument('--omega', type=_finite, default=None, help='fixed omega (backlash sweeps)')
    sw.add_argument('--backlash', type=_finite, default=None, help='fixed b (omega sweeps)')
    sw.add_argument('--mode', choices=SWEEP_MODES, default='fresh',
                    help='fresh initial conditions, or continuation up/down')
    sw.add_argument('--no-progress', action='store_true', help='no progress bar')
    sw.add_argument('--ics', type=int, default=1, metavar='N',
                    help='initial conditions per point (seeded, fresh mode): every branch')
    sw.add_argument('--rerun', default=None, metavar='OUT.rrd',
                    help='also export the sweep to Rerun')
    _add_distributed_options(sw, default_local=False)
    _add_study_options(sw)


ENVELOPE_OUT = os.path.join('out', 'envelope')
"""Where ``gear-twin envelope`` writes without ``--out``."""


def _envelope_parser(sub):
    ep = sub.add_parser('envelope', help='shaft-speed bands to avoid at one backlash and load: '
                                         'chaos, intermittency, tori, coexisting attractors')
    ep.add_argument('--backlash', type=_finite, default=None,
                    help="half backlash b (units of b_c; default: the preset's)")
    ep.add_argument('--load-torque-n-m', type=_finite, default=None,
                    help="driving-shaft load torque, N m (sets f_m; default: the preset's f_m)")
    ep.add_argument('--omega', type=_finite, nargs=2, default=(2.2, 3.1), metavar=('LO', 'HI'))
    ep.add_argument('--points', type=int, default=901, help='omega cells')
    ep.add_argument('--ics', type=int, default=4, metavar='N',
                    help='initial conditions per cell (seeded): coexisting attractors, basins')
    ep.add_argument('--seed', type=int, default=0, help='seed of the initial conditions')
    ep.add_argument('--chunk', type=int, default=64, help='cells per dask task')
    ep.add_argument('--no-progress', action='store_true', help='no progress bar')
    _add_distributed_options(ep, default_local=True)
    _add_study_options(ep)
    ep.set_defaults(out=ENVELOPE_OUT)


MAP_OUT = os.path.join('out', 'map')
"""Where ``gear-twin map`` writes without ``--out``."""


def _map_parser(sub):
    mp = sub.add_parser('map', help='2-D regime map over (omega, backlash) on a dask cluster')
    mp.add_argument('--omega', type=_finite, nargs=2, default=(2.2, 3.1), metavar=('LO', 'HI'))
    mp.add_argument('--backlash', type=_finite, nargs=2, default=(0.04, 1.2),
                    metavar=('LO', 'HI'), help='log-spaced')
    mp.add_argument('--points', type=int, nargs=2, default=(46, 41), metavar=('N_OMEGA', 'N_B'),
                    help='resolution: grid points along omega and backlash')
    mp.add_argument('--ics', type=int, default=1, metavar='N',
                    help='initial conditions per cell (seeded; the first is the static '
                         'equilibrium): every attractor found, coexistence marked')
    mp.add_argument('--seed', type=int, default=0, help='seed of the initial conditions')
    mp.add_argument('--samples-per-period', type=int, default=16,
                    help='z5 samples per forcing period for the contact fractions (must divide '
                         '--steps-per-period)')
    mp.add_argument('--chunk', type=int, default=64, help='cells per dask task')
    mp.add_argument('--project-workers', type=int, nargs='+', default=None, metavar='W',
                    help='cluster sizes for the projected runtime (default: 2 8 32 128)')
    mp.add_argument('--no-progress', action='store_true', help='no progress bar')
    _add_distributed_options(mp, default_local=True)
    _add_study_options(mp)
    mp.set_defaults(out=MAP_OUT)


def _calibrate_parser(sub):
    cal = sub.add_parser('calibrate', help="search the source's omitted constants against its "
                                           'published tables')
    cal.add_argument('--hypothesis', nargs='+', default=list(HYPOTHESES), choices=HYPOTHESES)
    cal.add_argument('--space', nargs='+', default=['grid', 'sobol'], choices=SPACES,
                     help='candidate sets: a coarse grid and/or a wider Sobol sample')
    cal.add_argument('--results', default='out/calibration/results.jsonl',
                     help='JSON-lines results file (resumed if it exists)')
    cal.add_argument('--chunk', type=int, default=2, help='candidates per task')
    cal.add_argument('--limit', type=int, default=None, help='evaluate at most N new candidates')
    cal.add_argument('--top', type=int, default=5, help='candidates listed per hypothesis')
    cal.add_argument('--rescore', type=int, default=0, metavar='K',
                     help='re-run the best K of each hypothesis with the full 1000 + 200 '
                          'periods into RESULTS with suffix .rescored.jsonl')
    cal.add_argument('--robust-top', type=int, default=0, metavar='K',
                     help='two stages: after the (single-branch) search, score the best K of '
                          'each hypothesis robustly (--nudges ...) into RESULTS with suffix '
                          '.robust.jsonl and rank those')
    cal.add_argument('--robust', action='store_true',
                     help='robust score: nudged copies x branches (fresh, seeded starts, up, '
                          'down), ranked by mean - 2 standard errors with tiers of ties')
    cal.add_argument('--nudges', type=int, default=4, help='robust: nudged copies')
    cal.add_argument('--nudge-size', type=float, default=1e-3,
                     help='robust: relative nudge half-width (1e-3 = 0.1 %%)')
    cal.add_argument('--initial-conditions', type=int, default=2,
                     help='robust: seeded starts besides the static equilibrium')
    cal.add_argument('--refine-tier1', type=int, default=0, metavar='N',
                     help='with --robust: score tier 1 of the robust ranking again with N new '
                          'nudges each (seed + 1, its other settings kept) into RESULTS with '
                          'suffix .tier1-nN.jsonl and rank those')
    cal.add_argument('--screen', default=None, metavar='SCREEN.jsonl',
                     help='with --robust: compare the robust scores with this single-branch '
                          "screen's (rank correlation per hypothesis; where the screen ranked "
                          'each robust best and the tier-1 candidates)')
    cal.add_argument('--verdict', default=None, metavar='OUT.md',
                     help='with robust scores: write the best of each hypothesis, its constants '
                          'and regime sequences beside the published ones, and where the '
                          'published boundaries appear in all sequences, as markdown')
    cal.add_argument('--no-progress', action='store_true', help='no progress bar')
    cal.add_argument('--json', action='store_true', help='print the ranking as JSON')
    _add_distributed_options(cal, default_local=True)


def _reproduce_parser(sub):
    rep = sub.add_parser('reproduce', help="the source's whole study, published vs gear_twin, "
                                           'into one folder')
    rep.add_argument('--out', default='out/reproduction', help='output folder')
    rep.add_argument('--preset', default='seed',
                     help=f'parameter preset ({", ".join(PRESET_NAMES)})')
    rep.add_argument('--map-points', type=int, nargs=2, default=(46, 41),
                     metavar=('N_OMEGA', 'N_B'))
    rep.add_argument('--map-ics', type=int, default=1, metavar='N',
                     help='seeded starts per map cell (every attractor found, coexistence '
                          'marked; see `gear-twin map --ics`)')
    _add_distributed_options(rep, default_local=True)


def _replay_parser(sub):
    rp = sub.add_parser('replay', help='re-analyse a recording (.mcap or rosbag2 directory)')
    rp.add_argument('log', help='bare .mcap file or rosbag2 directory')
    rp.add_argument('--window-periods', type=int, default=64)
    rp.add_argument('--hop-periods', type=int, default=16)
    rp.add_argument('--hysteresis-windows', type=int, default=2)
    rp.add_argument('--remap', nargs='*', default=[], metavar='FROM:=TO',
                    help='topic remapping, e.g. /plant/state:=/gear/state')
    rp.add_argument('--csv', default=None, help='write the timeline as CSV')
    rp.add_argument('--out-json', default=None, help='write the timeline as JSON')
    rp.add_argument('--json', action='store_true', help='print the timeline as JSON')
    rp.add_argument('--rerun', default=None, metavar='OUT.rrd', help='export to Rerun')


def _reindex_parser(sub):
    ri = sub.add_parser('reindex', help='rewrite a damaged recording (e.g. cut by kill -9) with '
                                        'summary, index and metadata.yaml, like ros2 bag reindex')
    ri.add_argument('log', help='bare .mcap file or rosbag2 directory (replaced)')
    ri.add_argument('--output', default=None,
                    help='write the repaired log here (same layout) and leave LOG as it is')


def build_parser():
    """Return the ``gear-twin`` argument parser (the ROS subcommands are listed for --help)."""
    parser = _Parser(prog='gear-twin', description='the twin of a spur-gear pair: the source\'s '
                     'study, calibration, replay of recordings, and the ROS executables')
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    for add in (_point_parser, _sweep_parser, _map_parser, _envelope_parser, _calibrate_parser,
                _reproduce_parser, _replay_parser, _reindex_parser):
        add(sub)
    for name, (_, text) in EXECUTABLES.items():
        sub.add_parser(name, help=f'{text}; every further argument goes to it')
    return parser


def _base_params(args):
    base = preset(args.preset)
    changes = {'bearing_clearances': bool(args.bearing_clearances)}
    if args.omega is not None:
        changes['omega'] = args.omega
    if args.backlash is not None:
        changes['backlash'] = args.backlash
    return base.with_changes(**changes)


def _settings(args, samples_per_period=1, max_periods=None):
    chosen = getattr(args, 'max_periods', None)
    limit = chosen if chosen is not None else max_periods
    return StudySettings(transient_periods=args.transient, record_periods=args.periods,
                         steps_per_period=args.steps_per_period,
                         samples_per_period=samples_per_period,
                         max_record_periods=max(limit, args.periods) if limit else None)


def _out_dir(args):
    if args.out:
        os.makedirs(args.out, exist_ok=True)
    return args.out


def _progress(args, total, unit, desc):
    if args.no_progress:
        return None
    from tqdm import tqdm
    return tqdm(total=total, unit=unit, desc=desc, file=sys.stderr)


def run_point(args):
    params = _base_params(args)
    settings = _settings(args, samples_per_period=64,
                         max_periods=CONVERGED.max_record_periods)
    attractors = None
    if args.ics > 1:
        (attractors,) = analyse_attractors([params], args.ics, settings)
        res = attractors[0].example if attractors else None
        if res is None:
            (res,) = analyse_points([params], settings)
    else:
        (res,) = analyse_points([params], settings)
    out = _out_dir(args)
    if out:
        from ..offline.outputs import point_files
        point_files(out, res, settings.samples_per_period)
    summary = res.summary()
    if args.json:
        out = {k: summary[k] for k in ('omega', 'backlash', 'regime', 'period', 'lle',
                                       'lle_stderr', 'lle2', 'lle2_stderr', 'settled')}
        if attractors is not None:
            out['attractors'] = [a.summary() for a in attractors]
            out.update(attractors.summary())
        print(json.dumps(out))
    else:
        print(f'omega = {res.omega:g}, backlash = {res.backlash:g}: {res.regime}'
              f'{f" (period {res.period})" if res.period else ""}, lambda1 = {res.lle:.5f}, '
              f'lambda2 = {res.lle2:.5f}, lambda_mesh = {res.lle_mesh:.5f}, '
              f'confidence {res.confidence:.2f}\n  {res.reason}')
        for a in attractors or []:
            print(f'  attractor: basin {a.basin_fraction:.2f}, {a.regime}'
                  f'{f" (period {a.period})" if a.period else ""}, '
                  f'lambda1 = {a.lle:.5f} +- {a.lle_stderr:.1g}')
        for i, why in (attractors.unsettled if attractors is not None else []):
            print(f'  unsettled: start {i}: {why}')
        if attractors is not None:
            print(f'  {len(attractors.unsettled)} of {attractors.starts} starts unsettled')
    return 0


def run_sweep(args):
    values = sweep_values(args.parameter, args.start, args.stop, args.points)
    base = _base_params(args)
    settings = _settings(args)
    total = (settings.transient_periods + settings.record_periods) * (
        1 if args.mode == 'fresh' else len(values))
    bar = _progress(args, total, 'period', f'sweep {args.parameter}')
    try:
        branches = None
        if args.ics > 1:
            if args.mode != 'fresh' or args.scheduler or args.workers:
                raise ValueError('--ics N runs locally in --mode fresh')
            params = [base.with_changes(**{args.parameter: float(v)}) for v in values]
            found = analyse_attractors(params, args.ics, settings,
                                       progress=bar.update if bar else None)
            # A point whose every start stayed unsettled shows start 0's result.
            firsts = analyse_points([p for p, atts in zip(params, found) if not atts],
                                    settings) if not all(found) else []
            results = [atts[0].example if atts else firsts.pop(0) for atts in found]
            branches = [[a.example for a in atts[1:]] for atts in found]
        elif args.scheduler or args.workers:
            if args.mode != 'fresh':
                raise ValueError('continuation sweeps are sequential: use --mode fresh with '
                                 '--scheduler or --workers')
            from ..offline.distributed import distributed_sweep
            results = distributed_sweep(base, args.parameter, values, settings, args.scheduler,
                                        args.workers,
                                        progress=(lambda f: bar.update(f * bar.total))
                                        if bar else None)
        else:
            results = sweep(base, args.parameter, values, settings, args.mode,
                            progress=bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    out = _out_dir(args)
    if out:
        from ..offline.outputs import sweep_files
        sweep_files(out, args.parameter, values, results, branches)
    if args.rerun:
        from ..io.rerun_log import log_sweep
        log_sweep(args.parameter, values, results, args.rerun)
    if args.json:
        rows = [{'parameter': float(v), 'regime': r.regime, 'period': r.period, 'lle': r.lle,
                 'lle_stderr': r.lle_stderr} for v, r in zip(values, results)]
        if branches is not None:
            for row, atts in zip(rows, found):
                row['attractors'] = [a.summary() for a in atts]
                row.update(atts.summary())
        print(json.dumps(rows))
    else:
        for v, r in zip(values, results):
            print(f'{args.parameter} = {v:.6g}: {r.regime}'
                  f'{f" (period {r.period})" if r.period else ""}, lambda1 = {r.lle:.5f}')
    return 0


def run_map(args):
    import numpy as np
    from ..core.published import STUDIES
    from ..offline import regime_map
    base = preset(args.preset).with_changes(bearing_clearances=bool(args.bearing_clearances))
    for lo, hi, name in ((*args.omega, 'omega'), (*args.backlash, 'backlash')):
        sweep_values(name, lo, hi, 2)
    if min(args.points) < 2:
        raise ValueError('--points must be >= 2 in both directions')
    if args.backlash[0] <= 0:
        raise ValueError('--backlash range must be > 0 (log-spaced)')
    if args.ics < 1 or args.chunk < 1:
        raise ValueError('--ics and --chunk must be >= 1')
    project = tuple(args.project_workers or regime_map.PROJECT_WORKERS)
    if min(project) < 1:
        raise ValueError('--project-workers must be >= 1')
    if args.samples_per_period < 1 or args.steps_per_period % args.samples_per_period:
        raise ValueError('--samples-per-period must be >= 1 and divide --steps-per-period')
    settings = _settings(args, samples_per_period=args.samples_per_period)
    omegas = np.linspace(*args.omega, args.points[0])
    backlashes = np.geomspace(*args.backlash, args.points[1])
    bar = _progress(args, omegas.size * backlashes.size, 'cell', 'regime map')
    try:
        rmap = regime_map.compute_map(base, omegas, backlashes, settings, args.scheduler,
                                      args.workers, chunk=args.chunk,
                                      progress=bar.update if bar else None, ics=args.ics,
                                      seed=args.seed)
    finally:
        if bar:
            bar.close()
    out = _out_dir(args)
    summary = regime_map.write_map(out, rmap, STUDIES, project)
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f'regime map {rmap.codes.shape[1]} x {rmap.codes.shape[0]} ({rmap.ics} starts per '
          f'cell; {summary["cells_with_coexistence"]} cells with coexisting attractors; '
          f'contact {summary["contact_counts"]}) written to {out}/regime_map.'
          '{npz,csv,json,png,rrd}')
    print(regime_map.format_timing(summary))
    return 0


def run_envelope(args):
    import numpy as np
    from ..core.geometry import mean_force_from_torque, seed_design, seed_scales
    from ..offline.envelope import compute_envelope, format_table, write_envelope
    base = preset(args.preset).with_changes(bearing_clearances=bool(args.bearing_clearances))
    if args.backlash is not None:
        base = base.with_changes(backlash=args.backlash)
    if args.load_torque_n_m is not None:
        design = seed_design()
        base = base.with_changes(f_m=float(mean_force_from_torque(
            args.load_torque_n_m, design, seed_scales(design, base.k33))))
    sweep_values('omega', *args.omega, 2)
    if args.points < 2 or args.ics < 1 or args.chunk < 1:
        raise ValueError('--points must be >= 2, --ics and --chunk >= 1')
    omegas = np.linspace(*args.omega, args.points)
    bar = _progress(args, omegas.size, 'cell', 'envelope')
    try:
        envelope = compute_envelope(base, omegas, _settings(args), ics=args.ics, seed=args.seed,
                                    scheduler=args.scheduler, workers=args.workers,
                                    chunk=args.chunk, progress=bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    write_envelope(_out_dir(args), envelope)
    if args.json:
        print(json.dumps({'backlash': envelope.backlash, 'f_m': envelope.f_m,
                          'bands': [vars(b) for b in envelope.bands]}))
    else:
        print(format_table(envelope))
        print(f'written to {args.out}/envelope.{{csv,json,png}}')
    return 0


def run_calibrate(args):
    from ..core.calibration import Robustness, search_space
    from ..offline import campaign
    if args.refine_tier1 and not args.robust:
        raise ValueError('--refine-tier1 refines robust results: give it with --robust')
    if args.screen and not args.robust:
        raise ValueError('--screen compares robust scores with a screen: give it with --robust')
    if args.robust_top and (args.robust or args.rescore):
        raise ValueError('--robust-top is the second stage of a single-branch search: '
                         'give it without --robust and --rescore')
    robust = Robustness(args.nudges, args.nudge_size, args.initial_conditions) \
        if args.robust else None
    os.makedirs(os.path.dirname(os.path.abspath(args.results)), exist_ok=True)
    total = sum(len(search_space(h, sp)) for h in args.hypothesis for sp in args.space)
    bar = _progress(args, total, 'candidate', 'calibrate')
    if bar:
        bar.update(len({r['key'] for r in campaign.load(args.results)}))
    try:
        records = campaign.run(args.hypothesis, args.results, args.scheduler, args.workers,
                               args.chunk, progress=bar.update if bar else None,
                               limit=args.limit, spaces=args.space, robustness=robust)
    finally:
        if bar:
            bar.close()
    if args.rescore:
        records, path = campaign.rescore(records, args.hypothesis, args.rescore, args.results,
                                         args.scheduler, args.workers, robust)
        print(f'rescored with the full settings: {path}')
    if args.robust_top:
        from ..core.calibration import SEARCH_SETTINGS
        records, path = campaign.rescore(
            records, args.hypothesis, args.robust_top, args.results, args.scheduler,
            args.workers, Robustness(args.nudges, args.nudge_size, args.initial_conditions),
            settings=SEARCH_SETTINGS, suffix='.robust')
        print(f'the best {args.robust_top} per hypothesis scored robustly: {path}')
    if args.refine_tier1:
        records, path = campaign.refine_tier1(records, args.results, args.refine_tier1,
                                              args.scheduler, args.workers)
        print(f'tier 1 scored again with {args.refine_tier1} nudges each: {path}')
    ranking = {h: campaign.ranking(records, h)[:args.top] for h in args.hypothesis}
    if args.json:
        keys = ('key', 'score', 'score_stderr', 'score_q25', 'score_q75', 'tier', 'tier_size',
                'branch_scores', 's_samples', 's_grid', 'boundary_distance')
        print(json.dumps({h: [{k: r[k] for k in keys if k in r} for r in rs]
                          for h, rs in ranking.items()}))
        return 0
    rejected = sum(1 for r in records if r.get('rejected'))
    shown = path if args.rescore or args.robust_top or args.refine_tier1 else args.results
    print(f'{len(records)} candidates in {shown} ({rejected} rejected as implausible)')
    for h, rs in ranking.items():
        print(f'hypothesis {h}: best {len(rs)}')
        for r in rs:
            if 'score_stderr' in r:
                print(f"  {r['score']:.3f} +- {r['score_stderr']:.3f}  IQR "
                      f"{r['score_q25']:.3f}-{r['score_q75']:.3f}  tier {r['tier']} "
                      f"({r['tier_size']})  {r['key']}")
            else:
                print(f"  {r['score']:.3f}  samples {r['s_samples']:.2f}  grid "
                      f"{r['s_grid']:.2f}  boundaries {r['boundary_distance']:.2f}  {r['key']}")
    if args.verdict:
        scored = [r for r in records if 'score_stderr' in r]
        if not scored:
            raise ValueError('--verdict needs robust scores (--robust or --robust-top)')
        with open(args.verdict, 'w') as f:
            f.write(campaign.verdict_markdown(scored, args.hypothesis) + '\n\n'
                    + campaign.boundaries_markdown(campaign.published_boundaries(scored))
                    + '\n')
        print(f'verdict tables written to {args.verdict}')
    if args.screen:
        print(f'against the single-branch screen {args.screen}:')
        rows = campaign.screen_agreement(campaign.load(args.screen), records, args.hypothesis)
        for h, row in rows.items():
            rho = 'n/a' if row['spearman'] is None else f"{row['spearman']:.2f}"
            print(f"  {h}: {row['n']} candidates, rank correlation {rho}; robust best at "
                  f"screen rank {row['best_screen_rank']}; {row['tier1']} in tier 1"
                  + (f", screen ranks up to {row['tier1_worst_screen_rank']}"
                     if row['tier1'] else ''))
    overall = campaign.ranking([r for r in records if 'score_stderr' in r])
    if overall:
        from ..core.calibration import robust_winner
        first = [r['key'] for r in overall if r['tier'] == 1]
        winner = robust_winner(overall)
        print(f"all hypotheses, robust: tier 1 holds {len(first)} ({', '.join(first)}); "
              + (f"robust winner {winner['key']}" if winner else 'no robust winner'))
    return 0


def run_reproduce(args):
    from ..offline.reproduce import run
    if min(args.map_points) < 2:
        raise ValueError('--map-points must be >= 2 in both directions')
    if args.map_ics < 1:
        raise ValueError('--map-ics must be >= 1')
    preset(args.preset)
    text = run(args.out, args.preset, map_points=tuple(args.map_points), map_ics=args.map_ics,
               scheduler=args.scheduler, workers=args.workers,
               log=lambda m: print(m, file=sys.stderr, flush=True))
    print(text)
    return 0


def run_replay(args):
    from ..io.bag.losses import describe_counts, recorder_counts
    from ..offline.reanalyse import format_table, replay, write_outputs
    remap = dict(map(streams.remap_rule, args.remap))
    try:
        result = replay(args.log, args.window_periods, args.hop_periods,
                        args.hysteresis_windows, remap=remap)
        write_outputs(result, args.csv, args.out_json)
        if args.rerun:
            from ..io.rerun_log import log_recording
            log_recording(args.log, args.rerun, remap=remap)
    except OSError as exc:
        raise ValueError(f'{exc.filename or args.log}: {exc.strerror or exc}') from None
    if args.json:
        print(json.dumps(result.timeline_json()))
    else:
        print(format_table(result))
        speed = result.sim_seconds and result.log_seconds / max(result.wall_seconds, 1e-9)
        print(describe_counts(recorder_counts(args.log)))
        print(f'{result.windows} windows, {len(result.resets)} window resets; '
              f'{result.log_seconds:.1f} s of recording analysed in {result.wall_seconds:.2f} s '
              f'({speed:.0f}x real time)')
    # 2: nothing in the log to analyse, or no window in a stream with problems (e.g. two
    # publishers interleaved on the state topic)
    status = 0 if result.state_rows and (result.windows or result.report.ok) else 2
    if not result.report.ok:
        print(f'gear-twin replay: {"warning" if status == 0 else "error"}: {result.report}',
              file=sys.stderr)
    return status


def run_reindex(args):
    from ..io.bag.losses import describe_counts, recorder_counts
    from ..io.bag.reindex import reindex
    try:
        report = reindex(args.log, args.output)
    except OSError as exc:
        raise ValueError(f'{exc.filename or args.log}: {exc.strerror or exc}') from None
    print(f'{args.output or args.log}: {report.messages} messages rewritten with summary, index '
          'and metadata.yaml')
    print(describe_counts(recorder_counts(args.output or args.log)))
    if not report.ok:
        print(f'gear-twin reindex: warning: what was not rewritten: {report}', file=sys.stderr)
    return 0


HANDLERS = {'point': run_point, 'sweep': run_sweep, 'map': run_map, 'envelope': run_envelope,
            'calibrate': run_calibrate,
            'reproduce': run_reproduce, 'replay': run_replay, 'reindex': run_reindex}


def main(argv):
    """Run the offline subcommand ``argv`` (``sys.argv[1:]`` form); return the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return HANDLERS[args.command](args)
    except ValueError as exc:
        print(f'gear-twin {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130

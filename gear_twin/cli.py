"""
The ``gear-twin`` command: the source's study (point, sweep) and the ROS executables.

Bad arguments give one line on stderr and exit status 2, never a traceback.
"""

import argparse
import csv
import json
import math
import os
import sys

import numpy as np

from .core.calibration import HYPOTHESES, SPACES
from .core.params import PRESET_NAMES, preset
from .core.study import SWEEP_MODES, StudySettings, analyse_points, sweep, sweep_values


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
    p.add_argument('--transient', type=int, default=1000, help='forcing periods discarded')
    p.add_argument('--periods', type=int, default=200, help='forcing periods recorded')
    p.add_argument('--steps-per-period', type=int, default=256, help='RK4 steps per period')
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


def build_parser():
    parser = _Parser(prog='gear-twin', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)

    pt = sub.add_parser('point', help='analyse one (omega, backlash) point: regime, LLE, figure')
    pt.add_argument('--omega', type=_finite, default=None, help='nondimensional mesh frequency')
    pt.add_argument('--backlash', type=_finite, default=None,
                    help='half backlash b (units of b_c)')
    _add_study_options(pt)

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
    sw.add_argument('--rerun', default=None, metavar='OUT.rrd',
                    help='also export the sweep to Rerun')
    _add_distributed_options(sw, default_local=False)
    _add_study_options(sw)

    mp = sub.add_parser('map', help='2-D regime map over (omega, backlash) on a dask cluster')
    mp.add_argument('--omega', type=_finite, nargs=2, default=(2.2, 3.1), metavar=('LO', 'HI'))
    mp.add_argument('--backlash', type=_finite, nargs=2, default=(0.04, 1.2),
                    metavar=('LO', 'HI'), help='log-spaced')
    mp.add_argument('--points', type=int, nargs=2, default=(46, 41), metavar=('N_OMEGA', 'N_B'))
    mp.add_argument('--no-progress', action='store_true', help='no progress bar')
    _add_distributed_options(mp, default_local=True)
    _add_study_options(mp)

    cal = sub.add_parser('calibrate', help="search the source's omitted constants against its "
                                           'published tables')
    cal.add_argument('--hypothesis', nargs='+', default=list(HYPOTHESES), choices=HYPOTHESES)
    cal.add_argument('--space', nargs='+', default=['grid', 'sobol'], choices=SPACES,
                     help='candidate sets: a coarse grid and/or a wider Sobol sample')
    cal.add_argument('--results', default='calibration/results.jsonl',
                     help='JSON-lines results file (resumed if it exists)')
    cal.add_argument('--chunk', type=int, default=2, help='candidates per task')
    cal.add_argument('--limit', type=int, default=None, help='evaluate at most N new candidates')
    cal.add_argument('--top', type=int, default=5, help='candidates listed per hypothesis')
    cal.add_argument('--rescore', type=int, default=0, metavar='K',
                     help='re-run the best K of each hypothesis with the full 1000 + 200 '
                          'periods into RESULTS with suffix .rescored.jsonl')
    cal.add_argument('--no-progress', action='store_true', help='no progress bar')
    cal.add_argument('--json', action='store_true', help='print the ranking as JSON')
    _add_distributed_options(cal, default_local=True)

    rep = sub.add_parser('reproduce', help="the source's whole study, published vs gear_twin, "
                                           'into one folder')
    rep.add_argument('--out', default='docs/reproduction', help='output folder')
    rep.add_argument('--preset', default='seed',
                     help=f'parameter preset ({", ".join(PRESET_NAMES)})')
    rep.add_argument('--map-points', type=int, nargs=2, default=(46, 41),
                     metavar=('N_OMEGA', 'N_B'))
    _add_distributed_options(rep, default_local=True)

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
    rp.add_argument('--publish', action='store_true',
                    help='republish to the original topics with /clock (like ros2 bag play)')
    rp.add_argument('--rate', type=_finite, default=1.0, help='playback rate for --publish')

    for name in ('sim', 'monitor', 'record', 'viz'):
        ros = sub.add_parser(name, help=f'run the ROS 2 {name} node (same as ros2 run gear_twin '
                                        f'{name})', add_help=False)
        ros.add_argument('ros_args', nargs=argparse.REMAINDER)
    return parser


def _base_params(args):
    base = preset(args.preset)
    changes = {'bearing_clearances': bool(args.bearing_clearances)}
    if args.omega is not None:
        changes['omega'] = args.omega
    if args.backlash is not None:
        changes['backlash'] = args.backlash
    return base.with_changes(**changes)


def _settings(args, samples_per_period=1):
    return StudySettings(transient_periods=args.transient, record_periods=args.periods,
                         steps_per_period=args.steps_per_period,
                         samples_per_period=samples_per_period)


def _out_dir(args):
    if args.out:
        os.makedirs(args.out, exist_ok=True)
    return args.out


def run_point(args):
    from .plots import point_figure
    params = _base_params(args)
    settings = _settings(args, samples_per_period=64)
    (res,) = analyse_points([params], settings)
    out = _out_dir(args)
    if out:
        name = f'point_omega{params.omega:g}_b{params.backlash:g}'
        point_figure(res, settings.samples_per_period, os.path.join(out, name + '.png'))
        np.savez_compressed(os.path.join(out, name + '.npz'), history=res.history,
                            section=res.section, peaks=res.peaks, local_lle=res.local_lle,
                            **{k: v for k, v in res.summary().items() if v is not None})
    summary = res.summary()
    if args.json:
        print(json.dumps({k: summary[k] for k in ('omega', 'backlash', 'regime', 'period', 'lle',
                                                  'lle2')}))
    else:
        print(f'omega = {res.omega:g}, backlash = {res.backlash:g}: {res.regime}'
              f'{f" (period {res.period})" if res.period else ""}, lambda1 = {res.lle:.5f}, '
              f'lambda2 = {res.lle2:.5f}, lambda_mesh = {res.lle_mesh:.5f}, '
              f'confidence {res.confidence:.2f}\n  {res.reason}')
    return 0


def _write_sweep(out, name, values, results):
    period = np.array([r.period or 0 for r in results])
    np.savez_compressed(
        os.path.join(out, f'sweep_{name}.npz'), parameter=values,
        lle=[r.lle for r in results], lle2=[r.lle2 for r in results],
        lle_mesh=[r.lle_mesh for r in results], period=period,
        regime=np.array([r.regime for r in results]),
        poincare_z5z6=np.stack([r.section[:, 4:6] for r in results]),
        peaks=np.concatenate([r.peaks for r in results]),
        peak_offsets=np.cumsum([0] + [r.peaks.size for r in results]))
    with open(os.path.join(out, f'sweep_{name}.csv'), 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow([name, 'regime', 'period', 'lle', 'lle2', 'lle_mesh', 'confidence',
                    'z5_maxima'])
        for v, r in zip(values, results):
            maxima = ';'.join(f'{x:.6g}' for x in np.unique(np.round(r.peaks, 6)))
            w.writerow([f'{v:.8g}', r.regime, r.period or '', f'{r.lle:.6g}', f'{r.lle2:.6g}',
                        f'{r.lle_mesh:.6g}', r.confidence, maxima])


def _progress(args, total, unit, desc):
    if args.no_progress:
        return None
    from tqdm import tqdm
    return tqdm(total=total, unit=unit, desc=desc, file=sys.stderr)


def _distributed_sweep(args, base, values, settings, bar):
    from functools import partial
    from .distributed import chunked, run_chunks
    if args.mode != 'fresh':
        raise ValueError('continuation sweeps are sequential: use --mode fresh with --scheduler')
    params = [base.with_changes(**{args.parameter: float(v)}) for v in values]
    chunks = chunked(params, max(len(params) // (4 * (args.workers or os.cpu_count())), 1))
    parts = [None] * len(chunks)
    for i, res in run_chunks(partial(analyse_points, settings=settings), chunks,
                             args.scheduler, args.workers):
        parts[i] = res
        if bar:
            bar.update(bar.total * len(res) / len(params))
    return [r for part in parts for r in part]


def run_map(args):
    from .core.published import STUDIES
    from . import regime_map
    base = preset(args.preset).with_changes(bearing_clearances=bool(args.bearing_clearances))
    for lo, hi, name in ((*args.omega, 'omega'), (*args.backlash, 'backlash')):
        sweep_values(name, lo, hi, 2)
    if min(args.points) < 2:
        raise ValueError('--points must be >= 2 in both directions')
    omegas = np.linspace(*args.omega, args.points[0])
    if args.backlash[0] <= 0:
        raise ValueError('--backlash range must be > 0 (log-spaced)')
    backlashes = np.geomspace(*args.backlash, args.points[1])
    bar = _progress(args, omegas.size * backlashes.size, 'point', 'regime map')
    try:
        codes, periods, lle = regime_map.compute(base, omegas, backlashes, _settings(args),
                                                 args.scheduler, args.workers,
                                                 progress=bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    out = _out_dir(args) or '.'
    np.savez_compressed(os.path.join(out, 'regime_map.npz'), omega=omegas, backlash=backlashes,
                        regime=codes, period=periods, lle=lle)
    regime_map.figure(omegas, backlashes, codes, periods, os.path.join(out, 'regime_map.png'),
                      STUDIES)
    from .io.rerun_log import log_regime_map
    log_regime_map(omegas, backlashes, codes, periods, lle, os.path.join(out, 'regime_map.rrd'))
    print(f'regime map {codes.shape[1]} x {codes.shape[0]} written to {out}/regime_map.'
          '{npz,png,rrd}')
    return 0


def run_calibrate(args):
    from . import calibrate
    from .core.calibration import search_space
    os.makedirs(os.path.dirname(os.path.abspath(args.results)), exist_ok=True)
    total = sum(len(search_space(h, sp)) for h in args.hypothesis for sp in args.space)
    bar = _progress(args, total, 'candidate', 'calibrate')
    if bar:
        bar.update(len({r['key'] for r in calibrate.load(args.results)}))
    try:
        records = calibrate.run(args.hypothesis, args.results, args.scheduler, args.workers,
                                args.chunk, progress=bar.update if bar else None,
                                limit=args.limit, spaces=args.space)
    finally:
        if bar:
            bar.close()
    if args.rescore:
        best = [calibrate.candidate_of(r) for h in args.hypothesis
                for r in calibrate.ranking(records, h)[:args.rescore]]
        path = args.results.replace('.jsonl', '') + '.rescored.jsonl'
        records = calibrate.run([], path, args.scheduler, args.workers, 1,
                                settings=StudySettings(), candidates=best)
        print(f'rescored with the full settings: {path}')
    ranking = {h: calibrate.ranking(records, h)[:args.top] for h in args.hypothesis}
    if args.json:
        keys = ('key', 'score', 's_samples', 's_grid', 'boundary_distance')
        print(json.dumps({h: [{k: r[k] for k in keys} for r in rs]
                          for h, rs in ranking.items()}))
        return 0
    rejected = sum(1 for r in records if r.get('rejected'))
    print(f'{len(records)} candidates in {args.results} ({rejected} rejected as implausible)')
    for h, rs in ranking.items():
        print(f'hypothesis {h}: best {len(rs)}')
        for r in rs:
            print(f"  {r['score']:.3f}  samples {r['s_samples']:.2f}  grid {r['s_grid']:.2f}  "
                  f"boundaries {r['boundary_distance']:.2f}  {r['key']}")
    return 0


def run_reproduce(args):
    from .reproduce import run
    if min(args.map_points) < 2:
        raise ValueError('--map-points must be >= 2 in both directions')
    preset(args.preset)
    text = run(args.out, args.preset, map_points=tuple(args.map_points),
               scheduler=args.scheduler, workers=args.workers,
               log=lambda m: print(m, file=sys.stderr, flush=True))
    print(text)
    return 0


def run_replay(args):
    from .replay import format_table, replay, write_outputs
    remap = {}
    for item in args.remap:
        if ':=' not in item:
            raise ValueError(f'--remap takes FROM:=TO, got {item!r}')
        src, dst = item.split(':=', 1)
        remap[src] = dst
    if args.publish:
        from .nodes.replay import main as publish_main
        return publish_main(args.log, args.rate, remap)
    result = replay(args.log, args.window_periods, args.hop_periods, args.hysteresis_windows,
                    remap=remap)
    write_outputs(result, args.csv, args.out_json)
    if args.rerun:
        from .io.rerun_log import log_recording
        log_recording(args.log, args.rerun, remap=remap)
    if args.json:
        print(json.dumps(result.timeline_json()))
    else:
        print(format_table(result))
        speed = result.sim_seconds and result.log_seconds / max(result.wall_seconds, 1e-9)
        print(f'{result.windows} windows, {len(result.resets)} window resets; '
              f'{result.log_seconds:.1f} s of recording analysed in {result.wall_seconds:.2f} s '
              f'({speed:.0f}x real time)')
    if not result.report.ok:
        print(f'gear-twin replay: warning: {result.report}', file=sys.stderr)
    return 0 if result.report.messages else 2


def run_sweep(args):
    from .plots import sweep_figure
    values = sweep_values(args.parameter, args.start, args.stop, args.points)
    base = _base_params(args)
    settings = _settings(args)
    total = (settings.transient_periods + settings.record_periods) * (
        1 if args.mode == 'fresh' else len(values))
    bar = _progress(args, total, 'period', f'sweep {args.parameter}')
    try:
        if args.scheduler or args.workers:
            results = _distributed_sweep(args, base, values, settings, bar)
        else:
            results = sweep(base, args.parameter, values, settings, args.mode,
                            progress=bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    out = _out_dir(args)
    if out:
        _write_sweep(out, args.parameter, values, results)
        sweep_figure(args.parameter, values, results,
                     os.path.join(out, f'sweep_{args.parameter}.png'))
    if args.rerun:
        from .io.rerun_log import log_sweep
        log_sweep(args.parameter, values, results, args.rerun)
    if args.json:
        print(json.dumps([{'parameter': float(v), 'regime': r.regime, 'period': r.period,
                           'lle': r.lle} for v, r in zip(values, results)]))
    else:
        for v, r in zip(values, results):
            print(f'{args.parameter} = {v:.6g}: {r.regime}'
                  f'{f" (period {r.period})" if r.period else ""}, lambda1 = {r.lle:.5f}')
    return 0


def run_ros(args):
    import importlib
    node = importlib.import_module(f'.nodes.{args.command}', __package__)
    return node.main([sys.argv[0]] + args.ros_args)


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    handlers = {'point': run_point, 'sweep': run_sweep, 'map': run_map,
                'calibrate': run_calibrate, 'reproduce': run_reproduce, 'replay': run_replay,
                'sim': run_ros,
                'monitor': run_ros, 'record': run_ros, 'viz': run_ros}
    try:
        return handlers[args.command](args)
    except ValueError as exc:
        print(f'gear-twin {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())

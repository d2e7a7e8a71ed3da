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
    _add_study_options(sw)

    for name in ('sim', 'monitor'):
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


def run_sweep(args):
    from .plots import sweep_figure
    values = sweep_values(args.parameter, args.start, args.stop, args.points)
    base = _base_params(args)
    settings = _settings(args)
    total = (settings.transient_periods + settings.record_periods) * (
        1 if args.mode == 'fresh' else len(values))
    bar = None
    if not args.no_progress:
        from tqdm import tqdm
        bar = tqdm(total=total, unit='period', desc=f'sweep {args.parameter}', file=sys.stderr)
    try:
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
    if args.json:
        print(json.dumps([{'parameter': float(v), 'regime': r.regime, 'period': r.period,
                           'lle': r.lle} for v, r in zip(values, results)]))
    else:
        for v, r in zip(values, results):
            print(f'{args.parameter} = {v:.6g}: {r.regime}'
                  f'{f" (period {r.period})" if r.period else ""}, lambda1 = {r.lle:.5f}')
    return 0


def run_ros(args):
    from .nodes import monitor, sim
    node_main = sim.main if args.command == 'sim' else monitor.main
    return node_main([sys.argv[0]] + args.ros_args)


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    handlers = {'point': run_point, 'sweep': run_sweep, 'sim': run_ros, 'monitor': run_ros}
    try:
        return handlers[args.command](args)
    except ValueError as exc:
        print(f'gear-twin {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())

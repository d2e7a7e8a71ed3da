"""
Output files of the offline study commands: a point's NPZ and figure, a sweep's NPZ, CSV, figure.

Every file names its columns; units are those of ``core.study`` (nondimensional: z in b_c,
exponents per unit of t = omega_n tau).
"""

import csv
import os

import numpy as np

from .figures import point_figure, sweep_figure


def point_files(out, result, samples_per_period):
    """Write ``point_omega<w>_b<b>.png`` and ``.npz`` of one analysed point into ``out``."""
    name = f'point_omega{result.omega:g}_b{result.backlash:g}'
    point_figure(result, samples_per_period, os.path.join(out, name + '.png'))
    np.savez_compressed(os.path.join(out, name + '.npz'), history=result.history,
                        section=result.section, peaks=result.peaks, local_lle=result.local_lle,
                        **{k: v for k, v in result.summary().items() if v is not None})
    return name


def sweep_files(out, name, values, results):
    """Write ``sweep_<name>.npz``, ``.csv`` and ``.png`` of a sweep over ``name`` into ``out``."""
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
    sweep_figure(name, values, results, os.path.join(out, f'sweep_{name}.png'))

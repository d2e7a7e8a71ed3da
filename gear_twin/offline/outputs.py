"""
Output files of the offline study commands: a point's NPZ and figure, a sweep's NPZ, CSV, figure.

Every file names its columns; units are those of ``core.study`` (nondimensional: z in b_c,
exponents per unit of t = omega_n tau).
"""

from __future__ import annotations

import csv
import os
from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

from ..core.study import SECTION_Z5Z6

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from ..core.study import PointResult

from .figures import point_figure, sweep_figure


def point_files(out: str, result: PointResult, samples_per_period: int) -> str:
    """
    Write ``point_omega<w>_b<b>.png`` and ``.npz`` of one analysed point into ``out``.

    Returns the files' name without extension. ``samples_per_period``: of ``result.history``.
    """
    name = f'point_omega{result.omega:g}_b{result.backlash:g}'
    point_figure(result, samples_per_period, os.path.join(out, name + '.png'))
    np.savez_compressed(os.path.join(out, name + '.npz'), history=result.history,
                        section=result.section, peaks=result.peaks, local_lle=result.local_lle,
                        **{k: v for k, v in result.summary().items() if v is not None})
    return name


def sweep_files(out: str, name: str, values: ArrayLike, results: Sequence[PointResult],
                branches: Optional[Sequence[Sequence[PointResult]]] = None) -> None:
    """
    Write ``sweep_<name>.npz``, ``.csv`` and ``.png`` of a sweep over ``name`` into ``out``.

    Parameters
    ----------
    out : str
        The folder.
    name : str
        The swept parameter.
    values : array_like, shape (n,)
        Its values (nondimensional).
    results : sequence of PointResult, length n
        The point at each value.
    branches : sequence of sequences of PointResult, optional
        Per value, the other attractors' PointResults (``--ics``); the NPZ then holds them as
        ``branch_*`` arrays (one row per other attractor), the CSV counts them, the figure
        draws them.

    """
    period = np.array([r.period or 0 for r in results])
    extra = {}
    if branches is not None:
        others = [(v, b) for v, bs in zip(values, branches) for b in bs]
        extra = dict(branch_parameter=[v for v, _ in others],
                     branch_regime=np.array([b.regime for _, b in others], dtype=str),
                     branch_period=[b.period or 0 for _, b in others],
                     branch_lle=[b.lle for _, b in others],
                     branch_lle_stderr=[b.lle_stderr for _, b in others])
    np.savez_compressed(
        os.path.join(out, f'sweep_{name}.npz'), parameter=values,
        lle=[r.lle for r in results], lle_stderr=[r.lle_stderr for r in results],
        lle2=[r.lle2 for r in results], lle2_stderr=[r.lle2_stderr for r in results],
        lle_mesh=[r.lle_mesh for r in results], period=period,
        regime=np.array([r.regime for r in results]),
        poincare_z5z6=np.stack([r.section[:, SECTION_Z5Z6] for r in results]),
        peaks=np.concatenate([r.peaks for r in results]),
        peak_offsets=np.cumsum([0] + [r.peaks.size for r in results]),
        settled=[bool(r.settled) for r in results], **extra)
    with open(os.path.join(out, f'sweep_{name}.csv'), 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow([name, 'regime', 'period', 'lle', 'lle_stderr', 'lle2', 'lle2_stderr',
                    'lle_mesh', 'confidence', 'settled', 'other_attractors', 'z5_maxima'])
        for i, (v, r) in enumerate(zip(values, results)):
            maxima = ';'.join(f'{x:.6g}' for x in np.unique(np.round(r.peaks, 6)))
            w.writerow([f'{v:.8g}', r.regime, r.period or '', f'{r.lle:.6g}',
                        f'{r.lle_stderr:.3g}', f'{r.lle2:.6g}', f'{r.lle2_stderr:.3g}',
                        f'{r.lle_mesh:.6g}', r.confidence, r.settled,
                        len(branches[i]) if branches is not None else '', maxima])
    sweep_figure(name, values, results, os.path.join(out, f'sweep_{name}.png'), branches)
